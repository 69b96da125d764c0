"""h-DQN: a learned meta-controller picks subgoals, a goal-conditioned DQN reaches them.

The algorithm class, in SB3's DQN: its setup, the rollout hooks and the save/load of
both levels. The meta-controller's own pieces are in :mod:`sb3_prl.learn.hdqn.meta`, the
controller's per-subgoal ε in :mod:`sb3_prl.learn.exploration`, the wrapper contract it reads
in :mod:`sb3_prl.common.contract`; ``docs/hdqn.md`` is the prose.
"""

from __future__ import annotations

import io
import warnings
from collections import deque
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, ClassVar, Literal, TypeVar

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictReplayBuffer, ReplayBuffer
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.save_util import load_from_pkl, save_to_pkl
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.common.utils import (
    FloatSchedule,
    LinearSchedule,
    polyak_update,
    update_learning_rate,
)
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.dqn import DQN
from stable_baselines3.dqn.policies import DQNPolicy, MultiInputPolicy, QNetwork

from sb3_prl.common import contract as keys
from sb3_prl.common.contract import SubgoalOutcome, attempt_outcome
from sb3_prl.learn.exploration import SubgoalExploration, success_rate_epsilon
from sb3_prl.learn.hdqn.meta import (
    MASK_KEY,
    META_KEYS,
    masked_choice,
    meta_buffer,
    meta_buffer_path,
    meta_td_loss,
    precondition_mask,
    read_subgoals,
)
from sb3_prl.learn.hdqn.policies import HDQNPolicy, check_goal_space
from sb3_prl.planning.task import normalize_fact

SelfHDQN = TypeVar("SelfHDQN", bound="HDQN")
MetaMode = Literal["learned", "planner"]
META_MODES: tuple[str, ...] = ("learned", "planner")
METHOD_NAMES: dict[str, str] = {"learned": "h-dqn", "planner": "sorl-style"}
__all__ = ["HDQN", "MASK_KEY", "META_KEYS", "META_MODES", "METHOD_NAMES"]


