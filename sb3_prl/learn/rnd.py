"""RND: a novelty bonus on every step's reward, the flat exploration baseline to PRL.

Random Network Distillation (Burda et al. 2018) rewards what a predictor network cannot
yet imitate of a fixed, random target network: observations seen often are predicted
well and pay little, new ones pay a lot. It is what a user would reach for on
Montezuma's Revenge instead of a planner, so the benchmarks run it in the same harness.

:class:`RNDReward` is a :class:`~stable_baselines3.common.vec_env.VecEnvWrapper`, so any
SB3 algorithm trains on it unchanged (PPO, as in the paper). Following the paper, the
observations the networks see are normalised by running statistics and clipped to
±5, the bonus is divided by a running standard deviation of its discounted sum, and the
predictor learns on a random ``update_proportion`` of the steps. The simplification:
one reward ``extrinsic_coef * sign(r) + intrinsic_coef * bonus`` for one value head,
where the paper keeps two heads and a non-episodic intrinsic return.

(rllte-core ships an RND module, but pins huggingface-hub 0.14, matplotlib 3.6 and
seaborn 0.12, which this package's own dependencies cannot share; the ~100 lines here
reuse SB3's ``RunningMeanStd`` and ``VecEnvWrapper``.)

>>> from stable_baselines3 import PPO
>>> from stable_baselines3.common.env_util import make_vec_env
>>> venv = RNDReward(make_vec_env("CartPole-v1", n_envs=2))
>>> model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1).learn(64)
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from sb3_prl.common import contract as keys

RND_BONUS = "rnd_bonus"
"""The info key of a step's normalised novelty bonus (before ``intrinsic_coef``)."""


def _network(inputs: int, hidden: int, features: int) -> th.nn.Sequential:
    return th.nn.Sequential(
        th.nn.Linear(inputs, hidden),
        th.nn.ReLU(),
        th.nn.Linear(hidden, hidden),
        th.nn.ReLU(),
        th.nn.Linear(hidden, features),
    )


class RNDReward(VecEnvWrapper):
    """Adds RND's novelty bonus to the reward of every step of ``venv``.

    :param venv: the vectorised env; its observation a flat Box, or a Dict whose
        ``key`` is one (a PRL env's ``observation``).
    :param intrinsic_coef: weight of the normalised bonus.
    :param extrinsic_coef: weight of the env's reward, after ``sign`` (the Atari
        convention; None keeps it as it is).
    :param gamma: discount of the bonus's running return, which sets its scale.
    :param hidden: width of the two hidden layers of both networks.
    :param features: size of the embedding the predictor imitates.
    :param learning_rate: the predictor's Adam step.
    :param batch_size: steps gathered (over all envs) per predictor update.
    :param update_proportion: share of those steps the predictor learns from.
    :param obs_clip: normalised observations are clipped to ±this.
    :param key: the Dict key to read (Dict observations only).
    :param seed: seeds both networks and the update mask.
    """

    def __init__(
        self,
        venv: VecEnv,
        *,
        intrinsic_coef: float = 1.0,
        extrinsic_coef: float | None = 2.0,
        gamma: float = 0.99,
        hidden: int = 256,
        features: int = 64,
        learning_rate: float = 1e-4,
        batch_size: int = 256,
        update_proportion: float = 0.25,
        obs_clip: float = 5.0,
        key: str = keys.OBSERVATION,
        seed: int = 0,
    ) -> None:
        super().__init__(venv)
        space = venv.observation_space
        if isinstance(space, spaces.Dict):
            if key not in space.spaces:
                raise ValueError(f"RNDReward: the observation has no key {key!r}: {space}")
            space = space.spaces[key]
        if not isinstance(space, spaces.Box):
            raise ValueError(f"RNDReward needs a Box observation (or Dict of one), got {space}")
        if not 0.0 < update_proportion <= 1.0:
            raise ValueError(f"update_proportion must be in (0, 1], got {update_proportion}")
        self.key = key if isinstance(venv.observation_space, spaces.Dict) else None
        self.intrinsic_coef, self.extrinsic_coef, self.gamma = (
            intrinsic_coef,
            extrinsic_coef,
            gamma,
        )
        self.batch_size, self.update_proportion, self.obs_clip = (
            batch_size,
            update_proportion,
            obs_clip,
        )
        size = int(np.prod(space.shape))
        self.generator = th.Generator().manual_seed(seed)  # the update mask's own stream
        with th.random.fork_rng():
            th.manual_seed(seed)
            self.target, self.predictor = (_network(size, hidden, features) for _ in range(2))
        self.target.requires_grad_(False)
        self.optimizer = th.optim.Adam(self.predictor.parameters(), lr=learning_rate)
        self.obs_rms = RunningMeanStd(shape=(size,))
        self.return_rms = RunningMeanStd(shape=())
        self.returns = np.zeros(self.num_envs)
        self.pending: list[np.ndarray] = []
        self.updates = 0

    def reset(self) -> Any:
        return self.venv.reset()

    def _flat(self, obs: Any) -> np.ndarray:
        obs = obs[self.key] if self.key is not None else obs
        return np.asarray(obs, dtype=np.float64).reshape(self.num_envs, -1)

    def novelty(self, flat: np.ndarray) -> np.ndarray:
        """The predictor's squared error on each row of ``flat``: RND's raw bonus."""
        scaled = (flat - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + 1e-8)
        x = th.as_tensor(np.clip(scaled, -self.obs_clip, self.obs_clip), dtype=th.float32)
        with th.no_grad():
            error = (self.predictor(x) - self.target(x)).pow(2).mean(dim=1)
        return error.numpy()

    def _learn(self) -> None:
        batch = np.concatenate(self.pending)
        self.pending.clear()
        scaled = (batch - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + 1e-8)
        x = th.as_tensor(np.clip(scaled, -self.obs_clip, self.obs_clip), dtype=th.float32)
        keep = th.rand(len(x), generator=self.generator) < self.update_proportion
        if not keep.any():
            return
        loss = (self.predictor(x[keep]) - self.target(x[keep])).pow(2).mean()
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()
        self.updates += 1

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        flat = self._flat(obs).copy()
        for i, done in enumerate(dones):  # the bonus is for the state reached, not the reset
            if done and "terminal_observation" in infos[i]:
                terminal = infos[i]["terminal_observation"]
                terminal = terminal[self.key] if self.key is not None else terminal
                flat[i] = np.asarray(terminal, dtype=np.float64).reshape(-1)
        self.obs_rms.update(flat)
        bonus = self.novelty(flat)
        self.returns = self.returns * self.gamma + bonus
        self.return_rms.update(self.returns)
        bonus = bonus / np.sqrt(self.return_rms.var + 1e-8)
        self.pending.append(flat)
        if sum(len(p) for p in self.pending) >= self.batch_size:
            self._learn()
        extrinsic = np.asarray(rewards, dtype=np.float64)
        if self.extrinsic_coef is not None:
            extrinsic = self.extrinsic_coef * np.sign(extrinsic)
        for i, info in enumerate(infos):
            info[RND_BONUS] = float(bonus[i])
        reward = (extrinsic + self.intrinsic_coef * bonus).astype(np.float32)
        return obs, reward, dones, infos
