"""rl-zoo trains and replays sb3-prl's envs through its own entry points."""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rl_zoo3")

CONFIGS = Path(__file__).resolve().parent.parent / "zoo_configs"


def zoo(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=240)


@pytest.mark.slow  # about 15-35 s: CI runs it with -m slow
def test_rl_zoo_trains_and_enjoys_prl_dqn_on_keydoor(tmp_path: Path) -> None:
    train = zoo(
        sys.executable,
        "-m",
        "rl_zoo3.train",
        "--algo",
        "dqn",
        "--env",
        "sb3_prl/KeyDoor-v0",
        "--gym-packages",
        "sb3_prl",
        "-conf",
        str(CONFIGS / "dqn.yml"),
        "-n",
        "1500",
        "-params",
        "learning_starts:100",  # games are won by the end: success rates are not all 0
        "--eval-freq",
        "-1",
        "-f",
        "logs",
        cwd=tmp_path,
    )
    assert train.returncode == 0, train.stderr[-2000:]
    run = tmp_path / "logs" / "dqn" / "sb3_prl-KeyDoor-v0_1"
    assert (run / "sb3_prl-KeyDoor-v0.zip").is_file()
    # rl-zoo's Monitor sits on the base env, inside the wrapper: its rows are whole games.
    rows = (run / "0.monitor.csv").read_text().splitlines()[2:]
    games = [(float(row.split(",")[0]), int(row.split(",")[1])) for row in rows]
    # a key-door game ends when the door opens (reward 1) or at its 100-step limit; a
    # controller episode (one subgoal) would be a row of reward 0, a few steps long
    assert games and all(r == 1.0 or length == 100 for r, length in games), games
    assert sum(length for _, length in games) <= 1500
    enjoy = zoo(
        sys.executable,
        "-m",
        "rl_zoo3.enjoy",
        "--algo",
        "dqn",
        "--env",
        "sb3_prl/KeyDoor-v0",
        "--gym-packages",
        "sb3_prl",
        "-f",
        "logs",
        "-n",
        "50",
        "--no-render",
        cwd=tmp_path,
    )
    assert enjoy.returncode == 0, enjoy.stderr[-2000:]
    # rl-zoo's own numbers: success_rate is a rate of games (the same as the callback's
    # game/is_success_mean), while time/episodes counts subgoal attempts, game/games games.
    last = _last_table(train.stdout)
    assert last["success_rate"] == last["is_success_mean"] > 0
    assert 0 < last["games"] < last["episodes"]
    # sb3-prl evaluate reads the rl-zoo folder (OrderedDict YAML and all) and plays games.
    evaluate = zoo("sb3-prl", "evaluate", str(run), "--games", "3", cwd=tmp_path)
    assert evaluate.returncode == 0, evaluate.stderr[-2000:]
    assert "(rl-zoo run) on sb3_prl/KeyDoor-v0, 3 games:" in evaluate.stdout
    assert "success rate" in evaluate.stdout


def _last_table(stdout: str) -> dict[str, float]:
    """The last of SB3's logger tables in a training's stdout, as {key: value}."""
    table: dict[str, float] = {}
    for line in stdout.splitlines():
        cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
        if len(cells) == 2 and cells[1]:
            with contextlib.suppress(ValueError):
                table[cells[0]] = float(cells[1])
    return table


def test_sb3s_success_rate_counts_games_and_game_metrics_count_them() -> None:
    from stable_baselines3 import DQN

    from sb3_prl.run.config import KEYDOOR_DQN, TrainConfig
    from sb3_prl.run.envs import make_env
    from sb3_prl.run.game_metrics import GameMetricsCallback

    env = make_env(TrainConfig())  # sb3-prl train's env: GameStatistics outside the wrapper
    model = DQN("MultiInputPolicy", env, seed=0, **{**KEYDOOR_DQN, "learning_starts": 100})
    metrics = GameMetricsCallback()
    model.learn(1_500, callback=metrics)
    games = len(env.get_wrapper_attr("get_episode_rewards")())  # the Monitor on the game
    assert games == metrics.n_games > 1
    # SB3 keeps its last 100: one entry per game in both, success read where a game ends.
    assert len(model.ep_success_buffer) == len(model.ep_info_buffer) == min(games, 100)
    recent = [bool(game["is_success"]) for game in metrics.games]  # also the last 100 games
    assert list(model.ep_success_buffer) == recent
    assert model._episode_num > games  # SB3's "episodes" are subgoal attempts


