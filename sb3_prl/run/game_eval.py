"""Greedy whole games every ``eval_freq`` agent steps of a training run (``--eval-freq``).

The monitor CSV shows the games the agent played while it trained, with its exploration
on; what a user wants to follow is what the final evaluation measures, so
:class:`GameEvalCallback` plays that evaluation (:func:`~sb3_prl.core.evaluation.evaluate_games`:
whole games from real resets, greedy) on an env of its own, during training. Each point
is logged through SB3's logger under EvalCallback's names (``eval/mean_reward``,
``eval/mean_ep_length``, ``eval/success_rate``, then ``logger.dump``) and written as a row
of ``evaluations.csv`` in the run folder (SB3's EvalCallback writes ``evaluations.npz``;
a CSV reads in any tool), which the learning curve plots beside the training games.
"""

from __future__ import annotations

import csv
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import pandas as pd
from stable_baselines3.common.callbacks import BaseCallback

from sb3_prl.common.errors import ConfigError
from sb3_prl.core.evaluation import GameEvaluation, evaluate_games
from sb3_prl.learn.dqn import configure_prl

EVALUATIONS_CSV = "evaluations.csv"
COLUMNS = ("timesteps", "n_games", "mean_reward", "std_reward", "success_rate", "mean_length")


class GameEvalCallback(BaseCallback):
    """Every ``eval_freq`` agent steps, ``n_games`` greedy games with the model as it is.

    The games are played on an env made by ``make_env`` for the purpose, never the
    training env, whose game in progress, Monitor CSV and random state stay untouched;
    game ``i`` is seeded ``seed + i`` at every evaluation, so that two points differ by
    what the model learned, not by the games it met.

    :param make_env: makes the evaluation env (once, when training starts).
    :param eval_freq: agent steps between evaluations (counted on the model's
        ``num_timesteps``, so a resumed run evaluates at the same steps).
    :param n_games: games per evaluation.
    :param csv_path: the CSV of evaluations; a resumed run keeps its rows up to the step
        it resumes from, and appends.
    :param seed: the seed of the first game.
    :param group: the key of subgoal statistics (see
        :func:`~sb3_prl.core.evaluation.subgoal_group`), unused in the CSV.
    """

    def __init__(
        self,
        make_env: Callable[[], gym.Env],
        eval_freq: int,
        n_games: int,
        csv_path: str | Path,
        seed: int = 0,
        group: str = "action",
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        if eval_freq < 1 or n_games < 1:
            raise ConfigError(
                f"eval_freq and its games must be at least 1, got {eval_freq} and {n_games}"
            )
        self.make_env, self.eval_freq, self.n_games = make_env, eval_freq, n_games
        self.csv_path, self.seed, self.group = Path(csv_path), seed, group
        self.eval_env: gym.Env | None = None
        self.evaluations: list[tuple[int, GameEvaluation]] = []
        self._next_step = eval_freq

    def _init_callback(self) -> None:
        self.eval_env = self.make_env()
        configure_prl(self.eval_env, getattr(self.model, "prl_options", {}))  # as trained
        step = self.model.num_timesteps  # the callback's own count starts at its first step
        self._next_step = (step // self.eval_freq + 1) * self.eval_freq
        kept = read_evaluations(self.csv_path.parent)
        rows = [] if kept is None else kept[kept["timesteps"] <= step].to_dict("records")
        with self.csv_path.open("w", newline="") as file:
            writer = csv.DictWriter(file, fieldnames=COLUMNS)
            writer.writeheader()
            writer.writerows(rows)

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next_step:
            self._next_step = (self.num_timesteps // self.eval_freq + 1) * self.eval_freq
            self.evaluate()
        return True

    def evaluate(self) -> GameEvaluation:
        """Play the games now: log them, append their row, return what they measured."""
        assert self.eval_env is not None, "the callback is initialised by learn()"
        result = evaluate_games(
            self.model, self.eval_env, self.n_games, seed=self.seed, group=self.group
        )
        self.evaluations.append((self.num_timesteps, result))
        # EvalCallback's keys and order: the point is dumped at its own step.
        self.logger.record("eval/mean_reward", result.mean_reward)
        self.logger.record("eval/mean_ep_length", result.mean_length)
        self.logger.record("eval/success_rate", result.success_rate)
        self.logger.record("time/total_timesteps", self.num_timesteps, exclude="tensorboard")
        self.logger.dump(self.num_timesteps)
        row: dict[str, Any] = {"timesteps": self.num_timesteps, "n_games": result.n_games}
        row.update({name: getattr(result, name) for name in COLUMNS[2:]})
        with self.csv_path.open("a", newline="") as file:
            csv.DictWriter(file, fieldnames=COLUMNS).writerow(row)
        if self.verbose:
            print(
                f"eval at step {self.num_timesteps}: success {result.success_rate:.0%}, "
                f"reward {result.mean_reward:.2f} ± {result.std_reward:.2f}"
            )
        return result

    def close(self) -> None:
        """Close the evaluation env (the training run does, however ``learn`` ended)."""
        if self.eval_env is not None:
            self.eval_env.close()
            self.eval_env = None


def read_evaluations(run_dir: str | Path) -> pd.DataFrame | None:
    """A run folder's ``evaluations.csv`` (one row per evaluation), or None without one."""
    path = Path(run_dir) / EVALUATIONS_CSV
    if not path.is_file():
        return None
    return pd.read_csv(path)
