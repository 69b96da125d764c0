"""A game counted as a game: under PRL many controller episodes make one game.

Every subgoal ends an episode, so whatever counts episodes (SB3's logger, a success
rate) would count subgoal attempts. Two pieces put the game back where it is read:

- :class:`GameBook`, inside :class:`~sb3_prl.core.wrapper.PlannerGuidedWrapper`, keeps
  the game in progress as SB3's ``Monitor`` keeps an episode (its return and length,
  plus the plan's length, the replans and the snapshot restores) and reports it once,
  as ``info["game_episode"]`` (a :class:`~sb3_prl.common.contract.GameEpisode`) on the
  game's last step: the step the base env ended it on, or the step a training protocol
  abandoned it on (:meth:`GameBook.abandon`, which also writes Monitor's row).
- :class:`GameStatistics`, outside the wrapper, keeps ``info["is_success"]`` only where
  a game ends, so that SB3's ``rollout/success_rate`` is a rate of games.

A restore is not a new game: its steps go on being counted in the game it restores.
"""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym

from sb3_prl.common import contract as keys
from sb3_prl.common.contract import GameEpisode


class GameBook:
    """The game in progress: what it has counted so far, and whether there is one.

    :param max_game_steps: end a game (truncated) after this many steps since its real
        reset; None leaves it to the env.
    """

    def __init__(self, max_game_steps: int | None = None) -> None:
        if max_game_steps is not None and max_game_steps < 1:
            raise ValueError(f"max_game_steps must be >= 1 or None, got {max_game_steps}")
        self.max_game_steps = max_game_steps
        self.over = True
        self.reward = 0.0  # the game's extrinsic return so far
        self.length = 0  # its steps so far, restores included
        self.plan_length = 0  # the plan's length at its start
        self.restores = 0
        self._replans_at_start = 0

    def start(self, replans: int, plan_length: int) -> None:
        """A real reset began a game; ``replans`` is the tracker's count after its first plan."""
        self.over = False
        self.reward, self.length, self.restores = 0.0, 0, 0
        self.plan_length = plan_length
        self._replans_at_start = replans

    def step(self, reward: float) -> bool:
        """Count one step of the game; True when it has used up ``max_game_steps``."""
        self.reward += reward
        self.length += 1
        return self.max_game_steps is not None and self.length >= self.max_game_steps

    def restored(self) -> None:
        """A snapshot was put back: the same game goes on, and counts the restore."""
        self.over = False
        self.restores += 1

    def require_game(self, what: str) -> None:
        """:raises RuntimeError: when no game is in progress, for ``what`` needs one."""
        if self.over:
            raise RuntimeError(f"{what} needs a game in progress: call reset() first")

    def finish(
        self, info: dict[str, Any], is_success: bool, truncated: bool, replans: int
    ) -> GameEpisode:
        """Mark the game over and put its :class:`GameEpisode` into ``info`` (its last step's).

        :param replans: the tracker's count now.
        """
        self.over = True
        game: GameEpisode = {
            "r": self.reward,
            "l": self.length,
            keys.IS_SUCCESS: is_success,
            "truncated": truncated,
            "plan_length": self.plan_length,
            "replans": replans - self._replans_at_start,
        }
        if self.restores:
            game["restores"] = self.restores
        info[keys.GAME_EPISODE] = game
        return game

    def abandon(
        self, env: gym.Env, info: dict[str, Any], *, is_success: bool, replans: int
    ) -> GameEpisode:
        """End the game in progress now, as a truncated one, reported in ``info``.

        For a training protocol that abandons a game the base env has not ended (a
        curriculum's restart): call it with the info of the step just taken, so that the
        game's steps are reported once, on that step, and not silently dropped by the next
        real reset. ``info`` gets the ``game_episode``, and, with SB3's ``Monitor`` in
        ``env``'s chain, Monitor's row and its ``episode`` (which SB3 logs), as a game the
        base env ended itself would have.

        :raises RuntimeError: when no game is in progress.
        """
        self.require_game("end_game()")
        close_monitor_episode(env, info)
        return self.finish(info, is_success, True, replans)


def close_monitor_episode(env: gym.Env, info: dict[str, Any]) -> None:
    """Write the row of SB3's ``Monitor`` in ``env``'s chain for a game ended above it.

    Monitor writes a row only when the base env says the game is over. A game that the
    PRL wrapper ends (its planning goal holds while the base env goes on, as ALE does
    after Montezuma's door; ``max_game_steps``; a curriculum's restart) would otherwise
    be dropped from the CSV, ``info["episode"]`` and SB3's ``ep_rew_mean`` by the real
    reset that follows. Monitor has no call
    to end an episode, so this does what its ``step()`` does at a game's end: the row, the
    per-episode lists, ``needs_reset``, and ``info["episode"]`` for SB3's logger.
    """
    from stable_baselines3.common.monitor import Monitor

    layer: gym.Env = env
    while not isinstance(layer, Monitor):
        if not isinstance(layer, gym.Wrapper):
            return
        layer = layer.env
    if layer.needs_reset or not layer.rewards:
        return
    episode_return, length = sum(layer.rewards), len(layer.rewards)
    elapsed = time.time() - layer.t_start
    episode: dict[str, Any] = {"r": round(episode_return, 6), "l": length, "t": round(elapsed, 6)}
    episode.update({key: info[key] for key in layer.info_keywords})
    episode.update(layer.current_reset_info)
    layer.episode_returns.append(episode_return)
    layer.episode_lengths.append(length)
    layer.episode_times.append(elapsed)
    if layer.results_writer is not None:
        layer.results_writer.write_row(episode)
    layer.needs_reset = True
    info["episode"] = episode


class GameStatistics(gym.Wrapper):
    """Keep ``info["is_success"]`` only where a *game* ends, so that SB3's
    ``rollout/success_rate`` (read at every ``done``) is a rate of games.

    Under PRL every subgoal ends an episode; the planning goal holds at none of those
    but the last, so SB3 would report the share of subgoal episodes that end a won game.
    SB3's ``ep_rew_mean``/``ep_len_mean`` come from the Monitor on the base env and are
    games already; ``time/episodes`` still counts controller episodes (subgoal attempts).
    Goes outside :class:`~sb3_prl.core.wrapper.PlannerGuidedWrapper`.
    """

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        ended = terminated or truncated
        if ended and keys.GAME_EPISODE not in info and keys.IS_SUCCESS in info:
            info = dict(info)
            info[keys.SUBGOAL_EPISODE_IS_SUCCESS] = info.pop(keys.IS_SUCCESS)
        return obs, reward, terminated, truncated, info
