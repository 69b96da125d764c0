"""The goal encoding: how the subgoal to reach, and the state reached, are seen as vectors.

- :class:`~sb3_prl.planning.subgoals.Subgoal` (U(a): facts that must hold and facts that
  must not) and :func:`~sb3_prl.planning.subgoals.default_subgoal` live in
  :mod:`sb3_prl.planning.subgoals`, gym-free.
- :class:`GoalEncoding` has one slot per grounded fluent fact, in a fixed order, so
  ``achieved_goal`` and ``desired_goal`` live in one space and SB3's HerReplayBuffer can
  relabel with achieved goals. ``achieved_goal[i]`` is 1 when fact ``i`` holds;
  ``desired_goal[i]`` is 1 when it must hold, -1 when it must not, 0 when it is free.
- :func:`goal_dict` is the observation: ``{observation, achieved_goal, desired_goal}``.
- :func:`goal_reached` and :func:`info_flag` are the vectorised pieces of the reward
  formula (:mod:`sb3_prl.core.reward`), which HER calls on batches.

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

from collections.abc import Iterable
from typing import Any

import numpy as np

from sb3_prl.common import contract as keys
from sb3_prl.planning import State
from sb3_prl.planning.subgoals import Subgoal


class GoalEncoding:
    """Goal vectors with one slot per fact of ``facts``, in that order.

    :param facts: the grounded fluent facts (a :class:`~sb3_prl.planning.GroundedTask`'s
        ``facts``).
    """

    _CACHE_SIZE = 65536  # states and subgoals repeat; their vectors' caches must not grow for ever

    def __init__(self, facts: tuple[str, ...]) -> None:
        self.facts = facts
        self.fact_index = {fact: i for i, fact in enumerate(facts)}
        self._encoded: dict[State, np.ndarray] = {}
        self._desired: dict[tuple[frozenset[str], frozenset[str]], np.ndarray] = {}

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
        key = (subgoal.positive, subgoal.negative)
        vector = self._desired.get(key)
        if vector is None:
            vector = np.zeros(len(self.facts), dtype=np.float32)
            vector[[self.fact_index[f] for f in subgoal.positive]] = 1.0
            vector[[self.fact_index[f] for f in subgoal.negative]] = -1.0
            if len(self._desired) < self._CACHE_SIZE:
                self._desired[key] = vector
        return vector.copy()

    def encode(self, state: Iterable[str], subgoal: Subgoal) -> tuple[np.ndarray, np.ndarray]:
        """The achieved and the desired goal of ``state`` while ``subgoal`` is attempted."""
        return self.encode_state(state), self.encode_subgoal(subgoal)

    def encode_subgoals(self, subgoals: Iterable[Subgoal]) -> np.ndarray:
        """The distinct desired-goal vectors of the subgoals that can be encoded, stacked
        (shape ``(k, len(facts))``): two actions with one subgoal give one goal."""
        vectors = {
            vector.tobytes(): vector
            for vector in (self.encode_subgoal(s) for s in subgoals if not self.unknown_facts(s))
        }
        return (
            np.stack(list(vectors.values()))
            if vectors
            else np.zeros((0, len(self)), dtype=np.float32)
        )

    def unknown_facts(self, subgoal: Subgoal) -> list[str]:
        """The subgoal's facts that have no slot, sorted (empty if it can be encoded)."""
        return subgoal.unknown_facts(self.fact_index)


def goal_dict(observation: Any, achieved_goal: Any, desired_goal: Any) -> dict[str, Any]:
    """The goal-augmented Dict a PRL env observes (of values, or of their spaces)."""
    return {
        keys.OBSERVATION: observation,
        keys.ACHIEVED_GOAL: achieved_goal,
        keys.DESIRED_GOAL: desired_goal,
    }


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
