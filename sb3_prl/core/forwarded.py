"""The wrapper's names of old, forwarded to the piece that owns each one now.

:class:`~sb3_prl.core.wrapper.PlannerGuidedWrapper` once held its task, plan, reward
settings and game counters itself, and the curriculum, HDQN, the benchmarks and users'
code read them by those names (``prl.task``, ``env.get_wrapper_attr("tracker")``,
``prl.compute_reward(...)``). Each name is now a :class:`Forward` to the piece that owns
the value, read and written there, so an old name and its piece can never disagree.
"""

from __future__ import annotations

from typing import Any, Generic, TypeVar, cast, overload

from sb3_prl.core.games import GameBook
from sb3_prl.core.goals import GoalEncoding
from sb3_prl.core.reward import SubgoalReward
from sb3_prl.planning.subgoals import SubgoalSource

T = TypeVar("T")
C = TypeVar("C")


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


# The old names, by the piece that owns each one now (``old:new`` where the piece's own
# name differs). SubgoalSource: the task planned on now (a layout's), its plan, U, the
# layout tasks grounded so far, the subgoal of the attempt in progress and W(s) of the
# latest observation. GoalEncoding: the facts of the goal vectors' slots and the goal
# vectors. SubgoalReward: the one reward formula and GoalEnv's API, as HER calls it.
# GameBook: the game in progress.
FORWARDED: dict[str, tuple[str, ...]] = {
    "source": (
        "task", "tracker", "planner", "layouts", "domain_file", "problem_file", "subgoal_fn",
        "on_unsolvable", "cache_size", "task_cache_size", "max_subgoal_steps", "groundings",
        "subgoals_reached", "state", "hindsight_subgoals", "candidate_subgoals", "task_subgoals",
        "subgoal",  # not a contract key: the attribute of the attempt in progress
    ),
    "encoding": ("facts", "encode_state", "encode_subgoal"),
    "reward": (
        "reward_mode:mode", "intrinsic_weight", "extrinsic_weight", "step_penalty",
        "deviation_penalty", "timeout_terminates", "compute_reward", "compute_terminated",
        "compute_truncated",
    ),
    "games": ("max_game_steps", "_game_length:length"),
}  # fmt: skip


def forward_names(cls: type[C]) -> type[C]:
    """Give ``cls`` a :class:`Forward` for every old name in :data:`FORWARDED`.

    One loop over one table, so that the list of old names is data, read in one place.
    """
    for piece, names in FORWARDED.items():
        for entry in names:
            old, _, new = entry.partition(":")
            setattr(cls, old, Forward[Any](piece, new or old))
    return cls


@forward_names
class ForwardedNames:
    """The pieces of a PRL wrapper, and (from :data:`FORWARDED`) the old names of what they own."""

    source: SubgoalSource
    encoding: GoalEncoding
    reward: SubgoalReward
    games: GameBook