def test_rl_zoo_is_run_with_one_torch_thread_unless_told(monkeypatch: pytest.MonkeyPatch) -> None:
    import rl_zoo3.train

    from sb3_prl.run.zoo import run_zoo

    seen: list[list[str]] = []
    monkeypatch.setattr(rl_zoo3.train, "train", lambda: seen.append(list(sys.argv)))
    run_zoo("train", ["--algo", "dqn"])
    run_zoo("train", ["--algo", "dqn", "--num-threads", "2"])
    assert seen[0][-2:] == ["--num-threads", "1"] and seen[1].count("--num-threads") == 1


def test_prl_options_reach_the_training_and_the_evaluation_envs() -> None:
    from stable_baselines3.common.callbacks import EvalCallback
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_prl.core.wrapper import find_prl_wrapper
    from sb3_prl.learn import PRLDQN

    options = {"max_subgoal_steps": 7, "intrinsic_reward": 2.5, "deviation_penalty": 0.3}
    train_env = make_vec_env("sb3_prl/KeyDoor-PRL-v0")
    eval_env = make_vec_env("sb3_prl/KeyDoor-PRL-v0")
    model = PRLDQN("MultiInputPolicy", train_env, prl_options=options, learning_starts=10)
    model.learn(20, callback=[EvalCallback(eval_env, eval_freq=10_000)])
    for env in (train_env, eval_env):
        prl = find_prl_wrapper(env.envs[0])
        assert prl is not None
        assert (
            prl.source.max_subgoal_steps,
            prl.reward.intrinsic_weight,
            prl.reward.deviation_penalty,
        ) == (7, 2.5, 0.3)


def test_prl_options_reach_a_loaded_models_env_and_a_new_one(tmp_path: Path) -> None:
    """A resumed, evaluated or published model plays the env it was trained on."""
    from stable_baselines3.common.env_util import make_vec_env

    from sb3_prl.core.wrapper import find_prl_wrapper
    from sb3_prl.learn import PRLDQN

    def limit(venv: Any) -> int:
        prl = find_prl_wrapper(venv.envs[0])
        assert prl is not None
        return prl.source.max_subgoal_steps

    model = PRLDQN(
        "MultiInputPolicy",
        make_vec_env("sb3_prl/KeyDoor-PRL-v0"),
        prl_options={"max_subgoal_steps": 7},
        learning_starts=10,
    )
    model.save(tmp_path / "model.zip")
    fresh = make_vec_env("sb3_prl/KeyDoor-PRL-v0")
    assert limit(fresh) != 7
    loaded = PRLDQN.load(tmp_path / "model.zip", env=fresh)
    assert loaded.prl_options == {"max_subgoal_steps": 7} and limit(fresh) == 7
    another = make_vec_env("sb3_prl/KeyDoor-PRL-v0")
    loaded.set_env(another)
    assert limit(another) == 7


def test_prl_options_reach_envs_in_other_processes_and_name_an_env_without_prl() -> None:
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from sb3_prl.common.errors import ConfigError
    from sb3_prl.envs.keydoor import PICKUP, make_keydoor_prl_env
    from sb3_prl.learn.dqn import configure_prl

    # A factory, not the id: a worker process has not imported sb3_prl, which registers it.
    venv = make_vec_env(make_keydoor_prl_env, n_envs=2, vec_env_cls=SubprocVecEnv)
    try:
        configure_prl(venv, {"max_subgoal_steps": 7})
        venv.seed(0)
        venv.reset()
        for step in range(1, 8):  # a pickup with no key changes nothing: only the limit ends it
            _, _, dones, infos = venv.step(np.array([PICKUP, PICKUP]))
            assert list(dones) == [step == 7] * 2
        assert all(info["subgoal_timeout"] for info in infos)
    finally:
        venv.close()
    plain = make_vec_env("CartPole-v1", n_envs=1, vec_env_cls=SubprocVecEnv)
    try:
        with pytest.raises(
            ConfigError,
            match=r"PlannerGuidedWrapper in every env of the "
            r"SubprocVecEnv; env\(s\) \[0\] have none",
        ):
            configure_prl(plain, {"max_subgoal_steps": 7})
    finally:
        plain.close()


