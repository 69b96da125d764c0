"""PRLDQN's shortcuts: SB3's numbers, in fewer calls.

The Montezuma recipe averages the target network at every gradient step (τ 0.005),
Double DQN reads the next observations through both networks, and the greedy action is
chosen at nearly every step; PRLDQN does each with fewer tensor calls than SB3's general
path (benchmarks/bench_throughput.py). These tests hold it to SB3's results to the bit.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch as th
from stable_baselines3 import DQN
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from sb3_prl.envs.keydoor import make_keydoor_prl_env
from sb3_prl.learn.dqn import PRLDQN


def polyak_run(algo: type[DQN], steps: int = 400, extractor: type | None = None) -> DQN:
    model = algo(
        "MultiInputPolicy",
        make_keydoor_prl_env(),
        learning_starts=50,
        target_update_interval=1,  # a Polyak average after every step
        tau=0.05,
        policy_kwargs={} if extractor is None else {"features_extractor_class": extractor},
        seed=0,
        device="cpu",
    )
    return model.learn(steps)


def weights_and_stats(model: DQN) -> list[th.Tensor]:
    return [*model.q_net_target.parameters(), *model.q_net_target.buffers()]


@pytest.mark.parametrize("extractor", [None, "BatchNormExtractor"])
def test_polyak_target_updates_are_sb3s_to_the_bit(extractor: str | None) -> None:
    """Weights, and batch norm's running statistics (copied at each update) too."""
    kind = None if extractor is None else BatchNormExtractor
    ours, theirs = polyak_run(PRLDQN, extractor=kind), polyak_run(DQN, extractor=kind)
    if kind is not None:
        assert ours.batch_norm_stats  # the statistics' update runs
    pairs = list(zip(weights_and_stats(ours), weights_and_stats(theirs), strict=True))
    assert pairs and all(th.equal(mine, sb3) for mine, sb3 in pairs)
    # and the target did move away from its start and trail the online network
    online = list(ours.q_net.parameters())
    assert not all(
        th.equal(a, b) for a, b in zip(online, ours.q_net_target.parameters(), strict=True)
    )


def test_the_target_update_follows_replaced_networks(tmp_path: Path) -> None:
    """A loaded model's weights are the ones averaged, not those listed before the load."""
    model = polyak_run(PRLDQN, steps=100)
    model.save(tmp_path / "model.zip")
    loaded = PRLDQN.load(tmp_path / "model.zip", env=make_keydoor_prl_env())
    assert loaded._networks is None  # the list is not saved
    loaded.learn(100)
    assert loaded._networks is not None
    assert loaded._listed().online_weights[0] is next(loaded.q_net.parameters())
    model.policy = loaded.policy
    model._create_aliases()  # as set_parameters or a new policy does: new networks
    networks = model._listed()
    assert networks.online_weights[0] is next(loaded.q_net.parameters())
    assert networks.target_weights[0] is next(loaded.q_net_target.parameters())


class BatchNormExtractor(BaseFeaturesExtractor):
    """Batch norm's running statistics: buffers that SB3 copies into the target."""

    def __init__(self, space: gym.spaces.Dict) -> None:
        size = sum(gym.spaces.flatdim(sub) for sub in space.spaces.values())
        super().__init__(space, features_dim=size)
        self.norm = th.nn.BatchNorm1d(size)

    def forward(self, obs: dict[str, th.Tensor]) -> th.Tensor:
        return self.norm(th.cat([obs[key] for key in sorted(obs)], dim=1))


class DropoutExtractor(BaseFeaturesExtractor):
    """No weights, yet not the same in both networks: the target stays in eval mode."""

    def __init__(self, space: gym.spaces.Dict) -> None:
        size = sum(gym.spaces.flatdim(sub) for sub in space.spaces.values())
        super().__init__(space, features_dim=size)
        self.dropout = th.nn.Dropout(0.5)

    def forward(self, obs: dict[str, th.Tensor]) -> th.Tensor:
        return self.dropout(th.cat([obs[key] for key in sorted(obs)], dim=1))


class LinearExtractor(BaseFeaturesExtractor):
    """A features extractor with weights: each network keeps its own."""

    def __init__(self, space: gym.spaces.Dict) -> None:
        size = sum(gym.spaces.flatdim(sub) for sub in space.spaces.values())
        super().__init__(space, features_dim=8)
        self.linear = th.nn.Linear(size, 8)

    def forward(self, obs: dict[str, th.Tensor]) -> th.Tensor:
        return self.linear(th.cat([obs[key] for key in sorted(obs)], dim=1))


