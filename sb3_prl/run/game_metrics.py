"""The games a training run has played, logged beside the subgoal rates (``game/games``).

Under PRL every subgoal ends an episode, so SB3's ``time/episodes`` counts subgoal
attempts; :class:`GameMetricsCallback` counts the games. (SB3's success rate is a rate of
games through :class:`~sb3_prl.core.games.GameStatistics` on the env.)
"""

from __future__ import annotations

from sb3_prl.common import contract as keys
from sb3_prl.learn.callbacks import SubgoalMetricsCallback


class GameMetricsCallback(SubgoalMetricsCallback):
    """:class:`~sb3_prl.learn.callbacks.SubgoalMetricsCallback` plus ``game/games``, the games
    played so far: SB3's ``time/episodes`` counts subgoal attempts under PRL."""

    def __init__(self, window: int = 100, group: str = "action", verbose: int = 0) -> None:
        super().__init__(window=window, group=group, verbose=verbose)
        self.n_games = 0

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            if keys.GAME_EPISODE in info:
                self.n_games += 1
        self.logger.record("game/games", self.n_games)
        return super()._on_step()
