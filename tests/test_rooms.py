"""The rooms of the package, and the old import paths that still lead into them.

sb3_prl is grouped into sub-packages, each of which may import only the ones above it:

    common -> planning -> detectors -> core -> learn -> envs -> run

(``sb3_prl.registration`` imports gymnasium alone, and any room may use it). The flat
module paths of earlier versions (``sb3_prl.wrapper``, ``sb3_prl.training``, ...) are
aliases of the moved modules: the same module object, so classes and monkeypatches agree.
"""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "sb3_prl"
ROOMS = ["common", "planning", "detectors", "core", "learn", "envs", "run"]
OLD_PATHS = {
    "sb3_prl.wrapper": "sb3_prl.core.wrapper",
    "sb3_prl.goals": "sb3_prl.core.goals",
    "sb3_prl.snapshots": "sb3_prl.core.snapshots",
    "sb3_prl.evaluation": "sb3_prl.core.evaluation",
    "sb3_prl.layouts": "sb3_prl.planning.layouts",
    "sb3_prl.domains": "sb3_prl.planning.domains",
    "sb3_prl.dqn": "sb3_prl.learn.dqn",
    "sb3_prl.exploration": "sb3_prl.learn.exploration",
    "sb3_prl.buffers": "sb3_prl.learn.buffers",
    "sb3_prl.curriculum": "sb3_prl.learn.curriculum",
    "sb3_prl.callbacks": "sb3_prl.learn.callbacks",
    "sb3_prl.hdqn.hdqn": "sb3_prl.learn.hdqn.hdqn",
    "sb3_prl.hdqn.policies": "sb3_prl.learn.hdqn.policies",
    "sb3_prl.hdqn.meta": "sb3_prl.learn.hdqn.meta",
    "sb3_prl.training": "sb3_prl.run.training",
    "sb3_prl.zoo": "sb3_prl.run.zoo",
    "sb3_prl.publish": "sb3_prl.run.publish",
    "sb3_prl.sources": "sb3_prl.run.sources",
    "sb3_prl.safe_load": "sb3_prl.run.safe_load",
    "sb3_prl.video": "sb3_prl.run.video",
    "sb3_prl.cli": "sb3_prl.run.cli",
    "sb3_prl.run_folder": "sb3_prl.run.run_folder",
}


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


@pytest.mark.parametrize(("old", "new"), sorted(OLD_PATHS.items()))
def test_an_old_import_path_is_the_moved_module_itself(old: str, new: str) -> None:
    assert importlib.import_module(old) is importlib.import_module(new)


def test_old_names_are_the_same_objects() -> None:
    from sb3_prl import PlannerGuidedWrapper as public
    from sb3_prl.core.wrapper import PlannerGuidedWrapper
    from sb3_prl.hdqn import HDQN, HDQNPolicy
    from sb3_prl.learn.hdqn import HDQN as moved_hdqn
    from sb3_prl.learn.hdqn import HDQNPolicy as moved_policy
    from sb3_prl.wrapper import PlannerGuidedWrapper as old

    assert public is old is PlannerGuidedWrapper
    assert HDQN is moved_hdqn and HDQNPolicy is moved_policy
