"""The meta-controller of h-DQN: SB3's DQN over subgoals, masked to the subgoals allowed.

:class:`MetaDQN` is the meta-controller: a DQN without an env of its own, whose steps are
the controller episodes of :class:`~sb3_prl.learn.hdqn.HDQN`'s envs. It decides which
subgoals are allowed, chooses among them, collects each episode's transition from what
HDQN tells it (episode begun, reward, episode ended), and learns on HDQN's clock.
Its update is SB3's own. The subgoals allowed come from one source, the env: asked live
at every choice, and read from ``info["final_subgoals"]`` where a game was cut short
(the state a truncated transition bootstraps from, which the VecEnv's auto-reset has
left behind). Beside it, the pure pieces: the masked ε-greedy choice, and where the
meta replay buffer is saved (the check of the env it drives and the subgoal list are in
:mod:`~sb3_prl.learn.hdqn.subgoals`). ``docs/hdqn.md`` tells the whole story.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictReplayBuffer
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.dqn import DQN

from sb3_prl.common import contract as keys
from sb3_prl.learn.hdqn.policies import MASK_KEY, META_KEYS, MetaPolicy, meta_space

# SB3 logs the meta DQN's update under train/, as the controller's; HDQN logs it under meta/.
_LOG_NAMES = {"rollout/exploration_rate": "rollout/meta_exploration_rate"}


def choice_kinds(mode: str, mask_subgoals: bool) -> tuple[str, ...]:
    """The kinds of subgoal list (:data:`~sb3_prl.common.contract.SUBGOAL_CHOICES`) a
    meta-controller chooses from, in order: the first that names any subgoal is the one.

    The planner's candidates (``"planner"``); else the task's actions applicable now
    (``mask_subgoals``), or all of the task's where none is (a dead end); else all.
    """
    if mode == "planner":
        return ("candidates",)
    return ("applicable", "all") if mask_subgoals else ("all",)


def masked_choice(
    q_values: np.ndarray, mask: np.ndarray, epsilon: float, deterministic: bool
) -> np.ndarray:
    """Per row, the best allowed subgoal (a random allowed one with probability ``epsilon``
    unless ``deterministic``); -1 where the mask allows nothing."""
    q_values = np.where(mask, q_values, -np.inf)
    choice = np.where(mask.any(axis=1), q_values.argmax(axis=1), -1)
    if not deterministic:
        for row in range(len(choice)):
            allowed = np.flatnonzero(mask[row])
            if len(allowed) and np.random.rand() < epsilon:
                choice[row] = np.random.choice(allowed)
    return choice


def meta_buffer_path(path: str | Path | io.BufferedIOBase) -> Path | None:
    """``buffer.pkl`` -> ``buffer_meta.pkl`` (SB3 adds ``.pkl`` to a bare name too)."""
    if not isinstance(path, str | Path):
        return None
    path = Path(path)
    if path.suffix == "":
        path = Path(f"{path}.pkl")
    return path.with_name(f"{path.stem}_meta.pkl")


class MetaDQN(DQN):
    """The meta-controller: SB3's DQN from meta states to subgoals, with no env of its own.

    Its observations are :func:`~sb3_prl.learn.hdqn.policies.meta_space`'s (the meta state
    and the mask of the subgoals allowed there), its policy a
    :class:`~sb3_prl.learn.hdqn.policies.MetaPolicy`, whose masked values make SB3's
    :meth:`train` maximise the TD target over the allowed subgoals only. Its replay buffer
    takes one env's transitions at a time (meta transitions of different envs end at
    different steps). What it logs goes to HDQN's logger, ``train/*`` as ``meta/*``. It
    chooses by :meth:`predict_subgoal`, masked; DQN's ``predict`` knows no mask.

    :param goal_space: PRL's goal-augmented Dict space of the controller.
    :param subgoal_names: the subgoals to choose among, as :func:`read_subgoals` gives them.
    :param mode: ``"learned"`` (among all subgoals, masked by ``mask_subgoals``) or
        ``"planner"`` (among the planner's candidates).
    :param mask_subgoals: in ``"learned"`` mode, only subgoals whose preconditions hold.
    :param net_arch: hidden layers of the meta Q-network.
    :param n_envs: envs HDQN steps at once: ``target_update_interval`` counts env steps.
    :param kwargs: SB3 :class:`~stable_baselines3.dqn.DQN` arguments (``learning_rate``,
        ``buffer_size``, ``batch_size``, ``gamma``, ``target_update_interval``, the
        ``exploration_*`` of the meta ε, ...), without env, policy or replay buffer.
    """

    policy: MetaPolicy
    replay_buffer: DictReplayBuffer

    def __init__(
        self,
        goal_space: spaces.Dict,
        subgoal_names: list[str],
        mode: str,
        mask_subgoals: bool,
        net_arch: list[int],
        n_envs: int = 1,
        **kwargs: Any,
    ) -> None:
        super().__init__(
            MetaPolicy,
            None,  # type: ignore[arg-type]  # no env, as SB3's own load() builds a model
            policy_kwargs={"net_arch": net_arch},
            replay_buffer_kwargs={"handle_timeout_termination": False},
            _init_setup_model=False,
            **kwargs,
        )
        self.subgoal_names = subgoal_names
        self.mode = mode
        self.mask_subgoals = mask_subgoals
        self.observation_space = meta_space(goal_space, len(subgoal_names))
        self.action_space = spaces.Discrete(len(subgoal_names))
        self.n_envs = 1  # the replay buffer takes one env's transitions at a time
        self._setup_model()
        # HDQN's envs, set once: target_update_interval counts the steps of all of them.
        self.n_envs = n_envs
        self.exploration_rate = self.exploration_initial_eps
        self.set_logger(Logger(folder=None, output_formats=[]))
        self.open_transitions(0)

    # ------------------------------------------------------------------ choosing
    def allowed_subgoals(self, names_of: Callable[[str], list[str]]) -> np.ndarray:
        """The mask of the subgoals an env may be given; ``names_of(kind)`` is the env's
        list of that kind (:func:`choice_kinds`), asked live or read from a game's end.

        The env is the one source, not the goal encoding: with a ``problem_fn`` the task
        changes with the layout, static facts decide what applies, and an action of the
        universe that this layout lacks cannot be set.
        """
        mask = np.zeros(len(self.subgoal_names), dtype=bool)
        for kind in choice_kinds(self.mode, self.mask_subgoals):
            mask = self._mask_of(names_of(kind))
            if mask.any():
                break
        return mask

    @staticmethod
    def ask(call: Callable[..., list[str]]) -> Callable[[str], list[str]]:
        """``names_of`` for :meth:`allowed_subgoals` from ``call(member, *args)`` on an env."""

        def names_of(kind: str) -> list[str]:
            member, args = keys.SUBGOAL_CHOICES[kind]
            return call(member, *args)

        return names_of

    def _mask_of(self, names: list[str]) -> np.ndarray:
        allowed = set(names)
        return np.array([name in allowed for name in self.subgoal_names], dtype=bool)

    def predict_subgoal(
        self,
        observation: Mapping[str, np.ndarray],
        mask: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> np.ndarray:
        """The subgoal indices (into ``subgoal_names``) chosen for meta states.

        :param observation: a meta state or a goal-augmented observation (its
            ``desired_goal`` is ignored), single or batched.
        :param mask: subgoals allowed (True), shape ``(n_subgoals,)`` or batched, as
            :meth:`allowed_subgoals` reads them off the env; default all of them.
        :param deterministic: greedy if True, else ε-greedy with the current ε.
        :return: one index per observation (a 0-d array for a single one); -1 where the
            mask allows nothing.
        """
        obs = {key: np.asarray(observation[key]) for key in META_KEYS}
        single = obs[keys.ACHIEVED_GOAL].ndim == 1  # a vector, see check_goal_space
        if single:
            obs = {key: value[None] for key, value in obs.items()}
        n, n_subgoals = obs[keys.ACHIEVED_GOAL].shape[0], len(self.subgoal_names)
        mask = np.ones((n, n_subgoals), dtype=bool) if mask is None else mask
        mask = np.asarray(mask, dtype=bool).reshape(n, n_subgoals)
        self.policy.set_training_mode(False)
        obs_tensor, _ = self.policy.obs_to_tensor({**obs, MASK_KEY: mask.astype(np.float32)})
        with th.no_grad():
            q_values = self.q_net(obs_tensor).cpu().numpy()
        choice = masked_choice(q_values, mask, self.exploration_rate, deterministic)
        return choice[0] if single else choice

    def choose_subgoal(
        self, env: gym.Env, observation: dict[str, np.ndarray], deterministic: bool = True
    ) -> tuple[dict[str, np.ndarray], str]:
        """Choose and set the subgoal of a single env right after its reset.

        For game loops and evaluation outside HDQN's ``learn``: ``obs, _ = env.reset()``,
        then ``obs, subgoal = model.choose_subgoal(env, obs)``, then the controller acts
        (:func:`~sb3_prl.core.evaluation.evaluate_games` does this).

        :param env: a (non-vectorised) PlannerGuidedWrapper-wrapped env.
        :param observation: the observation ``reset()`` returned.
        :param deterministic: greedy meta choice if True.
        :return: the observation with the chosen subgoal, and the subgoal's name (the
            wrapper's own subgoal where no candidate was allowed).
        """
        mask = self.allowed_subgoals(self.ask(lambda name, *a: env.get_wrapper_attr(name)(*a)))
        choice = int(self.predict_subgoal(observation, mask, deterministic=deterministic))
        if choice < 0:
            return observation, env.get_wrapper_attr(keys.SUBGOAL).name
        name = self.subgoal_names[choice]
        return env.get_wrapper_attr(keys.SET_SUBGOAL)(name), name

    # ------------------------------------------------------------------ HDQN's VecEnv
    def allowed_in(self, env: VecEnv, index: int) -> np.ndarray:
        """The subgoals env ``index`` of HDQN's VecEnv may be given now, as a boolean mask."""
        return self.allowed_subgoals(
            self.ask(lambda name, *args: env.env_method(name, *args, indices=[index])[0])
        )

    def begin_in(
        self,
        env: VecEnv,
        index: int,
        last_obs: dict[str, np.ndarray],
        mask: np.ndarray | None = None,
    ) -> None:
        """Choose the subgoal of env ``index``'s new controller episode, and set it in the env.

        :param last_obs: HDQN's observation of all envs; env ``index``'s desired goal in it
            becomes the chosen subgoal's.
        :param mask: the subgoals allowed; default :meth:`allowed_in`'s.
        """
        start = {key: np.array(last_obs[key][index]) for key in META_KEYS}
        mask = self.allowed_in(env, index) if mask is None else mask
        choice = self.begin(index, start, mask)
        if choice >= 0:
            name = self.subgoal_names[choice]
            obs = env.env_method(keys.SET_SUBGOAL, name, indices=[index])[0]
            # set_subgoal changes the desired goal only; the rest already went through
            # the VecEnv's wrappers (an image transpose, say), so it is kept as it is.
            last_obs[keys.DESIRED_GOAL][index] = obs[keys.DESIRED_GOAL]

    def after_step(
        self,
        env: VecEnv,
        last_obs: dict[str, np.ndarray],
        dones: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """Take in one step of HDQN's VecEnv: every env's extrinsic reward, and where a
        controller episode ended, its transition and the next episode's subgoal."""
        for index, info in enumerate(infos):
            self.add_reward(index, float(info.get(keys.EXTRINSIC_REWARD, 0.0)))
            if dones[index]:  # the next controller episode has begun (auto-reset)
                next_mask = self.allowed_in(env, index)
                self.end(index, info, next_mask)
                self.begin_in(env, index, last_obs, next_mask)

    # ------------------------------------------------------------------ transitions
    def open_transitions(self, n_envs: int) -> None:
        """Forget the transitions in progress, one slot per env of HDQN's VecEnv."""
        self._starts: list[dict[str, np.ndarray] | None] = [None] * n_envs
        self._choices = np.full(n_envs, -1, dtype=np.int64)
        self._returns = np.zeros(n_envs, dtype=np.float64)

    def transitions_open(self, n_envs: int) -> bool:
        """Whether every one of ``n_envs`` envs has a controller episode in progress."""
        return len(self._starts) == n_envs and None not in self._starts

    def begin(self, index: int, start: dict[str, np.ndarray], mask: np.ndarray) -> int:
        """Choose the subgoal of env ``index``'s new controller episode (ε-greedy).

        :param index: the env, in HDQN's VecEnv.
        :param start: the meta state at the choice.
        :param mask: the subgoals allowed there.
        :return: the subgoal's index, or -1 where none is allowed.
        """
        choice = int(self.predict_subgoal(start, mask, deterministic=False))
        self._starts[index] = {**start, MASK_KEY: mask.astype(np.float32)}
        self._choices[index] = choice
        self._returns[index] = 0.0
        return choice

    def add_reward(self, index: int, extrinsic_reward: float) -> None:
        """Add a step's extrinsic reward to env ``index``'s controller episode."""
        self._returns[index] += extrinsic_reward

    def end(self, index: int, info: Mapping[str, Any], next_mask: np.ndarray) -> None:
        """Store the transition of env ``index``'s controller episode, which has just ended.

        ``s'`` is its last observation, the VecEnv's ``terminal_observation`` (not the
        first one of the next episode, nor of a new game). The transition is terminal if
        the game ended, not by a time limit. None is stored where no subgoal was chosen.

        :param index: the env, in HDQN's VecEnv.
        :param info: the info of the episode's last step.
        :param next_mask: the subgoals allowed at the next choice, made at ``s'`` itself
            if the game goes on. Where the game ended the env has been reset since: the
            mask at ``s'`` is then ``info["final_subgoals"]``'s if it was cut short (the
            TD target bootstraps from ``s'``), and none if it ended (nothing follows).
        :raises RuntimeError: at a game cut short without ``info["final_subgoals"]`` (an
            env that :meth:`HDQN._setup_learn` did not configure).
        """
        start, terminal = self._starts[index], info.get("terminal_observation")
        if start is None or self._choices[index] < 0 or terminal is None:
            return
        end = {key: np.asarray(terminal[key]) for key in META_KEYS}
        game = info.get(keys.GAME_EPISODE)
        truncated = bool(info.get("TimeLimit.truncated", False)) or bool(
            game is not None and game.get("truncated", False)
        )
        if game is not None and not truncated:
            next_mask = np.zeros_like(next_mask)
        elif game is not None:
            final = info.get(keys.FINAL_SUBGOALS)
            if final is None:
                raise RuntimeError(
                    f"a game was cut short without info[{keys.FINAL_SUBGOALS!r}]: the env "
                    "must be configured with final_subgoals=choice_kinds(...) (HDQN's "
                    "learn does this), or the next state's subgoals are unknown"
                )
            next_mask = self.allowed_subgoals(final.__getitem__)
        self.replay_buffer.add(
            {key: value[None] for key, value in start.items()},
            {**{key: value[None] for key, value in end.items()}, MASK_KEY: next_mask[None]},
            np.array([[self._choices[index]]]),
            np.array([self._returns[index]], dtype=np.float32),
            np.array([game is not None and not truncated]),
            [{}],
        )

    # ------------------------------------------------------------------ learning
    def continue_from(self, n_calls: int, progress_remaining: float) -> None:
        """Take up HDQN's clock (a loaded model goes on with the ε it had reached and the
        phase of its target updates): ``n_calls`` steps of HDQN's VecEnv so far."""
        self._n_calls = n_calls
        self._current_progress_remaining = progress_remaining
        self.exploration_rate = self.exploration_schedule(progress_remaining)

    def step(self, progress_remaining: float, logger: Logger) -> None:
        """SB3's per-step update (target network, ε), after each step of HDQN's VecEnv.

        :param progress_remaining: HDQN's progress, from 1 to 0, that anneals the meta ε.
        :param logger: HDQN's logger.
        """
        self._current_progress_remaining = progress_remaining
        self._on_step()
        self._report(logger)

    def train_meta(self, gradient_steps: int, progress_remaining: float, logger: Logger) -> None:
        """SB3's DQN update, once the buffer holds ``max(batch_size, learning_starts)``.

        :param gradient_steps: meta gradient steps (none if 0).
        :param progress_remaining: HDQN's progress, for the learning rate schedule.
        :param logger: HDQN's logger.
        """
        size = self.replay_buffer.size()
        if gradient_steps < 1 or size < max(self.batch_size, self.learning_starts, 1):
            return
        self._current_progress_remaining = progress_remaining
        self.train(gradient_steps, self.batch_size)
        logger.record("meta/transitions", size)
        self._report(logger)

    def _report(self, logger: Logger) -> None:
        """Hand what SB3 logged here to HDQN's logger, under the meta-controller's names."""
        own = self.logger
        for key, value in own.name_to_value.items():
            name = _LOG_NAMES.get(key, key.replace("train/", "meta/", 1))
            logger.record(name, value, exclude=own.name_to_excluded.get(key))
        own.dump()
