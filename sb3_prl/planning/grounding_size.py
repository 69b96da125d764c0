"""How big pyperplan's grounding of a task will be, counted before it starts.

pyperplan grounds an action by building one operator per assignment of objects to its
parameters: the product, over its parameters, of the objects of each parameter's type.
Before that it tests every object of a parameter against each static precondition on
it, compiling a regex and running it over the problem's whole ``:init``. Both are
counted here from the parsed task in milliseconds, so that a task that would ground for
a minute into gigabytes is refused in one line that names the action instead: one
extra 5-parameter action over Montezuma's 15 places (200 bytes of PDDL) is 759,375
ground actions (41 s and 1.5 GB), and 110,000 unused places are 440,000 static tests (59 s).

What the counts miss (a cost model is only a model) is bounded by the clock: the
grounding stops with the action it was on once it runs past
:data:`MAX_GROUNDING_SECONDS` (see :class:`TimedActions`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pyperplan import grounding
from pyperplan.pddl.pddl import Action, Problem

from sb3_prl.planning.errors import PDDLError

MAX_GROUND_ACTIONS = 300_000
"""The most ground actions a task may have, all its actions together, counted as the
assignments of objects to each action's parameters (an upper bound: pyperplan drops
objects that fail a static precondition, and assignments that do, but only after it
enumerated them).

