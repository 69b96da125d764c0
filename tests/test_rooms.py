"""The rooms of the package: each may import only the ones above it, and no other's privates.

sb3_prl is grouped into sub-packages, each of which may import only the ones above it:

    common -> planning -> detectors -> core -> learn -> envs -> run

(``sb3_prl.registration`` imports gymnasium alone, and any room may use it). A room
reads another's state through its public names (and ``get_state``/``set_state``), never
through its ``_private`` attributes.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "sb3_prl"
ROOMS = ["common", "planning", "detectors", "core", "learn", "envs", "run"]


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
