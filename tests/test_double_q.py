"""PRLDQN(double_q=True): the bootstrap is the target net's value of the online net's argmax."""

from __future__ import annotations

import torch as th
from torch.nn import functional as F

from sb3_prl.envs.keydoor import make_keydoor_prl_env
from sb3_prl.learn.dqn import PRLDQN


def one_update_loss(model: PRLDQN) -> tuple[float, float, float]:
    """The logged loss of one update, and the losses of both bootstraps on its minibatch."""
    batch = model.replay_buffer.sample(32)
    model.replay_buffer.sample = lambda *args, **kwargs: batch  # the same minibatch
    with th.no_grad():
        current = th.gather(model.q_net(batch.observations), 1, batch.actions.long())
        target_q = model.q_net_target(batch.next_observations)
        online_q = model.q_net(batch.next_observations)
        double = th.gather(target_q, 1, online_q.argmax(dim=1, keepdim=True))
        plain = target_q.max(dim=1, keepdim=True).values
        bootstrap = (1 - batch.dones) * model.gamma

        def loss(next_q: th.Tensor) -> float:
            return F.smooth_l1_loss(current, batch.rewards + bootstrap * next_q).item()

        expected_double, expected_plain = loss(double), loss(plain)
    model.train(gradient_steps=1, batch_size=32)
    return model.logger.name_to_value["train/loss"], expected_double, expected_plain


def trained(double_q: bool) -> PRLDQN:
    model = PRLDQN(
        "MultiInputPolicy",
        make_keydoor_prl_env(),
        double_q=double_q,
        learning_starts=0,
        target_update_interval=10**6,  # the target net stays apart from the online net
        seed=0,
        device="cpu",
    )
    model.learn(300)
    th.manual_seed(0)
    with th.no_grad():  # a target net far from the online one, as early in training
        for weight in model.q_net_target.parameters():
            weight.add_(th.randn_like(weight))
    return model


def test_double_q_bootstraps_with_the_online_argmax() -> None:
    logged, double, plain = one_update_loss(trained(double_q=True))
    assert abs(double - plain) > 1e-6  # the two rules disagree on this minibatch
    assert abs(logged - double) < 1e-6


def test_without_double_q_it_is_sb3s_update() -> None:
    logged, double, plain = one_update_loss(trained(double_q=False))
    assert abs(logged - plain) < 1e-6
    assert abs(logged - double) > 1e-6


def test_advantage_learning_lowers_each_target_by_alpha_times_the_action_gap() -> None:
    """PRLDQN(advantage_learning=alpha): Bellemare et al.'s operator, on SB3's update."""
    model = trained(double_q=False)
    model.advantage_learning = 0.5
    batch = model.replay_buffer.sample(32)
    model.replay_buffer.sample = lambda *args, **kwargs: batch  # the same minibatch
    with th.no_grad():
        current = th.gather(model.q_net(batch.observations), 1, batch.actions.long())
        next_q = model.q_net_target(batch.next_observations).max(dim=1, keepdim=True).values
        plain = batch.rewards + (1 - batch.dones) * model.gamma * next_q
        here = model.q_net_target(batch.observations)
        gap = here.max(dim=1, keepdim=True).values - th.gather(here, 1, batch.actions.long())
        assert (gap > 1e-3).any()  # some taken actions are not the target net's best
        expected = F.smooth_l1_loss(current, plain - 0.5 * gap).item()
        unchanged = F.smooth_l1_loss(current, plain).item()
    model.train(gradient_steps=1, batch_size=32)
    logged = model.logger.name_to_value["train/loss"]
    assert abs(logged - expected) < 1e-6 and abs(logged - unchanged) > 1e-6


def test_advantage_learning_outside_zero_to_one_is_refused() -> None:
    import pytest

    with pytest.raises(ValueError, match=r"advantage_learning must be in \[0, 1\), got 1.5"):
        PRLDQN("MultiInputPolicy", make_keydoor_prl_env(), advantage_learning=1.5)
