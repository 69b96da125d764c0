"""The contract is spelt in one place: no info key, observation key, reset option or
subgoal outcome is written as a string literal where it is used as one, outside
sb3_prl/common/contract.py.

Code names them by the contract's constants (``info.get(keys.SUBGOAL_OUTCOME)``,
``SubgoalOutcome.ACHIEVED``), so that a renamed key is renamed everywhere, and a typo is
a NameError rather than a key that is silently never there. A literal counts where it is
used as one: ``info[...]``/``obs[...]`` and their ``.get``/``.pop``/``.setdefault`` and
``in`` (any name with ``info`` or ``obs`` in it), a subgoal outcome on either side of
``==``, and a dict literal's ``achieved_goal``/``desired_goal`` or reset option. Any other
string that happens to equal a key (a record's field, a file name, a command's name, a
label) is not one.
"""

from __future__ import annotations

import ast
from pathlib import Path

from sb3_prl.common import contract

ROOT = Path(__file__).resolve().parents[1]
CONTRACT = ROOT / "sb3_prl" / "common" / "contract.py"
SCANNED = ("sb3_prl", "benchmarks")
SPELT_BY_THE_CONTRACT = frozenset(
    (
        *contract.INFO_KEYS,
        *contract.GOAL_KEYS,
        *contract.RESET_OPTIONS,
        *(outcome.value for outcome in contract.SubgoalOutcome),
    )
)
OUTCOMES = frozenset(outcome.value for outcome in contract.SubgoalOutcome)
DICT_KEYS = frozenset((contract.ACHIEVED_GOAL, contract.DESIRED_GOAL, *contract.RESET_OPTIONS))
LOOKUPS = ("get", "pop", "setdefault")


def _is_info_or_obs(node: ast.expr) -> bool:
    """``info``, ``infos[i]``, ``self._info``, ``obs``, ``batch.next_observations``..."""
    while isinstance(node, ast.Subscript):
        node = node.value
    name = node.attr if isinstance(node, ast.Attribute) else getattr(node, "id", "")
    return "info" in name.lower() or "obs" in name.lower()


def _used_as_keys(tree: ast.AST) -> list[ast.Constant]:
    """The string constants that ``tree`` uses as a key, an option or an outcome."""
    found: list[ast.expr] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Subscript) and _is_info_or_obs(node.value):
            found.append(node.slice)
        elif isinstance(node, ast.Call) and node.args and isinstance(node.func, ast.Attribute):
            if node.func.attr in LOOKUPS and _is_info_or_obs(node.func.value):
                found.append(node.args[0])
        elif isinstance(node, ast.Dict):
            found.extend(
                key for key in node.keys if isinstance(key, ast.Constant) and key.value in DICT_KEYS
            )
        elif isinstance(node, ast.Compare):
            sides = [node.left, *node.comparators]
            found.extend(
                side for side in sides if isinstance(side, ast.Constant) and side.value in OUTCOMES
            )
            if isinstance(node.ops[0], (ast.In, ast.NotIn)) and _is_info_or_obs(sides[1]):
                found.append(node.left)
    return [
        node
        for node in found
        if isinstance(node, ast.Constant)
        and isinstance(node.value, str)
        and node.value in SPELT_BY_THE_CONTRACT
    ]


def contract_literals(source: str, where: str) -> list[str]:
    """``where:line:column: 'key'`` for every contract string used as a literal in ``source``."""
    found = sorted(
        (node.lineno, node.col_offset, node.value) for node in _used_as_keys(ast.parse(source))
    )
    return [f"{where}:{line}:{column + 1}: {value!r}" for line, column, value in found]


def test_the_contract_lists_every_key_it_defines() -> None:
    constants = {
        value for name, value in vars(contract).items() if name.isupper() and isinstance(value, str)
    }
    methods = {contract.SET_SUBGOAL, contract.CANDIDATE_SUBGOALS, contract.TASK_SUBGOALS}
    listed = {*contract.INFO_KEYS, *contract.GOAL_KEYS, *contract.RESET_OPTIONS}
    assert constants - methods == listed


def test_a_literal_used_as_a_key_or_outcome_is_found_and_any_other_string_is_not() -> None:
    source = (
        '"""Reads info["subgoal_outcome"]: prose."""\n'
        'ok = info.get("subgoal_outcome") == "achieved"\n'
        'print(f"subgoal {info[SUBGOAL]}")\n'
        'record = {"observation": 1, "subgoal": r["subgoal"]}\n'
        "goal = obs['desired_goal']\n"
        'plan_file = work / "plan"\n'
        'env.reset(options={"reset_game": True})\n'
        'if "curriculum_start" in infos[0]:\n'
        '    label = check(observation, "observation")\n'
        'new = {"achieved_goal": a, "desired_goal": d}\n'
    )
    assert contract_literals(source, "probe.py") == [
        "probe.py:2:15: 'subgoal_outcome'",
        "probe.py:2:37: 'achieved'",
        "probe.py:5:12: 'desired_goal'",
        "probe.py:7:20: 'reset_game'",
        "probe.py:8:4: 'curriculum_start'",
        "probe.py:10:8: 'achieved_goal'",
        "probe.py:10:28: 'desired_goal'",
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
