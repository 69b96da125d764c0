"""Evaluate a trained agent over whole games, not controller episodes.

A PRL-wrapped env ends an episode at every subgoal; what a user wants to know is how
often the *game* is won and what it scores. A game ends where the wrapper reports
``game_episode`` in info (a real end of the base env, or the planning goal reached).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.base_class import BaseAlgorithm
from tqdm.auto import tqdm

from sb3_prl.wrapper import find_prl_wrapper


def subgoal_group(name: str, group: str = "action") -> str:
    """The key under which a subgoal's statistics are kept.

    ``"action"`` keeps the ground action, e.g. ``(move rope right-ladder-top)``;
    ``"schema"`` keeps its name only, e.g. ``move``, for domains with many cells.
    """
    if group == "schema":
        return name.strip("()").split()[0] if name.strip("()") else name
    return name


@dataclass
class GameEvaluation:
    """What :func:`evaluate_games` measured."""

    n_games: int
    mean_reward: float
    std_reward: float
    success_rate: float
    mean_length: float
    subgoal_success: dict[str, float] = field(default_factory=dict)
    subgoal_attempts: dict[str, int] = field(default_factory=dict)
    rewards: list[float] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def evaluate_games(
    model: BaseAlgorithm,
    env: gym.Env,
    n_games: int = 20,
    deterministic: bool = True,
    seed: int | None = 0,
    group: str = "action",
    progress: bool = False,
    frames: list[np.ndarray] | None = None,
    frame_games: int | None = None,
) -> GameEvaluation:
    """Play ``n_games`` whole games with ``model`` and report rewards and success.

    Works on a PRL-wrapped env (games span many controller episodes) and on a flat env;
    a model with a ``set_subgoal(env, obs)`` method (HDQN) chooses every subgoal itself.
    Game ``i`` is seeded with ``seed + i`` (or not at all if ``seed`` is None), so two
    models compared with the same seed meet the same starts.

    :param frames: if given, ``env.render()`` frames are appended to it (for videos).
    :param frame_games: render only the first ``frame_games`` games (None: all): a
        video of one game need not slow the other games down.
    """
    prl = find_prl_wrapper(env)
    # A learned meta-controller (HDQN) picks each subgoal itself after every reset.
    meta = getattr(model, "set_subgoal", None) if prl is not None else None
    rewards, lengths, successes = [], [], []
    attempts: dict[str, int] = defaultdict(int)
    reached: dict[str, int] = defaultdict(int)
    for game in tqdm(range(n_games), desc="evaluate", unit="game", disable=not progress):
        obs, _ = env.reset(seed=None if seed is None else seed + game)
        if meta is not None:
            obs, _ = meta(env, obs, deterministic=deterministic)
        total, length = 0.0, 0
        while True:
            if frames is not None and (frame_games is None or game < frame_games):
                frames.append(env.render())
            action, _ = model.predict(obs, deterministic=deterministic)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(info.get("extrinsic_reward", reward))
            length += 1
            outcome = info.get("subgoal_outcome")
            if outcome in ("achieved", "deviated", "timeout"):
                key = subgoal_group(info["subgoal"], group)
                attempts[key] += 1
                reached[key] += outcome == "achieved"
            game_over = "game_episode" in info if prl is not None else terminated or truncated
            if game_over:
                successes.append(bool(info.get("is_success", False)))
                break
            if terminated or truncated:
                obs, _ = env.reset()
                if meta is not None:
                    obs, _ = meta(env, obs, deterministic=deterministic)
        rewards.append(total)
        lengths.append(length)
    return GameEvaluation(
        n_games=n_games,
        mean_reward=float(np.mean(rewards)),
        std_reward=float(np.std(rewards)),
        success_rate=float(np.mean(successes)),
        mean_length=float(np.mean(lengths)),
        subgoal_success={k: reached[k] / attempts[k] for k in sorted(attempts)},
        subgoal_attempts=dict(sorted(attempts.items())),
        rewards=rewards,
    )
