"""The examples in the docstrings run, as Minigrid runs its envs' doctests."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "sb3_prl.envs.keydoor",
    "sb3_prl.envs.minigrid_doorkey",
    "sb3_prl.envs.minigrid_unlockpickup",
    "sb3_prl.envs.minigrid_keycorridor",
    "sb3_prl.envs.taxi",
    "sb3_prl.common.contract",
    "sb3_prl.common.imports",
    "sb3_prl.common.statistics",
    "sb3_prl.core.goals",
    "sb3_prl.core.reward",
    "sb3_prl.planning.subgoals",
    "sb3_prl.learn.exploration",
    "sb3_prl.planning.task",
    "sb3_prl.planning.pddl_text",
    "sb3_prl.learn.buffers",
    "sb3_prl.learn.rnd",
    "sb3_prl.learn",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name: str) -> None:
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0, f"{name} has no example to run"
    assert result.failed == 0
