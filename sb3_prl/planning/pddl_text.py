"""PDDL text: a problem written from its parts, and text read for pyperplan (limits
first, then errors that name the file and line).

:func:`problem_text` writes the problem of a layout (or a family's universe) in one
format, so the shipped universe files compare equal to what the families generate.

pyperplan's parser raises on bad input with messages that echo the text or name no
place (``StopIteration`` on an empty file, a RecursionError on deep nesting). The text
is read here once, within the size and depth limits of :mod:`sb3_prl.planning.task`,
and a parse error becomes one :class:`~sb3_prl.planning.errors.PDDLError` with the
file, the line where it can be found, and the part at fault.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

from pyperplan.pddl.errors import ParseError
from pyperplan.pddl.tree_visitor import SemanticError

from sb3_prl.planning.errors import PDDLError

PARSE_ERRORS = (ParseError, SemanticError, ValueError, KeyError, AttributeError, StopIteration)

_QUOTED = re.compile(r"(?:got|token|keyword[^:]*:|type|predicate)\s*:?\s*'?([\w?-]+)'?", re.I)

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
# The keywords pyperplan reads: the sections but durative actions (temporal PDDL, which it
# does not read), and the three parts of an action.
_KEYWORDS = (_SECTIONS - {"durative-action"}) | {"parameters", "precondition", "effect"}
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


def error_line(text: str, message: str) -> int | None:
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


def without_content(cause: str) -> str:
    """One line that quotes no more of a file than a PDDL name.

    Anyone may point a domain at any file (``/etc/passwd``): a message names the file and
    what is wrong with it, and never repeats a line of it. Long words, which no PDDL name
    is, are replaced by their length, and the line is cut at 200 characters.
    """
    cause = " ".join(cause.split())
    cause = _LONG_WORD.sub(lambda word: f"<a {len(word.group())}-character word>", cause)
    return cause if len(cause) <= _MAX_CAUSE else cause[: _MAX_CAUSE - 3] + "..."


def error_cause(error: Exception, text: str, kind: str) -> str:
    """What is wrong with a ``kind`` ("domain", "problem") text, from pyperplan's error."""
    cause = _message(error)
    body = "".join(line.partition(";")[0] for line in text.splitlines())
    if "closing parenthesis" in cause or body.count("(") > body.count(")"):
        found = _unclosed_block(text)
        if found:
            return without_content(f"missing closing parenthesis: {found[1]}")
    if cause.lower().startswith("unexpected token"):
        # pyperplan quotes the token, which may be anything: say where it is instead.
        return "unexpected token after the end of (define ...)"
    keyword = _unknown_keyword(text)
    if "keyword" in cause.lower() and keyword:
        return without_content(f"{cause} (unknown keyword :{keyword})")
    if keyword is None and re.search(r"\(\s*define(?![\w-])", body, re.IGNORECASE):
        for section in _REQUIRED_SECTIONS[kind]:
            if not re.search(rf"\(\s*:{section}(?![\w-])", body, re.IGNORECASE):
                return f"no (:{section} ...) section"
    for section in _NEVER_EMPTY:
        if re.search(rf"\(\s*:{section}\s*\)", body, re.IGNORECASE):
            return f"the (:{section}) section is empty"
    if isinstance(error, StopIteration):  # pyperplan ran out of tokens inside a block
        return "the text ends where more was expected (a section or a formula left empty?)"
    return without_content(cause)


def checked_limit(value: int | None, default: int, name: str) -> int:
    """``value``, or ``default`` where None; refused below 1, naming the keyword."""
    limit = default if value is None else value
    if limit < 1:
        raise ValueError(f"{name} must be >= 1, got {limit}")
    return limit


def read_text(path: Path, kind: str, max_bytes: int) -> str:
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


def check_text(path: Path, text: str, max_bytes: int, max_depth: int) -> None:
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


def problem_text(
    name: str,
    domain: str,
    objects: Mapping[str, Sequence[str]],
    init: Iterable[str],
    goal: str,
) -> str:
    """A PDDL problem: its objects by type (a type with none is left out), one ``:init``
    fact a line, and the goal.

    >>> print(problem_text("p", "d", {"room": ["a", "b"], "door": []}, ["(in a)"], "(in b)"))
    (define (problem p)
      (:domain d)
      (:objects
        a b - room)
      (:init
        (in a))
      (:goal (in b)))
    <BLANKLINE>
    """
    declared = "\n".join(
        f"    {' '.join(names)} - {kind}" for kind, names in objects.items() if names
    )
    facts = "\n".join(f"    {fact}" for fact in init)
    return (
        f"(define (problem {name})\n"
        f"  (:domain {domain})\n"
        f"  (:objects\n{declared})\n"
        f"  (:init\n{facts})\n"
        f"  (:goal {goal}))\n"
    )
