"""SB3 callback that logs how the planner's subgoals are being learned.

A PRL run that stalls stalls on one subgoal. This callback makes that visible in SB3's
logger (stdout, CSV, TensorBoard alike): a success rate per subgoal, the plan length at
the start of each game, and the replans per game.
"""

from __future__ import annotations

from collections import defaultdict, deque
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from sb3_prl.common import contract as keys
from sb3_prl.common.contract import SubgoalOutcome, attempt_outcome
from sb3_prl.core.evaluation import subgoal_group


class SubgoalMetricsCallback(BaseCallback):
    """Logs ``subgoal/success/<name>``, ``subgoal/attempts/<name>``, ``plan/*`` and ``game/*``.

    :param window: success rates are over each subgoal's last ``window`` attempts.
    :param group: ``"action"`` (one key per ground action) or ``"schema"`` (per action
        name, for domains with many cells).
    """

    def __init__(self, window: int = 100, group: str = "action", verbose: int = 0) -> None:
        super().__init__(verbose)
        self.window = window
        self.group = group
        self.outcomes: dict[str, deque[bool]] = defaultdict(lambda: deque(maxlen=window))
        self.attempts: dict[str, int] = defaultdict(int)
        self.successes: dict[str, int] = defaultdict(int)
        self.games: deque[dict[str, Any]] = deque(maxlen=window)  # GameEpisode dicts

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            outcome = attempt_outcome(info)
            if outcome is not None:
                key = subgoal_group(info[keys.SUBGOAL], self.group)
                achieved = outcome is SubgoalOutcome.ACHIEVED
                self.outcomes[key].append(achieved)
                self.attempts[key] += 1
                self.successes[key] += achieved
                self.logger.record(f"subgoal/success/{key}", float(np.mean(self.outcomes[key])))
                self.logger.record(f"subgoal/attempts/{key}", self.attempts[key])
            game = info.get(keys.GAME_EPISODE)
            if game is not None:
                self.games.append(game)
                for name in ("r", "l", "is_success", "replans", "plan_length"):
                    values = [float(g[name]) for g in self.games if name in g]
                    if values:
                        self.logger.record(f"game/{name}_mean", float(np.mean(values)))
        return True

    def summary(self) -> dict[str, dict[str, float]]:
        """Cumulative attempts and success rate of each subgoal so far."""
        return {
            key: {
                "attempts": self.attempts[key],
                "success_rate": self.successes[key] / self.attempts[key],
            }
            for key in sorted(self.attempts)
        }
