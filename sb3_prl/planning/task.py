"""Parse and ground a PDDL task once, then plan from any symbolic state.

The paper writes a new problem file and calls a planner after every subgoal. Here the
domain and problem are parsed and grounded once, with pyperplan's own parser and
grounding; a replan only swaps the initial state of the grounded task. The fluent
facts of the problem's ``:init`` are placeholders: the state comes from ``atoms()``.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterable
from pathlib import Path

from pyperplan import grounding
from pyperplan.pddl.errors import ParseError
from pyperplan.pddl.parser import Parser
from pyperplan.pddl.pddl import Problem
from pyperplan.pddl.tree_visitor import SemanticError
from pyperplan.task import Task

from sb3_prl.planning.errors import PDDLError, UnknownFactError
from sb3_prl.planning.plan import GroundAction, State

_PARSE_ERRORS = (ParseError, SemanticError, ValueError, KeyError, AttributeError, StopIteration)
# What pyperplan's grounding raises on a task it cannot ground (it has no error type of
# its own): lookups and attribute accesses that fail on an odd type hierarchy, and its
# asserts. Anything else is a bug, and is left to surface as one.
_GROUNDING_ERRORS = (KeyError, AttributeError, TypeError, ValueError, AssertionError, re.error)
_KEYWORDS = {
    "requirements",
    "types",
    "constants",
    "predicates",
    "functions",
    "action",
    "parameters",
    "precondition",
    "effect",
    "objects",
    "init",
    "goal",
    "domain",
    "derived",
    "metric",
}
_QUOTED = re.compile(r"(?:got|token|keyword[^:]*:|type|predicate)\s*:?\s*'?([\w?-]+)'?", re.I)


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


# Blocks that open directly inside (define ...), and the keywords of an action's body.
_SECTIONS = {
    "requirements",
    "types",
    "constants",
    "predicates",
    "functions",
    "action",
    "durative-action",
    "derived",
    "objects",
    "init",
    "goal",
    "metric",
    "domain",
}
_ACTION_PARTS = {"parameters", "precondition", "effect", "vars", "duration", "condition"}
_TOKEN = re.compile(r"[()]|[^\s()]+")


def _unclosed_block(text: str) -> tuple[int, str] | None:
    """Where a missing ``)`` is: the innermost block still open where the structure says it
    must be closed (a section that opens inside another block, an action keyword outside
    its action, or the end of the file). Returns (its opening line, a description)."""
    stack: list[tuple[int, list[str]]] = []  # (line, its first tokens) of each open block
    for number, line in enumerate(text.splitlines(), start=1):
        tokens = _TOKEN.findall(line.partition(";")[0].lower())
        for i, token in enumerate(tokens):
            if token == "(":
                following = [t for t in tokens[i + 1 : i + 3] if t not in ("(", ")")]
                opens_block = i + 1 < len(tokens) and tokens[i + 1] not in ("(", ")")
                head = following[0] if following and opens_block else ""
                if head.startswith(":") and head[1:] in _SECTIONS and len(stack) > 1:
                    return _described(stack[-1], f"(:{head[1:]}", number)
                stack.append((number, following if head else []))
            elif token == ")":
                if stack:
                    stack.pop()
            elif token.startswith(":") and token[1:] in _ACTION_PARTS and stack:
                parent = stack[-1][1][:1]
                if parent and parent[0] not in (":action", ":durative-action", ":derived"):
                    return _described(stack[-1], token, number)
    if stack:
        opened, words = stack[-1]
        return opened, f"the ({' '.join(words)} block that opens on line {opened} is never closed"
    return None


def _described(block: tuple[int, list[str]], reached: str, number: int) -> tuple[int, str]:
    line, head = block
    return line, (
        f"the ({' '.join(head)} block that opens on line {line} is still open at "
        f"{reached} on line {number}"
    )


def _locate(text: str, message: str) -> int | None:
    """Best-effort 1-based line of a parse error, from pyperplan's message and the text."""
    lines = [line.partition(";")[0] for line in text.splitlines()]
    if "closing parenthesis" in message:
        found = _unclosed_block(text)
        return found[0] if found else None
    if "unexpected token" in message.lower():
        depth = 0
        for number, line in enumerate(lines, start=1):
            for char in line:
                depth += {"(": 1, ")": -1}.get(char, 0)
                if depth < 0 or (depth == 0 and char not in "() \t"):
                    return number
        return None
    if "keyword" in message.lower():
        for number, line in enumerate(lines, start=1):
            for keyword in re.findall(r"\(\s*:([\w-]+)", line.lower()):
                if keyword not in _KEYWORDS:
                    return number
    match = _QUOTED.search(message)
    if match:
        token = match.group(1).lower()
        pattern = re.compile(rf"(?<![\w-]){re.escape(token)}(?![\w-])")
        for number, line in enumerate(lines, start=1):
            if pattern.search(line.lower()):
                return number
    return None


