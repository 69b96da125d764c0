"""RNDReward: what is seen often pays less, and the reward is sign(r) * 2 + the bonus."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.wrappers import FilterObservation
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_prl.envs.keydoor import make_keydoor_prl_env
from sb3_prl.learn.rnd import RND_BONUS, RNDReward


class SameSight(gym.Env):
    """Always the same observation and a reward of -3: novelty can only fall."""

    observation_space = spaces.Box(0.0, 1.0, (8,), np.float32)
    action_space = spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):  # type: ignore[no-untyped-def]
        super().reset(seed=seed)
        return np.full(8, 0.5, np.float32), {}

    def step(self, action):  # type: ignore[no-untyped-def]
        return np.full(8, 0.5, np.float32), -3.0, False, False, {}


def test_an_observation_seen_often_pays_less_than_a_new_one() -> None:
    venv = RNDReward(DummyVecEnv([SameSight] * 2), batch_size=8, update_proportion=1.0)
    venv.reset()
    seen = np.full((2, 8), 0.5)
    before = venv.novelty(seen).mean()
    for _ in range(300):
        venv.step(np.zeros(2, dtype=int))
    assert venv.updates == 75
    assert venv.novelty(seen).mean() < 0.1 * before
    unseen = np.tile(np.linspace(-3, 3, 8), (2, 1))
    assert venv.novelty(unseen).mean() > 10 * venv.novelty(seen).mean()


def test_the_reward_is_the_signed_extrinsic_reward_plus_the_bonus() -> None:
    venv = RNDReward(DummyVecEnv([SameSight]), intrinsic_coef=0.5, extrinsic_coef=2.0)
    venv.reset()
    _, reward, _, infos = venv.step(np.zeros(1, dtype=int))
    assert infos[0][RND_BONUS] > 0
    assert reward[0] == pytest.approx(2.0 * -1 + 0.5 * infos[0][RND_BONUS], rel=1e-6)
    raw = RNDReward(DummyVecEnv([SameSight]), intrinsic_coef=0.0, extrinsic_coef=None)
    raw.reset()
    assert raw.step(np.zeros(1, dtype=int))[1][0] == pytest.approx(-3.0)


def test_ppo_trains_on_the_ram_like_observation_of_a_prl_env() -> None:
    venv = RNDReward(
        DummyVecEnv([lambda: FilterObservation(make_keydoor_prl_env(), ["observation"])] * 2),
        batch_size=64,
    )
    PPO("MultiInputPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0).learn(128)
    assert venv.updates > 0


def test_an_observation_it_cannot_read_is_refused() -> None:
    with pytest.raises(ValueError, match="no key 'pixels'"):
        RNDReward(DummyVecEnv([make_keydoor_prl_env]), key="pixels")
    with pytest.raises(ValueError, match="needs a Box"):
        RNDReward(DummyVecEnv([lambda: gym.make("FrozenLake-v1")]))
    with pytest.raises(ValueError, match="update_proportion"):
        RNDReward(DummyVecEnv([SameSight]), update_proportion=0.0)