The bundled domains and their layouts count at most 49,455 (KeyDoor at its largest size,
15), most a few thousand (Montezuma's 467); 300,000 of Montezuma's ground actions take
pyperplan about 7 s and 400 MB on a 2-core machine. Assign a larger value here for a real task that
needs it.
"""
MAX_GROUND_ATOMS = 3_000_000
"""The most atoms (preconditions and effects) those ground actions may hold, all together:
an action with a thousand effects grounds into a thousand times the memory of one with
one. The bundled domains and their layouts count at most 222,469."""
MAX_STATIC_TESTS = 30_000_000
"""The most work pyperplan's static-precondition tests may take, in matches of one
``:init`` fact: a test compiles a regex (counted as :data:`STATIC_TEST_OVERHEAD`
matches) and runs it over the whole ``:init``; 30 million are about 10 s on a 2-core
machine. The bundled domains and their layouts count at most 512,605."""
STATIC_TEST_OVERHEAD = 100  # a regex compiled costs about as much as 100 matches run
MAX_GROUNDING_SECONDS = 30.0
"""The longest the grounding may run, checked each time it moves on to the next action
(the bundled tasks take under 0.5 s)."""


@dataclass(frozen=True)
class ActionSize:
    """What grounding one action will build and test.

    :param action: its name.
    :param objects: how many objects each of its parameters ranges over.
    :param atoms: the atoms of its precondition and effects (each ground action's copy).
    :param static_tests: objects tested against a static precondition on their parameter.
    """

    action: str
    objects: tuple[int, ...]
    atoms: int
    static_tests: int

    @property
    def ground_actions(self) -> int:
        """Its ground actions at most: one per assignment of objects to its parameters."""
        return math.prod(self.objects)

    def described(self, domain: str) -> str:
        """``action move of domain.pddl would ground into up to 225 actions (15 x 15 ...)``."""
        factors = " x ".join(f"{n:,}" for n in self.objects)
        how = f" ({factors} objects for its parameters)" if self.objects else ""
        return (
            f"action {self.action} of {domain} would ground into up to "
            f"{self.ground_actions:,} actions{how}"
        )


def action_sizes(problem: Problem) -> list[ActionSize]:
    """The size of each action's grounding, counted with pyperplan's own type map and
    static predicates (those no action's effect changes) of the parsed task."""
    domain = problem.domain
    type_map = grounding._create_type_map({**problem.objects, **domain.constants})
    statics = set(grounding._get_statics(domain.predicates.values(), domain.actions.values()))
    sizes = []
    for action in domain.actions.values():
        objects = {
            name: len(set().union(*(type_map[t] for t in types)))
            for name, types in action.signature
        }
        # pyperplan tests each parameter's objects once per static precondition on it.
        tests = sum(
            objects[name]
            for pred in action.precondition
            if pred.name in statics
            for name in {var for var, _ in pred.signature} & objects.keys()
        )
        effect = action.effect
        atoms = len(action.precondition) + len(effect.addlist) + len(effect.dellist)
        sizes.append(ActionSize(action.name, tuple(objects.values()), atoms, tests))
    return sizes


def check_grounding_size(problem: Problem, domain_file: Path, problem_file: Path) -> None:
    """Refuse, before it starts, a grounding over :data:`MAX_GROUND_ACTIONS`,
    :data:`MAX_GROUND_ATOMS` or :data:`MAX_STATIC_TESTS`, naming its largest action.

    :raises PDDLError: naming the problem (its objects are what the counts multiply),
        the action of ``domain_file``, its count and the limit.
    """
    sizes = action_sizes(problem)
    domain, init = domain_file.name, len(problem.initial_state)
    matches = init + STATIC_TEST_OVERHEAD
    checks: list[tuple[str, int, str, Callable[[ActionSize], int], Callable[[ActionSize], str]]]
    checks = [
        (
            "ground actions",
            MAX_GROUND_ACTIONS,
            "MAX_GROUND_ACTIONS",
            lambda s: s.ground_actions,
            lambda s: s.described(domain),
        ),
        (
            "atoms",
            MAX_GROUND_ATOMS,
            "MAX_GROUND_ATOMS",
            lambda s: s.ground_actions * s.atoms,
            lambda s: f"{s.described(domain)} of {s.atoms:,} atoms each",
        ),
        (
            "fact matches",
            MAX_STATIC_TESTS,
            "MAX_STATIC_TESTS",
            lambda s: s.static_tests * matches,
            lambda s: (
                f"action {s.action} of {domain} would test {s.static_tests:,} objects against "
                f"its static preconditions, each a regex (worth {STATIC_TEST_OVERHEAD} matches) "
                f"over the {init:,} facts of the :init"
            ),
        ),
    ]
    for unit, limit, name, count, described in checks:
        total = sum(count(size) for size in sizes)
        if total > limit:
            largest = max(sizes, key=count)
            raise PDDLError(
                problem_file,
                f"{described(largest)}: {total:,} {unit} in all, over the limit of {limit:,} "
                f"(sb3_prl.planning.grounding_size.{name}); refused before grounding",
            )


class TimedActions(dict[str, Action]):
    """A domain's actions as pyperplan's ``ground()`` takes them, which grounds them one
    by one from ``domain.actions.values()``: each next action first checks the clock, so
    that a grounding past :data:`MAX_GROUNDING_SECONDS` stops, naming the action it was
    on. (One action is bounded by the counts of :func:`check_grounding_size`.)

    :param actions: the domain's actions.
    :param path: the file named in the error.
    """

    def __init__(self, actions: Mapping[str, Action], path: Path) -> None:
        super().__init__(actions)
        self.path = path
        self.began = time.perf_counter()

    def values(self) -> Any:  # what pyperplan iterates, twice: its statics, its grounding
        return _TimedValues(self)


class _TimedValues:
    def __init__(self, actions: TimedActions) -> None:
        self.actions = actions

    def __len__(self) -> int:
        return len(self.actions)

    def __iter__(self) -> Iterator[Action]:
        last = None
        for action in dict.values(self.actions):
            self._check(last)
            yield action  # pyperplan grounds it before it asks for the next one
            last = action
        self._check(last)

    def _check(self, last: Action | None) -> None:
        spent = time.perf_counter() - self.actions.began
        if last is not None and spent > MAX_GROUNDING_SECONDS:
            raise PDDLError(
                self.actions.path,
                f"grounding ran {spent:.1f} s, past the limit of {MAX_GROUNDING_SECONDS:g} s "
                "(sb3_prl.planning.grounding_size.MAX_GROUNDING_SECONDS), at action "
                f"{last.name}",
            )
