"""Parse and ground a PDDL task once, then plan from any symbolic state.

The paper writes a new problem file and calls a planner after every subgoal. Here the
domain and problem are parsed and grounded once, with pyperplan's own parser and
grounding; a replan only swaps the initial state of the grounded task. The fluent
facts of the problem's ``:init`` are placeholders: the state comes from ``atoms()``.
"""

from __future__ import annotations

import difflib
import re
import reprlib
from collections.abc import Iterable
from pathlib import Path

from pyperplan import grounding
from pyperplan.pddl.parser import Parser
from pyperplan.pddl.pddl import Problem
from pyperplan.task import Task

from sb3_prl.planning.errors import AtomsError, PDDLError, UnknownFactError
from sb3_prl.planning.grounding_size import TimedActions, check_grounding_size
from sb3_prl.planning.pddl_text import (
    PARSE_ERRORS,
    check_text,
    checked_limit,
    error_cause,
    error_line,
    read_text,
    without_content,
)
from sb3_prl.planning.plan import GroundAction, State

MAX_PDDL_BYTES = 1_000_000
"""The largest PDDL text (a domain or a problem, file or in memory) read, in bytes.

The bundled files are under 7 kB and a layout's problem under 20 kB, while pyperplan's
grounding time grows at least linearly with the objects of a problem (about 70 s per MB of
unused objects on a busy 2-core machine; a 50 MB file ran for minutes): a bigger file is
refused at once instead. Assign a larger value here for a real task that needs it.
"""
MAX_PDDL_DEPTH = 64
"""The deepest nesting of parentheses read.

The bundled domains need 5 levels. pyperplan parses recursively, a few frames per level,
so 100k nested parentheses end in a RecursionError deep inside it; 64 levels stay far
from Python's recursion limit. Assign a larger value here for a task that needs it.
"""

# What pyperplan's grounding raises on a task it cannot ground (it has no error type of
# its own): lookups and attribute accesses that fail on an odd type hierarchy, and its
# asserts. Anything else is a bug, and is left to surface as one.
_GROUNDING_ERRORS = (KeyError, AttributeError, TypeError, ValueError, AssertionError, re.error)


def normalize_fact(atom: str) -> str:
    """Spell a fact or a ground action's name the way pyperplan does.

    The one normaliser of names in the package: atoms, subgoal names given to the
    wrapper or to HDQN, and a planner's output all go through it, so that case and
    spacing never matter.

    >>> normalize_fact("At  C3-4")
    '(at c3-4)'
    >>> normalize_fact("(Move c1-5  c1-4)")
    '(move c1-5 c1-4)'
    """
    words = atom.strip().strip("()").lower().split()
    return "(" + " ".join(words) + ")"


def parse_problem(
    domain_file: str | Path,
    problem_file: str | Path,
    problem_text: str | None = None,
    *,
    max_bytes: int | None = None,
    max_depth: int | None = None,
) -> Problem:
    """Parse a domain and a problem with pyperplan, naming the file and line at fault.

    Every failure is one :class:`PDDLError` naming the file, the line where known, and
    what is wrong, without repeating the file's contents.

    :param problem_text: the problem itself, when it was made in memory (a layout's
        problem, rebuilt at every reset, need not go through a file); ``problem_file``
        then only names it in messages.
    :param max_bytes: the largest text read; default :data:`MAX_PDDL_BYTES`.
    :param max_depth: the deepest nesting of parentheses read; default
        :data:`MAX_PDDL_DEPTH`.
    """
    max_bytes = checked_limit(max_bytes, MAX_PDDL_BYTES, "max_bytes")
    max_depth = checked_limit(max_depth, MAX_PDDL_DEPTH, "max_depth")
    domain_path, problem_path = Path(domain_file), Path(problem_file)
    domain_text = read_text(domain_path, "domain", max_bytes)
    check_text(domain_path, domain_text, max_bytes, max_depth)
    if problem_text is None:
        problem_text = read_text(problem_path, "problem", max_bytes)
    check_text(problem_path, problem_text, max_bytes, max_depth)
    parser = Parser(str(domain_path), str(problem_path))
    parser.domInput, parser.probInput = domain_text, problem_text  # pyperplan's string input
    try:
        domain = parser.parse_domain(read_from_file=False)
    except PARSE_ERRORS as error:
        cause = error_cause(error, domain_text, "domain")
        # Not chained: pyperplan's error would print the parsed text under this one.
        raise PDDLError(domain_path, cause, error_line(domain_text, cause)) from None
    try:
        return parser.parse_problem(domain, read_from_file=False)
    except PARSE_ERRORS as error:
        cause = error_cause(error, problem_text, "problem")
        raise PDDLError(problem_path, cause, error_line(problem_text, cause)) from None


