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
from pyperplan.pddl.errors import ParseError
from pyperplan.pddl.parser import Parser
from pyperplan.pddl.pddl import Problem
from pyperplan.pddl.tree_visitor import SemanticError
from pyperplan.task import Task

from sb3_prl.planning.errors import AtomsError, PDDLError, UnknownFactError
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


# The sections pyperplan needs in a domain and in a problem, named when one is missing
# and no misspelt keyword explains it: its own messages ("StopIteration", "'NoneType'
# object has no attribute 'is_structure'") say nothing of what is wrong.
_REQUIRED_SECTIONS = {"domain": ("predicates",), "problem": ("init", "goal")}
_NEVER_EMPTY = ("domain", "goal")  # an empty (:init) or (:constants) is fine
_LONG_WORD = re.compile(r"\S{41,}")
_MAX_CAUSE = 200


def _message(error: Exception) -> str:
    """pyperplan's words, without the parsed contents some of its errors carry.

    Its ParseError holds the whole remaining parse tree as a second argument (a message of
    megabytes); its KeyErrors quote their message. Only the first string argument is kept.
    """
    first = error.args[0] if error.args else None
    return first if isinstance(first, str) and first else type(error).__name__


def _without_content(cause: str) -> str:
    """One line that quotes no more of a file than a PDDL name.

    Anyone may point a domain at any file (``/etc/passwd``): a message names the file and
    what is wrong with it, and never repeats a line of it. Long words, which no PDDL name
    is, are replaced by their length, and the line is cut at 200 characters.
    """
    cause = " ".join(cause.split())
    cause = _LONG_WORD.sub(lambda word: f"<a {len(word.group())}-character word>", cause)
    return cause if len(cause) <= _MAX_CAUSE else cause[: _MAX_CAUSE - 3] + "..."


def _cause(error: Exception, text: str, kind: str) -> str:
    cause = _message(error)
    body = "".join(line.partition(";")[0] for line in text.splitlines())
    if "closing parenthesis" in cause or body.count("(") > body.count(")"):
        found = _unclosed_block(text)
        if found:
            return _without_content(f"missing closing parenthesis: {found[1]}")
    if cause.lower().startswith("unexpected token"):
        # pyperplan quotes the token, which may be anything: say where it is instead.
        return "unexpected token after the end of (define ...)"
    keyword = _unknown_keyword(text)
    if "keyword" in cause.lower() and keyword:
        return _without_content(f"{cause} (unknown keyword :{keyword})")
    if keyword is None and re.search(r"\(\s*define(?![\w-])", body, re.IGNORECASE):
        for section in _REQUIRED_SECTIONS[kind]:
            if not re.search(rf"\(\s*:{section}(?![\w-])", body, re.IGNORECASE):
                return f"no (:{section} ...) section"
    for section in _NEVER_EMPTY:
        if re.search(rf"\(\s*:{section}\s*\)", body, re.IGNORECASE):
            return f"the (:{section}) section is empty"
    if isinstance(error, StopIteration):  # pyperplan ran out of tokens inside a block
        return "the text ends where more was expected (a section or a formula left empty?)"
    return _without_content(cause)


def _limit(value: int | None, default: int, name: str) -> int:
    limit = default if value is None else value
    if limit < 1:
        raise ValueError(f"{name} must be >= 1, got {limit}")
    return limit


def _read(path: Path, kind: str, max_bytes: int) -> str:
    """The text of a PDDL file, read no further than ``max_bytes`` + 1 bytes.

    Reading stops there, so a huge file (or one that grows, a FIFO) costs nothing before
    it is refused; the text is read once, here, and handed to pyperplan as a string, so
    what is checked is what is parsed.
    """
    if not path.is_file():
        raise PDDLError(path, f"{kind} file not found")
    try:
        with path.open("rb") as file:
            data = file.read(max_bytes + 1)
    except OSError as error:
        raise PDDLError(path, f"{kind} file cannot be read: {error.strerror}") from None
    if len(data) > max_bytes:
        raise PDDLError(path, _too_large(max_bytes))
    try:
        return data.decode("utf-8-sig")  # a byte-order mark is not a token
    except UnicodeDecodeError as error:
        raise PDDLError(path, f"not UTF-8 text (byte {error.start}): not a PDDL file") from None


def _too_large(max_bytes: int) -> str:
    return (
        f"larger than the limit of {max_bytes:,} bytes for a PDDL file "
        "(sb3_prl.planning.task.MAX_PDDL_BYTES)"
    )


def _check_text(path: Path, text: str, max_bytes: int, max_depth: int) -> None:
    """Refuse, before pyperplan sees it, a text it would fail on without a useful word.

    pyperplan says ``StopIteration`` on an empty file, echoes the first token of a file
    that is no PDDL (the first line of ``/etc/passwd``), and recurses once per open
    parenthesis, so that 100k of them end in a RecursionError deep inside it.
    """
    if len(text) > max_bytes or len(text.encode("utf-8")) > max_bytes:
        raise PDDLError(path, _too_large(max_bytes))
    code = re.sub(r";[^\n]*", "", text)  # comments out, lines kept
    if not code.strip():
        raise PDDLError(path, "empty file" if not text.strip() else "empty file (only comments)")
    if not code.lstrip().startswith("("):
        raise PDDLError(path, "not a PDDL file: it does not begin with '('")
    depth = 0
    for paren in re.finditer(r"[()]", code):
        if paren.group() == ")":
            depth = max(0, depth - 1)  # a stray ")" is pyperplan's to report
            continue
        depth += 1
        if depth > max_depth:
            line = code.count("\n", 0, paren.start()) + 1
            raise PDDLError(
                path,
                f"parentheses nest deeper than the limit of {max_depth} levels "
                "(sb3_prl.planning.task.MAX_PDDL_DEPTH)",
                line,
            )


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
    max_bytes = _limit(max_bytes, MAX_PDDL_BYTES, "max_bytes")
    max_depth = _limit(max_depth, MAX_PDDL_DEPTH, "max_depth")
    domain_path, problem_path = Path(domain_file), Path(problem_file)
    domain_text = _read(domain_path, "domain", max_bytes)
    _check_text(domain_path, domain_text, max_bytes, max_depth)
    if problem_text is None:
        problem_text = _read(problem_path, "problem", max_bytes)
    _check_text(problem_path, problem_text, max_bytes, max_depth)
    parser = Parser(str(domain_path), str(problem_path))
    parser.domInput, parser.probInput = domain_text, problem_text  # pyperplan's string input
    try:
        domain = parser.parse_domain(read_from_file=False)
    except _PARSE_ERRORS as error:
        cause = _cause(error, domain_text, "domain")
        # Not chained: pyperplan's error would print the parsed text under this one.
        raise PDDLError(domain_path, cause, _locate(domain_text, cause)) from None
    try:
        return parser.parse_problem(domain, read_from_file=False)
    except _PARSE_ERRORS as error:
        cause = _cause(error, problem_text, "problem")
        raise PDDLError(problem_path, cause, _locate(problem_text, cause)) from None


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
        try:
            # Irrelevant operators are kept: the wrapper compares observed states with the
            # plan's predictions, so every effect must be modelled, relevant or not.
            task = grounding.ground(self.problem, remove_irrelevant_operators=False)
        except _GROUNDING_ERRORS as error:
            cause = _without_content(f"grounding failed: {error}")
            raise PDDLError(self.problem_file, cause) from error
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
