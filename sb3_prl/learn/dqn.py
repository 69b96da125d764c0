"""PRLDQN: SB3's DQN with exploration per subgoal and Double DQN targets, for PRL envs.

Stock ``DQN`` trains on a PRL env unchanged. This subclass changes three things, each
only when asked to: its one global ε schedule becomes
:class:`~sb3_prl.learn.exploration.SubgoalExploration` (an ε per subgoal, read from
the desired goal in ``predict`` and annealed by the attempts that the info buffer
sees end); its max-over-target bootstrap becomes Double DQN's
(`van Hasselt et al. 2016 <https://arxiv.org/abs/1509.06461>`_); and its constant
learning rate decays to a floor. Everything else (buffers, save/load, callbacks,
the target update) is SB3's own, called the way SB3 calls it. The PRL wrapper's own
options may be hyperparameters too (``prl_options``), as rl-zoo's sweeps sample them.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from typing import Any, TypeVar

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import DQN
from stable_baselines3.common.preprocessing import is_image_space
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback
from stable_baselines3.common.utils import ConstantSchedule, LinearSchedule
from torch.nn import functional as F

from sb3_prl.common import contract as keys
from sb3_prl.common.contract import SubgoalOutcome, attempt_outcome
from sb3_prl.common.errors import ConfigError
from sb3_prl.core.wrapper import PlannerGuidedWrapper, find_prl_wrapper
from sb3_prl.learn.exploration import SubgoalExploration

PRL_OPTIONS = tuple(inspect.signature(PlannerGuidedWrapper.configure).parameters)[1:]
"""The PRL wrapper's options that may be hyperparameters: ``configure``'s keywords."""
SelfPRLDQN = TypeVar("SelfPRLDQN", bound="PRLDQN")


def configure_prl(env: Any, options: Mapping[str, Any]) -> None:
    """Set PRL options on the PlannerGuidedWrapper of every env of a VecEnv (or of one env).

    :raises ConfigError: for an unknown option, or an env without a PRL wrapper.
    """
    unknown = sorted(set(options) - set(PRL_OPTIONS))
    if unknown:
        raise ConfigError(f"unknown PRL options {unknown}; known: {sorted(PRL_OPTIONS)}")
    if not options:
        return
    while hasattr(env, "venv"):  # VecEnv wrappers (VecTransposeImage, ...)
        env = env.venv
    if not hasattr(env, "envs") and hasattr(env, "env_method"):  # SubprocVecEnv
        # Its envs live in other processes: ask them (a missing wrapper would otherwise
        # end a worker with an AttributeError and the main process with an EOFError).
        wrapped = env.env_is_wrapped(PlannerGuidedWrapper)
        if not all(wrapped):
            raise ConfigError(
                f"prl_options need a PlannerGuidedWrapper in every env of the "
                f"{type(env).__name__}; env(s) {[i for i, w in enumerate(wrapped) if not w]} "
                "have none"
            )
        env.env_method("configure", **options)
        return
    for sub in getattr(env, "envs", [env]):
        prl = find_prl_wrapper(sub)
        if prl is None:
            raise ConfigError(f"prl_options need a PlannerGuidedWrapper in the env, got {sub}")
        prl.configure(**options)


class PRLDQN(DQN):
    """DQN whose ε is chosen per subgoal, from the desired goal in each observation.

    With ``subgoal_exploration=None``, ``double_q=False`` and ``advantage_learning=0``
    it is SB3's DQN, step for step. With a ``subgoal_exploration``, DQN's own schedule
    (``exploration_fraction`` and friends) is unused, each env's action is random with
    the ε of the subgoal it is attempting, and each subgoal's ε anneals by its own
    attempts and successes (read from ``info["subgoal_outcome"]``).
    ``rollout/exploration_rate`` then logs the mean ε over the envs' current subgoals.

    :param subgoal_exploration: a :class:`SubgoalExploration`, or the keyword
        arguments of one (YAML configs), or None.
    :param double_q: bootstrap with the target network's value of the online network's
        greedy action (Double DQN), not the target network's own max. The max of noisy
        estimates is biased upwards, and with subgoal-conditioned values that bias lets
        one subgoal's inflated values leak into the next through the bootstrap.
    :param advantage_learning: alpha of the advantage-learning operator (Bellemare et
        al., "Increasing the Action Gap", AAAI 2016): the target of ``Q(s, a)`` is
        lowered by ``alpha (max_b Q'(s, b) - Q'(s, a))`` (``Q'`` the target network), so
        every action but the best is pushed further below it. Far from a subgoal,
        gamma^d leaves the best action barely above a no-op (a turn back, a pickup of
        nothing), by less than the network's error, and a greedy policy loops on it;
        0 (default): DQN's target.
    :param learning_rate_decay: ``{"final": F, "fraction": X}``: the (constant)
        ``learning_rate`` decays linearly to F over the first fraction X of the run and
        stays at F, as SB3's ``LinearSchedule`` does. A config's way to a schedule that
        rl-zoo can read too (rl-zoo reads a learning rate as a number or ``lin_X`` only):
        a rate high while the agent first learns, lower once it must keep what it knows.
    :param prl_options: the PRL wrapper's options as hyperparameters (:data:`PRL_OPTIONS`,
        see :meth:`PlannerGuidedWrapper.configure`): rl-zoo passes what a sweep samples to
        the algorithm, not to the env, so they are set here on the model's env (at
        construction, at ``load`` and at ``set_env``) and, at ``learn``, on the env of any
        ``EvalCallback`` (where rl-zoo's trials score games); an env a callback makes later
        takes them with :func:`configure_prl`.
    :param kwargs: :class:`stable_baselines3.DQN`'s arguments.
    """

    def __init__(
        self,
        *args: Any,
        subgoal_exploration: SubgoalExploration | dict[str, Any] | None = None,
        double_q: bool = False,
        advantage_learning: float = 0.0,
        learning_rate_decay: Mapping[str, float] | None = None,
        prl_options: Mapping[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        if not 0.0 <= advantage_learning < 1.0:
            raise ValueError(f"advantage_learning must be in [0, 1), got {advantage_learning}")
        self.double_q = double_q
        self.advantage_learning = float(advantage_learning)
        self.prl_options = dict(prl_options or {})
        self.learning_rate_decay = dict(learning_rate_decay or {}) or None
        if self.learning_rate_decay is not None:
            if len(args) > 2:  # DQN(policy, env, learning_rate, ...)
                raise TypeError("learning_rate_decay needs learning_rate as a keyword")
            rate = kwargs.get("learning_rate", _DQN_DEFAULT_RATE)
            kwargs["learning_rate"] = decayed_learning_rate(rate, self.learning_rate_decay)
        if isinstance(subgoal_exploration, dict):
            subgoal_exploration = SubgoalExploration(**subgoal_exploration)
        self.subgoal_exploration = subgoal_exploration
        super().__init__(*args, **kwargs)
        if subgoal_exploration is not None:
            space = self.observation_space
            if not isinstance(space, spaces.Dict) or keys.DESIRED_GOAL not in space.spaces:
                raise ValueError(
                    "subgoal_exploration needs Dict observations with a 'desired_goal' "
                    f"(a PRL-wrapped env), got {space}"
                )

    def _setup_model(self) -> None:
        """DQN's setup, then ``prl_options`` set on the env: a new model's, and a loaded
        one's (SB3's ``load`` restores the saved options before it calls this)."""
        super()._setup_model()
        if self.env is not None:
            configure_prl(self.env, self.prl_options)

    def set_env(self, env: GymEnv, force_reset: bool = True) -> None:
        """SB3's ``set_env``, with ``prl_options`` set on the new env."""
        super().set_env(env, force_reset)
        assert self.env is not None
        configure_prl(self.env, self.prl_options)

    def learn(
        self: SelfPRLDQN,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "DQN",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfPRLDQN:
        """DQN's ``learn``, with ``prl_options`` set on every ``EvalCallback``'s env first."""
        pending: list[Any] = [callback]
        while self.prl_options and pending:
            item = pending.pop()
            if isinstance(item, (list, tuple)):
                pending.extend(item)
            elif item is not None:
                pending.extend(getattr(item, "callbacks", []))
                if getattr(item, "eval_env", None) is not None:
                    configure_prl(item.eval_env, self.prl_options)
        return super().learn(
            total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar
        )

    def predict(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """DQN's ``predict``; with a ``subgoal_exploration``, each env's action is random
        with the ε of the subgoal in its observation's desired goal."""
        if self.subgoal_exploration is None:
            return super().predict(observation, state, episode_start, deterministic)
        if deterministic:
            return self._greedy(observation, state, episode_start)
        assert isinstance(observation, dict)
        goals = np.asarray(observation[keys.DESIRED_GOAL])
        eps = self.subgoal_exploration.epsilons(goals)
        self.exploration_rate = float(eps.mean())
        explore = np.random.rand(len(eps)) < eps
        if explore.all():  # as DQN.predict: no forward pass for random actions only
            if goals.ndim == 1:  # one observation, not a batch
                return np.array(self.action_space.sample()), state
            return np.array([self.action_space.sample() for _ in explore]), state
        action, state = self._greedy(observation, state, episode_start)
        for i in np.flatnonzero(explore):
            action[i] = self.action_space.sample()
        return action, state

    def _update_info_buffer(
        self, infos: list[dict[str, Any]], dones: np.ndarray | None = None
    ) -> None:
        """SB3's episode records, then each ended subgoal attempt counted for its ε."""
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

    def _on_step(self) -> None:
        """DQN's target update; with a ``subgoal_exploration``, ε stays the one
        ``predict`` set from the subgoals, not DQN's schedule."""
        rate = self.exploration_rate
        super()._on_step()
        if self.subgoal_exploration is not None:
            self.exploration_rate = rate
            self.logger.record("rollout/exploration_rate", rate)

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        # Switch to train mode (this affects batch norm / dropout)
        self.policy.set_training_mode(True)
        # Update learning rate according to schedule
        self._update_learning_rate(self.policy.optimizer)

        losses = []
        for _ in range(gradient_steps):
            # Sample replay buffer
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            # For n-step replay, discount factor is gamma**n_steps (when no early termination)
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma

            with th.no_grad():
                # Compute the next Q-values using the target network
                next_q_values = self.q_net_target(replay_data.next_observations)
                if self.double_q:
                    # Double DQN: the online network picks the next action, the target
                    # network values it
                    next_actions = self.q_net(replay_data.next_observations).argmax(
                        dim=1, keepdim=True
                    )
                    next_q_values = th.gather(next_q_values, dim=1, index=next_actions)
                else:
                    # Follow greedy policy: use the one with the highest value
                    next_q_values, _ = next_q_values.max(dim=1)
                    # Avoid potential broadcast issue
                    next_q_values = next_q_values.reshape(-1, 1)
                # 1-step TD target
                target_q_values = (
                    replay_data.rewards + (1 - replay_data.dones) * discounts * next_q_values
                )
                if self.advantage_learning:
                    # Advantage learning: minus alpha times the action's gap below the best
                    here = self.q_net_target(replay_data.observations)
                    taken = th.gather(here, dim=1, index=replay_data.actions.long())
                    gap = here.max(dim=1, keepdim=True)[0] - taken
                    target_q_values = target_q_values - self.advantage_learning * gap

            # Get current Q-values estimates
            current_q_values = self.q_net(replay_data.observations)

            # Retrieve the q-values for the actions from the replay buffer
            current_q_values = th.gather(current_q_values, dim=1, index=replay_data.actions.long())

            # Compute Huber loss (less sensitive to outliers)
            loss = F.smooth_l1_loss(current_q_values, target_q_values)
            losses.append(loss.item())

            # Optimize the policy
            self.policy.optimizer.zero_grad()
            loss.backward()
            # Clip gradient norm
            th.nn.utils.clip_grad_norm_(self.policy.parameters(), self.max_grad_norm)
            self.policy.optimizer.step()

        # Increase update counter
        self._n_updates += gradient_steps

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/loss", np.mean(losses))

    # ---------------------------------------------------------------------------------
    # The one shortcut around SB3's per-step paths, kept because it is measured at more
    # than 2% of a Montezuma run's wall time (benchmarks/speed/bench_prldqn_shortcuts.py,
    # benchmarks/results/prldqn_shortcuts.json); the greedy actions are policy.predict's.
    def _greedy(
        self,
        observation: np.ndarray | dict[str, np.ndarray],
        state: tuple[np.ndarray, ...] | None,
        episode_start: np.ndarray | None,
    ) -> tuple[np.ndarray, tuple[np.ndarray, ...] | None]:
        """``policy.predict(observation, deterministic=True)`` for a batch of vector Dict
        observations, with less around the forward pass.

        SB3's ``predict`` deep-copies the Dict, checks each key and walks every module to
        set eval mode at each call, and with ε at its floor nearly every step calls it.
        Here each array is copied once into a tensor, and eval mode is set (by SB3's call)
        only where a gradient step, or anything else, has left the policy or its network
        in train mode. Anything else (one unbatched observation, images, a key missing)
        takes SB3's path, which also says what is wrong.
        """
        space = self.observation_space
        sb3s = (observation, state, episode_start, True)
        if not isinstance(observation, dict) or not isinstance(space, spaces.Dict):
            return self.policy.predict(*sb3s)
        if observation.keys() != space.spaces.keys():
            return self.policy.predict(*sb3s)
        tensors = {}
        for key, sub in space.spaces.items():
            value = observation[key]
            if (
                not isinstance(value, np.ndarray)
                or not isinstance(sub, spaces.Box)
                or is_image_space(sub)
                or value.shape[1:] != sub.shape  # a batch of vectors
            ):
                return self.policy.predict(*sb3s)
            # a copy, as SB3's: any strides, read-only arrays, no memory shared
            tensors[key] = th.as_tensor(np.array(value), device=self.device)
        if self.policy.training or self.q_net.training:
            self.policy.set_training_mode(False)
        with th.no_grad():
            return self.q_net(tensors).argmax(dim=1).cpu().numpy(), state


_DQN_DEFAULT_RATE = inspect.signature(DQN.__init__).parameters["learning_rate"].default


def decayed_learning_rate(rate: Any, decay: Mapping[str, Any]) -> LinearSchedule:
    """``rate`` (a number, or rl-zoo's ``ConstantSchedule`` of one) decayed as ``decay``
    (``{"final": F, "fraction": X}``) says, as ``PRLDQN(learning_rate_decay=...)`` does:
    for any SB3 algorithm's ``learning_rate``. A clear error for anything else."""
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
