"""The Montezuma recipe travels with the registered id, so nobody needs to know its switches.

`sb3-prl train --env sb3_prl/MontezumaRevenge-PRL-v0` (stock DQN, zoo_configs/dqn.yml)
gets terminal subgoal timeouts, 3-step returns and gamma 0.95; `--algo prl_dqn`
(prl_dqn.yml) adds ε per subgoal, Double DQN and Polyak targets and a decayed learning
rate (docs/results.md, "Montezuma ablation"). Envs with no entry in prl_dqn.yml keep dqn.yml's.
"""

from __future__ import annotations

from typing import Any

import pytest
from stable_baselines3 import DQN

from sb3_prl.core.wrapper import find_prl_wrapper
from sb3_prl.learn.buffers import DictNStepReplayBuffer
from sb3_prl.learn.dqn import PRLDQN
from sb3_prl.run.config import TrainConfig, apply_zoo_defaults
from sb3_prl.run.envs import make_env
from sb3_prl.run.models import build_model
from sb3_prl.run.zoo_files import zoo_entry

MONTEZUMA = "sb3_prl/MontezumaRevenge-PRL-v0"


def test_prl_dqn_reads_its_own_entry_then_dqns() -> None:
    montezuma, path = zoo_entry(MONTEZUMA, "prl_dqn")
    assert path.name == "prl_dqn.yml" and montezuma is not None
    assert montezuma["gamma"] == 0.95
    assert montezuma["env_kwargs"]["timeout_terminates"] is True
    assert montezuma["double_q"] is True
    keydoor, path = zoo_entry("sb3_prl/KeyDoor-PRL-v0", "prl_dqn")
    assert path.name == "dqn.yml" and keydoor == zoo_entry("sb3_prl/KeyDoor-PRL-v0", "dqn")[0]
    stock, _ = zoo_entry(MONTEZUMA, "dqn")  # stock DQN's share: no ε per subgoal, no Double DQN
    assert stock is not None and stock["gamma"] == 0.95
    assert stock["env_kwargs"]["timeout_terminates"] is True
    assert "subgoal_exploration" not in stock and "double_q" not in stock


@pytest.mark.parametrize("algo", ["prl_dqn", "dqn"])
def test_the_registered_id_builds_the_recipe_its_algo_carries(algo: str) -> None:
    """prl_dqn: the whole recipe; stock DQN: the timeouts, 3-step returns and gamma."""
    pytest.importorskip("ale_py")
    config = TrainConfig(env_id=MONTEZUMA, algo=algo)
    apply_zoo_defaults(config)
    env = make_env(config)
    model = build_model(config, env, buffer_size=64, learning_starts=0)
    prl = find_prl_wrapper(env)
    assert prl is not None and prl.reward.timeout_terminates and prl.source.max_subgoal_steps == 200
    assert isinstance(model.replay_buffer, DictNStepReplayBuffer)
    assert model.replay_buffer.n_steps == 3 and model.gamma == 0.95
    if algo == "dqn":
        assert type(model) is DQN  # stock SB3, untouched
    else:
        assert isinstance(model, PRLDQN) and model.double_q
        assert model.subgoal_exploration is not None
        # 2e-4 while the skills are first learned, 1e-4 from 30% of the run on
        rates = [model.lr_schedule(progress) for progress in (1.0, 0.7, 0.0)]
        assert rates == pytest.approx([2e-4, 1e-4, 1e-4])
    env.close()


# The commands that gave docs/results.md's standard-protocol rows, each with the algorithm
# whose shipped entry it must equal: PRLDQN's whole recipe, and the stock path's (DQN).
RECIPES = {
    "prl_dqn": (
        "prl-eps",
        "PRLDQN",
        "--methods prl-eps --protocols standard --timeout-terminates --n-steps 3 --gamma 0.95 "
        "--double-q --tau 0.005 --target-update-interval 4 --exploration-final-eps 0.01 "
        "--learning-rate 2e-4 --learning-rate-decay 1e-4,0.3 "
        "--variant tt+nstep3+ledges+g95+ddqn+polyak+floor01+lin2to1e-4at300k --steps 1000000 "
        "--seeds 0",
    ),
    "dqn": (
        "prl-dqn",
        "DQN",
        "--methods prl-dqn --protocols standard --timeout-terminates --n-steps 3 --gamma 0.95 "
        "--variant tt+nstep3+ledges+g95 --steps 500000 --seeds 0",
    ),
}


@pytest.mark.parametrize("algo", list(RECIPES))
def test_the_benchmarks_runs_trained_the_shipped_config(algo: str) -> None:
    """benchmarks/montezuma/montezuma.py builds its own env and model; its recipe rows count for
    `sb3-prl train --algo <algo>` only while both make the same game and the same model."""
    pytest.importorskip("ale_py")
    from benchmark_scripts import load_script
    from script_args import parse_args

    from sb3_prl.run.models import TRUSTED, algo_kwargs

    method, model_class, command = RECIPES[algo]
    bench = load_script("montezuma.py", "montezuma_benchmark")
    args = parse_args(bench.Args, command.split())
    made: dict[str, Any] = {}
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(bench, model_class, lambda policy, env, **kwargs: made.update(kwargs))
        bench.make_model(method, None, args, 0)
    config = TrainConfig(env_id=MONTEZUMA, algo=algo)
    apply_zoo_defaults(config)
    shipped = algo_kwargs(config.hyperparams or {}, TRUSTED)
    if algo == "prl_dqn":
        exploration = made.pop("subgoal_exploration")
        assert exploration == {"anneal_on": "attempts", **shipped.pop("subgoal_exploration")}
        assert made.pop("double_q") is shipped.pop("double_q", False)
        # PRLDQN makes the config's decay the schedule of the benchmark's --learning-rate-decay
        decay = shipped.pop("learning_rate_decay")
        rate = PRLDQN(
            "MlpPolicy",
            "CartPole-v1",
            learning_rate=shipped.pop("learning_rate"),
            learning_rate_decay=decay,
            _init_setup_model=False,
        ).learning_rate
        assert vars(made.pop("learning_rate")) == vars(rate)
    else:  # DQN's global ε schedule is a fraction of the run: the same steps to its floor
        entry, _ = zoo_entry(MONTEZUMA, algo)
        assert entry is not None
        assert args.steps * made.pop("exploration_fraction") == pytest.approx(
            float(entry["n_timesteps"]) * shipped.pop("exploration_fraction")
        )
    assert {k: made[k] for k in shipped} == shipped
    assert made.keys() - shipped.keys() == {"seed", "device"}

    ours, theirs = bench.make_env(method, "standard", args), make_env(config)
    for env in (ours, theirs):
        env.reset(seed=0)
    prl, zoo = find_prl_wrapper(ours), find_prl_wrapper(theirs)
    assert prl is not None and zoo is not None
    settings = [(p.source.max_subgoal_steps, p.reward, p.reward_mode) for p in (prl, zoo)]
    assert settings[0] == settings[1]  # the subgoal limit, the whole reward, its mode
    ale, zoo_ale = ours.unwrapped.ale, theirs.unwrapped.ale  # type: ignore[attr-defined]
    assert ale.getFloat("repeat_action_probability") == zoo_ale.getFloat(
        "repeat_action_probability"
    )
    frames = zoo_ale.getInt("max_num_frames_per_episode")
    assert ale.getInt("max_num_frames_per_episode") == frames
    assert prl.games.max_game_steps == frames // 4 and zoo.games.max_game_steps in (
        None,
        frames // 4,
    )
    assert ours.observation_space == theirs.observation_space
    ours.close()
    theirs.close()
