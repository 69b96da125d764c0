"""PlannerGuidedWrapper: the thin gym layer of PRL (spaces, reset and step) over any env.

One controller episode is one subgoal: it ends when the subgoal is reached (terminated,
intrinsic reward), when the symbolic state changes into anything else (terminated, no
reward: bootstrapping through a deviation makes a wrong move look almost as good as a
right one), or after ``max_subgoal_steps`` (truncated). The game goes on: the next
``reset()`` continues it with a fresh plan, as SB3's ``EpisodicLifeEnv`` does after a
lost life. Every other job is a piece the wrapper calls, and reads or sets there:
:attr:`~PlannerGuidedWrapper.source` (a :class:`~sb3_prl.planning.subgoals.SubgoalSource`:
the task, the plan tracker, the attempt), :attr:`~PlannerGuidedWrapper.encoding` (a
:class:`~sb3_prl.core.goals.GoalEncoding`), :attr:`~PlannerGuidedWrapper.reward` (a
:class:`~sb3_prl.core.reward.SubgoalReward`), :attr:`~PlannerGuidedWrapper.games` (a
:class:`~sb3_prl.core.games.GameBook`) and :mod:`~sb3_prl.core.snapshots`. The wrapper
itself has only the members of the contract (:class:`~sb3_prl.common.contract.SubgoalEnv`)
and GoalEnv's ``compute_*`` functions, which HER calls.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sb3_prl.common import contract as keys
from sb3_prl.common.contract import GameEpisode
from sb3_prl.common.finite import check_step
from sb3_prl.common.imports import resolve_callable
from sb3_prl.core.games import GameBook, close_monitor_episode
from sb3_prl.core.goals import GoalEncoding, goal_dict
from sb3_prl.core.reward import RewardMode, SubgoalReward
from sb3_prl.core.snapshots import PRLState, restore_game, save_game
from sb3_prl.planning import GroundAction, GroundedTask, Planner, State, make_planner
from sb3_prl.planning.domains import resolve_pddl
from sb3_prl.planning.subgoals import Subgoal, SubgoalFn, SubgoalSource

AtomsFn = Callable[[gym.Env, Any, dict[str, Any]], Iterable[str]]
ProblemFn = Callable[[gym.Env], "str | Path"]


class PlannerGuidedWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Wraps an env so that an agent learns to reach a planner's subgoals one by one.

    Implements PRL (Yang, Das, Wayllace, Taylor, "Using Symbolic Planning with Deep RL
    to Improve Learning"). Observations are goal-augmented Dicts, so stock SB3
    algorithms, and SB3's ``HerReplayBuffer``, train on it unchanged.

    :param env: the base env. Put SB3's ``Monitor`` on it to log game episodes.
    :param domain: path of the PDDL domain, or the name of a bundled domain (``"keydoor"``).
    :param problem: path of the PDDL problem (objects, static facts, goal; its fluent
        ``:init`` facts are replaced by ``atoms()``), or a bundled domain's name. It fixes
        the goal encoding, whatever layout comes later.
    :param atoms: W, ``atoms(env, obs, info)`` -> the fluent facts that hold now; ``env``
        is the base env. A ``"module:name"`` string is imported (a class is instantiated).
    :param planner, planner_kwargs: ``"pyperplan"`` or ``"fast-downward"`` (made with
        ``planner_kwargs``), or a :class:`Planner`.
    :param subgoal_fn, on_unsolvable, cache_size, task_cache_size, max_subgoal_steps: U,
        what to do without a plan, the plan and layout caches, the attempt's step limit:
        see :class:`~sb3_prl.planning.subgoals.SubgoalSource`.
    :param reward_mode, intrinsic_reward, extrinsic_scale, step_penalty, deviation_penalty,
        timeout_terminates: the reward, see :class:`~sb3_prl.core.reward.SubgoalReward`.
    :param end_on_subgoal: end the controller episode when its subgoal is reached or
        fails (default). If False, one episode is one game, and the desired goal changes
        in the observation that follows a subgoal's end.
    :param end_game_on_goal: when the planning goal holds, end the game.
    :param problem_fn: the layout as input: ``problem_fn(env)`` -> the PDDL problem (text
        or path) of the layout the base env has just built, after every real reset (see
        :class:`~sb3_prl.planning.layouts.LayoutTasks`; its facts must be ``problem``'s).
    :param max_game_steps: end a game (truncated) after this many steps since its real
        reset: snapshot restores rewind an emulator's own time limit. None: the env's.
    :param hindsight: on a deviation, also report the other valid steps done instead
        (:meth:`hindsight_subgoals`) as ``info["hindsight_goals"]`` and this step's reward
        under each as ``info["hindsight_rewards"]`` (for ``DictNStepReplayBuffer``).
    :param check_finite: raise :class:`~sb3_prl.common.finite.NonFiniteError` on the first
        NaN or infinity in the base env's observation or reward.
    """

    source: SubgoalSource
    encoding: GoalEncoding
    reward: SubgoalReward
    games: GameBook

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
        arguments = {k: v for k, v in locals().items() if k not in ("self", "env")}
        gym.utils.RecordConstructorArgs.__init__(self, **arguments)  # gym.make's spec
        gym.Wrapper.__init__(self, env)
        if hindsight and not end_on_subgoal:
            raise ValueError("hindsight needs end_on_subgoal=True: an attempt must be an episode")
        reward_args = (intrinsic_reward, extrinsic_scale, step_penalty, deviation_penalty)
        self.reward = SubgoalReward(reward_mode, *reward_args, timeout_terminates)
        self.games = GameBook(max_game_steps)
        domain, problem = resolve_pddl(domain, problem)
        self.source = SubgoalSource(
            domain,
            problem,
            make_planner(planner, **(planner_kwargs or {})),
            subgoal_fn=None if subgoal_fn is None else resolve_callable(subgoal_fn, "subgoal_fn"),
            on_unsolvable=on_unsolvable,
            cache_size=cache_size,
            task_cache_size=task_cache_size,
            max_subgoal_steps=max_subgoal_steps,
        )
        self.encoding = GoalEncoding(self.source.facts)
        self.atoms_fn = resolve_callable(atoms, "atoms")
        self.problem_fn = None if problem_fn is None else resolve_callable(problem_fn, "problem_fn")
        self.end_on_subgoal, self.end_game_on_goal = end_on_subgoal, end_game_on_goal
        self.hindsight, self.check_finite = hindsight, bool(check_finite)
        goal = spaces.Box(-1.0, 1.0, shape=(len(self.encoding),), dtype=np.float32)
        self.observation_space = spaces.Dict(goal_dict(env.observation_space, goal, goal))
        self.final_subgoals: tuple[str, ...] = ()  # kinds reported at a game cut short
        self._obs: Any = None
        self._info: dict[str, Any] = {}

    # ------------------------------------------------------------------ the contract
    @property
    def task(self) -> GroundedTask:
        """The task planned on now (a layout's, under a ``problem_fn``)."""
        return self.source.task

    @property
    def subgoal(self) -> Subgoal:
        """The subgoal of the attempt in progress (its ``name`` is ``info["subgoal"]``)."""
        return self.source.subgoal

    @property
    def reward_mode(self) -> RewardMode:
        """Which rewards count: ``"intrinsic"``, ``"extrinsic"`` or ``"both"``."""
        return self.reward.mode

    def candidate_subgoals(self) -> list[str]:
        """The applicable actions that start some optimal plan (see
        :meth:`~sb3_prl.planning.subgoals.SubgoalSource.candidate_subgoals`)."""
        return self.source.candidate_subgoals()

    def task_subgoals(self, applicable: bool = True) -> list[str]:
        """The task's ground actions, those applicable now by default (see
        :meth:`~sb3_prl.planning.subgoals.SubgoalSource.task_subgoals`)."""
        return self.source.task_subgoals(applicable)

    def compute_reward(self, achieved_goal: Any, desired_goal: Any, info: Any) -> np.ndarray:
        """GoalEnv's reward, as HER calls it on batches: :meth:`SubgoalReward.compute_reward
        <sb3_prl.core.reward.SubgoalReward.compute_reward>`."""
        return self.reward.compute_reward(achieved_goal, desired_goal, info)

    def compute_terminated(self, achieved_goal: Any, desired_goal: Any, info: Any) -> np.ndarray:
        """GoalEnv's termination: :meth:`SubgoalReward.compute_terminated
        <sb3_prl.core.reward.SubgoalReward.compute_terminated>`."""
        return self.reward.compute_terminated(achieved_goal, desired_goal, info)

    def compute_truncated(self, achieved_goal: Any, desired_goal: Any, info: Any) -> np.ndarray:
        """GoalEnv's truncation: :meth:`SubgoalReward.compute_truncated
        <sb3_prl.core.reward.SubgoalReward.compute_truncated>`."""
        return self.reward.compute_truncated(achieved_goal, desired_goal, info)

    def configure(
        self,
        *,
        max_subgoal_steps: int | None = None,
        intrinsic_reward: float | None = None,
        step_penalty: float | None = None,
        deviation_penalty: float | None = None,
        final_subgoals: Iterable[str] | None = None,
    ) -> None:
        """Change settings of a running env (a sweep's trial does), each in the piece that
        reads it, so that no copy can disagree with the value in use. None leaves one as is.

        Through a VecEnv: ``venv.env_method("configure", step_penalty=0.01)``.

        :param final_subgoals: kinds of :data:`~sb3_prl.common.contract.SUBGOAL_CHOICES`
            to report in ``info["final_subgoals"]`` when a game is cut short (HDQN asks
            for its meta-controller's: a VecEnv's auto-reset leaves that state behind
            before anyone can ask the env about it); ``()``: none.
        """
        if max_subgoal_steps is not None:
            if int(max_subgoal_steps) < 1:
                raise ValueError(f"max_subgoal_steps must be >= 1, got {max_subgoal_steps}")
            self.source.max_subgoal_steps = int(max_subgoal_steps)
        if intrinsic_reward is not None:
            self.reward.intrinsic_reward = float(intrinsic_reward)
        if step_penalty is not None:
            self.reward.step_penalty = float(step_penalty)
        if deviation_penalty is not None:
            self.reward.deviation_penalty = float(deviation_penalty)
        if final_subgoals is not None:
            kinds = tuple(final_subgoals)
            unknown = sorted(set(kinds) - set(keys.SUBGOAL_CHOICES))
            if unknown:
                raise ValueError(
                    f"final_subgoals: unknown kind(s) {unknown}; "
                    f"the kinds are {sorted(keys.SUBGOAL_CHOICES)}"
                )
            self.final_subgoals = kinds

    # ------------------------------------------------------------------ the symbolic state
    def symbolic_state(self, obs: Any, info: dict[str, Any]) -> State:
        """W(s): the fluent facts that hold, from the user's ``atoms()``."""
        return self.source.task.state(self.atoms_fn(self.env, obs, info))

    # ------------------------------------------------------------------ gym API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Start a controller episode: continue the game unless it is over (or seeded)."""
        source = self.source
        new_game = self.games.over or seed is not None or (options or {}).get(keys.RESET_GAME)
        if new_game:
            self._obs, info = self.env.reset(seed=seed, options=options)
            if self.check_finite:
                check_step(self._obs, None, step=0)
            if self.problem_fn is not None:
                source.load_layout(self.problem_fn(self.env))
            self._info = dict(info)
            source.start_game(self.symbolic_state(self._obs, self._info))
        source.next_subgoal()
        if new_game:
            self.games.start(source.tracker.replans, len(source.plan_names))
        return self._observation(), {**self._info, **source.plan_info()}

    def step(self, action: Any) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        obs, env_reward, terminated, truncated, base_info = self.env.step(action)
        if self.check_finite:
            check_step(obs, env_reward, step=self.games.length + 1)
        extrinsic, info = float(env_reward), dict(base_info)
        self._obs, self._info = obs, info
        base_ended = terminated or truncated
        truncated = self.games.step(extrinsic) or truncated  # the step counts in any case
        progress = self.source.observe(self.symbolic_state(obs, info))
        game_over = terminated or truncated or (progress.goal_holds and self.end_game_on_goal)
        info[keys.EXTRINSIC_REWARD] = extrinsic
        info.update(self.source.attempt_info(progress, game_over))
        achieved_goal, desired_goal = self.encoding.encode(self.source.state, self.source.subgoal)
        reward = self.reward.step_reward(progress.achieved, progress.deviated, extrinsic)
        if self.hindsight and progress.deviated:
            goals = self.encoding.encode_subgoals(self.source.hindsight_subgoals())
            if len(goals):
                rewards = self.reward.hindsight_rewards(achieved_goal, goals, info, extrinsic)
                info.update({keys.HINDSIGHT_GOALS: goals, keys.HINDSIGHT_REWARDS: rewards})
        if game_over:
            cut_short, replans = bool(truncated and not terminated), self.source.tracker.replans
            if not base_ended:  # the goal or max_game_steps ended it: tell the base's Monitor
                close_monitor_episode(self.env, info)
            self.games.finish(info, progress.goal_holds, cut_short, replans)
            if cut_short and self.final_subgoals:
                info[keys.FINAL_SUBGOALS] = {
                    kind: getattr(self, member)(*args)
                    for kind in self.final_subgoals
                    for member, args in [keys.SUBGOAL_CHOICES[kind]]
                }
        if self.end_on_subgoal:
            decided = self.reward.terminates(progress.achieved, progress.deviated, progress.timeout)
            ends = terminated or decided or (game_over and not truncated)
            cut = not ends and (truncated or progress.timeout)
        else:
            ends = terminated or (progress.goal_holds and self.end_game_on_goal)
            cut = not ends and truncated
            if progress.ended and not game_over:
                self.source.next_subgoal()  # the next observation carries the next subgoal
                desired_goal = self.encoding.encode_subgoal(self.source.subgoal)
        info.update(self.source.plan_info())
        return goal_dict(obs, achieved_goal, desired_goal), reward, ends, cut, info

    # ------------------------------------------------------------------ the game
    def end_game(self, info: dict[str, Any]) -> GameEpisode:
        """End the game in progress now, as a truncated one reported in ``info``, for a
        training protocol that abandons it (:meth:`~sb3_prl.core.games.GameBook.abandon`)."""
        won, replans = self.source.task.goal_reached(self.source.state), self.source.tracker.replans
        return self.games.abandon(self.env, info, is_success=won, replans=replans)

    def set_subgoal(self, subgoal: str | GroundAction | Subgoal) -> dict[str, Any]:
        """Replace the planner's subgoal for the controller episode that just began (for
        h-DQN's meta-controller; see :meth:`~sb3_prl.planning.subgoals.SubgoalSource.set_subgoal`);
        the observation with the new desired goal."""
        self.source.set_subgoal(subgoal)
        return self._observation()

    def get_state(self) -> PRLState:
        """Snapshot the game here (the env, the detector's state, the plan): take it right
        after :meth:`reset` and :meth:`restore` it to retry that attempt. A restore goes
        on with the same game, whose counters keep counting every step."""
        self.games.require_game("get_state()")
        return save_game(self.env, self.atoms_fn, self.source, self._obs, self._info)

    def set_state(self, snapshot: PRLState) -> None:
        """Put back a snapshot of :meth:`get_state` (see :meth:`restore`)."""
        self._obs, self._info = restore_game(snapshot, self.env, self.atoms_fn, self.source)
        self.games.restored()

    def restore(self, snapshot: PRLState) -> tuple[dict[str, Any], dict[str, Any]]:
        """Restore a snapshot and return what :meth:`reset` returned when it was taken."""
        self.set_state(snapshot)
        return self._observation(), {**self._info, **self.source.plan_info()}

    def _observation(self) -> dict[str, Any]:
        return goal_dict(self._obs, *self.encoding.encode(self.source.state, self.source.subgoal))


def find_prl_wrapper(env: gym.Env) -> PlannerGuidedWrapper | None:
    """The PlannerGuidedWrapper in ``env``'s wrapper chain, or None for a flat env."""
    while isinstance(env, gym.Wrapper):
        if isinstance(env, PlannerGuidedWrapper):
            return env
        env = env.env
    return None
