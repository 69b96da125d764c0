"""Errors of the planning layer.

Every error names what is at fault (a file and line, a fact, an object, a binary), so
that a user debugging a domain never has to read a traceback to find the culprit.
"""

from __future__ import annotations

from pathlib import Path


class PlanningError(Exception):
    """Base class of every error the planning layer raises."""


class PDDLError(PlanningError, ValueError):
    """A domain or problem file that cannot be parsed or grounded.

    :param path: the file at fault.
    :param cause: what is wrong, in words.
    :param line: the 1-based line where the fault was located, if known.
    """

    def __init__(self, path: str | Path, cause: str, line: int | None = None) -> None:
        self.path = Path(path)
        self.cause = cause
        self.line = line
        where = f"{self.path}:{line}" if line is not None else str(self.path)
        super().__init__(f"{where}: {cause}")


class UnknownFactError(PlanningError, ValueError):
    """An atom that the grounded task does not know: a typo, or an object not in the problem."""


class AtomsError(PlanningError, TypeError):
    """A user's ``atoms()`` returned something other than an iterable of fact strings.

    None (a missing ``return``), a number, or one bare string, which iterates as its
    characters and would be reported as a nonsense fact ``'('``.
    """


class PlannerNotFoundError(PlanningError, FileNotFoundError):
    """The requested planner binary is not installed."""


class PlannerTimeoutError(PlanningError, TimeoutError):
    """The planner did not answer within its time limit."""


class PlannerCrashedError(PlanningError, RuntimeError):
    """The planner subprocess failed for a reason other than an unsolvable task."""


class UnsolvableError(PlanningError):
    """No plan reaches the goal from the current state (raised only when asked to)."""
