"""PRLDQN: SB3's DQN with exploration per subgoal (and Double DQN targets), for PRL envs.

Stock ``DQN`` trains on a PRL env unchanged; this subclass only replaces its one global
ε schedule by :class:`~sb3_prl.learn.exploration.SubgoalExploration` when asked to, and
its max-over-target bootstrap by Double DQN's (van Hasselt et al. 2016) when asked to,
and its constant learning rate by a decay to a floor when asked to. Everything else
(buffers, save/load, callbacks) is SB3's own. Its per-step paths (the Polyak target
update, Double DQN's next values, greedy actions, the train/eval mode switches and the
weights clipped at each gradient step) make fewer calls than SB3's general ones, with
SB3's numbers and flags (tests/test_prldqn_shortcuts.py).
"""

from __future__ import annotations

import inspect
from collections import OrderedDict
from collections.abc import Mapping
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import DQN
from stable_baselines3.common.policies import BaseModel
from stable_baselines3.common.preprocessing import is_image_space
from stable_baselines3.common.torch_layers import CombinedExtractor, FlattenExtractor
from stable_baselines3.common.utils import ConstantSchedule, LinearSchedule
from stable_baselines3.dqn.policies import DQNPolicy
from torch.nn import functional as F

from sb3_prl.common import contract as keys
from sb3_prl.common.contract import SubgoalOutcome, attempt_outcome
from sb3_prl.learn.exploration import SubgoalExploration


