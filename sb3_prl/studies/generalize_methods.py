"""Training and playing one method of the zero-shot study: prl-dqn, dqn, hdqn or random.

:func:`train_method` trains a method on the training layouts, side by side, with one
budget of agent steps; :func:`evaluate_method` plays it on a test set's seeds, one game
each, by the package's one game loop (:func:`~sb3_prl.core.evaluation.evaluate_games`).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3 import DQN
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_prl.common.contract import GAME_EPISODE, SubgoalChooser
from sb3_prl.core.evaluation import evaluate_games
from sb3_prl.learn.hdqn import HDQN
from sb3_prl.studies.generalize_setup import ENV_MAKERS, GeneralizeConfig, method_gamma


class Progress(BaseCallback):
    """Prints one line per ``every`` steps: games so far, the last 100 games' success
    rate and mean reward, steps per second. A game ends at the PRL wrapper's
    ``game_episode`` info, or (flat DQN) Monitor's ``episode``; MiniGrid pays only a won
    game, so a positive reward is a success."""

    def __init__(self, every: int, log: Callable[[str], None] = print) -> None:
        super().__init__()
        self.every, self.log = every, log
        self.rewards: deque[float] = deque(maxlen=100)
        self.games = 0
        self.curve: list[dict[str, float]] = []  # one point per line printed
        self.start = time.perf_counter()

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            game = info.get(GAME_EPISODE, info.get("episode"))
            if game is not None:
                self.games += 1
                self.rewards.append(float(game["r"]))
        if self.num_timesteps % self.every < self.training_env.num_envs:
            rate = np.mean([r > 0 for r in self.rewards]) if self.rewards else 0.0
            mean = np.mean(self.rewards) if self.rewards else 0.0
            speed = self.num_timesteps / (time.perf_counter() - self.start)
            self.curve.append(
                {
                    "steps": self.num_timesteps,
                    "games": self.games,
                    "success_rate": round(float(rate), 3),
                    "mean_reward": round(float(mean), 4),
                }
            )
            self.log(
                f"  {self.num_timesteps} steps, {self.games} games, last 100: "
                f"success {rate:.0%}, reward {mean:.2f}; {speed:.0f} steps/s"
            )
        return True


class RandomActions:
    """The ``random`` method: a uniformly random action whatever it sees (seeded)."""

    def __init__(self, n_actions: int, seed: int) -> None:
        self.n_actions, self.rng = n_actions, np.random.default_rng(seed)

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[Any, None]:
        return np.asarray(self.rng.integers(self.n_actions)), None


def train_method(
    method: str, config: GeneralizeConfig, progress: Progress | None = None
) -> tuple[Any, float]:
    """Train ``method`` on the training layouts (one env per training size, side by side).

    :param progress: the callback that prints (and keeps) the training curve; default a
        fresh one, a line every 5% of the budget.
    """
    make = ENV_MAKERS[method]
    if method == "random":  # nothing to train
        space = make(config.train_sizes[0], config, None).action_space
        assert isinstance(space, gym.spaces.Discrete)
        return RandomActions(int(space.n), config.seed), 0.0
    seeds = range(*config.train_seeds)

    def env_of(size: int | str) -> Callable[[], gym.Env]:
        return lambda: make(size, config, seeds)

    venv = DummyVecEnv([env_of(size) for size in config.train_sizes])
    params = {**config.hyperparams, "gamma": method_gamma(method, config), **config.overrides}
    if method == "hdqn":
        model: BaseAlgorithm = HDQN("MultiInputPolicy", venv, seed=config.seed, **params)
    else:
        policy = "MlpPolicy" if method == "dqn" else "MultiInputPolicy"
        model = DQN(policy, venv, seed=config.seed, **params)
    start = time.perf_counter()
    if progress is None:
        progress = Progress(max(config.steps // 20, 1))
    model.learn(config.steps, callback=progress)
    wall_s = time.perf_counter() - start
    venv.close()
    return model, wall_s


class EpsilonGreedy:
    """A trained model's greedy action, or with probability ``epsilon`` a random one.

    The evaluation policy of DQN since Mnih et al. (2015), ε = 0.05: a greedy policy on
    an unseen layout can bump into the same wall for the rest of the game, and a little
    noise tells a policy that is lost from one that is stuck. Seeded, so runs repeat;
    the same for every method.

    :param model: anything with SB3's ``predict``.
    :param epsilon: the chance of a random action (0: greedy).
    :param n_actions: the size of the Discrete action space.
    :param seed: of the random actions.
    """

    def __init__(self, model: Any, epsilon: float, n_actions: int, seed: int = 0) -> None:
        self.model, self.epsilon, self.n_actions = model, epsilon, n_actions
        self.rng = np.random.default_rng(seed)

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[Any, None]:
        action, _ = self.model.predict(observation, deterministic=True)
        if self.epsilon and self.rng.random() < self.epsilon:
            action = np.asarray(self.rng.integers(self.n_actions))
        return action, None


def evaluate_method(
    method: str, model: Any, size: int | str, config: GeneralizeConfig, epsilon: float
) -> dict[str, float]:
    """Play the test seeds of ``size`` once each: success rate, reward, game length."""
    env = ENV_MAKERS[method](size, config, None)
    first, stop = config.test_seeds
    assert isinstance(env.action_space, gym.spaces.Discrete)
    policy = EpsilonGreedy(model, epsilon, int(env.action_space.n), seed=first)
    # h-DQN plays with both levels: its meta-controller (greedy) picks every subgoal,
    # the controller acts as ``policy`` says.
    meta = model if method == "hdqn" and isinstance(model, SubgoalChooser) else None
    games = evaluate_games(policy, env, stop - first, seed=first, meta=meta)
    env.close()
    return {
        "success_rate": games.success_rate,
        "mean_reward": games.mean_reward,
        "mean_length": games.mean_length,
    }