class HDQN(DQN):
    """h-DQN (Kulkarni et al. 2016) on a PlannerGuidedWrapper env, in SB3's DQN.

    Paper: Kulkarni, Narasimhan, Saeedi, Tenenbaum, "Hierarchical Deep Reinforcement
    Learning: Integrating Temporal Abstraction and Intrinsic Motivation", NeurIPS 2016,
    https://arxiv.org/abs/1604.06057

    The controller is this DQN (its policy :class:`HDQNPolicy`), learning from the
    wrapper's intrinsic reward; the meta-controller is a second DQN over subgoals
    (ground actions of the domain), learning from the extrinsic reward summed over each
    controller episode. ``meta="learned"`` (``"h-dqn"``) chooses among the subgoals
    whose preconditions hold; ``meta="planner"`` (``"sorl-style"``, after SORL and SDRL)
    among the planner's candidates. The controller's ε is per subgoal: ``1 -`` its
    success rate, clipped to ``[exploration_final_eps, exploration_initial_eps]``.
    :meth:`choose_subgoal` lets the meta-controller drive a single env in a game loop.
    VecNormalize is refused. How and why, in full: ``docs/hdqn.md``.

    :param policy: the controller's policy: ``"HDQNPolicy"`` or its alias
        ``"MultiInputPolicy"``, or any DQN policy class for Dict observations (SB3's
        ``MultiInputPolicy`` class, for the flat network of PRL-DQN).
    :param env: a PlannerGuidedWrapper-wrapped env (or VecEnv of them, or its id),
        ``end_on_subgoal=True``, reward mode ``"intrinsic"``.
    :param meta: ``"learned"`` (h-DQN) or ``"planner"`` (SORL-style: the planner proposes).
    :param subgoals: names of the ground actions the meta-controller chooses among, in
        any case and spacing (``"Move c1-5 c1-4"``); default all of the domain's
        (``wrapper.task.actions``).
    :param mask_subgoals: in ``"learned"`` mode, choose only subgoals whose
        preconditions hold now (those whose preconditions never hold otherwise cost a
        whole wasted controller episode each). Masked or not, the choice is among the
        ground actions of the task the env plans on now (``task_subgoals()``): with a
        ``problem_fn`` a layout has only some of the universe's.
    :param subgoal_success_window: attempts per subgoal that its success rate, and so its
        ε, is computed over; short enough that ε follows the controller's progress.
    :param meta_learning_rate: the meta-controller's learning rate (default: the
        controller's).
    :param meta_buffer_size: meta transitions kept; one per controller episode.
    :param meta_batch_size: meta transitions per meta gradient step.
    :param meta_learning_starts: meta transitions collected before the meta-controller
        is trained.
    :param meta_gamma: discount per *subgoal* (default: ``gamma``); a meta step spans a
        whole controller episode.
    :param meta_gradient_steps: meta gradient steps after each controller ``train()``.
    :param meta_target_update_interval: env steps between meta target network updates
        (default: ``target_update_interval``).
    :param meta_exploration_fraction: fraction of training over which the
        meta-controller's ε is annealed (default: ``exploration_fraction``).
    :param subgoal_exploration: replace the rule above by a
        :class:`~sb3_prl.learn.exploration.SubgoalExploration` (or its keyword arguments), the
        schedule PRLDQN uses: ε per desired goal, annealed by attempts and successes.
    :param meta_exploration_initial_eps: the meta-controller's first ε.
    :param meta_exploration_final_eps: the meta-controller's last ε.
    :param meta_net_arch: hidden layers of the meta Q-network (default ``[64, 64]``).
    :param kwargs: everything else is SB3 DQN's, see
        :class:`~stable_baselines3.dqn.DQN`: ``learning_rate``, ``buffer_size``,
        ``learning_starts``, ``batch_size``, ``tau``, ``gamma``, ``train_freq``,
        ``gradient_steps``, ``target_update_interval``, ``exploration_initial_eps`` and
        ``exploration_final_eps`` (the bounds of ε_g), ``max_grad_norm``, ``policy_kwargs``,
        ``tensorboard_log``, ``verbose``, ``seed``, ``device``.
    """

    # As in sb3-contrib, the standard alias names this algorithm's own policy; SB3's stock
    # DQN MultiInputPolicy is still usable by passing the class itself.
    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "HDQNPolicy": HDQNPolicy,
        "MultiInputPolicy": HDQNPolicy,
    }
    meta_policy: DQNPolicy
    meta_q_net: QNetwork
    meta_q_net_target: QNetwork
    meta_replay_buffer: DictReplayBuffer

    def __init__(
        self,
        policy: str | type[DQNPolicy],
        env: GymEnv | str,
        learning_rate: float | Schedule = 1e-4,
        buffer_size: int = 1_000_000,
        learning_starts: int = 100,
        batch_size: int = 32,
        tau: float = 1.0,
        gamma: float = 0.99,
        train_freq: int | tuple[int, str] = 4,
        gradient_steps: int = 1,
        replay_buffer_class: type[ReplayBuffer] | None = None,
        replay_buffer_kwargs: dict[str, Any] | None = None,
        optimize_memory_usage: bool = False,
        target_update_interval: int = 10_000,
        exploration_fraction: float = 0.1,
        exploration_initial_eps: float = 1.0,
        exploration_final_eps: float = 0.05,
        max_grad_norm: float = 10,
        stats_window_size: int = 100,
        tensorboard_log: str | None = None,
        policy_kwargs: dict[str, Any] | None = None,
        verbose: int = 0,
        seed: int | None = None,
        device: th.device | str = "auto",
        *,
        meta: MetaMode = "learned",
        subgoals: list[str] | None = None,
        mask_subgoals: bool = True,
        subgoal_success_window: int = 50,
        subgoal_exploration: SubgoalExploration | dict[str, Any] | None = None,
        meta_learning_rate: float | Schedule | None = None,
        meta_buffer_size: int = 50_000,
        meta_batch_size: int = 32,
        meta_learning_starts: int = 100,
        meta_gamma: float | None = None,
        meta_gradient_steps: int = 1,
        meta_target_update_interval: int | None = None,
        meta_exploration_fraction: float | None = None,
        meta_exploration_initial_eps: float = 1.0,
        meta_exploration_final_eps: float = 0.1,
        meta_net_arch: list[int] | None = None,
        _init_setup_model: bool = True,
    ) -> None:
        if meta not in META_MODES:
            raise ValueError(f"meta must be one of {META_MODES}, got {meta!r}")
        if subgoal_success_window < 1:
            raise ValueError(f"subgoal_success_window must be >= 1, got {subgoal_success_window}")
        for name, value in (
            ("meta_batch_size", meta_batch_size),
            ("meta_buffer_size", meta_buffer_size),
        ):
            if value < 1:
                raise ValueError(f"{name} must be >= 1, got {value}")
        if meta_learning_starts < 0 or meta_gradient_steps < 0:
            raise ValueError("meta_learning_starts and meta_gradient_steps must be >= 0")
        if subgoals is not None and len(subgoals) == 0:
            raise ValueError("subgoals must name at least one ground action (or be None for all)")
        super().__init__(
            policy,
            env,
            learning_rate=learning_rate,
            buffer_size=buffer_size,
            learning_starts=learning_starts,
            batch_size=batch_size,
            tau=tau,
            gamma=gamma,
            train_freq=train_freq,
            gradient_steps=gradient_steps,
            replay_buffer_class=replay_buffer_class,
            replay_buffer_kwargs=replay_buffer_kwargs,
            optimize_memory_usage=optimize_memory_usage,
            target_update_interval=target_update_interval,
            exploration_fraction=exploration_fraction,
            exploration_initial_eps=exploration_initial_eps,
            exploration_final_eps=exploration_final_eps,
            max_grad_norm=max_grad_norm,
            stats_window_size=stats_window_size,
            tensorboard_log=tensorboard_log,
            policy_kwargs=policy_kwargs,
            verbose=verbose,
            seed=seed,
            device=device,
            _init_setup_model=False,
        )
        self.meta = meta
        self.mask_subgoals = mask_subgoals
        self.subgoal_success_window = subgoal_success_window
        if isinstance(subgoal_exploration, dict):
            subgoal_exploration = SubgoalExploration(**subgoal_exploration)
        self.subgoal_exploration = subgoal_exploration
        self.meta_learning_rate = (
            learning_rate if meta_learning_rate is None else meta_learning_rate
        )
        self.meta_buffer_size = meta_buffer_size
        self.meta_batch_size = meta_batch_size
        self.meta_learning_starts = meta_learning_starts
        self.meta_gamma = gamma if meta_gamma is None else meta_gamma
        self.meta_gradient_steps = meta_gradient_steps
        self.meta_target_update_interval = (
            target_update_interval
            if meta_target_update_interval is None
            else meta_target_update_interval
        )
        self.meta_exploration_fraction = (
            exploration_fraction if meta_exploration_fraction is None else meta_exploration_fraction
        )
        self.meta_exploration_initial_eps = meta_exploration_initial_eps
        self.meta_exploration_final_eps = meta_exploration_final_eps
        self.meta_net_arch = [64, 64] if meta_net_arch is None else meta_net_arch
        self.meta_exploration_rate = meta_exploration_initial_eps
        self.subgoal_outcomes: dict[str, deque[bool]] = {}
        self.subgoal_names: list[str] = []
        self.subgoal_preconditions = np.zeros((0, 0), dtype=np.float32)
        self._meta_n_updates = 0
        self._reset_pending(0)
        if self.env is not None:
            check_goal_space(self.observation_space)
            self._check_env(self.env)
            self._read_subgoals(self.env, subgoals)
        if _init_setup_model:
            self._setup_model()

    @property
    def method(self) -> str:
        """``"h-dqn"`` for a learned meta-controller, ``"sorl-style"`` for planner candidates."""
        return METHOD_NAMES[self.meta]

    # ------------------------------------------------------------------ setup
    def _check_env(self, env: VecEnv) -> None:
        """Refuse envs the meta-controller cannot drive, with what to do instead."""
        if self._vec_normalize_env is not None:
            raise ValueError(
                "HDQN does not support VecNormalize: subgoals are set through env_method, "
                "past the normalisation"
            )
        missing = [name for name in keys.SUBGOAL_ENV_MEMBERS if not env.has_attr(name)]
        if missing:
            raise TypeError(
                f"HDQN needs a PlannerGuidedWrapper-wrapped env (it lacks {missing}), "
                "e.g. gym.make('sb3_prl/KeyDoor-PRL-v0')"
            )
        if not all(env.get_attr("end_on_subgoal")):
            raise ValueError(
                "HDQN needs PlannerGuidedWrapper(end_on_subgoal=True): one controller "
                "episode per subgoal, so that the meta-controller picks each one"
            )
        modes = set(env.get_attr("reward_mode"))
        if modes != {"intrinsic"}:
            warnings.warn(
                f"the wrapper's reward_mode is {sorted(modes)}; h-DQN's controller learns "
                "from the intrinsic reward alone (reward_mode='intrinsic'), the "
                "meta-controller reads the extrinsic one from info either way",
                UserWarning,
                stacklevel=3,
            )

    def _read_subgoals(self, env: VecEnv, subgoals: list[str] | None) -> None:
        """Fix the subgoal list and each subgoal's preconditions as goal-slot masks."""
        task = env.get_attr("task", indices=[0])[0]
        self.subgoal_names, self.subgoal_preconditions = read_subgoals(task, subgoals)

    def _setup_model(self) -> None:
        super()._setup_model()
        assert isinstance(self.observation_space, spaces.Dict)
        meta_space = spaces.Dict({key: self.observation_space[key] for key in META_KEYS})
        n_subgoals = len(self.subgoal_names)
        self.meta_observation_space = meta_space
        self.meta_action_space = spaces.Discrete(n_subgoals)
        self.meta_lr_schedule = FloatSchedule(self.meta_learning_rate)
        self.meta_policy = MultiInputPolicy(
            meta_space,
            self.meta_action_space,
            self.meta_lr_schedule,
            net_arch=self.meta_net_arch,
        ).to(self.device)
        self.meta_q_net = self.meta_policy.q_net
        self.meta_q_net_target = self.meta_policy.q_net_target
        self.meta_replay_buffer = meta_buffer(
            self.meta_buffer_size, meta_space, n_subgoals, self.device
        )
        self.meta_exploration_schedule = LinearSchedule(
            self.meta_exploration_initial_eps,
            self.meta_exploration_final_eps,
            self.meta_exploration_fraction,
        )

    def set_env(self, env: GymEnv, force_reset: bool = True) -> None:
        """A new env, checked as at construction; pending meta transitions are dropped."""
        super().set_env(env, force_reset)
        assert self.env is not None
        self._check_env(self.env)
        self._reset_pending(self.n_envs)

    def _reset_pending(self, n_envs: int) -> None:
        """Forget the meta transitions in progress (a new env, or a reset one)."""
        self._meta_start: list[dict[str, np.ndarray] | None] = [None] * n_envs
        self._meta_choice = np.full(n_envs, -1, dtype=np.int64)
        self._meta_return = np.zeros(n_envs, dtype=np.float64)
        self._current_subgoal: list[str] = [""] * n_envs

    def _setup_learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        reset_num_timesteps: bool = True,
        tb_log_name: str = "run",
        progress_bar: bool = False,
    ) -> tuple[int, Any]:
        env_resets = reset_num_timesteps or self._last_obs is None
        result = super()._setup_learn(
            total_timesteps, callback, reset_num_timesteps, tb_log_name, progress_bar
        )
        assert self.env is not None
        if env_resets or len(self._meta_start) != self.n_envs or None in self._meta_start:
            self._reset_pending(self.n_envs)
            for index in range(self.n_envs):
                self._begin_controller_episode(index)
        return result

    # ------------------------------------------------------------------ subgoal choice
    def _precondition_mask(self, achieved_goal: np.ndarray) -> np.ndarray:
        """Subgoals whose preconditions all hold in the state ``achieved_goal`` encodes."""
        return precondition_mask(self.subgoal_preconditions, achieved_goal)

    def _valid_subgoals(self, index: int) -> np.ndarray:
        """The subgoals env ``index`` may be given now, as a boolean mask."""
        assert self.env is not None
        env = self.env
        return self._allowed_subgoals(
            lambda name, *args: env.env_method(name, *args, indices=[index])[0]
        )

    def _allowed_subgoals(self, call: Callable[..., list[str]]) -> np.ndarray:
        """The subgoals an env may be given now; ``call(method, *args)`` asks the env.

        The planner's candidates (``"planner"``), else the current task's actions
        applicable now (``mask_subgoals``), else all of them. The env is asked, not the
        goal encoding: with a ``problem_fn`` the task changes with the layout, and an
        action of the universe that this layout lacks cannot be set.
        """
        if self.meta == "planner":
            return self._mask_of(call(keys.CANDIDATE_SUBGOALS))
        if self.mask_subgoals:
            mask = self._mask_of(call(keys.TASK_SUBGOALS, True))
            if mask.any():
                return mask
        # Unmasked, or no applicable subgoal (a dead end): any action of the task will do.
        return self._mask_of(call(keys.TASK_SUBGOALS, False))

    def _mask_of(self, names: list[str]) -> np.ndarray:
        allowed = set(names)
        return np.array([name in allowed for name in self.subgoal_names], dtype=bool)

    def predict_subgoal(
        self,
        observation: dict[str, np.ndarray],
        mask: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> np.ndarray:
        """The meta-controller's subgoal indices (into :attr:`subgoal_names`).

        :param observation: a meta state or a goal-augmented observation (its
            ``desired_goal`` is ignored), single or batched.
        :param mask: subgoals allowed (True), shape ``(n_subgoals,)`` or batched; default
            those whose preconditions hold (``"learned"`` with ``mask_subgoals``) or all.
        :param deterministic: greedy if True, else ε-greedy with the current meta ε.
        :return: one index per observation (a 0-d array for a single one); -1 where the
            mask allows nothing.
        """
        obs = {key: np.asarray(observation[key]) for key in META_KEYS}
        single = not self.meta_policy.is_vectorized_observation(obs)
        if single:
            obs = {key: value[None] for key, value in obs.items()}
        n = obs[keys.ACHIEVED_GOAL].shape[0]
        if mask is None:
            if self.meta == "learned" and self.mask_subgoals:
                goals = obs[keys.ACHIEVED_GOAL]
                mask = np.stack([self._precondition_mask(goal) for goal in goals])
                mask[~mask.any(axis=1)] = True
            else:
                mask = np.ones((n, len(self.subgoal_names)), dtype=bool)
        mask = np.asarray(mask, dtype=bool).reshape(n, len(self.subgoal_names))
        self.meta_policy.set_training_mode(False)
        obs_tensor, _ = self.meta_policy.obs_to_tensor(obs)
        with th.no_grad():
            q_values = self.meta_q_net(obs_tensor).cpu().numpy()
        choice = masked_choice(q_values, mask, self.meta_exploration_rate, deterministic)
        return choice[0] if single else choice

    def _begin_controller_episode(self, index: int, mask: np.ndarray | None = None) -> None:
        """Pick the subgoal of the controller episode env ``index`` has just begun."""
        assert self.env is not None and isinstance(self._last_obs, dict)
        start = {key: np.array(self._last_obs[key][index]) for key in META_KEYS}
        if mask is None:
            mask = self._valid_subgoals(index)
        choice = int(self.predict_subgoal(start, mask, deterministic=False))
        if choice >= 0:
            name = self.subgoal_names[choice]
            obs = self.env.env_method(keys.SET_SUBGOAL, name, indices=[index])[0]
            # set_subgoal changes the desired goal only; the rest already went through
            # the VecEnv's wrappers (an image transpose, say), so it is kept as it is.
            self._last_obs[keys.DESIRED_GOAL][index] = obs[keys.DESIRED_GOAL]
        else:
            name = self.env.get_attr("subgoal", indices=[index])[0].name
        self._meta_start[index] = {**start, MASK_KEY: mask.astype(np.float32)}
        self._meta_choice[index] = choice
        self._meta_return[index] = 0.0
        self._current_subgoal[index] = name

    def choose_subgoal(
        self, env: gym.Env, observation: dict[str, np.ndarray], deterministic: bool = True
    ) -> tuple[dict[str, np.ndarray], str]:
        """Let the meta-controller choose the subgoal of a single env right after its reset.

        For game loops and evaluation outside :meth:`learn`: ``obs, _ = env.reset()``,
        then ``obs, subgoal = model.choose_subgoal(env, obs)``, then the controller acts
        (:func:`~sb3_prl.core.evaluation.evaluate_games` does this).

        :param env: a (non-vectorised) PlannerGuidedWrapper-wrapped env.
        :param observation: the observation ``reset()`` returned.
        :param deterministic: greedy meta choice if True.
        :return: the observation with the chosen subgoal, and the subgoal's name (the
            wrapper's own subgoal where no candidate was allowed).
        """
        mask = self._allowed_subgoals(lambda name, *args: env.get_wrapper_attr(name)(*args))
        choice = int(self.predict_subgoal(observation, mask, deterministic=deterministic))
        if choice < 0:
            return observation, env.get_wrapper_attr("subgoal").name
        name = self.subgoal_names[choice]
        return env.get_wrapper_attr(keys.SET_SUBGOAL)(name), name

    def set_subgoal(
        self, env: gym.Env, observation: dict[str, np.ndarray], deterministic: bool = True
    ) -> tuple[dict[str, np.ndarray], str]:
        """Deprecated name of :meth:`choose_subgoal` (the wrapper's ``set_subgoal`` sets a
        given subgoal; this one chooses it)."""
        warnings.warn(
            "HDQN.set_subgoal(env, obs) is now HDQN.choose_subgoal(env, obs)",
            DeprecationWarning,
            stacklevel=2,
        )
        return self.choose_subgoal(env, observation, deterministic)

    # ------------------------------------------------------------------ controller exploration
    def record_subgoal_outcome(self, subgoal: str, achieved: bool) -> None:
        """Count one attempt at ``subgoal`` towards its success rate, and so its ε."""
        outcomes = self.subgoal_outcomes.get(subgoal)
        if outcomes is None:
            outcomes = self.subgoal_outcomes[subgoal] = deque(maxlen=self.subgoal_success_window)
        outcomes.append(bool(achieved))

    def subgoal_success_rate(self, subgoal: str) -> float | None:
        """Success rate over ``subgoal``'s last attempts; None before the first."""
        outcomes = self._outcomes_of(subgoal)
        return float(np.mean(outcomes)) if outcomes else None

    def subgoal_exploration_rate(self, subgoal: str) -> float:
        """The controller's ε while pursuing ``subgoal``: ``1 - success rate``, clipped."""
        return success_rate_epsilon(
            self._outcomes_of(subgoal) or (),
            self.exploration_initial_eps,
            self.exploration_final_eps,
        )

    def _outcomes_of(self, subgoal: str) -> deque[bool] | None:
        """``subgoal``'s recent attempts, its name in any spelling."""
        found = self.subgoal_outcomes.get(subgoal)
        return found if found is not None else self.subgoal_outcomes.get(normalize_fact(subgoal))

    def _controller_eps(self, index: int) -> float:
        """ε of env ``index``'s current attempt, by whichever schedule is configured."""
        if self.subgoal_exploration is not None and isinstance(self._last_obs, dict):
            return self.subgoal_exploration.epsilon(self._last_obs[keys.DESIRED_GOAL][index])
        return self.subgoal_exploration_rate(self._current_subgoal[index])

    def _sample_action(
        self, learning_starts: int, action_noise: Any = None, n_envs: int = 1
    ) -> tuple[np.ndarray, np.ndarray]:
        if self.num_timesteps < learning_starts:
            action = np.array([self.action_space.sample() for _ in range(n_envs)])
            return action, action
        assert self._last_obs is not None
        action, _ = self.policy.predict(self._last_obs, deterministic=True)
        action = np.array(action).reshape(n_envs)
        for index in range(n_envs):
            if np.random.rand() < self._controller_eps(index):
                action[index] = self.action_space.sample()
        return action, action

    # ------------------------------------------------------------------ rollout hooks
    def _store_transition(
        self,
        replay_buffer: ReplayBuffer,
        buffer_action: np.ndarray,
        new_obs: np.ndarray | dict[str, np.ndarray],
        reward: np.ndarray,
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        if self.subgoal_exploration is not None:
            # Before SB3 moves _last_obs on: its desired goal is the ended attempt's.
            assert isinstance(self._last_obs, dict)
            for index, info in enumerate(infos):
                outcome = attempt_outcome(info)
                if outcome is not None:
                    self.subgoal_exploration.record(
                        self._last_obs[keys.DESIRED_GOAL][index],
                        outcome is SubgoalOutcome.ACHIEVED,
                        str(info.get(keys.SUBGOAL, "")),
                    )
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
        for index, info in enumerate(infos):
            self._meta_return[index] += float(info.get(keys.EXTRINSIC_REWARD, 0.0))
            outcome = attempt_outcome(info)
            if outcome is not None:
                subgoal = info.get(keys.SUBGOAL, self._current_subgoal[index])
                self.record_subgoal_outcome(subgoal, outcome is SubgoalOutcome.ACHIEVED)
            if dones[index]:
                self._end_controller_episode(index, info)

    def _end_controller_episode(self, index: int, info: Mapping[str, Any]) -> None:
        """Store env ``index``'s meta transition, then pick the next subgoal.

        ``s'`` is the controller episode's last observation, from the VecEnv's
        ``terminal_observation``: after an auto-reset, ``self._last_obs`` already holds
        the next episode's first one (in a new game, if this one ended).
        """
        assert isinstance(self._last_obs, dict)
        game = info.get(keys.GAME_EPISODE)
        game_over = game is not None
        next_mask = self._valid_subgoals(index)
        start, choice = self._meta_start[index], int(self._meta_choice[index])
        terminal = info.get("terminal_observation")
        if start is not None and choice >= 0 and terminal is not None:
            end = {key: np.asarray(terminal[key]) for key in META_KEYS}
            # If the game goes on, the next choice is made at s' itself; if it ended (by a
            # time limit, else the mask is unused), the choices it would have had there.
            end_mask = self._precondition_mask(end[keys.ACHIEVED_GOAL]) if game_over else next_mask
            truncated = bool(info.get("TimeLimit.truncated", False)) or bool(
                game is not None and game.get("truncated", False)
            )
            self.meta_replay_buffer.add(
                {key: value[None] for key, value in start.items()},
                {**{key: value[None] for key, value in end.items()}, MASK_KEY: end_mask[None]},
                np.array([[choice]]),
                np.array([self._meta_return[index]], dtype=np.float32),
                np.array([game_over and not truncated]),
                [{}],
            )
        self._begin_controller_episode(index, next_mask)

    def _on_step(self) -> None:
        super()._on_step()
        self.meta_exploration_rate = self.meta_exploration_schedule(
            self._current_progress_remaining
        )
        if self._n_calls % max(self.meta_target_update_interval // self.n_envs, 1) == 0:
            polyak_update(
                self.meta_q_net.parameters(), self.meta_q_net_target.parameters(), self.tau
            )
        rates = [self._controller_eps(index) for index in range(len(self._current_subgoal))]
        self.exploration_rate = float(np.mean(rates)) if rates else self.exploration_rate
        self.logger.record("rollout/exploration_rate", self.exploration_rate)
        self.logger.record("rollout/meta_exploration_rate", self.meta_exploration_rate)

    # ------------------------------------------------------------------ training
    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        super().train(gradient_steps, batch_size)
        self._train_meta(self.meta_gradient_steps)

    def _train_meta(self, gradient_steps: int) -> None:
        """DQN updates of the meta-controller, the TD target masked to valid subgoals."""
        buffer = self.meta_replay_buffer
        if buffer.size() < max(self.meta_batch_size, self.meta_learning_starts, 1):
            return
        self.meta_policy.set_training_mode(True)
        update_learning_rate(
            self.meta_policy.optimizer, self.meta_lr_schedule(self._current_progress_remaining)
        )
        losses = []
        for _ in range(gradient_steps):
            data = buffer.sample(self.meta_batch_size)
            loss = meta_td_loss(self.meta_q_net, self.meta_q_net_target, data, self.meta_gamma)
            losses.append(loss.item())
            self.meta_policy.optimizer.zero_grad()
            loss.backward()
            th.nn.utils.clip_grad_norm_(self.meta_policy.parameters(), self.max_grad_norm)
            self.meta_policy.optimizer.step()
        self._meta_n_updates += gradient_steps
        self.meta_policy.set_training_mode(False)
        if losses:
            self.logger.record("meta/loss", float(np.mean(losses)))
        self.logger.record("meta/n_updates", self._meta_n_updates, exclude="tensorboard")
        self.logger.record("meta/transitions", buffer.size())

    def learn(
        self: SelfHDQN,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "HDQN",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfHDQN:
        return super().learn(
            total_timesteps=total_timesteps,
            callback=callback,
            log_interval=log_interval,
            tb_log_name=tb_log_name,
            reset_num_timesteps=reset_num_timesteps,
            progress_bar=progress_bar,
        )

    # ------------------------------------------------------------------ save / load
    def save_replay_buffer(self, path: str | Path | io.BufferedIOBase) -> None:
        """Save the controller's replay buffer at ``path``, the meta-controller's beside it.

        The meta buffer goes to ``<name>_meta.pkl`` next to a file path (not for an open
        file), so SB3's CheckpointCallback and a resumed run keep both levels' experience.

        :param path: where the controller's buffer goes, as for SB3's DQN.
        """
        super().save_replay_buffer(path)
        meta_path = meta_buffer_path(path)
        if meta_path is not None:
            save_to_pkl(meta_path, self.meta_replay_buffer, self.verbose)

    def load_replay_buffer(
        self, path: str | Path | io.BufferedIOBase, truncate_last_traj: bool = True
    ) -> None:
        """Load the controller's replay buffer, and the meta-controller's if saved beside it.

        :param path: the controller's buffer, as written by :meth:`save_replay_buffer`.
        :param truncate_last_traj: as for SB3's DQN (HerReplayBuffer only).
        """
        super().load_replay_buffer(path, truncate_last_traj)
        meta_path = meta_buffer_path(path)
        if meta_path is not None and meta_path.is_file():
            buffer = load_from_pkl(meta_path, self.verbose)
            if not isinstance(buffer, DictReplayBuffer):
                raise TypeError(f"{meta_path} holds no meta replay buffer")
            buffer.device = self.device
            self.meta_replay_buffer = buffer

    def _excluded_save_params(self) -> list[str]:
        return [
            *super()._excluded_save_params(),
            "meta_policy",
            "meta_q_net",
            "meta_q_net_target",
            "meta_replay_buffer",
        ]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, tensors = super()._get_torch_save_params()
        return [*state_dicts, "meta_policy", "meta_policy.optimizer"], tensors