def _unknown_keyword(text: str) -> str | None:
    for line in text.splitlines():
        for keyword in re.findall(r"\(\s*:([\w-]+)", line.partition(";")[0].lower()):
            if keyword not in _KEYWORDS:
                return keyword
    return None


def _cause(error: Exception, text: str) -> str:
    cause = str(error) or type(error).__name__
    body = "".join(line.partition(";")[0] for line in text.splitlines())
    if "closing parenthesis" in cause or body.count("(") > body.count(")"):
        found = _unclosed_block(text)
        if found:
            return f"missing closing parenthesis: {found[1]}"
    if "keyword" in cause.lower():
        keyword = _unknown_keyword(text)
        if keyword:
            cause += f" (unknown keyword :{keyword})"
    return cause


def _read(path: Path, kind: str) -> str:
    if not path.is_file():
        raise PDDLError(path, f"{kind} file not found")
    return path.read_text(encoding="utf-8")


def parse_problem(
    domain_file: str | Path, problem_file: str | Path, problem_text: str | None = None
) -> Problem:
    """Parse a domain and a problem with pyperplan, naming the file and line at fault.

    :param problem_text: the problem itself, when it was made in memory (a layout's
        problem, rebuilt at every reset, need not go through a file); ``problem_file``
        then only names it in messages.
    """
    domain_path, problem_path = Path(domain_file), Path(problem_file)
    domain_text = _read(domain_path, "domain")
    from_file = problem_text is None
    problem_text = _read(problem_path, "problem") if problem_text is None else problem_text
    parser = Parser(str(domain_path), str(problem_path))
    try:
        domain = parser.parse_domain()
    except _PARSE_ERRORS as error:
        cause = _cause(error, domain_text)
        raise PDDLError(domain_path, cause, _locate(domain_text, cause)) from error
    try:
        if not from_file:
            parser.probInput = problem_text  # pyperplan's own way to parse a string
        return parser.parse_problem(domain, read_from_file=from_file)
    except _PARSE_ERRORS as error:
        cause = _cause(error, problem_text)
        raise PDDLError(problem_path, cause, _locate(problem_text, cause)) from error


class GroundedTask:
    """A PDDL task grounded once; plans are searched from states given later.

    :param domain_file: path of the PDDL domain.
    :param problem_file: path of the PDDL problem: its objects, static facts and goal.
        Fluent facts in its ``:init`` only define :attr:`default_state`.
    :param problem_text: the problem's text, when it was made in memory; ``problem_file``
        then only names it in messages.

    ``facts`` is the fixed, sorted order of the grounded fluent facts: the goal encoding
    of the wrapper has one slot per fact in this order.
    """

    def __init__(
        self,
        domain_file: str | Path,
        problem_file: str | Path,
        *,
        problem_text: str | None = None,
    ) -> None:
        self.domain_file = Path(domain_file)
        self.problem_file = Path(problem_file)
        self.problem = parse_problem(self.domain_file, self.problem_file, problem_text)
        self.object_names = frozenset(self.problem.objects) | frozenset(
            self.problem.domain.constants
        )
        self.predicates = {
            name: len(p.signature) for name, p in self.problem.domain.predicates.items()
        }
        try:
            # Irrelevant operators are kept: the wrapper compares observed states with the
            # plan's predictions, so every effect must be modelled, relevant or not.
            task = grounding.ground(self.problem, remove_irrelevant_operators=False)
        except _GROUNDING_ERRORS as error:
            raise PDDLError(self.problem_file, f"grounding failed: {error}") from error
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
        away); any other unknown atom raises :class:`UnknownFactError`.
        """
        cache = self._atom_cache
        facts = []
        for atom in atoms:
            fact = cache.get(atom, "")
            if fact == "":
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
