"""sb3-prl: planner-guided reinforcement learning (PRL) for Stable-Baselines3.

A classical planner reads a PDDL domain, plans from the symbolic state of the env and
hands the plan to a deep RL agent one subgoal at a time.

Importing the package registers its gymnasium ids under the ``sb3_prl/`` namespace, as
Minigrid does (and as rl-zoo's ``--gym-packages sb3_prl`` expects). The names here are
the gym layer (the wrapper, the planners, the game loop); they load neither torch nor
SB3, so ``import sb3_prl.planning`` stays light. The algorithms and the other learning
levers are in :mod:`sb3_prl.learn`, the run tooling (train, publish, load) in
:mod:`sb3_prl.run`. Where gymnasium is not installed, the planning room works alone:
there is no wrapper and no registry then.
"""

from __future__ import annotations

from sb3_prl.common.contract import GameEpisode, SubgoalOutcome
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
from sb3_prl.planning.subgoals import Subgoal, default_subgoal

__version__ = "0.2.0"

__all__ = [
    "FastDownwardPlanner",
    "GameEpisode",
    "GroundAction",
    "GroundedTask",
    "Plan",
    "PlanStatus",
    "Planner",
    "PlannerGuidedWrapper",  # the gym layer's two names: only where gymnasium is installed
    "PyperplanPlanner",
    "Subgoal",
    "SubgoalOutcome",
    "__version__",
    "bundled_domains",
    "default_subgoal",
    "domain_files",
    "evaluate_games",
]

try:
    import gymnasium  # noqa: F401  (the gym layer needs it; the planning room does not)
except ModuleNotFoundError as error:  # no gymnasium: planning alone still works
    if error.name != "gymnasium":
        raise
    __all__ = [name for name in __all__ if name not in ("PlannerGuidedWrapper", "evaluate_games")]
else:
    from sb3_prl.core.evaluation import evaluate_games
    from sb3_prl.core.wrapper import PlannerGuidedWrapper
    from sb3_prl.registration import register_envs

    register_envs()