@pytest.mark.parametrize("extractor", [None, LinearExtractor, DropoutExtractor])
def test_double_q_next_values_are_each_networks_own(extractor: type | None) -> None:
    policy_kwargs = {} if extractor is None else {"features_extractor_class": extractor}
    model = PRLDQN(
        "MultiInputPolicy",
        make_keydoor_prl_env(),
        double_q=True,
        learning_starts=0,
        policy_kwargs=policy_kwargs,
        seed=0,
        device="cpu",
    )
    model.learn(100)
    with th.no_grad():  # the two networks far apart, extractors included
        for weight in model.q_net_target.parameters():
            weight.add_(th.randn_like(weight))
    batch = model.replay_buffer.sample(16)  # type: ignore[union-attr]
    model.policy.set_training_mode(True)  # as in train(): the target stays in eval mode
    with th.no_grad():
        th.manual_seed(1)  # a dropout draws the same masks in both runs
        online, target = model._next_values(batch.next_observations)
        th.manual_seed(1)
        assert th.equal(online, model.q_net(batch.next_observations))
        assert th.equal(target, model.q_net_target(batch.next_observations))


def exploring_model() -> PRLDQN:
    model = PRLDQN(
        "MultiInputPolicy",
        make_keydoor_prl_env(),
        subgoal_exploration={"final_eps": 0.0, "anneal_attempts": 1},
        learning_starts=0,
        seed=0,
        device="cpu",
    )
    return model.learn(200)


def test_greedy_actions_are_the_policys_own() -> None:
    model = exploring_model()
    batch = model.replay_buffer.sample(64).observations  # type: ignore[union-attr]
    assert isinstance(batch, dict)
    observations = {key: value.numpy() for key, value in batch.items()}
    model.policy.set_training_mode(True)  # as after a gradient step
    ours, _ = model.predict(observations, deterministic=True)
    assert not model.policy.training  # eval mode set, as SB3's predict does
    theirs, _ = model.policy.predict(observations, deterministic=True)
    assert ours.shape == theirs.shape == (64,) and np.array_equal(ours, theirs)
    assert len(set(ours.tolist())) > 1  # a batch with more than one greedy action
    with th.no_grad():
        q_values = model.q_net(batch)
    assert np.array_equal(ours, q_values.argmax(dim=1).numpy())


def test_greedy_actions_of_any_array_and_after_any_mode_switch() -> None:
    """Reversed, read-only arrays as SB3 takes them; eval mode on the network itself."""
    model = exploring_model()
    batch = model.replay_buffer.sample(8).observations  # type: ignore[union-attr]
    assert isinstance(batch, dict)
    reversed_ = {key: value.numpy()[::-1] for key, value in batch.items()}
    for array in reversed_.values():
        array.flags.writeable = False
    expected, _ = model.policy.predict(reversed_, deterministic=True)
    model.q_net.train()  # the network in train mode, the policy's own flag not
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # torch warns of read-only arrays it shares
        ours, _ = model.predict(reversed_, deterministic=True)
    assert not model.q_net.training and np.array_equal(ours, expected)


def test_one_unbatched_observation_takes_sb3s_path() -> None:
    model = exploring_model()
    obs, _ = make_keydoor_prl_env().reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == () and action == model.policy.predict(obs, deterministic=True)[0]
    broken = {key: value for key, value in obs.items() if key != "desired_goal"}
    with pytest.raises(KeyError):  # SB3's path says what is missing
        model.predict({key: value[None] for key, value in broken.items()}, deterministic=True)


def module_flags(model: DQN) -> list[bool]:
    return [module.training for module in model.policy.modules()]


@pytest.mark.parametrize("mode", [True, False])
def test_training_mode_sets_the_flags_sb3s_call_sets(mode: bool) -> None:
    """From any mixture of flags: the online network's modules and the policy's own
    flag, not the target network's (which SB3 leaves in eval mode)."""
    model = exploring_model()
    modules = list(model.policy.modules())
    start = [index % 3 == 0 for index in range(len(modules))]  # mixed, target's included

    def flags_after(switch: Any) -> list[bool]:
        for module, flag in zip(modules, start, strict=True):
            module.training = flag
        switch(mode)
        return module_flags(model)

    assert model._listed().modes is not None  # the listed path, not SB3's call
    theirs = flags_after(model.policy.set_training_mode)
    ours = flags_after(model._set_training_mode)
    assert ours == theirs and ours != start
    assert {module.training for module in model.q_net.modules()} == {mode}


