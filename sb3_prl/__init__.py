"""sb3-prl: planner-guided reinforcement learning (PRL) for Stable-Baselines3.

A classical planner reads a PDDL domain, plans from the symbolic state of the env and
hands the plan to a deep RL agent one subgoal at a time.

Importing the package registers its gymnasium ids under the ``sb3_prl/`` namespace, as
Minigrid does (and as rl-zoo's ``--gym-packages sb3_prl`` expects): that imports
gymnasium, and nothing heavier. Every public name is a lazy attribute, so ``import
sb3_prl.planning`` loads neither torch nor SB3, and the planning room works where
gymnasium is not installed at all (there is no registry to register in then).
"""

from __future__ import annotations

import importlib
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
try:  # sb3_prl.registration imports gymnasium alone; an env's module loads when it is made
    from sb3_prl import registration
except ModuleNotFoundError as error:  # no gymnasium: planning alone still works
    if error.name != "gymnasium":
        raise
else:
    registration.register_envs()
