"""The in-process pyperplan planner, and :func:`make_planner`, which picks a planner by name.

The interface, :class:`~sb3_prl.planning.base.Planner`, lives in ``base.py`` (re-exported
here), so that this module and ``fast_downward.py`` both build on it without importing
each other.
"""

from __future__ import annotations

import weakref
from typing import Any

from pyperplan.planner import HEURISTICS, SEARCHES

from sb3_prl.planning.base import Planner
from sb3_prl.planning.fast_downward import FastDownwardPlanner
from sb3_prl.planning.plan import Plan, State
from sb3_prl.planning.task import GroundedTask

__all__ = ["Planner", "PyperplanPlanner", "make_planner"]

# Searches that take no heuristic: pyperplan calls them with the task alone.
_BLIND_SEARCHES = {"bfs", "ids", "sat"}


class PyperplanPlanner(Planner):
    """Searches in-process with pyperplan, on the task grounded once.

    :param search: one of pyperplan's searches: ``bfs`` (breadth-first, optimal for unit
        costs and the fastest on the bundled domains), ``astar``, ``wastar``, ``gbf``,
        ``ehs``, ``ids``.
    :param heuristic: a pyperplan heuristic (``hff``, ``hadd``, ``hmax``, ``lmcut``,
        ``landmark``, ``blind``, ``hsa``) for the informed searches; default ``hff``
        for them, none for ``bfs``.
    """

    name = "pyperplan"

    def __init__(self, search: str = "bfs", heuristic: str | None = None) -> None:
        if search not in SEARCHES:
            raise ValueError(f"unknown pyperplan search {search!r}; choose from {sorted(SEARCHES)}")
        if search in _BLIND_SEARCHES:
            if heuristic is not None:
                raise ValueError(f"search {search!r} takes no heuristic (got {heuristic!r})")
        else:
            heuristic = heuristic or "hff"
            if heuristic not in HEURISTICS:
                raise ValueError(
                    f"unknown pyperplan heuristic {heuristic!r}; choose from {sorted(HEURISTICS)}"
                )
        self.search = search
        self.heuristic = heuristic
        # A heuristic is built from the operators and the goal, not the initial state,
        # so one instance per grounded task serves every replan.
        self._heuristics: weakref.WeakKeyDictionary[GroundedTask, Any] = weakref.WeakKeyDictionary()

    def __getstate__(self) -> dict[str, Any]:
        # The heuristic cache is rebuilt on demand; a WeakKeyDictionary does not pickle
        # (SubprocVecEnv's get_attr, copy.deepcopy of an env).
        return {**self.__dict__, "_heuristics": None}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._heuristics = weakref.WeakKeyDictionary()

    def solve(self, task: GroundedTask, state: State) -> Plan | None:
        """Search from ``state``; the heuristic is built once per task."""
        pyperplan_task = task.pyperplan_task(state)
        search = SEARCHES[self.search]
        if self.heuristic is None:
            operators = search(pyperplan_task)
        else:
            heuristic = self._heuristics.get(task)
            if heuristic is None:
                heuristic = HEURISTICS[self.heuristic](pyperplan_task)
                self._heuristics[task] = heuristic
            operators = search(pyperplan_task, heuristic)
        if operators is None:
            return None
        return Plan(frozenset(state), tuple(task.action_by_name[op.name] for op in operators))

    def __repr__(self) -> str:
        suffix = f", heuristic={self.heuristic!r}" if self.heuristic else ""
        return f"PyperplanPlanner(search={self.search!r}{suffix})"


def make_planner(planner: str | Planner, **kwargs: Any) -> Planner:
    """A planner from its name (``"pyperplan"`` or ``"fast-downward"``) or as given."""
    if isinstance(planner, Planner):
        if kwargs:
            raise ValueError("planner_kwargs apply only when the planner is given by name")
        return planner
    if planner == "pyperplan":
        return PyperplanPlanner(**kwargs)
    if planner in ("fast-downward", "fast_downward", "fd"):
        return FastDownwardPlanner(**kwargs)
    raise ValueError(f"unknown planner {planner!r}: use 'pyperplan', 'fast-downward' or a Planner")
