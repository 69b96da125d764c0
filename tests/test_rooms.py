"""The rooms of the package: each may import only the ones above it, and no other's privates.

sb3_prl is grouped into sub-packages, each of which may import only the ones above it:

    common -> planning -> detectors -> core -> learn -> envs -> studies -> run

(``sb3_prl.registration`` imports gymnasium alone, and any room may use it). A room
reads another's state through its public names (and ``get_state``/``set_state``), never
through its ``_private`` attributes.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "sb3_prl"
ROOMS = ["common", "planning", "detectors", "core", "learn", "envs", "studies", "run"]


def _imports(path: Path) -> set[str]:
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
    return found


@pytest.mark.parametrize("room", ROOMS)
def test_a_room_imports_only_the_rooms_above_it(room: str) -> None:
    allowed = {f"sb3_prl.{r}" for r in ROOMS[: ROOMS.index(room) + 1]} | {"sb3_prl.registration"}
    wrong = {
        f"{path.relative_to(PACKAGE)} imports {module}"
        for path in (PACKAGE / room).rglob("*.py")
        for module in _imports(path)
        if module.startswith("sb3_prl")
        and not any(module == a or module.startswith(a + ".") for a in allowed)
    }
    assert not wrong, sorted(wrong)


def _written_attributes(path: Path) -> list[tuple[int, ast.Attribute]]:
    """The attributes a module assigns to (``x.a = ...``, ``x.a += ...``, in tuples too)."""
    return _written_attributes_of(ast.parse(path.read_text()))


def _is_own(node: ast.Attribute) -> bool:
    return isinstance(node.value, ast.Name) and node.value.id in ("self", "cls")


def _last_name(node: ast.expr) -> str:
    if isinstance(node, ast.Attribute):
        return node.attr
    return node.id if isinstance(node, ast.Name) else ""


def _fields_of(path: Path, classes: set[str]) -> set[str]:
    """The attributes that ``classes`` of the module at ``path`` set on ``self``."""
    fields = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ClassDef) and node.name in classes:
            fields |= {n.attr for _, n in _written_attributes_of(node) if _is_own(n)}
    return fields


def _written_attributes_of(tree: ast.AST) -> list[tuple[int, ast.Attribute]]:
    return [
        (node.lineno, node)
        for node in ast.walk(tree)
        if isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store)
    ]


def test_no_module_writes_another_objects_private_fields() -> None:
    wrong = [
        f"{path.relative_to(PACKAGE)}:{line}: {ast.unparse(node)} = ..."
        for path in PACKAGE.rglob("*.py")
        for line, node in _written_attributes(path)
        if node.attr.startswith("_") and not node.attr.startswith("__") and not _is_own(node)
    ]
    assert wrong == []


# The settings a sweep or a user may change mid-run, written where they are read
# (PlannerGuidedWrapper.configure); everything else of the plan is the planning room's.
PLANNING_SETTINGS = {"max_subgoal_steps"}


def test_only_the_planning_room_writes_the_plans_state() -> None:
    """Snapshots and the curriculum put a game back through SubgoalSource's and
    PlanTracker's own get_state/set_state, not by writing their fields."""
    planning = PACKAGE / "planning"
    fields = _fields_of(planning / "subgoals.py", {"SubgoalSource"})
    fields |= _fields_of(planning / "tracker.py", {"PlanTracker"})
    assert {"task", "tracker", "plan", "index", "state", "subgoal", "steps"} <= fields
    wrong = [
        f"{path.relative_to(PACKAGE)}:{line}: {ast.unparse(node)} = ..."
        for path in PACKAGE.rglob("*.py")
        if planning not in path.parents
        for line, node in _written_attributes(path)
        if not _is_own(node)
        and node.attr in fields - PLANNING_SETTINGS
        and _last_name(node.value).endswith(("source", "tracker"))
    ]
    assert wrong == []