class GroundedTask:
    """A PDDL task grounded once; plans are searched from states given later.

    :param domain_file: path of the PDDL domain.
    :param problem_file: path of the PDDL problem: its objects, static facts and goal.
        Fluent facts in its ``:init`` only define :attr:`default_state`.
    :param problem_text, max_bytes, max_depth: the problem's text, when it was made in
        memory, and the limits of what is read: see :func:`parse_problem`.

    ``facts`` is the fixed, sorted order of the grounded fluent facts: the goal encoding
    of the wrapper has one slot per fact in this order.
    """

    def __init__(
        self,
        domain_file: str | Path,
        problem_file: str | Path,
        *,
        problem_text: str | None = None,
        max_bytes: int | None = None,
        max_depth: int | None = None,
    ) -> None:
        self.domain_file = Path(domain_file)
        self.problem_file = Path(problem_file)
        self.problem = parse_problem(
            self.domain_file,
            self.problem_file,
            problem_text,
            max_bytes=max_bytes,
            max_depth=max_depth,
        )
        self.object_names = frozenset(self.problem.objects) | frozenset(
            self.problem.domain.constants
        )
        self.predicates = {
            name: len(p.signature) for name, p in self.problem.domain.predicates.items()
        }
        # Counted first, timed while it runs: a task that would ground for minutes into
        # gigabytes (a tampered download's) is one line naming its action instead.
        check_grounding_size(self.problem, self.domain_file, self.problem_file)
        domain = self.problem.domain
        actions, domain.actions = domain.actions, TimedActions(domain.actions, self.problem_file)
        try:
            # Irrelevant operators are kept: the wrapper compares observed states with the
            # plan's predictions, so every effect must be modelled, relevant or not.
            task = grounding.ground(self.problem, remove_irrelevant_operators=False)
        except PDDLError:
            raise
        except _GROUNDING_ERRORS as error:
            cause = without_content(f"grounding failed: {error}")
            raise PDDLError(self.problem_file, cause) from error
        finally:
            domain.actions = actions
        self.facts: tuple[str, ...] = tuple(sorted(task.facts))
        self.fact_index = {fact: i for i, fact in enumerate(self.facts)}
        self.goal: State = frozenset(task.goals)
        self.default_state: State = frozenset(task.initial_state)
        init_facts = {normalize_fact(str_fact) for str_fact in _init_strings(self.problem)}
        self.static_facts: frozenset[str] = frozenset(init_facts - set(self.facts))
        # Sorted by name so that search order, and so the plans, never depend on hashing.
        operators = sorted(task.operators, key=lambda op: op.name)
        self.operators = operators
        self.actions: tuple[GroundAction, ...] = tuple(
            GroundAction(op.name, op.preconditions, op.add_effects, op.del_effects)
            for op in operators
        )
        self.action_by_name = {action.name: action for action in self.actions}
        # Planners spell argument-less actions differently ("(noop )" or "(noop)").
        self.action_by_key = {normalize_fact(action.name): action for action in self.actions}
        self.name = task.name
        self._atom_cache: dict[str, str | None] = {}

    def pyperplan_task(self, state: State) -> Task:
        """The grounded task with ``state`` as its initial state (no re-grounding)."""
        return Task(self.name, set(self.facts), frozenset(state), self.goal, self.operators)

    def goal_reached(self, state: State) -> bool:
        """Whether every goal fact holds in ``state``."""
        return self.goal <= state

    def find_action(self, name: str) -> GroundAction | None:
        """The ground action called ``name``, in any case and spacing, or None.

        ``"Move c1-5  c1-4"``, ``"(move c1-5 c1-4)"`` and ``"(MOVE C1-5 C1-4)"`` name one
        action (see :func:`normalize_fact`).
        """
        return self.action_by_key.get(normalize_fact(name))

    def state(self, atoms: Iterable[str]) -> State:
        """The symbolic state W(s) from the atoms a user's ``atoms()`` returned.

        Static facts of the problem are accepted and dropped (grounding compiled them
        away); any other unknown atom raises :class:`UnknownFactError`, and anything but
        an iterable of strings (None, a number, one bare string, which would be read as
        its characters) raises :class:`AtomsError`.
        """
        if atoms is None or isinstance(atoms, (str, bytes)):
            raise AtomsError(_atoms_message(atoms))
        try:
            iterator = iter(atoms)
        except TypeError:
            raise AtomsError(_atoms_message(atoms)) from None
        cache = self._atom_cache
        facts = []
        for atom in iterator:
            try:
                fact = cache.get(atom, "")
            except TypeError:  # unhashable (a list, a dict): no fact string
                raise AtomsError(_atoms_message(atoms, atom)) from None
            if fact == "":  # not seen before: the only place its type need be checked
                if not isinstance(atom, str):
                    raise AtomsError(_atoms_message(atoms, atom))
                fact = self._resolve(atom)
                cache[atom] = fact
            if fact is not None:
                facts.append(fact)
        return frozenset(facts)

    def _resolve(self, atom: str) -> str | None:
        fact = normalize_fact(atom)
        if fact in self.fact_index:
            return fact
        if fact in self.static_facts:
            return None
        name, *args = fact.strip("()").split() or [""]
        where = f"{self.domain_file.name}/{self.problem_file.name}"
        if name not in self.predicates:
            close = difflib.get_close_matches(name, list(self.predicates), n=3)
            raise UnknownFactError(
                f"atom {atom!r}: predicate {name!r} is not declared in {where}; "
                f"closest predicates: {close or sorted(self.predicates)}"
            )
        missing = [arg for arg in args if arg not in self.object_names]
        if missing:
            raise UnknownFactError(
                f"atom {atom!r}: object {missing[0]!r} is not declared in {self.problem_file}; "
                + _suggest(missing[0], sorted(self.object_names), "objects")
            )
        same_predicate = [f for f in self.facts if f.startswith(f"({name} ") or f == fact]
        raise UnknownFactError(
            f"atom {atom!r} is not a fact of the grounded task {where} "
            "(wrong arity or types, or a static fact that is false); "
            + _suggest(fact, same_predicate or list(self.facts), "known facts")
        )

    def __repr__(self) -> str:
        return (
            f"GroundedTask({self.domain_file.name}, {self.problem_file.name}: "
            f"{len(self.facts)} facts, {len(self.actions)} actions)"
        )


