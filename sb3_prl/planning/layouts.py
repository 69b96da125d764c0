"""The layout as input: one grounded task per layout a ``problem_fn`` describes.

A procedurally generated env (MiniGrid's KeyCorridor) builds a new layout at every
reset. Its PDDL problem is rebuilt from the layout, and grounded only the first time
its text is seen: an LRU cache keeps ``size`` tasks, each with its own plan cache.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Collection
from pathlib import Path

from sb3_prl.planning import GroundedTask, Planner, PlanTracker


class LayoutTasks:
    """Grounded tasks (and their plan trackers) of the layouts seen, least recent first out.

    :param domain_file: the PDDL domain every layout's problem is written for.
    :param encoded_facts: the facts of the goal encoding: a layout's task may use no others.
    :param problem_file: the problem that fixes the goal encoding, for messages.
    :param planner: the planner of every layout's tracker.
    :param cache_size: states per layout whose plans its tracker keeps.
    :param size: layouts kept.
    """

    def __init__(
        self,
        domain_file: Path,
        encoded_facts: Collection[str],
        problem_file: Path,
        planner: Planner,
        cache_size: int,
        size: int,
    ) -> None:
        self.domain_file = domain_file
        self.encoded_facts = frozenset(encoded_facts)
        self.problem_file = problem_file
        self.planner = planner
        self.cache_size = cache_size
        self.size = max(1, int(size))
        self.groundings = 0  # layouts grounded: the misses of the cache
        self._tasks: OrderedDict[str, tuple[GroundedTask, PlanTracker]] = OrderedDict()

    def __len__(self) -> int:
        return len(self._tasks)

    def load(self, problem: str | Path) -> tuple[GroundedTask, PlanTracker]:
        """The task and tracker of a layout's problem (its text, or a path to it).

        :raises ValueError: if the layout's task has a fact the goal encoding lacks.
        """
        text_given = isinstance(problem, str) and "(" in problem
        text = str(problem) if text_given else Path(problem).read_text(encoding="utf-8")
        entry = self._tasks.get(text)
        if entry is not None:
            self._tasks.move_to_end(text)
            return entry
        name = Path("problem_fn.pddl") if text_given else Path(problem)
        task = GroundedTask(self.domain_file, name, problem_text=text)
        missing = set(task.facts) - self.encoded_facts
        if missing:
            raise ValueError(
                f"the layout's task has facts the goal encoding (the facts of "
                f"{self.problem_file}) lacks: {sorted(missing)[:5]}; declare them "
                "in the problem given as `problem`"
            )
        entry = (task, PlanTracker(task, self.planner, cache_size=self.cache_size))
        self._tasks[text] = entry
        self.groundings += 1
        while len(self._tasks) > self.size:
            self._tasks.popitem(last=False)
        return entry
