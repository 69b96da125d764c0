"""sb3-prl: planner-guided reinforcement learning (PRL) for Stable-Baselines3.

A classical planner reads a PDDL domain, plans from the symbolic state of the env and
hands the plan to a deep RL agent one subgoal at a time. Importing the package
registers its gymnasium ids under the ``sb3_prl/`` namespace.
"""

from sb3_prl import envs as _envs  # noqa: F401  (registers the sb3_prl/ gymnasium ids)
from sb3_prl.domains import bundled_domains, domain_files
from sb3_prl.planning import (
    FastDownwardPlanner,
    GroundAction,
    GroundedTask,
    Plan,
    Planner,
    PlanStatus,
    PyperplanPlanner,
)
from sb3_prl.wrapper import PlannerGuidedWrapper, Subgoal, default_subgoal

__version__ = "0.1.0"

__all__ = [
    "HDQN",
    "FastDownwardPlanner",
    "GroundAction",
    "GroundedTask",
    "HDQNPolicy",
    "Plan",
    "PlanStatus",
    "Planner",
    "PlannerGuidedWrapper",
    "PyperplanPlanner",
    "Subgoal",
    "__version__",
    "bundled_domains",
    "default_subgoal",
    "domain_files",
]


# Sub-modules that pull in torch or SB3: imported on first use as attributes, so that
# ``import sb3_prl; sb3_prl.publish.load_published(...)`` works without slowing down
# ``import sb3_prl`` for those who only register the envs.
_LAZY_MODULES = ("publish", "training", "evaluation", "sources", "zoo", "safe_load", "video")


def __getattr__(name: str) -> object:
    # h-DQN pulls in torch; import it when it is asked for, not to register the envs.
    if name in ("HDQN", "HDQNPolicy"):
        from sb3_prl import hdqn

        return getattr(hdqn, name)
    if name in _LAZY_MODULES:
        import importlib

        return importlib.import_module(f"sb3_prl.{name}")
    raise AttributeError(f"module 'sb3_prl' has no attribute {name!r}")
