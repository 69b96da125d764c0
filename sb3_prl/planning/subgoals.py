"""The planner as the meta-controller, gym-free: which subgoal to reach from a symbolic state.

:class:`SubgoalSource` is everything PRL decides symbolically, with no gymnasium in it:
the grounded task (one per layout, see :class:`~sb3_prl.planning.layouts.LayoutTasks`),
the plan tracker, U (a plan action's :class:`Subgoal`) and the attempt in progress (the
state it began in, its subgoal, its steps). A gym wrapper feeds it W(s) and reads back
the subgoal to encode; anything else that plays symbolically can too.

>>> from sb3_prl.planning.domains import domain_files
>>> from sb3_prl.planning.planners import make_planner
>>> source = SubgoalSource(*domain_files("keydoor"), make_planner("pyperplan"))
>>> source.start_game(source.task.state(["(at c1-5)", "(key-at c1-1)"]))
>>> source.next_subgoal().name
'(move c1-5 c1-4)'
>>> progress = source.observe(source.task.state(["(at c1-4)", "(key-at c1-1)"]))
>>> progress.achieved, progress.deviated
(True, False)
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Collection, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, NamedTuple

from sb3_prl.common import contract as keys
from sb3_prl.common.contract import SubgoalOutcome
from sb3_prl.planning.base import Planner
from sb3_prl.planning.errors import UnsolvableError
from sb3_prl.planning.layouts import LayoutTasks
from sb3_prl.planning.plan import GroundAction, State
from sb3_prl.planning.task import GroundedTask
from sb3_prl.planning.tracker import PlanStatus, PlanTracker, TrackerState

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

    def unknown_facts(self, known: Collection[str]) -> list[str]:
        """Its facts that ``known`` lacks, sorted: those a goal encoding has no slot for."""
        return sorted((self.positive | self.negative).difference(known))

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


class Progress(NamedTuple):
    """What one step did to the attempt in progress (:meth:`SubgoalSource.observe`); a
    NamedTuple, for one is made at every step."""

    achieved: bool  # the subgoal holds
    deviated: bool  # the symbolic state changed into anything but the subgoal
    timeout: bool  # the attempt has used up its steps
    goal_holds: bool  # the planning goal holds

    @property
    def ended(self) -> bool:
        """Whether the attempt is decided: the next subgoal is due."""
        return self.achieved or self.deviated or self.timeout

    def outcome(self, game_over: bool) -> SubgoalOutcome | None:
        """The first of achieved, deviated, timeout; else game over if the game ended."""
        if self.achieved:
            return SubgoalOutcome.ACHIEVED
        if self.deviated:
            return SubgoalOutcome.DEVIATED
        if self.timeout:
            return SubgoalOutcome.TIMEOUT
        return SubgoalOutcome.GAME_OVER if game_over else None


class PlanNames(list[str]):
    """The names of a plan's remaining actions, as every step's ``info["plan"]`` carries them.

    A list, made anew for each attempt and never changed after, so a deep copy may share
    it: SB3's ``DummyVecEnv`` deep-copies every step's infos, and copying ~20 names a
    step was a measurable share of a training step's cost.
    """

    def __deepcopy__(self, memo: dict[int, object]) -> PlanNames:
        return self


@dataclass(frozen=True)
class SourceState:
    """A :class:`SubgoalSource` mid-game (:meth:`SubgoalSource.get_state`): the task and
    its tracker (a layout's), where the plan is, and the attempt in progress."""

    task: GroundedTask
    tracker: PlanTracker
    plan: TrackerState
    state: State
    start_state: State
    subgoal: Subgoal
    plan_names: tuple[str, ...]
    steps: int


class SubgoalSource:
    """The task, its plan and the attempt at the plan's next step.

    :param domain_file: the PDDL domain.
    :param problem_file: the PDDL problem; its facts are :attr:`facts` for good, whatever
        layout is loaded later (see :meth:`load_layout`).
    :param planner: the planner of every task's tracker.
    :param subgoal_fn: U, ``subgoal_fn(action, state)`` -> a :class:`Subgoal` or a pair
        (facts that must hold, facts that must not); default :func:`default_subgoal`.
    :param on_unsolvable: ``"warn"`` (once; the planning goal becomes the subgoal) or
        ``"raise"`` (:class:`~sb3_prl.planning.UnsolvableError`).
    :param cache_size: states per task whose plans the LRU cache keeps.
    :param task_cache_size: layout tasks kept.
    :param max_subgoal_steps: steps after which an attempt has timed out.
    """

    def __init__(
        self,
        domain_file: Path,
        problem_file: Path,
        planner: Planner,
        *,
        subgoal_fn: SubgoalFn | None = None,
        on_unsolvable: Literal["warn", "raise"] = "warn",
        cache_size: int = 1024,
        task_cache_size: int = 64,
        max_subgoal_steps: int = 500,
    ) -> None:
        if on_unsolvable not in ("warn", "raise"):
            raise ValueError(f"on_unsolvable must be 'warn' or 'raise', got {on_unsolvable!r}")
        if max_subgoal_steps < 1:
            raise ValueError(f"max_subgoal_steps must be >= 1, got {max_subgoal_steps}")
        # The planner and the cache sizes live where they are read: in each task's tracker
        # and in the layout cache.
        self.task = GroundedTask(domain_file, problem_file)
        self.facts: tuple[str, ...] = self.task.facts
        self.tracker = PlanTracker(self.task, planner, cache_size=cache_size)
        self.layouts = LayoutTasks(
            domain_file, self.facts, problem_file, planner, cache_size, task_cache_size
        )
        self.subgoal_fn: SubgoalFn = subgoal_fn or default_subgoal
        self.on_unsolvable = on_unsolvable
        self.max_subgoal_steps = int(max_subgoal_steps)
        self.subgoals_reached = 0
        # The attempt in progress.
        self.state: State = frozenset()
        self.start_state: State = frozenset()
        self.subgoal = Subgoal(self.task.goal)
        self.plan_names: PlanNames = PlanNames()
        self.steps = 0
        self._known = frozenset(self.facts)
        self._warned_unsolvable = False

    @property
    def groundings(self) -> int:
        """Layout tasks grounded so far (the misses of the layout cache)."""
        return self.layouts.groundings

    def get_state(self) -> SourceState:
        """The task, the plan and the attempt, to continue from later (the protocol of
        :class:`~sb3_prl.core.snapshots.Snapshottable`); the layout cache and the counters
        are not part of it."""
        return SourceState(
            self.task,
            self.tracker,
            self.tracker.get_state(),
            self.state,
            self.start_state,
            self.subgoal,
            tuple(self.plan_names),
            self.steps,
        )

    def set_state(self, state: SourceState) -> None:
        """Continue from a state of :meth:`get_state`."""
        self.task, self.tracker = state.task, state.tracker
        self.tracker.set_state(state.plan)
        self.state, self.start_state = state.state, state.start_state
        self.subgoal = state.subgoal
        self.plan_names = PlanNames(state.plan_names)
        self.steps = state.steps

    def load_layout(self, problem: str | Path) -> None:
        """Plan on a layout's task from now on (its problem text, or a path to it)."""
        self.task, self.tracker = self.layouts.load(problem)

    def start_game(self, state: State) -> None:
        """A new game begins in ``state``: the plan is forgotten (not the cache)."""
        self.tracker.reset()
        self.state = state

    def next_subgoal(self) -> Subgoal:
        """Bring the plan in line with the state and begin the attempt at its next step."""
        status = self.tracker.update(self.state)
        action = self.tracker.next_action
        if status is PlanStatus.UNSOLVABLE:
            self._no_plan()
            subgoal = Subgoal(self.task.goal)
        elif action is None:  # the goal holds already
            subgoal = Subgoal(self.task.goal)
        else:
            subgoal = self.subgoal_of(action)
        self._begin(subgoal)
        self.plan_names = PlanNames(a.name for a in self.tracker.remaining)
        return subgoal

    def set_subgoal(self, subgoal: str | GroundAction | Subgoal) -> Subgoal:
        """Begin the attempt at another subgoal than the plan's (a learned meta-controller).

        A ground action (or its name, in any case and spacing) goes through U.

        :raises ValueError: for a name that is no ground action of the task, or a subgoal
            with facts outside :attr:`facts`.
        :raises RuntimeError: once the attempt has taken a step.
        """
        if self.steps:
            raise RuntimeError("set_subgoal() must come right after reset(), before any step")
        if isinstance(subgoal, str):
            action = self.task.find_action(subgoal)
            if action is None:
                raise ValueError(f"no ground action {subgoal!r} in {self.task.domain_file}")
            subgoal = action
        if isinstance(subgoal, GroundAction):
            subgoal = self.subgoal_of(subgoal)
        self._begin(subgoal)
        return subgoal

    def observe(self, state: State) -> Progress:
        """One step of the attempt ended in ``state``: what it did to the attempt."""
        self.state = state
        self.steps += 1
        achieved = self.subgoal.reached(state)
        self.subgoals_reached += achieved
        return Progress(
            achieved=achieved,
            deviated=not achieved and state != self.start_state,
            timeout=self.steps >= self.max_subgoal_steps,
            goal_holds=self.task.goal_reached(state),
        )

    def attempt_info(self, progress: Progress, game_over: bool) -> dict[str, Any]:
        """The info keys of a step about the attempt (see :mod:`sb3_prl.common.contract`)."""
        outcome = progress.outcome(game_over)
        return {
            keys.SUBGOAL: self.subgoal.name,
            keys.SUBGOAL_ACHIEVED: progress.achieved,
            keys.DEVIATION: progress.deviated,
            keys.SUBGOAL_TIMEOUT: progress.timeout and not (progress.achieved or progress.deviated),
            keys.SUBGOAL_OUTCOME: None if outcome is None else outcome.value,
            keys.SUBGOAL_STEPS: self.steps,
            keys.IS_SUCCESS: progress.goal_holds,
        }

    def plan_info(self) -> dict[str, Any]:
        """The info keys about the plan: the subgoal, the steps left, how it was found."""
        return {
            keys.SUBGOAL: self.subgoal.name,
            keys.PLAN: self.plan_names,
            keys.PLAN_STATUS: self.tracker.status.value,
        }

    def subgoal_of(self, action: GroundAction, state: State | None = None) -> Subgoal:
        """U(action) in ``state`` (default: now)."""
        made = self.subgoal_fn(action, self.state if state is None else state)
        return as_subgoal(made, action)

    def hindsight_subgoals(self, state: State | None = None) -> list[Subgoal]:
        """The subgoals of other valid steps that reaching ``state`` (default: now) achieved.

        The U(a) of each ground action applicable where the attempt began that holds in
        ``state`` and did not hold at the start: the agent did a valid step, only not the
        planned one. A subgoal that already held is left out, so that standing still, or
        facts that were true anyway, are never paid for (plain HER "future" goals are).
        """
        state = self.state if state is None else state
        start = self.start_state
        found = []
        for action in self.task.actions:
            if action.applicable(start):
                subgoal = self.subgoal_of(action, start)
                if subgoal.reached(state) and not subgoal.reached(start):
                    found.append(subgoal)
        return found

    def candidate_subgoals(self) -> list[str]:
        """The ground actions applicable now that start some optimal plan."""
        return [action.name for action in self.tracker.optimal_actions(self.state)]

    def task_subgoals(self, applicable: bool = True) -> list[str]:
        """The ground actions of the task planned on now, those applicable now by default.

        What a learned meta-controller may choose. With layouts the task changes with the
        layout, and its actions are a subset of the universe's: a universe action that
        this layout lacks (a door it does not have) cannot be set. Applicability is
        checked here, static facts included, which the goal encoding leaves out.
        """
        actions = self.task.actions
        if applicable:
            return [action.name for action in actions if action.applicable(self.state)]
        return [action.name for action in actions]

    def _begin(self, subgoal: Subgoal) -> None:
        unknown = subgoal.unknown_facts(self._known)
        if unknown:
            raise ValueError(f"subgoal of {subgoal.name} names facts the task lacks: {unknown}")
        self.subgoal = subgoal
        self.start_state = self.state
        self.steps = 0

    def _no_plan(self) -> None:
        """No plan reaches the goal: raise, or warn once (the goal becomes the subgoal)."""
        message = (
            f"no plan reaches the goal of {self.task.problem_file} from state {sorted(self.state)}"
        )
        if self.on_unsolvable == "raise":
            raise UnsolvableError(message)
        if not self._warned_unsolvable:
            warnings.warn(
                message + "; the final goal is the desired goal until a plan exists",
                RuntimeWarning,
                stacklevel=4,  # the caller of the gym wrapper's reset()
            )
            self._warned_unsolvable = True
