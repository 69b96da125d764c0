"""Spend practice where it is needed: a curriculum over the start states of attempts.

Two extremes fail on long plans. Retrying every failed attempt from its own start puts
all practice at the frontier: early skills are practised once per game, and the states
that follow a death are never practised. Restarting the game after every failure puts
all practice on the early skills: a hard skill in the middle of the plan eats the
budget and the skills behind it starve. :class:`SubgoalCurriculum` sits between them:

- **An archive of start states per subgoal**, from the agent's own play: whenever an
  attempt begins (after a real reset, or continuing the game), the game is snapshot
  (:meth:`PlannerGuidedWrapper.get_state`) and kept, per subgoal, in a reservoir of
  ``archive_size`` states. No demonstrations.
- **The start of each attempt** after a failed one: restore an archived start with
  probability ``restore_prob``, restart the game with ``restart_prob``, else continue the
  game from where the failure left it (a death: the respawned state gets practised). The
  subgoal to restore is drawn with weight ``max(rehearsal, 1 - success)``, ``success``
  being its success rate over its last ``window`` attempts: skills not yet mastered come
  first, mastered ones are rehearsed at the floor rate, so nothing is forgotten.
- **Everything counts**: every step is in exactly one game. A restore is not a new game:
  its steps, and the restore itself, count in the game in progress. A restart ends that
  game on the step whose attempt failed, with its ``game_episode`` and its Monitor row
  (:meth:`PlannerGuidedWrapper.end_game`), as if the game had run out of time. A game's
  time limit must count steps since its real reset, because an emulator restore rewinds
  its frame counter: the PRL wrapper's ``max_game_steps`` does that.

This is Go-Explore's "return" step, read per subgoal. It is a training protocol: it
makes training games longer and their rewards a measure of the search. Evaluate a
policy by whole games from real resets, with no curriculum (:func:`evaluate_games`).
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any, Literal, SupportsFloat

import gymnasium as gym
import numpy as np

from sb3_prl.common import contract as keys
from sb3_prl.common.contract import SubgoalOutcome, attempt_outcome
from sb3_prl.common.statistics import SubgoalStatistics
from sb3_prl.core.snapshots import PRLState
from sb3_prl.core.wrapper import PlannerGuidedWrapper, find_prl_wrapper

Start = Literal["reset", "continue", "restart", "restore"]
"""How an attempt starts (``info["curriculum_start"]``)."""


class SubgoalCurriculum(gym.Wrapper):
    """Choose where each attempt starts: continue, restart, or an archived start.

    Wrap it around a PRL env (outside the :class:`PlannerGuidedWrapper`). The info of a
    reset says how the attempt started (``curriculum_start``: ``"reset"``, ``"continue"``,
    ``"restart"`` or ``"restore"``), and a game's ``game_episode`` counts its ``restores``.
    How the next attempt starts is drawn in the step that ends a failed one, so that a
    restart's ``game_episode`` (``truncated``) comes in that step's info, where SB3 and
    Monitor see game ends.

    :param env: a PRL-wrapped env whose base env can be snapshotted (ALE, or an env with
        ``get_state()/set_state()``, see :mod:`sb3_prl.core.snapshots`).
    :param restore_prob: after a failed attempt, the probability to start the next one
        from an archived start.
    :param restart_prob: after a failed attempt, the probability to restart the game.
    :param rehearsal: the floor of a subgoal's weight, however well it is mastered.
    :param archive_size: start states kept per subgoal (a reservoir sample).
    :param window: attempts over which a subgoal's success rate is measured.
    :param focus: ``"plan"``: restore only subgoals of a plan made at a real reset (the
        main line; detours after a mistake are practised when play meets them, but not
        restored: in Montezuma they were a third of all restores and none of them helps
        to win). ``"all"``: every archived subgoal.
    :param seed: seeds the curriculum's own draws (a seeded ``reset`` does too).
    """

    def __init__(
        self,
        env: gym.Env,
        restore_prob: float = 0.5,
        restart_prob: float = 0.0,
        rehearsal: float = 0.1,
        archive_size: int = 32,
        window: int = 50,
        focus: Literal["plan", "all"] = "plan",
        seed: int | None = None,
    ) -> None:
        super().__init__(env)
        prl = find_prl_wrapper(env)
        if prl is not env:
            raise ValueError(
                "SubgoalCurriculum must wrap a PlannerGuidedWrapper directly (a restore "
                f"returns the PRL env's observation), got {env}"
            )
        assert prl is not None
        if min(restore_prob, restart_prob) < 0 or restore_prob + restart_prob > 1:
            raise ValueError(
                "restore_prob and restart_prob must be >= 0 with a sum <= 1, got "
                f"{restore_prob} and {restart_prob}"
            )
        if not 0.0 < rehearsal <= 1.0:
            raise ValueError(f"rehearsal must be in (0, 1], got {rehearsal}")
        if archive_size < 1 or window < 1:
            raise ValueError(f"archive_size and window must be >= 1, got {archive_size}, {window}")
        if restore_prob > 0 and prl.games.max_game_steps is None and _has_emulator(prl):
            raise ValueError(
                "restoring an ALE snapshot rewinds the emulator's frame counter, and with it "
                "the game's time limit: give the PRL env max_game_steps= (e.g. 27000)"
            )
        if focus not in ("plan", "all"):
            raise ValueError(f"focus must be 'plan' or 'all', got {focus!r}")
        self.focus = focus
        self.main_line: set[str] = set()
        self.prl: PlannerGuidedWrapper = prl
        self.restore_prob = float(restore_prob)
        self.restart_prob = float(restart_prob)
        self.rehearsal = float(rehearsal)
        self.archive_size = int(archive_size)
        self.window = int(window)
        self._rng = np.random.default_rng(seed)
        self.archive: dict[str, list[PRLState]] = defaultdict(list)
        self._offered: dict[str, int] = defaultdict(int)  # starts seen, for the reservoir
        self.statistics: SubgoalStatistics[str] = SubgoalStatistics(self.window)
        self.starts: dict[str, int] = defaultdict(int)
        self._next_start: Start = "reset"

    @property
    def restores(self) -> int:
        """Restored starts so far, over all games (each game's own count is its
        ``game_episode["restores"]``, kept by the wrapper's GameBook)."""
        return self.starts.get("restore", 0)

    def success(self, subgoal: str) -> float:
        """A subgoal's success rate over its recent attempts (0 before the first)."""
        rate = self.statistics.recent_rate(subgoal)
        return 0.0 if rate is None else rate

    def weights(self) -> dict[str, float]:
        """Each restorable subgoal's weight of being the next restored start."""
        return {g: max(self.rehearsal, 1.0 - self.success(g)) for g in self._restorable()}

    def _restorable(self) -> list[str]:
        if self.focus == "all":
            return list(self.archive)
        return [g for g in self.archive if g in self.main_line]

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        how = self._next_start
        if seed is not None or (options or {}).get(keys.RESET_GAME):
            how = "reset"
        if how == "restore":
            obs, info = self._restore()
        else:  # after a restart the PRL game is over already: this reset is a real one
            obs, info = self.env.reset(seed=seed, options=options)
            self._remember(str(info[keys.SUBGOAL]))
        if how in ("reset", "restart"):
            self.main_line.update(info.get(keys.PLAN, ()))
        self._next_start = "continue"
        self.starts[how] += 1
        info[keys.CURRICULUM_START] = how
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step the game; where a failed attempt ends, choose how the next one starts.

        The choice is made here, not at the next reset, because a restart ends the game in
        progress, and a game is reported (``game_episode``, Monitor's row) in the info of
        its last step: the step that failed. Reported at a reset, SB3 would never see it.
        """
        obs, reward, terminated, truncated, info = self.env.step(action)
        outcome = attempt_outcome(info)
        if outcome is not None:
            self.statistics.record(str(info[keys.SUBGOAL]), outcome is SubgoalOutcome.ACHIEVED)
        game_over = keys.GAME_EPISODE in info
        if game_over:
            self._next_start = "reset"
        elif outcome not in (None, SubgoalOutcome.ACHIEVED) and (terminated or truncated):
            self._next_start = self._choose_start()
            if self._next_start == "restart":
                self.prl.end_game(info)
        return obs, reward, terminated, truncated, info

    def _choose_start(self) -> Start:
        """Where the attempt after a failed one starts (with nothing archived yet, the
        restore share restarts)."""
        draw = self._rng.random()
        if draw < self.restore_prob and self._restorable():
            return "restore"
        if draw < self.restore_prob + self.restart_prob:
            return "restart"
        return "continue"

    def _remember(self, subgoal: str) -> None:
        """Offer the state this attempt starts from to the subgoal's reservoir."""
        self._offered[subgoal] += 1
        kept = self.archive[subgoal]
        if len(kept) < self.archive_size:
            kept.append(self.prl.get_state())
        else:
            slot = int(self._rng.integers(self._offered[subgoal]))
            if slot < self.archive_size:
                kept[slot] = self.prl.get_state()

    def _restore(self) -> tuple[Any, dict[str, Any]]:
        weighted = self.weights()
        names = list(weighted)
        weights = np.array([weighted[g] for g in names])
        subgoal = names[int(self._rng.choice(len(names), p=weights / weights.sum()))]
        kept = self.archive[subgoal]
        snapshot = kept[int(self._rng.integers(len(kept)))]
        return self.prl.restore(snapshot)  # the game's GameBook counts it


def _has_emulator(prl: PlannerGuidedWrapper) -> bool:
    return hasattr(prl.env.unwrapped, "ale")
