"""h-DQN: a learned meta-controller picks subgoals, a goal-conditioned DQN reaches them.

The algorithm class. The controller is this DQN, a :class:`~sb3_prl.learn.dqn.PRLDQN`
(ε per subgoal); the meta-controller is a second DQN, :class:`~sb3_prl.learn.hdqn.meta.MetaDQN`,
that this class feeds and clocks from the rollout hooks SB3 offers. The networks are in
:mod:`sb3_prl.learn.hdqn.policies`, the wrapper contract read here in
:mod:`sb3_prl.common.contract`; ``docs/hdqn.md`` is the prose.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any, ClassVar, Literal, TypeVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.type_aliases import GymEnv, MaybeCallback, Schedule
from stable_baselines3.dqn.policies import DQNPolicy

from sb3_prl.learn.dqn import PRLDQN
from sb3_prl.learn.exploration import SubgoalExploration
from sb3_prl.learn.hdqn.meta import MetaDQN, choice_kinds, meta_buffer_path
from sb3_prl.learn.hdqn.policies import (
    MASK_KEY,
    META_KEYS,
    HDQNPolicy,
    MetaPolicy,
    check_goal_space,
)
from sb3_prl.learn.hdqn.subgoals import check_subgoal_env, read_subgoals
from sb3_prl.planning.task import normalize_fact

SelfHDQN = TypeVar("SelfHDQN", bound="HDQN")
Setting = TypeVar("Setting")
MetaMode = Literal["learned", "planner"]
META_MODES: tuple[str, ...] = ("learned", "planner")
METHOD_NAMES: dict[str, str] = {"learned": "h-dqn", "planner": "sorl-style"}
__all__ = ["HDQN", "MASK_KEY", "META_KEYS", "META_MODES", "METHOD_NAMES"]
META_SETTINGS: tuple[str, ...] = (
    "meta_learning_rate", "meta_buffer_size", "meta_learning_starts", "meta_batch_size",
    "meta_gamma", "meta_gradient_steps", "meta_target_update_interval",
    "meta_exploration_fraction", "meta_exploration_initial_eps", "meta_exploration_final_eps",
)  # fmt: skip
"""HDQN's settings of its meta-controller, each the MetaDQN attribute less ``meta_``. They
are kept once, in the MetaDQN: HDQN reads and writes them there (properties), and holds
them itself only from its ``__init__`` (or SB3's load) until ``_setup_model`` hands them
over, and while :meth:`HDQN.save` writes them into the zip."""
SHARED_SETTINGS: tuple[str, ...] = ("tau", "max_grad_norm", "device")
"""The controller's settings that the meta-controller uses too."""


class HDQN(PRLDQN):
    """h-DQN (Kulkarni et al. 2016) on a PlannerGuidedWrapper env, in SB3's DQN.

    Paper: Kulkarni, Narasimhan, Saeedi, Tenenbaum, "Hierarchical Deep Reinforcement
    Learning: Integrating Temporal Abstraction and Intrinsic Motivation", NeurIPS 2016,
    https://arxiv.org/abs/1604.06057

    The controller is this DQN (policy :class:`HDQNPolicy`), learning from the wrapper's
    intrinsic reward; the meta-controller, :attr:`meta_controller` (policy
    :attr:`meta_policy`), a second DQN over subgoals (ground actions of the domain),
    learning from the extrinsic reward summed over each controller episode. The
    controller's ε is per subgoal (:attr:`subgoal_exploration`), by default h-DQN's: ``1 -``
    its recent success rate, clipped to ``[exploration_final_eps, exploration_initial_eps]``.
    VecNormalize is refused. How and why, in full: ``docs/hdqn.md``.

    :param policy: the controller's policy: ``"HDQNPolicy"`` or its alias
        ``"MultiInputPolicy"``, or any DQN policy class for Dict observations (SB3's
        ``MultiInputPolicy`` class, for the flat network of PRL-DQN).
    :param env: a PlannerGuidedWrapper-wrapped env (or VecEnv of them, or its id),
        ``end_on_subgoal=True``, reward mode ``"intrinsic"``.
    :param meta: ``"learned"`` (``"h-dqn"``: among the subgoals whose preconditions hold)
        or ``"planner"`` (``"sorl-style"``, after SORL and SDRL: the planner's candidates).
    :param subgoals: names of the ground actions the meta-controller chooses among, in
        any case and spacing (``"Move c1-5 c1-4"``); default all of the domain's
        (``wrapper.task.actions``).
    :param mask_subgoals: in ``"learned"`` mode, choose only subgoals whose
        preconditions hold now (any other costs a wasted controller episode). Masked or
        not, the choice is among the actions of the task the env plans on now.
    :param subgoal_success_window: attempts per subgoal that its success rate, and so its
        ε, is computed over; short enough that ε follows the controller's progress.
    :param subgoal_exploration: the controller's ε per subgoal instead of h-DQN's rule: a
        :class:`~sb3_prl.learn.exploration.SubgoalExploration` (or its keyword
        arguments), e.g. PRLDQN's, which also anneals each ε by the subgoal's attempts.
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
    :param meta_exploration_initial_eps: the meta-controller's first ε.
    :param meta_exploration_final_eps: the meta-controller's last ε.
    :param meta_net_arch: hidden layers of the meta Q-network (default ``[64, 64]``).
    :param kwargs: everything else is SB3 DQN's (:class:`~stable_baselines3.dqn.DQN`, by
        keyword), ``exploration_initial_eps`` and ``exploration_final_eps`` the bounds of ε_g.
    """

    # As in sb3-contrib, the standard alias names this algorithm's own policy; SB3's stock
    # DQN MultiInputPolicy is still usable by passing the class itself.
    policy_aliases: ClassVar[dict[str, type[BasePolicy]]] = {
        "HDQNPolicy": HDQNPolicy,
        "MultiInputPolicy": HDQNPolicy,
    }
    subgoal_exploration: SubgoalExploration
    meta_controller: MetaDQN
    meta_policy: MetaPolicy
    # META_SETTINGS, properties of meta_controller (set below the class)
    meta_learning_rate: float | Schedule
    meta_buffer_size: int
    meta_learning_starts: int
    meta_batch_size: int
    meta_gamma: float
    meta_gradient_steps: int
    meta_target_update_interval: int
    meta_exploration_fraction: float
    meta_exploration_initial_eps: float
    meta_exploration_final_eps: float

    def __init__(
        self,
        policy: str | type[DQNPolicy],
        env: GymEnv | str,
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
        **kwargs: Any,
    ) -> None:
        if meta not in META_MODES:
            raise ValueError(f"meta must be one of {META_MODES}, got {meta!r}")
        if subgoal_success_window < 1:
            raise ValueError(f"subgoal_success_window must be >= 1, got {subgoal_success_window}")
        if min(meta_batch_size, meta_buffer_size) < 1:
            raise ValueError("meta_batch_size and meta_buffer_size must be >= 1")
        if meta_learning_starts < 0 or meta_gradient_steps < 0:
            raise ValueError("meta_learning_starts and meta_gradient_steps must be >= 0")
        if subgoals is not None and len(subgoals) == 0:
            raise ValueError("subgoals must name at least one ground action (or be None for all)")
        super().__init__(policy, env, _init_setup_model=False, **kwargs)
        self.meta = meta
        self.mask_subgoals = mask_subgoals
        self.subgoal_success_window = subgoal_success_window
        if isinstance(subgoal_exploration, dict):
            subgoal_exploration = SubgoalExploration(**subgoal_exploration)
        if subgoal_exploration is None:
            subgoal_exploration = self._hdqn_exploration()
        self.subgoal_exploration = subgoal_exploration
        # The meta-controller's own settings, each the controller's unless given, held
        # here only until _setup_model builds the MetaDQN with them (see META_SETTINGS).
        self.__dict__.update(
            meta_learning_rate=_given(meta_learning_rate, self.learning_rate),
            meta_buffer_size=meta_buffer_size,
            meta_batch_size=meta_batch_size,
            meta_learning_starts=meta_learning_starts,
            meta_gamma=_given(meta_gamma, self.gamma),
            meta_gradient_steps=meta_gradient_steps,
            meta_target_update_interval=_given(
                meta_target_update_interval, self.target_update_interval
            ),
            meta_exploration_fraction=_given(meta_exploration_fraction, self.exploration_fraction),
            meta_exploration_initial_eps=meta_exploration_initial_eps,
            meta_exploration_final_eps=meta_exploration_final_eps,
        )
        self.meta_net_arch = [64, 64] if meta_net_arch is None else meta_net_arch
        self.subgoal_names: list[str] = []
        if self.env is not None:
            check_goal_space(self.observation_space)
            check_subgoal_env(self.env)
            task = self.env.get_attr("task", indices=[0])[0]
            self.subgoal_names = read_subgoals(task, subgoals)
        if _init_setup_model:
            self._setup_model()

    @property
    def method(self) -> str:
        """``"h-dqn"`` for a learned meta-controller, ``"sorl-style"`` for planner candidates."""
        return METHOD_NAMES[self.meta]

    # ------------------------------------------------------------------ setup
    def _hdqn_exploration(self) -> SubgoalExploration:
        """h-DQN's rule: each subgoal's ε from its recent success rate alone, clipped."""
        return SubgoalExploration(
            anneal_attempts=None,
            initial_eps=self.exploration_initial_eps,
            final_eps=self.exploration_final_eps,
            window=self.subgoal_success_window,
        )

    def _setup_model(self) -> None:
        if self.subgoal_exploration is None:  # a save from before HDQN had one ε rule
            self.subgoal_exploration = self._hdqn_exploration()
        super()._setup_model()
        assert isinstance(self.observation_space, spaces.Dict)
        # The settings given to __init__, or set by SB3's load from the zip, handed over.
        settings = {name.removeprefix("meta_"): self.__dict__.pop(name) for name in META_SETTINGS}
        settings |= {name: getattr(self, name) for name in SHARED_SETTINGS}
        self.meta_controller = MetaDQN(
            self.observation_space,
            self.subgoal_names,
            mode=self.meta,
            mask_subgoals=self.mask_subgoals,
            net_arch=self.meta_net_arch,
            n_envs=self.n_envs,
            **settings,
        )
        # Its clock is the controller's: a loaded model goes on with the ε it had reached
        # and the phase of its target updates.
        self.meta_controller.continue_from(self._n_calls, self._current_progress_remaining)
        self.meta_policy = self.meta_controller.policy  # saved beside the controller's policy

    def save(
        self,
        path: str | Path | io.BufferedIOBase,
        exclude: Any = None,
        include: Any = None,
    ) -> None:
        """SB3's save, with the meta-controller's settings (which SB3's load hands back to
        ``_setup_model``) written into the zip from where they are kept, the MetaDQN."""
        self.__dict__.update({name: getattr(self, name) for name in META_SETTINGS})
        try:
            super().save(path, exclude, include)
        finally:
            for name in META_SETTINGS:
                self.__dict__.pop(name, None)

    def set_env(self, env: GymEnv, force_reset: bool = True) -> None:
        """A new env, checked as at construction; pending meta transitions are dropped."""
        super().set_env(env, force_reset)
        assert self.env is not None
        check_subgoal_env(self.env)
        self.meta_controller.open_transitions(self.n_envs)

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
        # A game cut short is left behind by the auto-reset before the env can be asked
        # about its last state, which the meta transition bootstraps from: the env reports
        # it instead, in the meta-controller's kinds (MetaDQN.end).
        kinds = choice_kinds(self.meta, self.mask_subgoals)
        self.env.env_method("configure", final_subgoals=kinds)
        if env_resets or not self.meta_controller.transitions_open(self.n_envs):
            assert isinstance(self._last_obs, dict)
            self.meta_controller.open_transitions(self.n_envs)
            for index in range(self.n_envs):
                self.meta_controller.begin_in(self.env, index, self._last_obs)
        return result

    # ------------------------------------------------------------------ subgoal choice
    def predict_subgoal(
        self,
        observation: dict[str, np.ndarray],
        mask: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> np.ndarray:
        """The meta-controller's subgoal indices (into :attr:`subgoal_names`), -1 where the
        mask allows none; see :meth:`MetaDQN.predict_subgoal
        <sb3_prl.learn.hdqn.meta.MetaDQN.predict_subgoal>` for the arguments."""
        return self.meta_controller.predict_subgoal(observation, mask, deterministic)

    def choose_subgoal(
        self, env: gym.Env, observation: dict[str, np.ndarray], deterministic: bool = True
    ) -> tuple[dict[str, np.ndarray], str]:
        """Let the meta-controller choose the subgoal of a single env right after its reset,
        in game loops outside :meth:`learn`: see :meth:`MetaDQN.choose_subgoal
        <sb3_prl.learn.hdqn.meta.MetaDQN.choose_subgoal>`."""
        return self.meta_controller.choose_subgoal(env, observation, deterministic)

    # ------------------------------------------------------------------ exploration
    @property
    def meta_exploration_rate(self) -> float:
        """The meta-controller's ε now (annealed over training, see ``meta_exploration_*``)."""
        return float(self.meta_controller.exploration_rate)

    @meta_exploration_rate.setter
    def meta_exploration_rate(self, value: float) -> None:
        self.meta_controller.exploration_rate = value

    def subgoal_success_rate(self, subgoal: str) -> float | None:
        """Success rate over ``subgoal``'s last attempts (any spelling); None before the first."""
        row = self.subgoal_exploration.summary().get(normalize_fact(subgoal))
        return None if row is None else row["recent_success"]

    def subgoal_exploration_rate(self, subgoal: str) -> float:
        """The controller's ε while pursuing ``subgoal`` (any spelling)."""
        row = self.subgoal_exploration.summary().get(normalize_fact(subgoal))
        return self.subgoal_exploration.initial_eps if row is None else row["epsilon"]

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
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
        assert self.env is not None and isinstance(self._last_obs, dict)
        self.meta_controller.after_step(self.env, self._last_obs, dones, infos)

    def _on_step(self) -> None:
        super()._on_step()  # the controller's target network, its ε logged
        self.meta_controller.step(self._current_progress_remaining, self.logger)

    # ------------------------------------------------------------------ training
    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        super().train(gradient_steps, batch_size)
        meta = self.meta_controller
        meta.train_meta(meta.gradient_steps, self._current_progress_remaining, self.logger)

    def learn(
        self: SelfHDQN,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "HDQN",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> SelfHDQN:
        """SB3's DQN ``learn``, logged as ``HDQN`` by default."""
        return super().learn(
            total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar
        )

    # ------------------------------------------------------------------ save / load
    def save_replay_buffer(self, path: str | Path | io.BufferedIOBase) -> None:
        """Save the controller's replay buffer at ``path``, the meta-controller's beside it
        as ``<name>_meta.pkl`` (for a file path): SB3's CheckpointCallback and a resumed
        run keep both levels' experience.

        :param path: where the controller's buffer goes, as for SB3's DQN.
        """
        super().save_replay_buffer(path)
        meta_path = meta_buffer_path(path)
        if meta_path is not None:
            self.meta_controller.save_replay_buffer(meta_path)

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
            self.meta_controller.load_replay_buffer(meta_path)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "meta_controller", "meta_policy"]

    def _get_torch_save_params(self) -> tuple[list[str], list[str]]:
        state_dicts, tensors = super()._get_torch_save_params()
        return [*state_dicts, "meta_policy", "meta_policy.optimizer"], tensors


def _meta_setting(name: str) -> property:
    """HDQN's ``name`` as a property of its MetaDQN's ``name`` less ``meta_``."""
    own = name.removeprefix("meta_")

    def get(self: HDQN) -> Any:
        return getattr(self.meta_controller, own)

    def set_(self: HDQN, value: Any) -> None:
        setattr(self.meta_controller, own, value)

    return property(get, set_, doc=f"The meta-controller's ``{own}`` (kept there).")


for _name in META_SETTINGS:
    setattr(HDQN, _name, _meta_setting(_name))


def _given(value: Setting | None, default: Setting) -> Setting:
    """``value``, or ``default`` where it was not given."""
    return default if value is None else value
