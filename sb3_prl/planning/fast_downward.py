"""Fast Downward as a subprocess: the paper's own way of planning.

Each call writes the problem for the current state (objects, static facts, the state's
fluents, the goal), runs the Fast Downward driver in a private temporary folder and
reads its plan file back into the shared :class:`Plan` type.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from sb3_prl.planning.base import Planner
from sb3_prl.planning.errors import (
    PlannerCrashedError,
    PlannerNotFoundError,
    PlannerTimeoutError,
)
from sb3_prl.planning.plan import Plan, State
from sb3_prl.planning.task import GroundedTask, normalize_fact

INSTALL_HINT = (
    'install it with `pip install "sb3-prl[fd]"` (the up-fast-downward wheel ships a '
    "Fast Downward binary), or set FAST_DOWNWARD to the path of fast-downward.py"
)
# Exit codes of the Fast Downward driver that mean "no plan exists", not "crashed".
_UNSOLVABLE_CODES = {10, 11, 12}


def find_fast_downward() -> list[str]:
    """The command that starts Fast Downward's driver.

    Looked up, in order, in ``$FAST_DOWNWARD``, ``fast-downward`` on ``PATH`` and the
    installed ``up-fast-downward`` package (found without importing it: its
    ``__init__`` needs unified-planning, which the driver itself does not).
    """
    candidates: list[Path] = []
    if os.environ.get("FAST_DOWNWARD"):
        env_path = Path(os.environ["FAST_DOWNWARD"])
        if not env_path.is_file():
            raise PlannerNotFoundError(f"FAST_DOWNWARD={env_path} is not a file; {INSTALL_HINT}")
        candidates.append(env_path)
    on_path = shutil.which("fast-downward") or shutil.which("fast-downward.py")
    if on_path:
        candidates.append(Path(on_path))
    spec = importlib.util.find_spec("up_fast_downward")
    if spec is not None and spec.submodule_search_locations:
        for location in spec.submodule_search_locations:
            candidates.append(Path(location) / "downward" / "fast-downward.py")
    for candidate in candidates:
        if candidate.is_file():
            if candidate.suffix == ".py":
                return [sys.executable, str(candidate)]
            return [str(candidate)]
    raise PlannerNotFoundError(f"Fast Downward was not found; {INSTALL_HINT}")


def problem_text(task: GroundedTask, state: State) -> str:
    """The PDDL problem of ``task`` with ``state`` as its initial fluents."""
    problem = task.problem
    constants = set(problem.domain.constants)
    objects = " ".join(
        f"{name} - {type_.name}"
        for name, type_ in sorted(problem.objects.items())
        if name not in constants
    )
    init = " ".join(sorted(task.static_facts | state))
    goal = " ".join(
        "(" + " ".join([pred.name, *(arg for arg, _ in pred.signature)]) + ")"
        for pred in problem.goal
    )
    return (
        f"(define (problem {problem.name}) (:domain {problem.domain.name})\n"
        f"  (:objects {objects})\n"
        f"  (:init {init})\n"
        f"  (:goal (and {goal})))\n"
    )


class FastDownwardPlanner(Planner):
    """Plans with a Fast Downward binary, one subprocess per call.

    :param search: Fast Downward's ``--search`` argument; ``astar(lmcut())`` is optimal.
    :param timeout: seconds before the call is abandoned with :class:`PlannerTimeoutError`.
    :param command: the driver command; found by :func:`find_fast_downward` if omitted.
    """

    name = "fast-downward"

    def __init__(
        self,
        search: str = "astar(lmcut())",
        timeout: float = 60.0,
        command: list[str] | None = None,
    ) -> None:
        self.search = search
        self.timeout = timeout
        self.command = command or find_fast_downward()

    def solve(self, task: GroundedTask, state: State) -> Plan | None:
        """Run Fast Downward on the problem of ``state``; None when it proves no plan exists."""
        with tempfile.TemporaryDirectory(prefix="sb3-prl-fd-") as folder:
            work = Path(folder)
            problem_file = work / "problem.pddl"
            problem_file.write_text(problem_text(task, state), encoding="utf-8")
            plan_file = work / "plan"
            args = [
                *self.command,
                "--plan-file",
                str(plan_file),
                str(task.domain_file.resolve()),
                str(problem_file),
                "--search",
                self.search,
            ]
            try:
                result = subprocess.run(
                    args, cwd=work, capture_output=True, text=True, timeout=self.timeout
                )
            except subprocess.TimeoutExpired as error:
                raise PlannerTimeoutError(
                    f"Fast Downward did not finish within {self.timeout:g} s on {task.problem_file}"
                ) from error
            except OSError as error:
                raise PlannerCrashedError(
                    f"Fast Downward could not start ({args[0]}): {error}"
                ) from error
            if result.returncode in _UNSOLVABLE_CODES:
                return None
            if result.returncode != 0 or not plan_file.is_file():
                tail = (result.stdout + result.stderr).strip().splitlines()[-8:]
                raise PlannerCrashedError(
                    f"Fast Downward exited with code {result.returncode} on {task.problem_file}:\n"
                    + "\n".join(tail)
                )
            names = [
                line.strip()
                for line in plan_file.read_text(encoding="utf-8").splitlines()
                if line.strip() and not line.startswith(";")
            ]
        try:
            actions = tuple(task.action_by_key[normalize_fact(name)] for name in names)
        except KeyError as error:
            raise PlannerCrashedError(
                f"Fast Downward returned action {error.args[0]}, unknown to the grounded task"
            ) from error
        return Plan(frozenset(state), actions)

    def __repr__(self) -> str:
        return f"FastDownwardPlanner(search={self.search!r}, timeout={self.timeout})"