class PRLDQN(DQN):
    """DQN whose ε is chosen per subgoal, from the desired goal in each observation.

    With ``subgoal_exploration=None`` and ``double_q=False`` it is SB3's DQN, step for
    step. With a ``subgoal_exploration``, DQN's own schedule (``exploration_fraction``
    and friends) is unused, each env's action is random with the ε of the subgoal it is
    attempting, and each subgoal's ε anneals by its own attempts and successes (read
    from ``info["subgoal_outcome"]``).
    ``rollout/exploration_rate`` then logs the mean ε over the envs' current subgoals.

    :param subgoal_exploration: a :class:`SubgoalExploration`, or the keyword
        arguments of one (YAML configs), or None.
    :param double_q: bootstrap with the target network's value of the online network's
        greedy action (Double DQN), not the target network's own max. The max of noisy
        estimates is biased upwards, and with subgoal-conditioned values that bias lets
        one subgoal's inflated values leak into the next through the bootstrap.
    :param learning_rate_decay: ``{"final": F, "fraction": X}``: the (constant)
        ``learning_rate`` decays linearly to F over the first fraction X of the run and
        stays at F, as SB3's ``LinearSchedule`` does. A config's way to a schedule that
        rl-zoo can read too (rl-zoo reads a learning rate as a number or ``lin_X`` only):
        a rate high while the agent first learns, lower once it must keep what it knows.
    :param kwargs: :class:`stable_baselines3.DQN`'s arguments.
    """

    def __init__(
        self,
        *args: Any,
        subgoal_exploration: SubgoalExploration | dict[str, Any] | None = None,
        double_q: bool = False,
        learning_rate_decay: Mapping[str, float] | None = None,
        **kwargs: Any,
    ) -> None:
        self.double_q = double_q
        self.learning_rate_decay = dict(learning_rate_decay or {}) or None
        if self.learning_rate_decay is not None:
            if len(args) > 2:  # DQN(policy, env, learning_rate, ...)
                raise TypeError("learning_rate_decay needs learning_rate as a keyword")
            rate = kwargs.get("learning_rate", _DQN_DEFAULT_RATE)
            kwargs["learning_rate"] = _decayed(rate, self.learning_rate_decay)
        if isinstance(subgoal_exploration, dict):
            subgoal_exploration = SubgoalExploration(**subgoal_exploration)
        self.subgoal_exploration = subgoal_exploration
        self._networks: _Networks | None = None  # see _listed
        super().__init__(*args, **kwargs)
        if subgoal_exploration is not None:
            space = self.observation_space
            if not isinstance(space, spaces.Dict) or keys.DESIRED_GOAL not in space.spaces:
                raise ValueError(
                    "subgoal_exploration needs Dict observations with a 'desired_goal' "
                    f"(a PRL-wrapped env), got {space}"
                )

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        if self.subgoal_exploration is None:
            return super().predict(observation, state, episode_start, deterministic)
        if deterministic:
            return self._greedy(observation, state, episode_start)
        assert isinstance(observation, dict)
        goals = np.asarray(observation[keys.DESIRED_GOAL])
        eps = self.subgoal_exploration.epsilons(goals)
        self.exploration_rate = float(eps.mean())
        explore = np.random.rand(len(eps)) < eps
        if goals.ndim == 1:  # one observation, not a batch
            if explore[0]:  # as DQN.predict: no forward pass for a random action
                return np.array(self.action_space.sample()), state
            return self.policy.predict(observation, state, episode_start, True)
        if explore.all():
            return np.array([self.action_space.sample() for _ in explore]), state
        action, state = self._greedy(observation, state, episode_start)
        for i in np.flatnonzero(explore):
            action[i] = self.action_space.sample()
        return action, state

    def _greedy(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None,
        episode_start: np.ndarray | None,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """The greedy actions of a batch of vector Dict observations, as
        ``policy.predict(..., deterministic=True)`` gives them, with less around the
        forward pass.

        SB3's ``predict`` deep-copies the Dict, checks each key and walks every module
        to set eval mode, at every step: on the Montezuma PRL env it took 83 µs a call
        around a 36 µs forward pass (40 µs here), and with ε at its 1% floor nearly
        every step calls it. Here each array is copied once into a tensor, and eval mode
        is set through the modules listed once (:meth:`_set_training_mode`). Anything else (one
        unbatched observation, images, a key missing) takes SB3's path, which also says
        what is wrong.
        """
        tensors = self._batch_tensors(observation)
        if tensors is None:
            return self.policy.predict(observation, state, episode_start, True)
        self._set_training_mode(False)
        with th.no_grad():
            q_values = self.q_net(tensors)
        return q_values.argmax(dim=1).cpu().numpy(), state

    def _batch_tensors(self, observation: Any) -> dict[str, th.Tensor] | None:
        """Tensors of a batch of vector Dict observations, or None for SB3's path."""
        space = self.observation_space
        if not isinstance(observation, dict) or not isinstance(space, spaces.Dict):
            return None
        if observation.keys() != space.spaces.keys():
            return None
        tensors = {}
        for key, value in observation.items():
            sub = space.spaces[key]
            if (
                not isinstance(value, np.ndarray)
                or not isinstance(sub, spaces.Box)
                or is_image_space(sub)
                or value.shape[1:] != sub.shape
                or value.ndim != len(sub.shape) + 1
            ):
                return None
            # a copy, as SB3's: any strides, read-only arrays, no memory shared
            tensors[key] = th.as_tensor(np.array(value), device=self.policy.device)
        return tensors

    def _update_info_buffer(
        self, infos: list[dict[str, Any]], dones: np.ndarray | None = None
    ) -> None:
        super()._update_info_buffer(infos, dones)
        if self.subgoal_exploration is None or not isinstance(self._last_obs, dict):
            return
        # _last_obs is still the observation the action was taken in: its desired goal is
        # the subgoal of the attempt that this step may have ended.
        goals = self._last_obs[keys.DESIRED_GOAL]
        for i, info in enumerate(infos):
            outcome = attempt_outcome(info)
            if outcome is not None:
                name = str(info.get(keys.SUBGOAL, ""))
                achieved = outcome is SubgoalOutcome.ACHIEVED
                eps = self.subgoal_exploration.record(goals[i], achieved, name)
                self.logger.record(f"subgoal_eps/{name}", eps)

    def _store_transition(
        self,
        replay_buffer: Any,
        buffer_action: np.ndarray,
        new_obs: np.ndarray | dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """SB3's ``_store_transition``, with a Dict observation copied array by array.

        SB3 deep-copies the new observation only so that the terminal observations of
        ended episodes can be written into the copy without touching ``new_obs``. For
        a ``dict`` (DummyVecEnv's is an ``OrderedDict``) of arrays, a copy of each
        array is the same copy without ``deepcopy``'s dispatch
        (benchmarks/bench_update_overheads.py times both). Anything else (a Box,
        VecNormalize, a dict that holds more than arrays) takes SB3's path.
        """
        if (
            self._vec_normalize_env is not None
            or not isinstance(new_obs, dict)
            or type(new_obs) not in (dict, OrderedDict)
            or not all(type(value) is np.ndarray for value in new_obs.values())
        ):
            super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
            return
        self._last_original_obs = self._last_obs
        next_obs = type(new_obs)([(key, value.copy()) for key, value in new_obs.items()])
        for i, done in enumerate(dones):
            terminal = infos[i].get("terminal_observation")
            if done and terminal is not None:
                for key, value in next_obs.items():
                    value[i] = terminal[key]
        replay_buffer.add(self._last_original_obs, next_obs, buffer_action, reward, dones, infos)
        self._last_obs = new_obs

    def _on_step(self) -> None:
        """DQN's ``_on_step``: the target update, then the ε schedule or ε per subgoal.

        The target update is SB3's ``polyak_update`` arithmetic to the bit (scale by
        1 - τ, add τ times the online weights), done by one ``torch._foreach`` call per
        operation over all the weights: with Polyak updates at every gradient step, as
        the Montezuma recipe has, SB3's loop over the tensors one by one cost 54 µs an
        update, the fused calls 23 (benchmarks/bench_throughput.py).
        """
        self._n_calls += 1
        if self._n_calls % max(self.target_update_interval // self.n_envs, 1) == 0:
            networks = self._listed()
            _polyak_update(networks.online_weights, networks.target_weights, self.tau)
            _polyak_update(self.batch_norm_stats, self.batch_norm_stats_target, 1.0)
        if self.subgoal_exploration is None:
            self.exploration_rate = self.exploration_schedule(self._current_progress_remaining)
        # else: set by predict, from the subgoals; DQN's schedule must not overwrite it
        self.logger.record("rollout/exploration_rate", self.exploration_rate)

    def _listed(self) -> _Networks:
        """The online and target networks' weights, listed once (walking the modules at
        every update costs as much as the update itself), and listed again if either
        network is replaced, as loading does."""
        networks = self._networks
        if (
            networks is None
            or networks.policy is not self.policy
            or networks.optimizer is not self.policy.optimizer
            or networks.online is not self.q_net
            or networks.target is not self.q_net_target
        ):
            networks = self._networks = _Networks(self.policy, self.q_net, self.q_net_target)
        return networks

    def _set_training_mode(self, mode: bool) -> None:
        """``policy.set_training_mode(mode)``: the same flags, set on the modules listed
        once. SB3's walks the network's modules recursively at each call, 23 µs, and
        the policy switches mode twice per gradient step (train, then predict's eval).
        A module with its own ``train`` (or a policy or network with its own
        ``set_training_mode``) takes SB3's call, which runs it."""
        modules = self._listed().modes
        if modules is None:
            self.policy.set_training_mode(mode)
            return
        for module in modules:
            # what nn.Module.train sets: "training" is never a parameter, buffer or
            # submodule, so Module.__setattr__ would write the instance dict too
            module.__dict__["training"] = mode

    def _create_aliases(self) -> None:
        super()._create_aliases()
        self._networks = None  # new networks: list their weights anew

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_networks"]

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        """SB3's DQN update; with ``double_q`` the bootstrap is Double DQN's."""
        if not self.double_q:
            super().train(gradient_steps, batch_size)
            return
        self._set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        weights = self._listed().policy_weights  # policy.parameters(), listed once
        losses = []
        for _ in range(gradient_steps):
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            discounts = getattr(data, "discounts", None)  # SB3 >= 2.7: n-step discounts
            discounts = self.gamma if discounts is None else discounts
            with th.no_grad():
                online_next, target_next = self._next_values(data.next_observations)
                greedy = online_next.argmax(dim=1, keepdim=True)
                next_q = th.gather(target_next, 1, greedy)
                target = data.rewards + (1 - data.dones) * discounts * next_q
            current = th.gather(self.q_net(data.observations), 1, data.actions.long())
            loss = F.smooth_l1_loss(current, target)
            losses.append(loss.item())
            self.policy.optimizer.zero_grad()
            loss.backward()
            th.nn.utils.clip_grad_norm_(weights, self.max_grad_norm)
            self.policy.optimizer.step()
        self._n_updates += gradient_steps
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", float(np.mean(losses)))

    def _next_values(self, next_obs: Any) -> tuple[th.Tensor, th.Tensor]:
        """The online and the target network's values of the next observations; their
        features computed once where both extractors only reshape (see _Networks)."""
        networks = self._listed()
        online, target = networks.online, networks.target
        if networks.same_features:
            features = online.extract_features(next_obs, online.features_extractor)
            return online.q_net(features), target.q_net(features)
        return online(next_obs), target(next_obs)


class _Networks:
    """What PRLDQN's shortcuts read of its two Q-networks, found once.

    ``same_features``: both features extractors are made only of SB3's and torch's
    pure reshaping modules (``CombinedExtractor`` and ``FlattenExtractor`` on vector
    observations), so their output depends on the observation alone and one pass
    serves both networks. Having no weights is not enough: the target network stays in
    eval mode while the online one trains, so a ``Dropout`` would differ.


    ``modes``: the modules whose ``training`` flag ``policy.set_training_mode`` sets
    (SB3's DQN policy's sets the online network's, recursively, then its own), or None
    where one of them has its own ``train`` or ``set_training_mode`` to run, or keeps
    its flag elsewhere (a TorchScript module's is on its C++ side).

    Found once per policy, networks and optimizer: a layer swapped into a network in
    place, without a new optimizer, is not seen (nor by the target update's lists).
    """

    def __init__(self, policy: Any, online: Any, target: Any) -> None:
        self.policy, self.online, self.target = policy, online, target
        self.optimizer = policy.optimizer
        self.policy_weights: list[th.Tensor] = list(policy.parameters())
        self.online_weights: list[th.Tensor] = list(online.parameters())
        self.target_weights: list[th.Tensor] = list(target.parameters())
        self.same_features = _pure(online.features_extractor) and _pure(target.features_extractor)
        modules = [*online.modules(), policy]
        plain = (
            type(policy).set_training_mode is DQNPolicy.set_training_mode
            and type(online).set_training_mode is BaseModel.set_training_mode
            and all(_plain_flag(module) for module in modules)
        )
        self.modes: list[th.nn.Module] | None = modules if plain else None


def _plain_flag(module: th.nn.Module) -> bool:
    """Whether ``module.train(mode)`` only writes ``training`` into the instance dict."""
    kind = type(module)
    return (
        kind.train is th.nn.Module.train
        and kind.__setattr__ is th.nn.Module.__setattr__
        and "training" not in dir(kind)
    )


def _polyak_update(params: list[th.Tensor], targets: list[th.Tensor], tau: float) -> None:
    """SB3's ``polyak_update`` (``target = target * (1 - tau) + tau * param``, in that
    order, so the result is the same to the bit) in two calls over all the tensors."""
    if len(params) != len(targets):
        raise ValueError(f"{len(params)} tensors to average into {len(targets)}")
    if not targets:
        return
    with th.no_grad():  # on .data, as SB3: no version bump, no autograd bookkeeping
        data = [target.data for target in targets]
        th._foreach_mul_(data, 1 - tau)
        th._foreach_add_(data, [param.data for param in params], alpha=tau)


_PURE_MODULES = (
    CombinedExtractor,
    FlattenExtractor,
    th.nn.ModuleDict,
    th.nn.Flatten,
    th.nn.Identity,
)


def _pure(module: th.nn.Module) -> bool:
    """Made only of modules whose output is their input reshaped, in any mode."""
    return all(type(part) in _PURE_MODULES for part in module.modules())


_DQN_DEFAULT_RATE = inspect.signature(DQN.__init__).parameters["learning_rate"].default


def _decayed(rate: Any, decay: Mapping[str, Any]) -> LinearSchedule:
    """``rate`` (a number, or rl-zoo's ``ConstantSchedule`` of one) decayed as ``decay``
    says; a clear error for anything else."""
    if set(decay) != {"final", "fraction"}:
        raise ValueError(f"learning_rate_decay={dict(decay)}: give exactly 'final' and 'fraction'")
    start = rate.val if isinstance(rate, ConstantSchedule) else rate
    if isinstance(start, bool) or not isinstance(start, (int, float)):
        raise ValueError(
            f"learning_rate_decay needs a constant learning_rate to decay, got {rate!r}"
        )
    final, fraction = decay["final"], decay["fraction"]
    if not (isinstance(final, (int, float)) and 0 < final <= start):
        raise ValueError(f"learning_rate_decay final={final!r}: a rate in (0, {start}]")
    if not (isinstance(fraction, (int, float)) and 0 < fraction <= 1):
        raise ValueError(f"learning_rate_decay fraction={fraction!r}: a fraction in (0, 1]")
    return LinearSchedule(float(start), float(final), float(fraction))
