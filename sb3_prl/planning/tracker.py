"""Keep a plan in step with the observed symbolic state, searching only on surprises.

While the world goes where the plan predicted, the plan is advanced with no search.
On a deviation the tracker looks the new state up in a bounded LRU cache of plans, and
only searches when the state has never been planned from.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass
from enum import Enum

from sb3_prl.planning.base import Planner
from sb3_prl.planning.plan import GroundAction, Plan, State
from sb3_prl.planning.task import GroundedTask


class PlanStatus(str, Enum):
    """What the last :meth:`PlanTracker.update` did."""

    VALID = "valid"  # the state is the one the current step starts from
    ADVANCED = "advanced"  # the state is one the plan predicted further on
    CACHED = "cached"  # a deviation, answered from the cache
    SEARCHED = "searched"  # a deviation, answered by a search
    GOAL = "goal"  # the goal holds: nothing left to do
    UNSOLVABLE = "unsolvable"  # no plan exists from this state

    def __str__(self) -> str:
        return self.value


@dataclass(frozen=True)
class TrackerState:
    """Where a :class:`PlanTracker` is in its plan (:meth:`PlanTracker.get_state`)."""

    plan: Plan | None
    index: int
    status: PlanStatus


class PlanTracker:
    """The current plan, and where in it the world is.

    :param task: the grounded task.
    :param planner: the planner to search with.
    :param cache_size: how many states' plans the LRU cache keeps (0 disables it).
    """

    def __init__(self, task: GroundedTask, planner: Planner, cache_size: int = 1024) -> None:
        if cache_size < 0:
            raise ValueError(f"cache_size must be >= 0, got {cache_size}")
        self.task = task
        self.planner = planner
        self.cache_size = cache_size
        self._cache: OrderedDict[State, Plan | None] = OrderedDict()
        self.plan: Plan | None = None
        self.index = 0
        self.status = PlanStatus.UNSOLVABLE
        self.searches = 0
        self.cache_hits = 0
        self.replans = 0

    def reset(self) -> None:
        """Forget the current plan (not the cache): the next update plans afresh."""
        self.plan = None
        self.index = 0

    def get_state(self) -> TrackerState:
        """The plan and the place in it, to continue from later (the cache and the
        counters are not part of it: they keep counting across a restore)."""
        return TrackerState(self.plan, self.index, self.status)

    def set_state(self, state: TrackerState) -> None:
        """Continue from a state of :meth:`get_state`."""
        self.plan, self.index, self.status = state.plan, state.index, state.status

    @property
    def next_action(self) -> GroundAction | None:
        """The plan's action to do now; None without a plan or at its end."""
        if self.plan is None or self.index >= len(self.plan):
            return None
        return self.plan.actions[self.index]

    @property
    def remaining(self) -> tuple[GroundAction, ...]:
        """The plan's actions from :attr:`next_action` on."""
        return () if self.plan is None else self.plan.actions[self.index :]

    @property
    def predicted_next_state(self) -> State | None:
        """The state the plan expects once :attr:`next_action` is done."""
        if self.next_action is None:
            return None
        assert self.plan is not None
        return self.plan.states[self.index + 1]

    def update(self, state: State) -> PlanStatus:
        """Bring the plan in line with ``state``; search only if the plan did not foresee it."""
        if self.task.goal_reached(state):
            self.plan, self.index = Plan(state, ()), 0
            self.status = PlanStatus.GOAL
            return self.status
        plan = self.plan
        if plan is not None:
            if plan.states[self.index] == state:
                self.status = PlanStatus.VALID
                return self.status
            for later in range(self.index + 1, len(plan.states)):
                if plan.states[later] == state:
                    self.index = later
                    self.status = PlanStatus.ADVANCED
                    return self.status
        self.replans += 1
        self.plan, self.index = self._plan_from(state), 0
        return self.status

    def optimal_actions(self, state: State) -> list[GroundAction]:
        """The actions applicable in ``state`` that start some optimal plan.

        The candidates a learned meta-controller picks from when the planner only
        proposes (the SORL/SDRL arrangement). Plans from successor states go through
        the cache, so repeated states cost nothing.
        """
        best = self._plan_from(state)
        if best is None or self.task.goal_reached(state):
            return []
        candidates = []
        for action in self.task.actions:
            if action.applicable(state):
                rest = self._plan_from(action.apply(state))
                if rest is not None and action.cost + rest.cost <= best.cost + 1e-9:
                    candidates.append(action)
        return candidates

    def _plan_from(self, state: State) -> Plan | None:
        if state in self._cache:
            self._cache.move_to_end(state)
            self.cache_hits += 1
            plan = self._cache[state]
            self.status = PlanStatus.CACHED if plan is not None else PlanStatus.UNSOLVABLE
            return plan
        self.searches += 1
        plan = self.planner.solve(self.task, state)
        self.status = PlanStatus.SEARCHED if plan is not None else PlanStatus.UNSOLVABLE
        self._remember(state, plan)
        return plan

    def _remember(self, state: State, plan: Plan | None) -> None:
        if self.cache_size == 0:
            return
        self._cache[state] = plan
        self._cache.move_to_end(state)
        while len(self._cache) > self.cache_size:
            self._cache.popitem(last=False)

    @property
    def cache_len(self) -> int:
        """How many states the plan cache holds now."""
        return len(self._cache)
