"""PRL-DQN against flat DQN on the key-door grid, with the same small budget."""

from __future__ import annotations

import gymnasium as gym
import pytest
from stable_baselines3 import DQN

from sb3_prl.core.evaluation import evaluate_games
from sb3_prl.envs.keydoor import KeyDoorEnv
from sb3_prl.run.config import KEYDOOR_DQN

BUDGET = 3_000


def success_rate(env_id_or_env: str | gym.Env, policy: str, seed: int) -> float:
    make = (lambda: gym.make(env_id_or_env)) if isinstance(env_id_or_env, str) else None
    env = make() if make else env_id_or_env
    model = DQN(policy, env, seed=seed, **KEYDOOR_DQN).learn(BUDGET)
    eval_env = make() if make else KeyDoorEnv()
    return evaluate_games(model, eval_env, n_games=50, seed=1_000).success_rate


@pytest.mark.parametrize("seed", [0])
def test_prl_dqn_opens_the_door_where_flat_dqn_mostly_does_not(seed: int) -> None:
    prl = success_rate("sb3_prl/KeyDoor-PRL-v0", "MultiInputPolicy", seed)
    flat = success_rate(KeyDoorEnv(), "MlpPolicy", seed)
    assert prl >= 0.9
    assert flat < prl


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_prl_dqn_beats_flat_dqn_on_more_seeds(seed: int) -> None:
    test_prl_dqn_opens_the_door_where_flat_dqn_mostly_does_not(seed)
