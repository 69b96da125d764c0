"""The planner interface, on its own so that every planner module can import it.

A planner turns (grounded task, symbolic state) into a :class:`~sb3_prl.planning.plan.Plan`,
or ``None`` when the goal is unreachable from that state. Every planner returns the same
type, so the wrapper never knows which one it is talking to.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

from sb3_prl.planning.plan import Plan, State
from sb3_prl.planning.task import GroundedTask


class Planner(ABC):
    """Finds a plan from a state of a grounded task."""

    name: str = "planner"

    @abstractmethod
    def solve(self, task: GroundedTask, state: State) -> Plan | None:
        """A plan from ``state`` to the task's goal, or ``None`` if there is none."""
