"""Exploration per subgoal: each skill anneals its own ε, by its own attempts and successes.

DQN's global schedule anneals ε over the run's steps. Under PRL that is the wrong clock:
a skill the plan reaches late is first attempted when ε has already annealed, and a
skill learned early keeps exploring while the run's clock runs. Here every subgoal,
keyed by its desired-goal vector, has its own ε::

    ε(g) = max(final_eps, min(initial_eps * (1 - attempts(g) / anneal_attempts),
                              1 - success(g)))

``success(g)`` is the success rate over the last ``window`` attempts at ``g``. So a
new skill explores, a skill that succeeds gets greedy at once (h-DQN's rule, 1 minus the
success rate), and a skill that keeps failing still anneals by its attempts instead of
exploring for ever, which is what stalled h-DQN's rule on its own.

The same object serves stock DQN on a PRL env (through :class:`sb3_prl.learn.dqn.PRLDQN`) and
HDQN's controller; with ``anneal_attempts=None`` it is h-DQN's rule alone, HDQN's default.
The counts are a :class:`~sb3_prl.common.statistics.SubgoalStatistics` keyed by the goal:
the goal is what the controller's network sees, so subgoals that share one share their ε.

>>> success_rate_epsilon([True, True, False, True], initial_eps=1.0, final_eps=0.05)
0.25
>>> success_rate_epsilon([], initial_eps=1.0, final_eps=0.05)
1.0
"""

from __future__ import annotations

from collections.abc import Collection

import numpy as np

from sb3_prl.common.statistics import SubgoalStatistics


def success_rate_epsilon(
    outcomes: Collection[bool], initial_eps: float, final_eps: float, cap: float | None = None
) -> float:
    """h-DQN's ε of a subgoal: ``1 - success rate`` over ``outcomes``, clipped.

    :param outcomes: the subgoal's recent attempts (True: reached).
    :param initial_eps: the ceiling, and ε before the first attempt.
    :param final_eps: the floor.
    :param cap: a further ceiling (the attempt-annealed ε of :class:`SubgoalExploration`).
    """
    ceiling = initial_eps if cap is None else min(initial_eps, cap)
    if not outcomes:
        return float(ceiling)
    return float(max(final_eps, min(ceiling, 1.0 - sum(outcomes) / len(outcomes))))


class SubgoalExploration:
    """Per-subgoal ε, keyed by the desired goal (see the module docstring).

    :param anneal_attempts: attempts (or successes, see ``anneal_on``) over which a
        subgoal's ε falls from ``initial_eps`` to ``final_eps`` at the latest; None: ε
        follows the success rate alone (h-DQN's rule, HDQN's default).
    :param anneal_on: ``"attempts"``, or ``"successes"``: a skill that has never succeeded
        keeps exploring instead of annealing into a greedy policy that cannot find the
        reward (Montezuma's jump onto the left ledge: 933 attempts, none a success, once
        its ε had annealed by attempts to the floor).
    :param initial_eps: ε of a subgoal never attempted.
    :param final_eps: the floor.
    :param window: attempts over which the recent success rate is measured.
    """

    def __init__(
        self,
        anneal_attempts: int | None = 500,
        initial_eps: float = 1.0,
        final_eps: float = 0.05,
        window: int = 100,
        anneal_on: str = "attempts",
    ) -> None:
        if anneal_on not in ("attempts", "successes"):
            raise ValueError(f"anneal_on must be 'attempts' or 'successes', got {anneal_on!r}")
        if anneal_attempts is not None and anneal_attempts < 1:
            raise ValueError(f"anneal_attempts must be >= 1 or None, got {anneal_attempts}")
        if not 0.0 <= final_eps <= initial_eps <= 1.0:
            raise ValueError(
                f"need 0 <= final_eps <= initial_eps <= 1, got {final_eps} and {initial_eps}"
            )
        self.anneal_on = anneal_on
        self.anneal_attempts = None if anneal_attempts is None else int(anneal_attempts)
        self.initial_eps = float(initial_eps)
        self.final_eps = float(final_eps)
        self.statistics: SubgoalStatistics[bytes] = SubgoalStatistics(window)
        self.names: dict[bytes, str] = {}

    @property
    def window(self) -> int:
        """Attempts over which the recent success rate is measured."""
        return self.statistics.window

    @staticmethod
    def key(desired_goal: np.ndarray) -> bytes:
        """The subgoal's key: its desired-goal vector's bytes (one vector, not a batch)."""
        return np.ascontiguousarray(desired_goal, dtype=np.float32).tobytes()

    def epsilon(self, desired_goal: np.ndarray) -> float:
        """ε for one desired-goal vector."""
        return self._epsilon(self.key(desired_goal))

    def epsilons(self, desired_goals: np.ndarray) -> np.ndarray:
        """ε for a batch of desired-goal vectors, shape ``(batch,)``."""
        return np.array([self.epsilon(goal) for goal in np.atleast_2d(desired_goals)])

    def _epsilon(self, key: bytes) -> float:
        kept = self.statistics.records.get(key)
        if kept is None:
            return self.initial_eps
        count = kept.successes if self.anneal_on == "successes" else kept.attempts
        annealed = self.initial_eps
        if self.anneal_attempts is not None:
            annealed *= max(0.0, 1.0 - count / self.anneal_attempts)
        return success_rate_epsilon(kept.recent, 1.0, self.final_eps, cap=annealed)

    def record(self, desired_goal: np.ndarray, achieved: bool, name: str | None = None) -> float:
        """Count one finished attempt at a subgoal; returns its new ε.

        :param desired_goal: the goal the attempt pursued, which keys its statistics.
        :param achieved: whether it was reached.
        :param name: the subgoal's name for :meth:`summary` (the goal's bytes if None).
        """
        key = self.key(desired_goal)
        self.statistics.record(key, achieved)
        if name is not None:
            self.names[key] = name
        return self._epsilon(key)

    def summary(self) -> dict[str, dict[str, float]]:
        """Per subgoal (named where known): its :class:`SubgoalStatistics` summary and ε."""
        out = {
            self.names.get(key, key.hex()[:16]): {**row, "epsilon": self._epsilon(key)}
            for key, row in self.statistics.summary().items()
        }
        return dict(sorted(out.items()))
