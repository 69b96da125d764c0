"""sb3-prl: planner-guided reinforcement learning (PRL) for Stable-Baselines3.

A classical planner reads a PDDL domain, plans from the symbolic state of the env and
hands the plan to a deep RL agent one subgoal at a time.

Importing the package registers its gymnasium ids under the ``sb3_prl/`` namespace (as
rl-zoo's ``--gym-packages sb3_prl`` expects), and imports nothing heavy itself: every
public name is a lazy attribute, so ``import sb3_prl.planning`` needs neither gymnasium
nor torch. The ids are registered as soon as gymnasium is imported too: at once if it
already is, else right after ``import gymnasium``, in whichever order the two come.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
from collections.abc import Sequence
from types import ModuleType
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

# public name -> the module that defines it
_LAZY_ATTRIBUTES = {
    "HDQN": "sb3_prl.learn.hdqn",
    "HDQNPolicy": "sb3_prl.learn.hdqn",
    "PlannerGuidedWrapper": "sb3_prl.core.wrapper",
    "Subgoal": "sb3_prl.core.goals",
    "default_subgoal": "sb3_prl.core.goals",
    "bundled_domains": "sb3_prl.planning.domains",
    "domain_files": "sb3_prl.planning.domains",
    "FastDownwardPlanner": "sb3_prl.planning",
    "GroundAction": "sb3_prl.planning",
    "GroundedTask": "sb3_prl.planning",
    "Plan": "sb3_prl.planning",
    "PlanStatus": "sb3_prl.planning",
    "Planner": "sb3_prl.planning",
    "PyperplanPlanner": "sb3_prl.planning",
    "SubgoalOutcome": "sb3_prl.common.contract",
    "GameEpisode": "sb3_prl.common.contract",
}
# Sub-modules imported on first use as attributes: ``import sb3_prl;
# sb3_prl.run.publish.load_published(...)`` works without slowing down ``import sb3_prl``.
_LAZY_MODULES = (
    "publish",
    "training",
    "evaluation",
    "sources",
    "zoo",
    "safe_load",
    "video",
    "envs",
    "planning",
    "common",
    "wrapper",
    "hdqn",
)

__all__ = [
    "HDQN",
    "FastDownwardPlanner",
    "GameEpisode",
    "GroundAction",
    "GroundedTask",
    "HDQNPolicy",
    "Plan",
    "PlanStatus",
    "Planner",
    "PlannerGuidedWrapper",
    "PyperplanPlanner",
    "Subgoal",
    "SubgoalOutcome",
    "__version__",
    "bundled_domains",
    "default_subgoal",
    "domain_files",
]

if TYPE_CHECKING:  # what the lazy attributes are, for type checkers and editors
    from sb3_prl.common.contract import GameEpisode, SubgoalOutcome
    from sb3_prl.core.goals import Subgoal, default_subgoal
    from sb3_prl.core.wrapper import PlannerGuidedWrapper
    from sb3_prl.learn.hdqn import HDQN, HDQNPolicy
    from sb3_prl.planning import (
        FastDownwardPlanner,
        GroundAction,
        GroundedTask,
        Plan,
        Planner,
        PlanStatus,
        PyperplanPlanner,
    )
    from sb3_prl.planning.domains import bundled_domains, domain_files


def __getattr__(name: str) -> Any:
    if name in _LAZY_ATTRIBUTES:
        return getattr(importlib.import_module(_LAZY_ATTRIBUTES[name]), name)
    if name in _LAZY_MODULES:
        return importlib.import_module(f"sb3_prl.{name}")
    raise AttributeError(f"module 'sb3_prl' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*globals(), *_LAZY_ATTRIBUTES, *_LAZY_MODULES})


# ---------------------------------------------------------------- id registration
def _register_ids() -> None:
    # sb3_prl.registration imports gymnasium alone: safe to run inside any import chain.
    from sb3_prl.registration import register_envs

    register_envs()


class _RegisterAfterGymnasium(importlib.abc.MetaPathFinder):
    """Registers the ids right after gymnasium's own ``__init__`` has run, then leaves
    ``sys.meta_path``. Finds nothing itself: the normal finders load gymnasium."""

    def find_spec(
        self,
        fullname: str,
        path: Sequence[str] | None,
        target: ModuleType | None = None,
    ) -> importlib.machinery.ModuleSpec | None:
        if fullname != "gymnasium":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec("gymnasium")
        if spec is None or spec.loader is None:
            return spec
        loader = spec.loader
        exec_module = loader.exec_module

        def exec_then_register(module: ModuleType) -> None:
            exec_module(module)
            del loader.exec_module  # back to the loader's own method
            _register_ids()

        loader.exec_module = exec_then_register  # type: ignore[method-assign]
        return spec


if "gymnasium" in sys.modules:
    _register_ids()
elif not any(isinstance(finder, _RegisterAfterGymnasium) for finder in sys.meta_path):
    sys.meta_path.insert(0, _RegisterAfterGymnasium())
