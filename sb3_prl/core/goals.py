"""Subgoals and the goal encoding: what the controller must reach, and how it is seen.

- :class:`Subgoal` is U(a): facts that must hold and facts that must not;
  :func:`default_subgoal` is the U of the design (an action's add effects hold, its
  delete effects do not).
- :class:`GoalEncoding` has one slot per grounded fluent fact, in a fixed order, so
  ``achieved_goal`` and ``desired_goal`` live in one space and SB3's HerReplayBuffer can
  relabel with achieved goals. ``achieved_goal[i]`` is 1 when fact ``i`` holds;
  ``desired_goal[i]`` is 1 when it must hold, -1 when it must not, 0 when it is free.
- :func:`goal_reached` and :func:`info_flag` are the vectorised pieces of
  ``compute_reward``, which HER calls on batches.

>>> encoding = GoalEncoding(("(at c1)", "(at c2)", "(has-key)"))
>>> encoding.encode_state({"(at c2)"}).tolist()
[0.0, 1.0, 0.0]
>>> move = Subgoal(frozenset({"(at c1)"}), frozenset({"(at c2)"}))
>>> encoding.encode_subgoal(move).tolist()
[1.0, -1.0, 0.0]
>>> bool(goal_reached(encoding.encode_state({"(at c1)"}), encoding.encode_subgoal(move)))
True
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from sb3_prl.planning import GroundAction, State

SubgoalFn = Callable[[GroundAction, State], "Subgoal | tuple[Iterable[str], Iterable[str]]"]


@dataclass(frozen=True)
class Subgoal:
    """What the controller must reach: facts that must hold and facts that must not.

    :param positive: facts that must hold.
    :param negative: facts that must not hold.
    :param action: the plan action this subgoal stands for (None for the final goal).
    """

    positive: frozenset[str]
    negative: frozenset[str] = frozenset()
    action: GroundAction | None = None

    def reached(self, state: State) -> bool:
        """Whether ``state`` holds every positive fact and no negative one."""
        return self.positive <= state and self.negative.isdisjoint(state)

    @property
    def name(self) -> str:
        """The action's name, or ``"(goal)"`` for the planning goal itself."""
        return self.action.name if self.action is not None else "(goal)"


def default_subgoal(action: GroundAction, state: State) -> Subgoal:
    """U(a): the action's add effects hold and its delete effects do not."""
    return Subgoal(action.add_effects, action.del_effects - action.add_effects, action)


def as_subgoal(
    made: Subgoal | tuple[Iterable[str], Iterable[str]], action: GroundAction
) -> Subgoal:
    """What a user's ``subgoal_fn`` returned, as a :class:`Subgoal` of ``action``."""
    if isinstance(made, Subgoal):
        return made
    positive, negative = made
    return Subgoal(frozenset(positive), frozenset(negative), action)


class GoalEncoding:
    """Goal vectors with one slot per fact of ``facts``, in that order.

    :param facts: the grounded fluent facts (a :class:`~sb3_prl.planning.GroundedTask`'s
        ``facts``).
    """

    _CACHE_SIZE = 65536  # states repeat; the cache of their vectors must not grow for ever

    def __init__(self, facts: tuple[str, ...]) -> None:
        self.facts = facts
        self.fact_index = {fact: i for i, fact in enumerate(facts)}
        self._encoded: dict[State, np.ndarray] = {}

    def __len__(self) -> int:
        return len(self.facts)

    def encode_state(self, state: Iterable[str]) -> np.ndarray:
        """The achieved-goal vector of a symbolic state (1 where a fact holds)."""
        state = frozenset(state)
        vector = self._encoded.get(state)
        if vector is None:
            vector = np.zeros(len(self.facts), dtype=np.float32)
            vector[[self.fact_index[f] for f in state]] = 1.0
            if len(self._encoded) < self._CACHE_SIZE:
                self._encoded[state] = vector
        return vector.copy()

    def encode_subgoal(self, subgoal: Subgoal) -> np.ndarray:
        """The desired-goal vector of a subgoal (1 must hold, -1 must not, 0 free)."""
        vector = np.zeros(len(self.facts), dtype=np.float32)
        index = self.fact_index
        vector[[index[f] for f in subgoal.positive]] = 1.0
        vector[[index[f] for f in subgoal.negative]] = -1.0
        return vector

    def unknown_facts(self, subgoal: Subgoal) -> list[str]:
        """The subgoal's facts that have no slot, sorted (empty if it can be encoded)."""
        return sorted((subgoal.positive | subgoal.negative) - self.fact_index.keys())


def goal_reached(achieved_goal: np.ndarray, desired_goal: np.ndarray) -> np.ndarray:
    """Whether each achieved goal satisfies its desired goal, over the last axis."""
    achieved = np.asarray(achieved_goal) > 0.5
    desired = np.asarray(desired_goal)
    missing = (desired > 0.5) & ~achieved
    forbidden = (desired < -0.5) & achieved
    return ~np.any(missing | forbidden, axis=-1)


def info_flag(info: Any, key: str) -> np.ndarray:
    """``info[key]`` as a bool array, for one info dict or a batch of them (as HER passes)."""
    if info is None:
        return np.asarray(False)
    if isinstance(info, dict):
        return np.asarray(bool(info.get(key, False)))
    return np.asarray([bool(item.get(key, False)) for item in info], dtype=bool)
