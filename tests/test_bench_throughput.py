"""The throughput benchmark's profile says where a training run's time goes, part by part."""

from __future__ import annotations

import gymnasium as gym
import torch
from benchmark_scripts import load_script
from stable_baselines3 import DQN

torch.set_num_threads(1)
bench = load_script("bench_throughput.py", "bench_throughput")


def small_dqn(**kwargs: object) -> DQN:
    return DQN(
        "MlpPolicy",
        gym.make("CartPole-v1"),
        learning_starts=100,
        train_freq=4,
        policy_kwargs={"net_arch": [16]},
        seed=0,
        device="cpu",
        **kwargs,
    )


def test_a_profile_finds_each_part_inside_the_whole_run() -> None:
    parts = bench.profile_parts(small_dqn(tau=0.1, target_update_interval=4), 400)
    assert set(parts) == {"total", *bench.PARTS}
    for part in ("env_step", "buffer_add", "buffer_sample", "train", "target_update", "act"):
        assert 0 < parts[part] < parts["total"], part
    assert parts["buffer_sample"] < parts["train"]  # a sample is part of a gradient step


def test_a_run_that_never_updates_its_target_profiles_no_update() -> None:
    parts = bench.profile_parts(small_dqn(target_update_interval=10_000), 300)
    assert parts["target_update"] == 0.0 and parts["train"] > 0


def test_prldqns_own_gradient_step_is_the_train_part() -> None:
    """PRLDQN(double_q=True) replaces DQN.train; its time still lands in "train", once."""
    from sb3_prl.envs.keydoor import make_keydoor_prl_env
    from sb3_prl.learn.dqn import PRLDQN

    model = PRLDQN(
        "MultiInputPolicy",
        make_keydoor_prl_env(),
        double_q=True,
        learning_starts=100,
        train_freq=4,
        policy_kwargs={"net_arch": [16]},
        seed=0,
        device="cpu",
    )
    parts = bench.profile_parts(model, 400)
    assert 0 < parts["buffer_sample"] < parts["train"] < parts["total"]


def test_a_gradient_step_is_timed_apart_from_its_sample() -> None:
    model = small_dqn()
    model.learn(300)
    before = model._n_updates
    step_us, sample_us = bench.gradient_step_us(model, 20)
    assert step_us is not None and sample_us is not None
    assert 0 < sample_us < step_us  # the sample is one part of the step
    assert model._n_updates == before + 20  # the steps were real updates
    assert bench.gradient_step_us(model, 0) == (None, None)
