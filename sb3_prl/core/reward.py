"""PRL's reward, one formula: what ``step()`` pays is what ``compute_reward()`` recomputes.

HER relabels a stored transition with another goal and asks the env for its reward
(``compute_reward``, vectorised over a batch). That answer must be the one ``step()``
gave for the goal it had, or the relabelled transitions teach another task than the
one played. So :meth:`SubgoalReward.formula` is the only place the reward is written,
on bools and bool arrays alike: ``step()`` calls it on one step's facts (was the
subgoal reached, did the state deviate: two set tests, no array work on the hot path),
``compute_reward`` on a batch of goal vectors. :meth:`SubgoalReward.terminates` is the
one rule for an attempt's end, the same way. The extrinsic share (the env's own reward,
where ``mode`` counts it) does not depend on the goal and is added by ``step()`` alone.

>>> reward = SubgoalReward("both", step_penalty=0.1, extrinsic_scale=10.0)
>>> reward.step_reward(reached=True, deviated=False, extrinsic=1.0)  # 1 - 0.1 + 10 x 1
10.9
>>> move = np.array([1.0, -1.0])  # fact 0 must hold, fact 1 must not
>>> batch = np.array([[1.0, 0.0], [0.0, 1.0]])  # reached, and not
>>> reward.compute_reward(batch, move, {})  # float32, as HER stores it
array([ 0.9, -0.1], dtype=float32)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from sb3_prl.common import contract as keys
from sb3_prl.core.goals import goal_reached, info_flag

RewardMode = Literal["intrinsic", "extrinsic", "both"]
Flags = Any  # a bool, or a bool array: the formula is written once for both


@dataclass
class SubgoalReward:
    """The reward of reaching a subgoal, and the GoalEnv functions HER calls.

    :param mode: ``"intrinsic"`` (subgoal rewards only), ``"extrinsic"`` (the env's
        reward only) or ``"both"``.
    :param intrinsic_reward: the reward for reaching a subgoal.
    :param extrinsic_scale: the factor on the env's reward, where it counts.
    :param step_penalty: subtracted from the intrinsic reward on every step.
    :param deviation_penalty: subtracted when the symbolic state changes into anything
        but the subgoal.
    :param timeout_terminates: a subgoal's step limit ends its attempt as a failure
        (terminated, no reward) instead of a truncation. A truncated attempt is
        bootstrapped, so standing still until the limit is valued almost as highly as any
        move and, with DQN's overestimation, can come to look best; a terminal timeout
        grounds it at zero. The observation does not show the steps left, so this is a
        deliberate approximation, as in h-DQN's controller episodes.
    """

    mode: RewardMode = "intrinsic"
    intrinsic_reward: float = 1.0
    extrinsic_scale: float = 1.0
    step_penalty: float = 0.0
    deviation_penalty: float = 0.0
    timeout_terminates: bool = False

    def __post_init__(self) -> None:
        if self.mode not in ("intrinsic", "extrinsic", "both"):
            raise ValueError(f"reward_mode must be intrinsic, extrinsic or both, got {self.mode!r}")
        self.intrinsic_reward = float(self.intrinsic_reward)
        self.extrinsic_scale = float(self.extrinsic_scale)
        self.step_penalty = float(self.step_penalty)
        self.deviation_penalty = float(self.deviation_penalty)
        self.timeout_terminates = bool(self.timeout_terminates)

    @property
    def intrinsic_weight(self) -> float:
        """The reward for reaching a subgoal, as ``mode`` counts it."""
        return 0.0 if self.mode == "extrinsic" else self.intrinsic_reward

    @property
    def extrinsic_weight(self) -> float:
        """The factor on the env's reward, as ``mode`` counts it."""
        return 0.0 if self.mode == "intrinsic" else self.extrinsic_scale

    def formula(self, reached: Flags, deviated: Flags) -> float | np.ndarray:
        """The reward, on one step's bools or on a batch's bool arrays alike: the subgoal's
        reward where it was reached, less the step penalty, less the deviation penalty
        where the symbolic state changed into anything else instead."""
        return (
            self.intrinsic_weight * reached
            - self.step_penalty
            - self.deviation_penalty * deviated * (1 - reached)
        )

    def terminates(self, reached: Flags, deviated: Flags, timed_out: Flags) -> Flags:
        """Whether an attempt ends decided (bools or bool arrays alike): its subgoal was
        reached, it failed, or, with ``timeout_terminates``, it ran out of steps."""
        return reached | deviated | (timed_out & self.timeout_terminates)

    def step_reward(self, reached: bool, deviated: bool, extrinsic: float) -> float:
        """What ``step()`` pays: the formula on this step's facts, plus the extrinsic share."""
        return float(self.formula(reached, deviated)) + self.extrinsic_share(extrinsic)

    def hindsight_rewards(
        self, achieved_goal: np.ndarray, goals: np.ndarray, info: Any, extrinsic: float
    ) -> np.ndarray:
        """What ``step()`` would have paid had each of ``goals`` (stacked) been its goal."""
        rewards = self.compute_reward(achieved_goal[None], goals, info)
        return rewards + self.extrinsic_share(extrinsic)

    def extrinsic_share(self, extrinsic: float) -> float:
        """The part of the env's own reward that counts."""
        return self.extrinsic_weight * float(extrinsic)

    # ------------------------------------------------------------------ GoalEnv API
    def compute_reward(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any
    ) -> np.ndarray:
        """The intrinsic reward, vectorised over a batch (shape ``(batch,)``) for HER."""
        reached = goal_reached(achieved_goal, desired_goal)
        return np.asarray(self.formula(reached, info_flag(info, keys.DEVIATION)), np.float32)

    def compute_terminated(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any
    ) -> np.ndarray:
        """A controller episode terminates when its subgoal is reached or has failed."""
        reached = goal_reached(achieved_goal, desired_goal)
        deviated, timed_out = info_flag(info, keys.DEVIATION), info_flag(info, keys.SUBGOAL_TIMEOUT)
        return np.asarray(self.terminates(reached, deviated, timed_out))

    def compute_truncated(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any
    ) -> np.ndarray:
        """A controller episode is truncated when it runs out of steps."""
        return info_flag(info, keys.SUBGOAL_TIMEOUT) & ~self.compute_terminated(
            achieved_goal, desired_goal, info
        )
