"""Every registered ``sb3_prl/`` id, in the style of Minigrid's tests/test_envs.py: the env
checkers, seeded determinism, a SubprocVecEnv with the "spawn" start method, and copy and
pickle of a made env."""

from __future__ import annotations

import copy
import pickle
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import SubprocVecEnv

import sb3_prl  # noqa: F401  (registers the sb3_prl/ ids)
from sb3_prl.envs import register_envs

ALL_IDS = sorted(env_id for env_id in gym.registry if env_id.startswith("sb3_prl/"))
# ale-py's ALEInterface does not pickle, nor does gymnasium's DtypeObservation (a
# lambda): a Montezuma env is copied by snapshot (sb3_prl.core.snapshots), and SubprocVecEnv
# pickles the env's factory, never the env.
LEVEL1 = "sb3_prl/MontezumaRevenge-Level1-PRL-v0"
UNPICKLABLE = {"sb3_prl/MontezumaRevenge-PRL-v0", "sb3_prl/MontezumaRevenge-RAM-v0", LEVEL1}
UNCOPYABLE = {"sb3_prl/MontezumaRevenge-PRL-v0", LEVEL1}


def make(env_id: str) -> gym.Env:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # gymnasium's notes on ALE's spaces
        return gym.make(env_id)


def test_every_id_is_registered_once_in_one_place() -> None:
    assert len(ALL_IDS) == 10
    before = dict(gym.registry)
    register_envs()  # again: no duplicate, no warning
    assert dict(gym.registry) == before


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_the_env_checkers_pass(env_id: str) -> None:
    env = make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # "differs from unwrapped" and the like
        gym_check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env, warn=False)
    env.close()


def rollout(env_id: str, seed: int, steps: int = 60) -> list[Any]:
    env = make(env_id)
    env.action_space.seed(seed)
    obs, info = env.reset(seed=seed)
    trace: list[Any] = [_flat(obs), info.get("subgoal")]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        trace += [_flat(obs), float(reward), terminated, truncated, info.get("subgoal")]
        if terminated or truncated:
            obs, info = env.reset()
            trace += [_flat(obs), info.get("subgoal")]
    env.close()
    return trace


def _flat(obs: Any) -> Any:
    if isinstance(obs, dict):
        return tuple((key, np.asarray(value).tobytes()) for key, value in sorted(obs.items()))
    return np.asarray(obs).tobytes()


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_the_same_seed_gives_the_same_games(env_id: str) -> None:
    first = rollout(env_id, seed=3)
    assert rollout(env_id, seed=3) == first
    assert rollout(env_id, seed=4) != first  # the seed matters: the check can fail


def _factory(env_id: str) -> Any:
    def make_in_worker() -> gym.Env:

        return make(env_id)

    return make_in_worker


@pytest.mark.slow  # about 15-35 s: CI runs it with -m slow
def test_spawned_subprocess_workers_make_and_play_every_id() -> None:
    """One SubprocVecEnv worker per id, all started at once ("spawn": each worker starts
    from a fresh interpreter, as on macOS and Windows, and must register the ids itself).
    The ids have different spaces, so each worker is driven on its own."""
    venv = SubprocVecEnv([_factory(env_id) for env_id in ALL_IDS], start_method="spawn")
    try:
        spaces = venv.get_attr("action_space")
        observation_spaces = venv.get_attr("observation_space")
        for index, (action_space, observation_space) in enumerate(
            zip(spaces, observation_spaces, strict=True)
        ):
            obs, _ = venv.env_method("reset", seed=index, indices=[index])[0]
            assert observation_space.contains(obs), ALL_IDS[index]
            for _ in range(5):
                step = venv.env_method("step", action_space.sample(), indices=[index])[0]
                assert observation_space.contains(step[0]), ALL_IDS[index]
                if step[2] or step[3]:
                    venv.env_method("reset", indices=[index])
    finally:
        venv.close()


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_a_made_env_copies_and_pickles(env_id: str) -> None:
    env = make(env_id)
    env.reset(seed=0)
    for name, clone, refused in (
        ("copy", copy.deepcopy, UNCOPYABLE),
        ("pickle", lambda e: pickle.loads(pickle.dumps(e)), UNPICKLABLE),
    ):
        if env_id in refused:
            with pytest.raises((TypeError, AttributeError, pickle.PicklingError)):
                clone(env)
            continue
        twin = clone(env)
        assert twin.observation_space == env.observation_space, name
        action = env.action_space.sample()
        if hasattr(env.unwrapped, "ale"):
            # Sticky actions draw from the emulator's own RNG, which a copy does not
            # share: the twin must step, but not necessarily as the original does.
            assert twin.observation_space.contains(twin.step(action)[0]), name
        else:
            assert _flat(twin.step(action)[0]) == _flat(env.step(action)[0]), name
        twin.close()
    env.close()
