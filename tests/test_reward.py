"""One reward formula: what ``step()`` pays is what ``compute_reward()`` recomputes for HER.

HER relabels a stored step with another goal and asks ``compute_reward`` what it would
have paid; if that answer differed from ``step()``'s, relabelled steps would teach
another task than the one played.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from gymnasium.wrappers import TransformReward

from sb3_prl import PlannerGuidedWrapper, domain_files
from sb3_prl.core.reward import SubgoalReward
from sb3_prl.envs.keydoor import KeyDoorEnv, keydoor_atoms

MOVE = np.array([1.0, -1.0, 0.0])  # fact 0 must hold, fact 1 must not, fact 2 is free
REACHED = np.array([1.0, 0.0, 1.0])
MISSED = np.array([0.0, 1.0, 0.0])
# reached, deviated, timed out: the four cases below as one step's bools
ONE_STEP_FLAGS = [(True, False, False), (False, True, False), (False, False, True), (False,) * 3]


def paying_keydoor(**kwargs: Any) -> PlannerGuidedWrapper:
    """Key-door whose every step also pays 0.25, so that the extrinsic share shows."""
    base = TransformReward(KeyDoorEnv(), lambda reward: float(reward) + 0.25)
    return PlannerGuidedWrapper(base, *domain_files("keydoor"), keydoor_atoms, **kwargs)


@pytest.mark.parametrize(
    ("mode", "reached", "missed", "share"),
    [("intrinsic", 0.9, -0.1, 0.0), ("extrinsic", -0.1, -0.1, 5.0), ("both", 0.9, -0.1, 5.0)],
)
def test_the_formula_by_mode(mode: str, reached: float, missed: float, share: float) -> None:
    reward = SubgoalReward(mode, step_penalty=0.1, extrinsic_scale=5.0)  # type: ignore[arg-type]
    batch = np.stack([REACHED, MISSED])
    np.testing.assert_allclose(reward.compute_reward(batch, MOVE, {}), [reached, missed])
    assert reward.step_reward(reached=True, deviated=False, extrinsic=1.0) == reached + share
    assert reward.step_reward(reached=False, deviated=False, extrinsic=0.0) == missed


def test_a_deviation_costs_its_penalty_unless_the_subgoal_was_reached() -> None:
    reward = SubgoalReward(deviation_penalty=0.5)
    infos = np.array([{"deviation": True}, {"deviation": True}, {}])
    batch = np.stack([MISSED, REACHED, MISSED])
    assert reward.compute_reward(batch, MOVE, infos).tolist() == [-0.5, 1.0, 0.0]
    assert reward.step_reward(reached=False, deviated=True, extrinsic=0.0) == -0.5


def test_an_attempt_ends_reached_failed_or_if_asked_timed_out() -> None:
    infos = np.array([{}, {"deviation": True}, {"subgoal_timeout": True}, {}])
    batch = np.stack([REACHED, MISSED, MISSED, MISSED])
    for timeout_terminates in (False, True):
        reward = SubgoalReward(timeout_terminates=timeout_terminates)
        ends = [True, True, timeout_terminates, False]
        assert reward.compute_terminated(batch, MOVE, infos).tolist() == ends
        assert [reward.terminates(*flags) for flags in ONE_STEP_FLAGS] == ends
        truncated = [False, False, not timeout_terminates, False]
        assert reward.compute_truncated(batch, MOVE, infos).tolist() == truncated


def test_a_bad_mode_is_named() -> None:
    with pytest.raises(ValueError, match="reward_mode must be intrinsic, extrinsic or both"):
        SubgoalReward("sparse")  # type: ignore[arg-type]


@pytest.mark.parametrize("mode", ["intrinsic", "extrinsic", "both"])
def test_step_pays_compute_reward_on_its_own_goals_plus_the_extrinsic_share(mode: str) -> None:
    env = paying_keydoor(
        reward_mode=mode, step_penalty=0.01, deviation_penalty=0.2, extrinsic_scale=10.0
    )
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    deviations = 0
    for _ in range(300):
        obs, reward, terminated, truncated, info = env.step(int(rng.integers(6)))
        recomputed = env.compute_reward(obs["achieved_goal"], obs["desired_goal"], info)
        share = env.reward.extrinsic_share(info["extrinsic_reward"])
        assert reward == pytest.approx(float(recomputed) + share)
        deviations += info["deviation"]
        if terminated or truncated:
            obs, _ = env.reset()
    assert deviations > 10  # the deviation penalty was exercised


def test_hindsight_rewards_are_the_same_formula_on_the_hindsight_goals() -> None:
    env = paying_keydoor(hindsight=True, reward_mode="both", deviation_penalty=0.3)
    rng = np.random.default_rng(1)
    env.reset(seed=1)
    checked = 0
    for _ in range(400):
        obs, _, terminated, truncated, info = env.step(int(rng.integers(4)))
        if "hindsight_goals" in info:
            goals = info["hindsight_goals"]
            achieved = np.repeat(obs["achieved_goal"][None], len(goals), axis=0)
            expected = env.compute_reward(achieved, goals, info) + env.reward.extrinsic_share(
                info["extrinsic_reward"]
            )
            np.testing.assert_allclose(info["hindsight_rewards"], expected)
            checked += 1
        if terminated or truncated:
            env.reset()
    assert checked > 5


@pytest.mark.parametrize("timeout_terminates", [False, True])
def test_step_ends_an_attempt_as_compute_terminated_and_truncated_say(
    timeout_terminates: bool,
) -> None:
    env = paying_keydoor(max_subgoal_steps=3, timeout_terminates=timeout_terminates)
    rng = np.random.default_rng(2)
    obs, _ = env.reset(seed=2)
    timeouts = 0
    for _ in range(300):
        obs, _, terminated, truncated, info = env.step(int(rng.integers(6)))
        if "game_episode" not in info:  # the game's own end ends the attempt as well
            goals = (obs["achieved_goal"], obs["desired_goal"], info)
            assert terminated == env.compute_terminated(*goals)
            assert truncated == env.compute_truncated(*goals)
        timeouts += info["subgoal_timeout"]
        if terminated or truncated:
            obs, _ = env.reset()
    assert timeouts > 10
