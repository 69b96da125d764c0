"""The benchmark scripts' command lines: one option per dataclass field, each with help.

benchmarks/script_args.py turns a script's ``Args`` dataclass into argparse options: the
field's docstring (or comment) is the help line, a ``Literal`` gives choices, and a
comma list is checked item by item. Every script of benchmarks/ reads its options so.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Literal

import pytest
from benchmark_scripts import load_script
from script_args import build_parser, comma_list, parse_args

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
SCRIPTS = sorted(
    str(p.relative_to(BENCHMARKS)) for p in BENCHMARKS.glob("*/*.py") if p.name != "generalize.py"
)
# generalize.py runs sb3_prl.studies.generalize, whose options are the CLI's.


@dataclass
class Args:
    steps: int = 1_000  # agent steps of training
    obs: Literal["ram", "pixels"] = "ram"
    """what the network sees"""
    methods: str = comma_list("prl-eps", choices=("prl-eps", "dqn"))  # what learns
    seeds: str = comma_list("0", item=int)  # one run per seed
    fast: bool = False  # skip the final evaluation
    sizes: tuple[int, ...] = (5, 6)  # grid sizes, 50% of them new
    gamma: float | None = None  # None: the method's own


@dataclass
class Undocumented:
    steps: int = 1_000


def test_a_dataclass_becomes_a_command_line() -> None:
    argv = ["--steps", "5", "--obs", "pixels", "--methods", "dqn,prl-eps", "--seeds", "3,4"]
    argv += ["--fast", "--sizes", "8", "16", "--gamma", "0.9"]
    args = parse_args(Args, argv)
    assert args == Args(5, "pixels", "dqn,prl-eps", "3,4", True, (8, 16), 0.9)
    assert parse_args(Args, []) == Args()  # the defaults


def test_every_option_has_its_field_comment_or_docstring_as_help() -> None:
    text = build_parser(Args, "Train things.\n\nMore about it.").format_help()
    for line in ("agent steps of training", "what the network sees", "skip the final"):
        assert line in text
    assert "comma list of: prl-eps, dqn" in text and "{ram,pixels}" in text
    assert "50% of them new" in text  # a % in a help line is text, not a format
    assert "Train things." in text and "More about it" not in text


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--methods", "prl-eps,ppo"], "'ppo' (in 'prl-eps,ppo') is not one of: prl-eps, dqn"),
        (["--seeds", "0,one"], "'one' (in '0,one') is not a valid int"),
        (["--obs", "rgb"], "invalid choice: 'rgb'"),
    ],
)
def test_a_bad_value_is_named_with_what_is_valid(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit):
        parse_args(Args, argv)
    assert message in capsys.readouterr().err


def test_a_field_without_help_is_refused() -> None:
    with pytest.raises(TypeError, match=r"Undocumented.steps has no help line"):
        build_parser(Undocumented)


def load(script: str) -> ModuleType:
    """A script of benchmarks/, loaded by path (once) as a module."""
    return load_script(script, f"{Path(script).stem}_script_args")


@pytest.mark.parametrize("script", SCRIPTS)
def test_every_benchmark_option_has_a_help_line(script: str) -> None:
    """Every script of benchmarks/<group>/ (benchmarks/ itself holds only script_args.py)."""
    parser = build_parser(load(script).Args)  # refuses a field without help
    options = [action for action in parser._actions if action.dest != "help"]
    assert options and all(action.help for action in options)
    assert "parse_args(Args" in (BENCHMARKS / script).read_text()  # and reads them so


def test_benchmarks_are_grouped_and_each_script_has_a_line_in_the_readme() -> None:
    flat = sorted(p.name for p in BENCHMARKS.glob("*.py"))
    assert flat == ["script_args.py"]  # every script in a group: montezuma/, minigrid/, ...
    readme = (BENCHMARKS / "README.md").read_text()
    scripts = [p for p in BENCHMARKS.glob("*/*") if p.suffix in (".py", ".sh")]
    assert len(scripts) > 8
    for group in {p.parent for p in scripts}:
        assert len([p for p in scripts if p.parent == group]) <= 8, group.name
    missing = [p for p in scripts if f"`{p.relative_to(BENCHMARKS)}`" not in readme]
    assert missing == []