_SHORT = reprlib.Repr()  # a shortened repr of what atoms() returned, for its message
_SHORT.maxstring = _SHORT.maxother = 40
_NOTHING = object()


def _atoms_message(returned: object, item: object = _NOTHING) -> str:
    """What ``atoms()`` should return and what it did: the type and a shortened repr of
    its result, or of the first item in it that is no string."""
    expected = "atoms() must return an iterable of fact strings like '(at key room1)', got "
    if item is _NOTHING:
        hint = " (one fact? return it in a list)" if isinstance(returned, str) else ""
        return expected + f"{type(returned).__name__}: {_SHORT.repr(returned)}{hint}"
    return expected + (
        f"a {type(returned).__name__} holding {type(item).__name__}: {_SHORT.repr(item)}"
    )


def _suggest(name: str, known: list[str], what: str, shown: int = 8) -> str:
    """The closest of ``known`` to ``name``, or, when none is close, a few that exist: an
    empty list of suggestions tells a user nothing."""
    close = difflib.get_close_matches(name, known, n=3) or difflib.get_close_matches(
        name, known, n=3, cutoff=0.3
    )
    if close:
        return f"closest {what}: {close}"
    more = ", ..." if len(known) > shown else ""
    some = ", ".join(known[:shown])
    return f"none of the {len(known)} {what} is close; some that exist: {some}{more}"


def _init_strings(problem: Problem) -> list[str]:
    return [
        "(" + " ".join([pred.name, *(name for name, _ in pred.signature)]) + ")"
        for pred in problem.initial_state
    ]
