"""PlannerGuidedWrapper: a planner as the meta-controller of any gymnasium env.

One step, in full::

    base env --obs, info--> atoms(env, obs, info) --> W(s), a set of fluent facts
    plan still valid? advance it; else look up the plan cache; else search
    next plan action a --U(a)--> subgoal g (facts that must hold / must not hold)
    Dict obs {observation, achieved_goal: enc(W(s)), desired_goal: enc(g)}
    reward = compute_reward(achieved_goal, desired_goal, info) + extrinsic share

One controller episode is one subgoal. It ends when the subgoal is reached
(terminated, intrinsic reward), when the symbolic state changes into anything else
(terminated, no reward: a deviation is a failure, and bootstrapping through it would
make a wrong move look almost as good as a right one), or after ``max_subgoal_steps``
(truncated). The game itself is not reset by that: the next ``reset()`` continues from
where it is with a fresh plan, as SB3's ``EpisodicLifeEnv`` does after a lost life.

Game episodes stay measurable: wrap the *base* env in SB3's ``Monitor`` (inside this
wrapper), and SB3 logs game returns and lengths; the info of a game's last step also
carries ``game_episode``, a :class:`~sb3_prl.common.contract.GameEpisode`
(``r``, ``l``, ``is_success``, ``truncated``, ``plan_length``, ``replans``).

This module is the gym API; the pieces it composes live in their own modules:
:mod:`sb3_prl.core.goals` (subgoals, goal encoding, rewards), :mod:`sb3_prl.planning.layouts` (one
grounded task per layout), :mod:`sb3_prl.planning.domains` (bundled domains),
:mod:`sb3_prl.common.imports` (``"module:name"`` strings) and
:mod:`sb3_prl.common.contract` (the info keys).
"""

from __future__ import annotations

import copy
import time
import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_prl.common import contract as keys
from sb3_prl.common.contract import GameEpisode, SubgoalOutcome
from sb3_prl.common.finite import check_step
from sb3_prl.common.imports import resolve_callable
from sb3_prl.core.goals import (
    GoalEncoding,
    Subgoal,
    SubgoalFn,
    as_subgoal,
    default_subgoal,
    goal_reached,
    info_flag,
)
from sb3_prl.core.snapshots import EnvState, Snapshottable, restore_env_state, save_env_state
from sb3_prl.planning import (
    GroundAction,
    GroundedTask,
    Plan,
    Planner,
    PlanStatus,
    PlanTracker,
    State,
    UnsolvableError,
    make_planner,
)
from sb3_prl.planning.domains import resolve_pddl
from sb3_prl.planning.layouts import LayoutTasks

# Moved to their own modules; still importable from here.
__all__ = [
    "AtomsFn",
    "PRLState",
    "PlannerGuidedWrapper",
    "ProblemFn",
    "RewardMode",
    "Subgoal",
    "SubgoalFn",
    "default_subgoal",
    "find_prl_wrapper",
    "resolve_callable",
    "resolve_pddl",
]

AtomsFn = Callable[[gym.Env, Any, dict[str, Any]], Iterable[str]]
ProblemFn = Callable[[gym.Env], "str | Path"]
RewardMode = Literal["intrinsic", "extrinsic", "both"]


@dataclass(frozen=True)
class PRLState:
    """A snapshot of a PRL game (see :meth:`PlannerGuidedWrapper.get_state`)."""

    env: EnvState
    atoms: Any
    task: GroundedTask
    tracker: PlanTracker
    plan: Plan | None
    plan_index: int
    plan_status: PlanStatus
    obs: Any
    info: dict[str, Any]
    state: State
    start_state: State
    subgoal: Subgoal
    plan_names: tuple[str, ...]
    subgoal_steps: int


class PlannerGuidedWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Wraps an env so that an agent learns to reach a planner's subgoals one by one.

    Implements PRL (Yang, Das, Wayllace, Taylor, "Using Symbolic Planning with Deep RL
    to Improve Learning"). Observations are goal-augmented Dicts (``observation``,
    ``achieved_goal``, ``desired_goal``), so stock SB3 algorithms, and SB3's
    ``HerReplayBuffer``, train on it unchanged.

    Goal encoding: one slot per grounded fluent fact, in the order of :attr:`facts`.
    ``achieved_goal[i]`` is 1 when fact ``i`` holds, else 0. ``desired_goal[i]`` is 1
    when fact ``i`` must hold, -1 when it must not, 0 when it does not matter.

    :param env: the base env. Put SB3's ``Monitor`` on it to log game episodes.
    :param domain: path of the PDDL domain, or the name of a bundled domain
        (``"keydoor"``), which YAML configs can spell.
    :param problem: path of the PDDL problem (objects, static facts, goal; its fluent
        ``:init`` facts are replaced by ``atoms()``); a bundled domain's name means its
        ``problem.pddl``.
    :param atoms: W, ``atoms(env, obs, info)`` -> the fluent facts that hold now, with or
        without parentheses. ``env`` is the base env given here. A ``"module:name"``
        string is imported (for YAML configs); if it names a class, an instance is made.
    :param planner: ``"pyperplan"``, ``"fast-downward"`` or a :class:`Planner`.
    :param planner_kwargs: arguments of the planner named by ``planner``.
    :param subgoal_fn: U, ``subgoal_fn(action, state)`` -> a :class:`Subgoal` or a pair
        (facts that must hold, facts that must not); default :func:`default_subgoal`.
    :param reward_mode: ``"intrinsic"`` (subgoal rewards only), ``"extrinsic"`` (the
        env's reward only) or ``"both"``.
    :param intrinsic_reward: the reward for reaching a subgoal.
    :param extrinsic_scale: the factor on the env's reward, where it counts.
    :param step_penalty: subtracted from the intrinsic reward on every step.
    :param deviation_penalty: subtracted when the symbolic state changes into anything
        but the subgoal.
    :param max_subgoal_steps: steps after which a controller episode is truncated.
    :param end_on_subgoal: end the controller episode when its subgoal is reached or
        fails (default). If False, one episode is one game, and the desired goal changes
        in the observation that follows a subgoal's end.
    :param end_game_on_goal: when the planning goal holds, end the game: the next
        ``reset()`` resets the base env.
    :param on_unsolvable: ``"warn"`` (once; the planning goal becomes the desired goal and
        ``plan_status`` says ``unsolvable``) or ``"raise"`` (:class:`UnsolvableError`).
    :param cache_size: states whose plans the LRU cache keeps.
    :param problem_fn: the layout as input: ``problem_fn(env)`` -> the PDDL problem (its
        text, or a path) of the layout the base env has just built, called after every
        reset of the base env. The task is grounded only for a problem text not seen
        before (an LRU cache of ``task_cache_size`` tasks, each with its own plan cache),
        so write only what the layout fixes: fluent ``:init`` facts are placeholders.
        ``problem`` still fixes the goal encoding: every fluent fact of a layout's task
        must be one of its facts, so that one observation space serves every layout
        (write it over a fixed universe of objects, or with layout-free places).
    :param task_cache_size: grounded layout tasks kept.
    :param max_game_steps: end a game (truncated) after this many steps since its real
        reset. Needed with snapshot restores (:meth:`get_state`), which rewind an
        emulator's own frame counter and so its time limit; None leaves it to the env.
    :param timeout_terminates: a subgoal's step limit ends its attempt as a failure
        (terminated, no reward) instead of a truncation. A truncated attempt is
        bootstrapped, so standing still until the limit is valued almost as highly as any
        move and, with DQN's overestimation, can come to look best; a terminal timeout
        grounds it at zero. The observation does not show the steps left, so this is a
        deliberate approximation, as in h-DQN's controller episodes.
    :param hindsight: on a deviation, also report the subgoals of the other valid steps
        the agent did instead (:meth:`hindsight_subgoals`) in ``info["hindsight_goals"]``
        (desired-goal vectors) and ``info["hindsight_rewards"]`` (this step's reward under
        each), for a replay buffer that stores the attempt again as their success
        (:class:`sb3_prl.learn.buffers.DictNStepReplayBuffer`). Off: info is as it always was.
    :param check_finite: raise :class:`~sb3_prl.common.finite.NonFiniteError` on the first
        NaN or infinity in the base env's observation or reward, naming its key, index and
        step, before it reaches ``atoms()`` or a replay buffer. Off by default (it costs
        an ``np.isfinite`` per step).
    """

    def __init__(
        self,
        env: gym.Env,
        domain: str | Path,
        problem: str | Path,
        atoms: AtomsFn,
        planner: str | Planner = "pyperplan",
        *,
        planner_kwargs: dict[str, Any] | None = None,
        subgoal_fn: SubgoalFn | None = None,
        reward_mode: RewardMode = "intrinsic",
        intrinsic_reward: float = 1.0,
        extrinsic_scale: float = 1.0,
        step_penalty: float = 0.0,
        deviation_penalty: float = 0.0,
        max_subgoal_steps: int = 500,
        end_on_subgoal: bool = True,
        end_game_on_goal: bool = True,
        on_unsolvable: Literal["warn", "raise"] = "warn",
        cache_size: int = 1024,
        problem_fn: ProblemFn | None = None,
        task_cache_size: int = 64,
        max_game_steps: int | None = None,
        hindsight: bool = False,
        timeout_terminates: bool = False,
        check_finite: bool = False,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self,
            domain=domain,
            problem=problem,
            atoms=atoms,
            planner=planner,
            planner_kwargs=planner_kwargs,
            subgoal_fn=subgoal_fn,
            reward_mode=reward_mode,
            intrinsic_reward=intrinsic_reward,
            extrinsic_scale=extrinsic_scale,
            step_penalty=step_penalty,
            deviation_penalty=deviation_penalty,
            max_subgoal_steps=max_subgoal_steps,
            end_on_subgoal=end_on_subgoal,
            end_game_on_goal=end_game_on_goal,
            on_unsolvable=on_unsolvable,
            cache_size=cache_size,
            problem_fn=problem_fn,
            task_cache_size=task_cache_size,
            max_game_steps=max_game_steps,
            hindsight=hindsight,
            timeout_terminates=timeout_terminates,
            check_finite=check_finite,
        )
        gym.Wrapper.__init__(self, env)
        if reward_mode not in ("intrinsic", "extrinsic", "both"):
            raise ValueError(
                f"reward_mode must be intrinsic, extrinsic or both, got {reward_mode!r}"
            )
        if on_unsolvable not in ("warn", "raise"):
            raise ValueError(f"on_unsolvable must be 'warn' or 'raise', got {on_unsolvable!r}")
        if max_subgoal_steps < 1:
            raise ValueError(f"max_subgoal_steps must be >= 1, got {max_subgoal_steps}")
        domain, problem = resolve_pddl(domain, problem)
        atoms = resolve_callable(atoms, "atoms")
        if subgoal_fn is not None:
            subgoal_fn = resolve_callable(subgoal_fn, "subgoal_fn")
        self.task = GroundedTask(domain, problem)
        self.planner = make_planner(planner, **(planner_kwargs or {}))
        self.tracker = PlanTracker(self.task, self.planner, cache_size=cache_size)
        # The goal encoding is the task of ``problem``'s, for good: layouts change tasks.
        self.encoding = GoalEncoding(self.task.facts)
        self.domain_file, self.problem_file = domain, problem
        self.problem_fn = None if problem_fn is None else resolve_callable(problem_fn, "problem_fn")
        self.cache_size = cache_size
        self.task_cache_size = max(1, int(task_cache_size))
        self.layouts = LayoutTasks(
            domain, self.encoding.facts, problem, self.planner, cache_size, self.task_cache_size
        )
        self.atoms_fn = atoms
        self.subgoal_fn = subgoal_fn or default_subgoal
        self.reward_mode = reward_mode
        self.intrinsic_weight = 0.0 if reward_mode == "extrinsic" else float(intrinsic_reward)
        self.extrinsic_weight = 0.0 if reward_mode == "intrinsic" else float(extrinsic_scale)
        self.step_penalty = float(step_penalty)
        self.deviation_penalty = float(deviation_penalty)
        self.max_subgoal_steps = int(max_subgoal_steps)
        if max_game_steps is not None and max_game_steps < 1:
            raise ValueError(f"max_game_steps must be >= 1 or None, got {max_game_steps}")
        self.max_game_steps = max_game_steps
        if hindsight and not end_on_subgoal:
            raise ValueError("hindsight needs end_on_subgoal=True: an attempt must be an episode")
        self.hindsight = hindsight
        self.timeout_terminates = bool(timeout_terminates)
        self.check_finite = bool(check_finite)
        self.end_on_subgoal = end_on_subgoal
        self.end_game_on_goal = end_game_on_goal
        self.on_unsolvable = on_unsolvable

        n = len(self.encoding)
        goal_space = spaces.Box(-1.0, 1.0, shape=(n,), dtype=np.float32)
        self.observation_space = spaces.Dict(
            {
                keys.OBSERVATION: env.observation_space,
                keys.ACHIEVED_GOAL: goal_space,
                keys.DESIRED_GOAL: goal_space,
            }
        )
        self._game_over = True
        self._warned_unsolvable = False
        self._obs: Any = None
        self._info: dict[str, Any] = {}
        self._state: State = frozenset()
        self._start_state: State = frozenset()
        self._subgoal = Subgoal(self.task.goal)
        self._desired = np.zeros(n, dtype=np.float32)
        self._plan_names: list[str] = []
        self._subgoal_steps = 0
        self._game_return = 0.0
        self._game_length = 0
        self._game_plan_length = 0
        self._game_replans_start = 0
        self.subgoals_reached = 0

    # ------------------------------------------------------------------ encoding
    @property
    def facts(self) -> tuple[str, ...]:
        """The grounded fluent facts, in the order of the goal vectors' slots."""
        return self.encoding.facts

    @property
    def groundings(self) -> int:
        """Layout tasks grounded so far (the misses of the layout cache, see ``problem_fn``)."""
        return self.layouts.groundings

    def encode_state(self, state: Iterable[str]) -> np.ndarray:
        """The achieved-goal vector of a symbolic state (1 where a fact holds)."""
        return self.encoding.encode_state(state)

    def encode_subgoal(self, subgoal: Subgoal) -> np.ndarray:
        """The desired-goal vector of a subgoal (1 must hold, -1 must not, 0 free)."""
        return self.encoding.encode_subgoal(subgoal)

    def symbolic_state(self, obs: Any, info: dict[str, Any]) -> State:
        """W(s): the fluent facts that hold, from the user's ``atoms()``."""
        return self.task.state(self.atoms_fn(self.env, obs, info))

    # ------------------------------------------------------------------ GoalEnv API
    def compute_reward(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any
    ) -> np.ndarray:
        """The intrinsic reward, vectorised over a batch (shape ``(batch,)``) for HER."""
        success = goal_reached(achieved_goal, desired_goal)
        reward = np.where(success, self.intrinsic_weight, 0.0) - self.step_penalty
        if self.deviation_penalty:
            deviated = info_flag(info, keys.DEVIATION) & ~success
            reward = reward - self.deviation_penalty * deviated
        return reward.astype(np.float32)

    def compute_terminated(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any
    ) -> np.ndarray:
        """A controller episode terminates when its subgoal is reached or has failed."""
        ended = goal_reached(achieved_goal, desired_goal) | info_flag(info, keys.DEVIATION)
        if self.timeout_terminates:
            ended = ended | info_flag(info, keys.SUBGOAL_TIMEOUT)
        return ended

    def compute_truncated(
        self, achieved_goal: np.ndarray, desired_goal: np.ndarray, info: Any
    ) -> np.ndarray:
        """A controller episode is truncated when it runs out of steps."""
        return info_flag(info, keys.SUBGOAL_TIMEOUT) & ~self.compute_terminated(
            achieved_goal, desired_goal, info
        )

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Start a controller episode: continue the game unless it is over (or seeded)."""
        if self._game_over or seed is not None or (options or {}).get("reset_game", False):
            self._obs, info = self.env.reset(seed=seed, options=options)
            if self.check_finite:
                check_step(self._obs, None, step=0)
            if self.problem_fn is not None:
                self.task, self.tracker = self.layouts.load(self.problem_fn(self.env))
            self._info = dict(info)
            self._game_over = False
            self._game_return, self._game_length = 0.0, 0
            self.tracker.reset()
            self._state = self.symbolic_state(self._obs, self._info)
            self._begin_subgoal()
            self._game_replans_start = self.tracker.replans
            self._game_plan_length = len(self.tracker.remaining)
        else:
            self._begin_subgoal()
        info = {**self._info, **self._plan_info()}
        return self._observation(), info

    def step(self, action: Any) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        obs, extrinsic, terminated, truncated, base_info = self.env.step(action)
        if self.check_finite:
            check_step(obs, extrinsic, step=self._game_length + 1)
        self._obs, self._info = obs, dict(base_info)
        self._game_return += float(extrinsic)
        self._game_length += 1
        self._subgoal_steps += 1
        if self.max_game_steps is not None and self._game_length >= self.max_game_steps:
            truncated = True
        state = self.symbolic_state(obs, self._info)
        self._state = state

        achieved = self._subgoal.reached(state)
        deviated = not achieved and state != self._start_state
        timeout = self._subgoal_steps >= self.max_subgoal_steps
        goal_holds = self.task.goal_reached(state)
        game_over = terminated or truncated or (goal_holds and self.end_game_on_goal)
        self.subgoals_reached += achieved

        reward = (
            (self.intrinsic_weight if achieved else 0.0)
            - self.step_penalty
            - (self.deviation_penalty if deviated else 0.0)
            + self.extrinsic_weight * float(extrinsic)
        )
        outcome = _outcome(achieved, deviated, timeout, game_over)
        info = self._info
        info.update(
            {
                keys.EXTRINSIC_REWARD: float(extrinsic),
                keys.SUBGOAL: self._subgoal.name,
                keys.SUBGOAL_ACHIEVED: achieved,
                keys.DEVIATION: deviated,
                keys.SUBGOAL_TIMEOUT: timeout and not (achieved or deviated),
                keys.SUBGOAL_OUTCOME: None if outcome is None else outcome.value,
                keys.SUBGOAL_STEPS: self._subgoal_steps,
                keys.IS_SUCCESS: goal_holds,
            }
        )
        achieved_goal = self.encode_state(state)
        desired_goal = self._desired.copy()
        if self.hindsight and deviated:
            self._report_hindsight(info, achieved_goal, float(extrinsic))
        if game_over:
            self._finish_game(info, goal_holds, bool(truncated and not terminated))
        if self.end_on_subgoal:
            episode_terminated = (
                terminated
                or achieved
                or deviated
                or (game_over and not truncated)
                or (timeout and self.timeout_terminates)
            )
            episode_truncated = not episode_terminated and (truncated or timeout)
        else:
            episode_terminated = terminated or (goal_holds and self.end_game_on_goal)
            episode_truncated = not episode_terminated and truncated
            if (achieved or deviated or timeout) and not game_over:
                self._begin_subgoal()  # the next observation carries the next subgoal
                desired_goal = self._desired.copy()
        info.update(self._plan_info())
        observation = {
            keys.OBSERVATION: obs,
            keys.ACHIEVED_GOAL: achieved_goal,
            keys.DESIRED_GOAL: desired_goal,
        }
        return observation, reward, episode_terminated, episode_truncated, info

    def end_game(self, info: dict[str, Any]) -> GameEpisode:
        """End the game in progress now, as a truncated one, reported in ``info``.

        For a training protocol that abandons a game the base env has not ended (a
        curriculum's restart): call it with the info of the step just taken, so that the
        game's steps are reported once, on that step, and not silently dropped by the next
        real reset. ``info`` gets the ``game_episode``, and, with SB3's ``Monitor`` on the
        base env, Monitor's row and its ``episode`` (which SB3 logs), as a game the base
        env ended itself would have. The next :meth:`reset` resets the base env.

        :raises RuntimeError: when no game is in progress.
        """
        if self._game_over:
            raise RuntimeError("end_game() needs a game in progress")
        _close_monitor_episode(self.env, info)
        return self._finish_game(info, self.task.goal_reached(self._state), truncated=True)

    def _finish_game(self, info: dict[str, Any], is_success: bool, truncated: bool) -> GameEpisode:
        """Mark the game over and put its :class:`GameEpisode` into the info of its last step."""
        self._game_over = True
        game: GameEpisode = {
            "r": self._game_return,
            "l": self._game_length,
            "is_success": is_success,
            "truncated": truncated,
            "plan_length": self._game_plan_length,
            "replans": self.tracker.replans - self._game_replans_start,
        }
        info[keys.GAME_EPISODE] = game
        return game

    def set_subgoal(self, subgoal: str | GroundAction | Subgoal) -> dict[str, Any]:
        """Replace the planner's subgoal for the controller episode that just began.

        For a learned meta-controller (h-DQN): call it right after ``reset()``, before
        the first step; it returns the observation with the new desired goal. A ground
        action (or its name, in any case and spacing) goes through U, as the planner's
        actions do.

        :raises ValueError: for a name that is no ground action of the task, or a subgoal
            with facts the goal encoding lacks.
        :raises RuntimeError: once the controller episode has taken a step.
        """
        if self._subgoal_steps:
            raise RuntimeError("set_subgoal() must come right after reset(), before any step")
        if isinstance(subgoal, str):
            action = self.task.find_action(subgoal)
            if action is None:
                raise ValueError(f"no ground action {subgoal!r} in {self.task.domain_file}")
            subgoal = action
        if isinstance(subgoal, GroundAction):
            subgoal = self._apply_subgoal_fn(subgoal)
        self._set(subgoal)
        return self._observation()

    def hindsight_subgoals(self, state: State | None = None) -> list[Subgoal]:
        """The subgoals of other valid steps that reaching ``state`` (default: now) achieved.

        The U(a) of each ground action applicable where the attempt began that holds in
        ``state`` and did not hold at the start: the agent did a valid step, only not the
        planned one. A subgoal that already held is left out, so that standing still, or
        facts that were true anyway, are never paid for (plain HER "future" goals are).
        """
        state = self._state if state is None else state
        start = self._start_state
        found = []
        for action in self.task.actions:
            if action.applicable(start):
                subgoal = self._apply_subgoal_fn(action, start)
                if subgoal.reached(state) and not subgoal.reached(start):
                    found.append(subgoal)
        return found

    def candidate_subgoals(self) -> list[str]:
        """The ground actions applicable now that start some optimal plan."""
        return [action.name for action in self.tracker.optimal_actions(self._state)]

    def task_subgoals(self, applicable: bool = True) -> list[str]:
        """The ground actions of the task planned on now, those applicable now by default.

        What a learned meta-controller may choose. With a ``problem_fn`` the task changes
        with the layout, and its actions are a subset of the universe's: a universe action
        that this layout lacks (a door it does not have) cannot be set. Applicability is
        checked here, static facts included, which the goal encoding leaves out.
        """
        actions = self.task.actions
        if applicable:
            return [action.name for action in actions if action.applicable(self._state)]
        return [action.name for action in actions]

    # ------------------------------------------------------------------ snapshots
    def get_state(self) -> PRLState:
        """Snapshot the game at this point: the env, the detector's state and the plan.

        Take it right after :meth:`reset` (an attempt's start) and :meth:`restore` it to
        retry that attempt. The game's own counters (return, length) are not part of it:
        a restore continues the same game, and every step still counts.
        """
        if self._game_over:
            raise RuntimeError("get_state() needs a game in progress: call reset() first")
        atoms_state = (
            self.atoms_fn.get_state() if isinstance(self.atoms_fn, Snapshottable) else None
        )
        return PRLState(
            env=save_env_state(self.env),
            atoms=atoms_state,
            task=self.task,
            tracker=self.tracker,
            plan=self.tracker.plan,
            plan_index=self.tracker.index,
            plan_status=self.tracker.status,
            obs=copy.deepcopy(self._obs),
            info=copy.deepcopy(self._info),
            state=self._state,
            start_state=self._start_state,
            subgoal=self._subgoal,
            plan_names=tuple(self._plan_names),
            subgoal_steps=self._subgoal_steps,
        )

    def set_state(self, snapshot: PRLState) -> None:
        """Put back a snapshot of :meth:`get_state` (see :meth:`restore`)."""
        restore_env_state(self.env, snapshot.env)
        if snapshot.atoms is not None:
            cast(Snapshottable, self.atoms_fn).set_state(snapshot.atoms)
        self.task, self.tracker = snapshot.task, snapshot.tracker
        self.tracker.plan = snapshot.plan
        self.tracker.index = snapshot.plan_index
        self.tracker.status = snapshot.plan_status
        self._obs = copy.deepcopy(snapshot.obs)
        self._info = copy.deepcopy(snapshot.info)
        self._state, self._start_state = snapshot.state, snapshot.start_state
        self._subgoal = snapshot.subgoal
        self._desired = self.encode_subgoal(snapshot.subgoal)
        self._plan_names = list(snapshot.plan_names)
        self._subgoal_steps = snapshot.subgoal_steps
        self._game_over = False

    def restore(self, snapshot: PRLState) -> tuple[dict[str, Any], dict[str, Any]]:
        """Restore a snapshot and return what :meth:`reset` returned when it was taken."""
        self.set_state(snapshot)
        return self._observation(), {**self._info, **self._plan_info()}

    # ------------------------------------------------------------------ internals
    def _apply_subgoal_fn(self, action: GroundAction, state: State | None = None) -> Subgoal:
        return as_subgoal(self.subgoal_fn(action, self._state if state is None else state), action)

    def _set(self, subgoal: Subgoal) -> None:
        unknown = self.encoding.unknown_facts(subgoal)
        if unknown:
            raise ValueError(f"subgoal of {subgoal.name} names facts the task lacks: {unknown}")
        self._subgoal = subgoal
        self._desired = self.encode_subgoal(subgoal)
        self._start_state = self._state
        self._subgoal_steps = 0

    def _report_hindsight(
        self, info: dict[str, Any], achieved_goal: np.ndarray, extrinsic: float
    ) -> None:
        """Put the deviation's hindsight goals, and its reward under each, into ``info``."""
        goals = {  # keyed by the vector: two actions with one subgoal give one goal
            vector.tobytes(): vector
            for vector in (
                self.encode_subgoal(subgoal)
                for subgoal in self.hindsight_subgoals()
                if not self.encoding.unknown_facts(subgoal)
            )
        }
        if goals:
            stacked = np.stack(list(goals.values()))
            rewards = self.compute_reward(achieved_goal[None], stacked, info)
            info[keys.HINDSIGHT_GOALS] = stacked
            info[keys.HINDSIGHT_REWARDS] = rewards + self.extrinsic_weight * extrinsic

    def _begin_subgoal(self) -> None:
        """Bring the plan in line with the state and fix the subgoal for this episode."""
        status = self.tracker.update(self._state)
        action = self.tracker.next_action
        if status is PlanStatus.UNSOLVABLE:
            message = (
                f"no plan reaches the goal of {self.task.problem_file} from state "
                f"{sorted(self._state)}"
            )
            if self.on_unsolvable == "raise":
                raise UnsolvableError(message)
            if not self._warned_unsolvable:
                warnings.warn(
                    message + "; the final goal is the desired goal until a plan exists",
                    RuntimeWarning,
                    stacklevel=3,
                )
                self._warned_unsolvable = True
            subgoal = Subgoal(self.task.goal)
        elif action is None:  # the goal holds already
            subgoal = Subgoal(self.task.goal)
        else:
            subgoal = self._apply_subgoal_fn(action)
        self._set(subgoal)
        self._plan_names = [a.name for a in self.tracker.remaining]

    def _plan_info(self) -> dict[str, Any]:
        return {
            keys.SUBGOAL: self._subgoal.name,
            keys.PLAN: self._plan_names,
            keys.PLAN_STATUS: self.tracker.status.value,
        }

    def _observation(self) -> dict[str, Any]:
        return {
            keys.OBSERVATION: self._obs,
            keys.ACHIEVED_GOAL: self.encode_state(self._state),
            keys.DESIRED_GOAL: self._desired.copy(),
        }

    @property
    def subgoal(self) -> Subgoal:
        """The subgoal of the controller episode in progress."""
        return self._subgoal

    @property
    def state(self) -> State:
        """W(s) of the latest observation."""
        return self._state


def _outcome(
    achieved: bool, deviated: bool, timeout: bool, game_over: bool
) -> SubgoalOutcome | None:
    """What this step did to the attempt: the first of achieved, deviated, timeout, else
    game over if the game ended, else nothing."""
    if achieved:
        return SubgoalOutcome.ACHIEVED
    if deviated:
        return SubgoalOutcome.DEVIATED
    if timeout:
        return SubgoalOutcome.TIMEOUT
    return SubgoalOutcome.GAME_OVER if game_over else None


def _close_monitor_episode(env: gym.Env, info: dict[str, Any]) -> None:
    """Write the row of SB3's ``Monitor`` in ``env``'s chain for a game ended above it.

    Monitor writes a row only when the base env says the game is over, and the real reset
    that follows an abandoned game would drop its steps from the CSV. Monitor has no call
    to end an episode, so this does what its ``step()`` does at a game's end: the row, the
    per-episode lists, ``needs_reset``, and ``info["episode"]`` for SB3's logger.
    """
    from stable_baselines3.common.monitor import Monitor

    layer: gym.Env = env
    while not isinstance(layer, Monitor):
        if not isinstance(layer, gym.Wrapper):
            return
        layer = layer.env
    if layer.needs_reset or not layer.rewards:
        return
    episode_return, length = sum(layer.rewards), len(layer.rewards)
    elapsed = time.time() - layer.t_start
    episode: dict[str, Any] = {"r": round(episode_return, 6), "l": length, "t": round(elapsed, 6)}
    episode.update({key: info[key] for key in layer.info_keywords})
    episode.update(layer.current_reset_info)
    layer.episode_returns.append(episode_return)
    layer.episode_lengths.append(length)
    layer.episode_times.append(elapsed)
    if layer.results_writer is not None:
        layer.results_writer.write_row(episode)
    layer.needs_reset = True
    info["episode"] = episode


def find_prl_wrapper(env: gym.Env) -> PlannerGuidedWrapper | None:
    """The PlannerGuidedWrapper in ``env``'s wrapper chain, or None for a flat env."""
    while isinstance(env, gym.Wrapper):
        if isinstance(env, PlannerGuidedWrapper):
            return env
        env = env.env
    return None
