"""PDDL in, plans out. This layer knows nothing of gymnasium or torch."""

from sb3_prl.planning.base import Planner
from sb3_prl.planning.errors import (
    AtomsError,
    PDDLError,
    PlannerCrashedError,
    PlannerNotFoundError,
    PlannerTimeoutError,
    PlanningError,
    UnknownFactError,
    UnsolvableError,
)
from sb3_prl.planning.fast_downward import FastDownwardPlanner, find_fast_downward
from sb3_prl.planning.plan import GroundAction, Plan, State
from sb3_prl.planning.planners import PyperplanPlanner, make_planner
from sb3_prl.planning.task import GroundedTask, normalize_fact, parse_problem
from sb3_prl.planning.tracker import PlanStatus, PlanTracker

__all__ = [
    "AtomsError",
    "FastDownwardPlanner",
    "GroundAction",
    "GroundedTask",
    "PDDLError",
    "Plan",
    "PlanStatus",
    "PlanTracker",
    "Planner",
    "PlannerCrashedError",
    "PlannerNotFoundError",
    "PlannerTimeoutError",
    "PlanningError",
    "PyperplanPlanner",
    "State",
    "UnknownFactError",
    "UnsolvableError",
    "find_fast_downward",
    "make_planner",
    "normalize_fact",
    "parse_problem",
]
