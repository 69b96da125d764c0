"""ε per subgoal: a skill that succeeds gets greedy, a new one explores, a failing one anneals."""

from __future__ import annotations

import base64
import json
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3 import DQN

from sb3_prl.envs.keydoor import KeyDoorEnv, make_keydoor_prl_env
from sb3_prl.learn import HDQN
from sb3_prl.learn.dqn import PRLDQN
from sb3_prl.learn.exploration import SubgoalExploration

HEADLINE_ZIP = Path(__file__).resolve().parents[1] / "models" / "montezuma-prl-dqn" / "model.zip"
ROPE = np.array([1.0, -1.0, 0.0], dtype=np.float32)
DOOR = np.array([0.0, 1.0, 0.0], dtype=np.float32)


def test_a_new_subgoal_explores_fully() -> None:
    assert SubgoalExploration().epsilon(ROPE) == 1.0


def test_a_subgoal_that_succeeds_gets_greedy_at_once() -> None:
    exploration = SubgoalExploration(anneal_attempts=1000, final_eps=0.05)
    for _ in range(20):
        exploration.record(ROPE, True)
    assert exploration.epsilon(ROPE) == pytest.approx(0.05)
    assert exploration.epsilon(DOOR) == 1.0  # each subgoal keeps its own ε


def test_a_subgoal_that_keeps_failing_anneals_by_its_attempts() -> None:
    exploration = SubgoalExploration(anneal_attempts=100, final_eps=0.05)
    for _ in range(50):
        exploration.record(ROPE, False)
    assert exploration.epsilon(ROPE) == pytest.approx(0.5)
    for _ in range(100):
        exploration.record(ROPE, False)
    assert exploration.epsilon(ROPE) == pytest.approx(0.05)


def test_half_success_halves_epsilon_before_annealing_does() -> None:
    exploration = SubgoalExploration(anneal_attempts=1000, window=10)
    for achieved in [True, False] * 5:
        exploration.record(ROPE, achieved, "(move start-platform rope)")
    assert exploration.epsilon(ROPE) == pytest.approx(0.5)
    summary = exploration.summary()["(move start-platform rope)"]
    assert summary == {
        "attempts": 10,
        "successes": 5,
        "success_rate": 0.5,
        "recent_success": 0.5,
        "epsilon": 0.5,
    }


@pytest.mark.parametrize(
    "kwargs", [{"anneal_attempts": 0}, {"final_eps": 0.5, "initial_eps": 0.2}, {"window": 0}]
)
def test_bad_settings_are_refused(kwargs: dict) -> None:  # type: ignore[type-arg]
    with pytest.raises(ValueError):
        SubgoalExploration(**kwargs)


def test_prl_dqn_without_the_option_is_stock_dqn_step_for_step() -> None:
    def train(cls: type[DQN]) -> list[np.ndarray]:
        model = cls("MultiInputPolicy", make_keydoor_prl_env(), learning_starts=100, seed=3)
        model.learn(600)
        return [p.detach().numpy().copy() for p in model.policy.parameters()]

    for stock, ours in zip(train(DQN), train(PRLDQN), strict=True):
        np.testing.assert_array_equal(stock, ours)


def test_prl_dqn_anneals_each_subgoal_on_its_own() -> None:
    model = PRLDQN(
        "MultiInputPolicy",
        make_keydoor_prl_env(),
        subgoal_exploration={"anneal_attempts": 50},
        learning_starts=200,
        gamma=0.9,
        seed=0,
    )
    model.learn(2_000)
    summary = model.subgoal_exploration.summary()
    assert len(summary) > 3
    assert all(s["attempts"] > 0 for s in summary.values())
    eps = {round(s["epsilon"], 3) for s in summary.values()}
    assert len(eps) > 1  # subgoals with different histories explore differently


