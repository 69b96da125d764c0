"""Count the attempts at each subgoal: how many, how many succeeded, and the last few.

The training logs, the curriculum's weights, the ε per subgoal of PRLDQN and HDQN, and
the success rates of an evaluation all count one thing, the outcomes of attempts at each
subgoal; :class:`SubgoalStatistics` is that count. A subgoal is named by whatever its
user keys it by: its ground action, its action schema, or its desired goal's bytes.

>>> statistics = SubgoalStatistics(window=2)
>>> for achieved in (True, False, False):
...     _ = statistics.record("(pickup key)", achieved)
>>> statistics.attempts("(pickup key)"), statistics.successes("(pickup key)")
(3, 1)
>>> round(statistics.rate("(pickup key)"), 2), statistics.recent_rate("(pickup key)")
(0.33, 0.0)
>>> print(statistics.recent_rate("(open door)"))  # never attempted
None
"""

from __future__ import annotations

from collections import deque
from collections.abc import Hashable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Generic, TypeVar

Name = TypeVar("Name", bound=Hashable)


@dataclass
class SubgoalRecord:
    """One subgoal's attempts and successes so far, and its most recent outcomes.

    :param attempts: attempts so far (reached, failed or timed out).
    :param successes: those that reached the subgoal.
    :param recent: the outcomes of the last attempts (True: reached), oldest first.
    """

    attempts: int = 0
    successes: int = 0
    recent: deque[bool] = field(default_factory=deque)


class SubgoalStatistics(Generic[Name]):
    """Attempts, successes and a window of recent outcomes per subgoal.

    :param window: attempts per subgoal that :meth:`recent_rate` is measured over.
    :param records: counts to start from (e.g. read from an older save), per subgoal.
    """

    def __init__(
        self, window: int = 100, records: Mapping[Name, SubgoalRecord] | None = None
    ) -> None:
        if window < 1:
            raise ValueError(f"window must be >= 1, got {window}")
        self.window = int(window)
        self.records: dict[Name, SubgoalRecord] = {
            name: SubgoalRecord(kept.attempts, kept.successes, deque(kept.recent, maxlen=window))
            for name, kept in (records or {}).items()
            if kept.attempts and kept.recent
        }

    def record(self, name: Name, achieved: bool) -> SubgoalRecord:
        """Count one finished attempt at ``name``; returns its updated record."""
        kept = self.records.get(name)
        if kept is None:
            kept = self.records[name] = SubgoalRecord(recent=deque(maxlen=self.window))
        kept.attempts += 1
        kept.successes += bool(achieved)
        kept.recent.append(bool(achieved))
        return kept

    def attempts(self, name: Name) -> int:
        """Attempts at ``name`` so far (0 if never attempted)."""
        kept = self.records.get(name)
        return 0 if kept is None else kept.attempts

    def successes(self, name: Name) -> int:
        """Attempts at ``name`` that reached it."""
        kept = self.records.get(name)
        return 0 if kept is None else kept.successes

    def rate(self, name: Name) -> float | None:
        """The share of all attempts at ``name`` that reached it; None before the first."""
        kept = self.records.get(name)
        return None if kept is None or not kept.attempts else kept.successes / kept.attempts

    def recent_rate(self, name: Name) -> float | None:
        """The share of the last ``window`` attempts at ``name`` that reached it; None
        before the first."""
        kept = self.records.get(name)
        return None if kept is None or not kept.recent else sum(kept.recent) / len(kept.recent)

    def __contains__(self, name: object) -> bool:
        return name in self.records

    def __iter__(self) -> Iterator[Name]:
        return iter(self.records)

    def __len__(self) -> int:
        return len(self.records)

    def summary(self) -> dict[Name, dict[str, float]]:
        """Per subgoal attempted, in order of its name: ``attempts``, ``successes``,
        ``success_rate`` (over all attempts) and ``recent_success`` (over the window)."""
        return {
            name: {
                "attempts": kept.attempts,
                "successes": kept.successes,
                "success_rate": kept.successes / kept.attempts,
                "recent_success": sum(kept.recent) / len(kept.recent),
            }
            for name, kept in sorted(self.records.items(), key=lambda item: str(item[0]))
        }
