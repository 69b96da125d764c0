"""SB3 callback that logs how the planner's subgoals are being learned.

A PRL run that stalls stalls on one subgoal. This callback makes that visible in SB3's
logger (stdout, CSV, TensorBoard alike): a success rate per subgoal, the plan length at
the start of each game, and the replans per game.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from sb3_prl.common import contract as keys
from sb3_prl.common.contract import SubgoalOutcome, attempt_outcome
from sb3_prl.common.statistics import SubgoalStatistics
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
        self.statistics: SubgoalStatistics[str] = SubgoalStatistics(window)
        self.games: deque[dict[str, Any]] = deque(maxlen=window)  # GameEpisode dicts

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            outcome = attempt_outcome(info)
            if outcome is not None:
                key = subgoal_group(info[keys.SUBGOAL], self.group)
                kept = self.statistics.record(key, outcome is SubgoalOutcome.ACHIEVED)
                self.logger.record(f"subgoal/success/{key}", self.statistics.recent_rate(key))
                self.logger.record(f"subgoal/attempts/{key}", kept.attempts)
            game = info.get(keys.GAME_EPISODE)
            if game is not None:
                self.games.append(game)
                for name in ("r", "l", keys.IS_SUCCESS, "replans", "plan_length"):
                    values = [float(g[name]) for g in self.games if name in g]
                    if values:
                        self.logger.record(f"game/{name}_mean", float(np.mean(values)))
        return True

    def summary(self) -> dict[str, dict[str, float]]:
        """Each subgoal's attempts and successes so far, and its success rates over all of
        them (``success_rate``) and over the last ``window`` (``recent_success``)."""
        return self.statistics.summary()