@pytest.mark.slow  # about 15-35 s: CI runs it with -m slow
def test_two_optuna_workers_fill_one_study_with_prl_options(tmp_path: Path) -> None:
    """rl-zoo's own -optimize, two processes, one journal storage (as on one machine)."""
    import optuna

    from sb3_prl.run.sweeps import convert_prl_dqn_params

    storage = tmp_path / "study.log"
    command = ["sb3-prl", "zoo", "train", "--algo", "prl_dqn", "--env", "sb3_prl/KeyDoor-v0"]
    command += ["-conf", str(CONFIGS / "dqn.yml"), "-optimize", "--storage", str(storage)]
    command += ["--study-name", "prl", "--n-trials", "2", "-n", "200", "--n-evaluations", "1"]
    command += ["--eval-episodes", "1", "--sampler", "random", "--pruner", "none"]
    command += ["--no-optim-plots", "-f", "logs", "--optimization-log-path", "opt"]
    workers = [
        subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        for _ in range(2)
    ]
    outputs = [worker.communicate(timeout=240)[0].decode() for worker in workers]
    assert [worker.returncode for worker in workers] == [0, 0], outputs[0][-2000:]
    backend = optuna.storages.journal.JournalFileBackend(str(storage))
    study = optuna.load_study(study_name="prl", storage=optuna.storages.JournalStorage(backend))
    trials = study.get_trials(states=[optuna.trial.TrialState.COMPLETE])
    assert len(trials) == 4  # 2 workers x 2 trials, all in the one study
    for trial in trials:
        assert {"max_subgoal_steps", "intrinsic_reward", "deviation_penalty", "exploration"} <= set(
            trial.params
        )
        assert {"learning_rate", "one_minus_gamma"} <= set(trial.params)  # DQN's own too
        hyperparams = convert_prl_dqn_params(trial.params)  # rl-zoo's --trial-id path
        assert hyperparams["prl_options"]["max_subgoal_steps"] == trial.params["max_subgoal_steps"]
        per_subgoal = trial.params["exploration"] == "per_subgoal"
        assert ("subgoal_exploration" in hyperparams) == per_subgoal
        # The model of the trial got them (rl-zoo saves each trial's best model).
        with zipfile.ZipFile(tmp_path / "opt" / f"trial_{trial.number}" / "best_model.zip") as z:
            data = json.loads(z.read("data"))
        assert data["prl_options"] == hyperparams["prl_options"]
        assert (data["subgoal_exploration"] is not None) == per_subgoal


def test_sb3_prl_zoo_registers_hdqn_for_rl_zoo(tmp_path: Path) -> None:
    train = zoo(
        "sb3-prl",
        "zoo",
        "train",
        "--algo",
        "hdqn",
        "--env",
        "sb3_prl/KeyDoor-v0",
        "-conf",
        str(CONFIGS / "hdqn.yml"),
        "-n",
        "400",
        "--eval-freq",
        "-1",
        "-f",
        "logs",
        cwd=tmp_path,
    )
    assert train.returncode == 0, train.stderr[-2000:]
    assert (
        tmp_path / "logs" / "hdqn" / "sb3_prl-KeyDoor-v0_1" / "sb3_prl-KeyDoor-v0.zip"
    ).is_file()


def test_sb3_prl_zoo_resolves_the_n_step_buffer_named_in_a_zoo_entry() -> None:
    """rl-zoo evaluates a buffer class written as a string in its own module; there the
    Montezuma entries' ``sb3_prl.learn.buffers.DictNStepReplayBuffer`` must resolve."""
    import rl_zoo3.exp_manager

    from sb3_prl.learn.buffers import DictNStepReplayBuffer
    from sb3_prl.run.zoo import register_algos
    from sb3_prl.run.zoo_files import zoo_entry

    register_algos()
    for algo in ("dqn", "prl_dqn"):
        entry, _ = zoo_entry("sb3_prl/MontezumaRevenge-PRL-v0", algo)
        assert entry is not None
        name = entry["replay_buffer_class"]
        assert eval(name, vars(rl_zoo3.exp_manager)) is DictNStepReplayBuffer  # rl-zoo's step
