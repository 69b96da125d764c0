"""The wrapper's names of old, forwarded to the piece that owns each one now.

:class:`~sb3_prl.core.wrapper.PlannerGuidedWrapper` once held its task, plan, reward
settings and game counters itself, and the curriculum, HDQN, the benchmarks and users'
code read them by those names (``prl.task``, ``env.get_wrapper_attr("tracker")``,
``prl.compute_reward(...)``). Each name is now a :class:`Forward` to the piece that owns
the value, read and written there, so an old name and its piece can never disagree.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, Generic, TypeVar, cast, overload

import numpy as np

from sb3_prl.core.games import GameBook
from sb3_prl.core.goals import GoalEncoding
from sb3_prl.core.reward import RewardMode, SubgoalReward
from sb3_prl.planning import GroundedTask, Planner, PlanTracker, State
from sb3_prl.planning.layouts import LayoutTasks
from sb3_prl.planning.subgoals import Subgoal, SubgoalFn, SubgoalSource

T = TypeVar("T")
GoalFn = Callable[[np.ndarray, np.ndarray, Any], np.ndarray]


class Forward(Generic[T]):
    """An attribute of the owner's piece ``piece``, under the owner's name for it.

    :param piece: the owner's attribute that holds the piece.
    :param name: the piece's name for it; by default the owner's.
    """

    def __init__(self, piece: str, name: str = "") -> None:
        self.piece, self.name = piece, name

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = self.name or name

    @overload
    def __get__(self, obj: None, owner: type) -> Forward[T]: ...
    @overload
    def __get__(self, obj: object, owner: type | None = None) -> T: ...
    def __get__(self, obj: object | None, owner: type | None = None) -> T | Forward[T]:
        if obj is None:
            return self
        return cast(T, getattr(getattr(obj, self.piece), self.name))

    def __set__(self, obj: object, value: T) -> None:
        setattr(getattr(obj, self.piece), self.name, value)


class ForwardedNames:
    """The pieces of a PRL wrapper, and the old names of what they own."""

    source: SubgoalSource
    encoding: GoalEncoding
    reward: SubgoalReward
    games: GameBook

    # SubgoalSource: the task, its plan, U and the attempt in progress
    task = Forward[GroundedTask]("source")  # the task planned on now (a layout's)
    tracker = Forward[PlanTracker]("source")
    planner = Forward[Planner]("source")
    layouts = Forward[LayoutTasks]("source")
    domain_file = Forward[Path]("source")
    problem_file = Forward[Path]("source")
    subgoal_fn = Forward[SubgoalFn]("source")
    on_unsolvable = Forward[str]("source")
    cache_size = Forward[int]("source")
    task_cache_size = Forward[int]("source")
    max_subgoal_steps = Forward[int]("source")
    groundings = Forward[int]("source")  # layout tasks grounded so far
    subgoals_reached = Forward[int]("source")
    subgoal = Forward[Subgoal]("source")  # the subgoal of the attempt in progress
    state = Forward[State]("source")  # W(s) of the latest observation
    hindsight_subgoals = Forward[Callable[..., list[Subgoal]]]("source")
    candidate_subgoals = Forward[Callable[[], list[str]]]("source")
    task_subgoals = Forward[Callable[..., list[str]]]("source")
    # GoalEncoding: the goal vectors
    facts = Forward[tuple[str, ...]]("encoding")  # the facts of the goal vectors' slots
    encode_state = Forward[Callable[[Iterable[str]], np.ndarray]]("encoding")
    encode_subgoal = Forward[Callable[[Subgoal], np.ndarray]]("encoding")
    # SubgoalReward: the one reward formula and GoalEnv's API, as HER calls it
    reward_mode = Forward[RewardMode]("reward", "mode")
    intrinsic_weight = Forward[float]("reward")
    extrinsic_weight = Forward[float]("reward")
    step_penalty = Forward[float]("reward")
    deviation_penalty = Forward[float]("reward")
    timeout_terminates = Forward[bool]("reward")
    compute_reward = Forward[GoalFn]("reward")
    compute_terminated = Forward[GoalFn]("reward")
    compute_truncated = Forward[GoalFn]("reward")
    # GameBook: the game in progress
    max_game_steps = Forward[int | None]("games")
    _game_length = Forward[int]("games", "length")
