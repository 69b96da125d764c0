"""PRLDQN's one shortcut: ``_greedy`` gives SB3's greedy actions, in fewer calls.

With ε at its floor nearly every step asks for the greedy action, and SB3's ``predict``
deep-copies the Dict and walks every module to set eval mode each time. The shortcut is
kept because it is measured at more than 2% of a Montezuma run
(benchmarks/speed/bench_prldqn_shortcuts.py); these tests hold it to SB3's actions.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch as th

from sb3_prl.envs.keydoor import make_keydoor_prl_env
from sb3_prl.learn.dqn import PRLDQN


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
