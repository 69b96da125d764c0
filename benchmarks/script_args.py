"""The command line of a script from a dataclass of its settings: one option a field.

CleanRL's way (tyro's, without the dependency: the GPU runs of
benchmarks/montezuma/montezuma_pixels_gpu.sh install only the wheels they carry): a script declares
its settings as a dataclass, so a reader sees each setting, its type and its default in
one place, and the command line follows from it::

    METHODS = ("prl-dqn", "dqn")

    @dataclass
    class Args:
        steps: int = 100_000  # agent steps of training
        obs: Literal["ram", "pixels"] = "ram"
        \"\"\"what the network sees: RAM bytes (an MLP) or frames (a CNN)\"\"\"
        methods: str = comma_list("prl-dqn", choices=METHODS)  # the methods to train

    args = parse_args(Args, description=__doc__)  # --steps, --obs {ram,pixels}, --methods

A field's help line is its docstring, the string right under it, or else its comment,
on the field's own line; a field with neither is refused, so that no option goes
undocumented. A ``Literal`` type gives the option its ``choices``; a :func:`comma_list`
field is checked item by item, and a bad item is named with the valid ones. A ``bool``
is a switch (``--flag``/``--no-flag``), ``tuple[int, ...]`` takes one or more values,
``X | None`` defaults to None. Values keep the field's type: a comma list stays the
string given, so records that store the settings read as the command line was typed.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import io
import textwrap
import tokenize
import types
import typing
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Literal, TypeVar

T = TypeVar("T")

_COMMA_LIST = "comma_list"
_SCALARS: tuple[type, ...] = (int, float, str, Path)


@dataclasses.dataclass(frozen=True)
class _CommaList:
    """How a :func:`comma_list` field checks its items."""

    choices: tuple[str, ...] | None
    item: Callable[[str], Any]

    def __call__(self, text: str) -> str:
        """``text`` itself once every item is valid (argparse's ``type=``)."""
        for part in text.split(","):
            if self.choices is not None and part not in self.choices:
                raise argparse.ArgumentTypeError(
                    f"{part!r} (in {text!r}) is not one of: {', '.join(self.choices)}"
                )
            try:
                self.item(part)
            except ValueError:
                name = getattr(self.item, "__name__", "value")
                raise argparse.ArgumentTypeError(
                    f"{part!r} (in {text!r}) is not a valid {name}"
                ) from None
        return text

    def describe(self) -> str:
        """What the help line adds: the valid items, or their type."""
        if self.choices is not None:
            return f"comma list of: {', '.join(self.choices)}"
        return f"comma list of {getattr(self.item, '__name__', 'value')}s"


def comma_list(
    default: str, *, choices: Sequence[str] | None = None, item: Callable[[str], Any] = str
) -> Any:
    """A ``str`` field that holds a comma list, e.g. ``"prl-eps,dqn"`` or ``"0,1,2"``.

    Every item is checked when the command line is read (the default too), not when the
    script gets to it an hour of training later.

    :param default: the field's default, a comma list itself.
    :param choices: the valid items; None: any item that ``item`` accepts.
    :param item: converts one item, raising ValueError when it is not one (``int``).
    """
    check = _CommaList(None if choices is None else tuple(choices), item)
    return dataclasses.field(default=default, metadata={_COMMA_LIST: check})


def parse_args(
    cls: type[T], argv: Sequence[str] | None = None, *, description: str | None = None
) -> T:
    """Read the command line (``argv``, default ``sys.argv[1:]``) into a ``cls``.

    :param cls: a dataclass whose every field has a default and a help line.
    :param description: the script's docstring: its first paragraph heads ``--help``.
    """
    parsed = vars(build_parser(cls, description).parse_args(argv))
    hints = typing.get_type_hints(cls)
    for name, value in parsed.items():
        if isinstance(value, list) and typing.get_origin(hints[name]) is tuple:
            parsed[name] = tuple(value)
    return cls(**parsed)


def build_parser(cls: type, description: str | None = None) -> argparse.ArgumentParser:
    """The argparse parser of ``cls``'s fields (:func:`parse_args` uses it).

    :raises TypeError: for a field with no help line, no default, or a type that is
        not an option's (a dict: keep it out of the arguments).
    """
    first_paragraph = (description or "").strip().split("\n\n")[0]
    parser = argparse.ArgumentParser(
        description=" ".join(first_paragraph.split()) or None,
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    helps = field_help(cls)
    hints = typing.get_type_hints(cls)
    for spec in dataclasses.fields(cls):
        where = f"{cls.__name__}.{spec.name}"
        if spec.name not in helps:
            raise TypeError(f"{where} has no help line: give it a comment or a docstring")
        if spec.default is dataclasses.MISSING:
            raise TypeError(f"{where} has no default: every option needs one")
        options, values = _argument(where, hints[spec.name], spec.metadata.get(_COMMA_LIST))
        text = helps[spec.name] + (f" ({values})" if values else "")
        parser.add_argument(
            "--" + spec.name.replace("_", "-"),
            dest=spec.name,
            default=spec.default,
            help=text.replace("%", "%%"),  # argparse formats help with %
            **options,
        )
    return parser


def _argument(where: str, hint: Any, comma: _CommaList | None) -> tuple[dict[str, Any], str]:
    """argparse's keywords for one field (its type, choices, how many values, or a
    switch), and what the help line should add about the values ('' for nothing)."""
    if comma is not None:
        return {"type": comma, "metavar": "A,B,..."}, comma.describe()
    if hint is bool:
        return {"action": argparse.BooleanOptionalAction}, ""
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (typing.Union, types.UnionType) and type(None) in args:
        (hint,) = (a for a in args if a is not type(None))  # X | None: an X, default None
    several = typing.get_origin(hint) is tuple and len(args) == 2 and args[1] is Ellipsis
    options: dict[str, Any] = {"nargs": "+"} if several else {}
    if several:
        hint = args[0]
    if typing.get_origin(hint) is Literal:
        choices = typing.get_args(hint)
        options |= {"type": type(choices[0]), "choices": choices}
        if not several:
            return options, ""  # argparse shows {a,b} itself
        metavar = where.rpartition(".")[2].upper()
        return options | {"metavar": metavar}, f"one or more of: {', '.join(choices)}"
    if hint not in _SCALARS:
        raise TypeError(f"{where}: {hint!r} cannot be an option (int, float, str, Path, ...)")
    return options | {"type": hint}, ""


def field_help(cls: type) -> dict[str, str]:
    """Each documented field's help line: its docstring, or else its line's comment."""
    source = textwrap.dedent(inspect.getsource(cls))
    comments: dict[int, str] = {}
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type == tokenize.COMMENT:
            comments[token.start[0]] = token.string.lstrip("#").strip()
    (node,) = ast.parse(source).body
    assert isinstance(node, ast.ClassDef)
    helps: dict[str, str] = {}
    for statement, following in zip(node.body, [*node.body[1:], None], strict=True):
        if not (isinstance(statement, ast.AnnAssign) and isinstance(statement.target, ast.Name)):
            continue
        doc = _docstring(following)
        lines = range(statement.lineno, (statement.end_lineno or statement.lineno) + 1)
        comment = " ".join(comments[n] for n in lines if n in comments)
        if doc or comment:
            helps[statement.target.id] = doc or comment
    return helps


def _docstring(statement: ast.stmt | None) -> str:
    """A field's docstring, folded onto one line ('' if the next statement is none)."""
    if (
        isinstance(statement, ast.Expr)
        and isinstance(statement.value, ast.Constant)
        and isinstance(statement.value.value, str)
    ):
        return " ".join(statement.value.value.split())
    return ""