def test_prl_dqn_acts_at_random_where_its_subgoal_explores_and_greedily_where_not() -> None:
    env = make_keydoor_prl_env()
    exploration = SubgoalExploration(final_eps=0.0)
    model = PRLDQN("MultiInputPolicy", env, subgoal_exploration=exploration, seed=0)
    obs, _ = env.reset(seed=0)
    greedy, _ = model.predict(obs, deterministic=True)
    explored = {int(model.predict(obs)[0]) for _ in range(200)}
    assert len(explored) == env.action_space.n  # ε = 1 before any attempt
    for _ in range(10):
        exploration.record(obs["desired_goal"], True)
    assert {int(model.predict(obs)[0]) for _ in range(50)} == {int(greedy)}


def test_a_random_action_costs_no_forward_pass_as_in_dqn() -> None:
    """Like DQN.predict, PRLDQN only runs the network for the envs that act greedily."""
    env = make_keydoor_prl_env()
    model = PRLDQN("MultiInputPolicy", env, subgoal_exploration={"final_eps": 0.0}, seed=0)
    obs, _ = env.reset(seed=0)
    batch = {key: value[None] for key, value in obs.items()}
    calls: list[int] = []
    model.q_net.register_forward_hook(lambda *_: calls.append(1))  # each forward pass
    for _ in range(20):  # ε = 1 before any attempt: every action is random
        assert model.predict(obs)[0].shape == ()
        assert model.predict(batch)[0].shape == (1,)
    assert calls == []
    for _ in range(10):  # mastered: ε = 0, every action greedy
        model.subgoal_exploration.record(obs["desired_goal"], True)
    model.predict(obs)
    model.predict(batch)
    assert len(calls) == 2


def test_prl_dqn_refuses_an_env_without_desired_goals() -> None:
    with pytest.raises(ValueError, match="desired_goal"):
        PRLDQN("MlpPolicy", KeyDoorEnv(), subgoal_exploration={})


def test_prl_dqn_saves_and_loads_its_exploration(tmp_path) -> None:  # type: ignore[no-untyped-def]
    model = PRLDQN(
        "MultiInputPolicy", make_keydoor_prl_env(), subgoal_exploration={}, learning_starts=50
    )
    model.learn(400)
    model.save(tmp_path / "model.zip")
    loaded = PRLDQN.load(tmp_path / "model.zip")
    assert loaded.subgoal_exploration.summary() == model.subgoal_exploration.summary()


def test_hdqn_can_use_the_same_schedule() -> None:
    exploration = SubgoalExploration(anneal_attempts=50)
    model = HDQN(
        "HDQNPolicy",
        make_keydoor_prl_env(),
        meta="planner",
        subgoal_exploration=exploration,
        learning_starts=100,
        seed=0,
    )
    model.learn(1_000)
    assert sum(s["attempts"] for s in exploration.summary().values()) > 10


def test_annealing_by_successes_keeps_a_skill_that_never_succeeds_exploring() -> None:
    by_attempts = SubgoalExploration(anneal_attempts=100)
    by_successes = SubgoalExploration(anneal_attempts=100, anneal_on="successes")
    for _ in range(300):
        by_attempts.record(ROPE, False)
        by_successes.record(ROPE, False)
    assert by_attempts.epsilon(ROPE) == pytest.approx(0.05)
    assert by_successes.epsilon(ROPE) == 1.0
    for achieved in [True, False] * 50:  # 50 successes: half annealed, half succeeding
        by_successes.record(ROPE, achieved)
    assert by_successes.epsilon(ROPE) == pytest.approx(0.5)


def test_the_published_models_exploration_loads_with_its_counts() -> None:
    # The published headline model pickled its SubgoalExploration and SubgoalStatistics.
    with zipfile.ZipFile(HEADLINE_ZIP) as archive:
        entry = json.loads(archive.read("data"))["subgoal_exploration"][":serialized:"]
    exploration = pickle.loads(base64.b64decode(entry))  # a file of this repo: trusted
    statistics = exploration.statistics
    assert statistics.window == exploration.window == 100 and len(statistics) > 10
    key = next(iter(statistics))
    kept = statistics.records[key]
    assert 0 < kept.successes <= kept.attempts and 0 < len(kept.recent) <= 100
    summary = exploration.summary()[exploration.names[key]]
    assert summary["attempts"] == kept.attempts
    assert exploration.epsilon(np.frombuffer(key, dtype=np.float32)) == summary["epsilon"]