class CountingExtractor(BaseFeaturesExtractor):
    """A module with its own ``train``: it must run at each mode switch."""

    switches = 0

    def __init__(self, space: gym.spaces.Dict) -> None:
        size = sum(gym.spaces.flatdim(sub) for sub in space.spaces.values())
        super().__init__(space, features_dim=size)

    def forward(self, obs: dict[str, th.Tensor]) -> th.Tensor:
        return th.cat([obs[key] for key in sorted(obs)], dim=1)

    def train(self, mode: bool = True) -> CountingExtractor:
        CountingExtractor.switches += 1
        return super().train(mode)


def test_a_module_with_its_own_train_gets_sb3s_call() -> None:
    model = PRLDQN(
        "MultiInputPolicy",
        make_keydoor_prl_env(),
        double_q=True,
        learning_starts=0,
        policy_kwargs={"features_extractor_class": CountingExtractor},
        seed=0,
        device="cpu",
    )
    assert model._listed().modes is None
    before = CountingExtractor.switches
    model._set_training_mode(False)
    assert CountingExtractor.switches == before + 1 and not model.q_net.training


def test_the_clipped_weights_are_the_policys_and_follow_a_new_policy(tmp_path: Path) -> None:
    model = PRLDQN("MultiInputPolicy", make_keydoor_prl_env(), double_q=True, seed=0)
    listed = model._listed().policy_weights
    assert [id(w) for w in listed] == [id(w) for w in model.policy.parameters()]
    model.save(tmp_path / "model.zip")
    loaded = PRLDQN.load(tmp_path / "model.zip", env=make_keydoor_prl_env())
    model.policy = loaded.policy  # a new policy, its networks not yet aliased
    assert [id(w) for w in model._listed().policy_weights] == [
        id(w) for w in loaded.policy.parameters()
    ]


class ScriptedDropoutExtractor(BaseFeaturesExtractor):
    """A TorchScript module keeps its mode on its C++ side, not in the instance dict."""

    def __init__(self, space: gym.spaces.Dict) -> None:
        size = sum(gym.spaces.flatdim(sub) for sub in space.spaces.values())
        super().__init__(space, features_dim=size)
        self.dropout = th.jit.script(th.nn.Dropout(0.5))

    def forward(self, obs: dict[str, th.Tensor]) -> th.Tensor:
        return self.dropout(th.cat([obs[key] for key in sorted(obs)], dim=1))


@pytest.mark.filterwarnings("ignore:`torch.jit.script` is deprecated")
def test_a_scripted_module_is_switched_by_its_own_train() -> None:
    model = PRLDQN(
        "MultiInputPolicy",
        make_keydoor_prl_env(),
        policy_kwargs={"features_extractor_class": ScriptedDropoutExtractor},
        seed=0,
        device="cpu",
    )
    assert model._listed().modes is None
    model._set_training_mode(False)
    features = th.ones(1, model.q_net.features_extractor.features_dim)
    assert th.equal(model.q_net.features_extractor.dropout(features), features)  # eval: no drop


# ------------------------------------------------------------------- storing a transition
def stored(algo: type[DQN], n_envs: int) -> dict[str, np.ndarray]:
    """A short run's replay buffer, over many ended episodes of each env."""
    env = make_vec_env(lambda: make_keydoor_prl_env(max_steps=12), n_envs=n_envs, seed=0)
    model = algo("MultiInputPolicy", env, learning_starts=10_000, seed=0, device="cpu")
    model.learn(300)
    buffer = model.replay_buffer
    arrays = {f"obs/{k}": v for k, v in buffer.observations.items()}  # type: ignore[union-attr]
    arrays |= {f"next/{k}": v for k, v in buffer.next_observations.items()}  # type: ignore[union-attr]
    arrays |= {"actions": buffer.actions, "dones": buffer.dones, "timeouts": buffer.timeouts}  # type: ignore[union-attr]
    return {key: array[: buffer.pos].copy() for key, array in arrays.items()}  # type: ignore[union-attr]


@pytest.mark.parametrize("n_envs", [1, 2])
def test_stored_transitions_are_sb3s_terminal_observations_included(n_envs: int) -> None:
    sb3s, ours = stored(DQN, n_envs), stored(PRLDQN, n_envs)
    assert sb3s["dones"].sum() >= 10  # episodes ended: their terminal observations were stored
    # A row after an ended episode holds the reset observation: had the terminal one
    # been written into the new observation itself, that row would differ from SB3's.
    for key, array in sb3s.items():
        np.testing.assert_array_equal(ours[key], array, err_msg=key)
