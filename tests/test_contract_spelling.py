"""The contract is spelt in one place: no info key, observation key or subgoal outcome is
written as a string literal outside sb3_prl/common/contract.py.

Code names them by the contract's constants (``info.get(keys.SUBGOAL_OUTCOME)``,
``SubgoalOutcome.ACHIEVED``), so that a renamed key is renamed everywhere, and a typo is
a NameError rather than a key that is silently never there. Docstrings and comments may
spell them; so may the text of an f-string. A literal that only looks like a key (a
record's field, a command's name) says so on its line with ``# not a contract key``.
"""

from __future__ import annotations

import ast
from pathlib import Path

from sb3_prl.common import contract

ROOT = Path(__file__).resolve().parents[1]
CONTRACT = ROOT / "sb3_prl" / "common" / "contract.py"
SCANNED = ("sb3_prl", "benchmarks")
PRAGMA = "# not a contract key"
SPELT_BY_THE_CONTRACT = frozenset(
    (
        *contract.INFO_KEYS,
        *contract.GOAL_KEYS,
        *(outcome.value for outcome in contract.SubgoalOutcome),
    )
)


def _prose(tree: ast.AST) -> set[int]:
    """The ids of the string constants that are prose: docstrings and f-string text."""
    found: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.JoinedStr):
            found.update(id(part) for part in node.values if isinstance(part, ast.Constant))
        body = getattr(node, "body", None)
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            first = body[0] if body else None
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                found.add(id(first.value))
    return found


def contract_literals(source: str, where: str) -> list[str]:
    """``where:line:column: 'key'`` for every contract string spelt as a literal in ``source``."""
    lines = source.splitlines()
    tree = ast.parse(source)
    prose = _prose(tree)
    found = sorted(
        (node.lineno, node.col_offset, node.value)
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant)
        and isinstance(node.value, str)
        and node.value in SPELT_BY_THE_CONTRACT
        and id(node) not in prose
        and PRAGMA not in lines[node.lineno - 1]
    )
    return [f"{where}:{line}:{column + 1}: {value!r}" for line, column, value in found]


def test_the_contract_lists_every_key_it_defines() -> None:
    constants = {
        value for name, value in vars(contract).items() if name.isupper() and isinstance(value, str)
    }
    methods = {contract.SET_SUBGOAL, contract.CANDIDATE_SUBGOALS, contract.TASK_SUBGOALS}
    assert constants - methods == {*contract.INFO_KEYS, *contract.GOAL_KEYS}


def test_a_literal_key_or_outcome_is_found_and_prose_or_a_marked_line_is_not() -> None:
    source = (
        '"""Reads info["subgoal_outcome"]: prose."""\n'
        'ok = info.get("subgoal_outcome") == "achieved"\n'
        'print(f"subgoal {info[SUBGOAL]}")\n'
        'record = {"observation": 1}  # not a contract key\n'
        "obs = x['desired_goal']\n"
        "def plan_of(info):\n"
        "    '''plan'''\n"
        "    return f'plan{info}'\n"
    )
    assert contract_literals(source, "probe.py") == [
        "probe.py:2:15: 'subgoal_outcome'",
        "probe.py:2:37: 'achieved'",
        "probe.py:5:9: 'desired_goal'",
    ]


def test_no_contract_key_or_outcome_is_spelt_as_a_literal_outside_the_contract() -> None:
    found = [
        item
        for folder in SCANNED
        for path in sorted((ROOT / folder).rglob("*.py"))
        if path != CONTRACT
        for item in contract_literals(path.read_text(encoding="utf-8"), str(path.relative_to(ROOT)))
    ]
    assert not found, "spelt outside common/contract.py:\n" + "\n".join(found)
