"""The contract between a PRL env and whatever reads it: one place, no string literals.

:class:`~sb3_prl.core.wrapper.PlannerGuidedWrapper` writes these keys into every step's
``info``; HDQN, PRLDQN, the callbacks, the curriculum, the replay buffers and the game
loop of :func:`~sb3_prl.core.evaluation.evaluate_games` read them, by these names:

=====================  ==============================================================
key                    value
=====================  ==============================================================
``extrinsic_reward``   the base env's own reward of this step
``subgoal``            the name of the subgoal being attempted, e.g. ``(pickup c1-2)``
``subgoal_outcome``    a :class:`SubgoalOutcome` value where an attempt (or the game)
                       ended this step, else None
``subgoal_achieved``   the subgoal holds now
``deviation``          the symbolic state changed into anything but the subgoal
``subgoal_timeout``    the attempt ran out of steps
``subgoal_steps``      steps into the attempt
``is_success``         the planning goal holds
``plan``               the names of the plan's remaining actions
``plan_status``        a :class:`~sb3_prl.planning.PlanStatus` value
``game_episode``       only on a game's last step: a :class:`GameEpisode`
=====================  ==============================================================

Values are plain ``str``/``float``/``bool`` (an outcome is its enum's *value*), so infos
pickle, copy and dump to JSON or YAML as they always did.

>>> info = {SUBGOAL_OUTCOME: "achieved", SUBGOAL: "(pickup c1-2)"}
>>> attempt_outcome(info) is SubgoalOutcome.ACHIEVED
True
>>> attempt_outcome({SUBGOAL_OUTCOME: "game_over"}) is None
True
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from enum import Enum
from typing import TYPE_CHECKING, Any, Final, Protocol, TypedDict, runtime_checkable

if TYPE_CHECKING:  # for annotations only: the contract imports neither at run time
    import gymnasium as gym
    import numpy as np

# ------------------------------------------------------------------ info keys
EXTRINSIC_REWARD: Final = "extrinsic_reward"
SUBGOAL: Final = "subgoal"
SUBGOAL_OUTCOME: Final = "subgoal_outcome"
SUBGOAL_ACHIEVED: Final = "subgoal_achieved"
DEVIATION: Final = "deviation"
SUBGOAL_TIMEOUT: Final = "subgoal_timeout"
SUBGOAL_STEPS: Final = "subgoal_steps"
IS_SUCCESS: Final = "is_success"
PLAN: Final = "plan"
PLAN_STATUS: Final = "plan_status"
GAME_EPISODE: Final = "game_episode"
# Only with PlannerGuidedWrapper(hindsight=True), on a deviation that was another valid step.
HINDSIGHT_GOALS: Final = "hindsight_goals"
HINDSIGHT_REWARDS: Final = "hindsight_rewards"
# Only under GameStatistics: a subgoal episode's own is_success, where no game ended.
SUBGOAL_EPISODE_IS_SUCCESS: Final = "subgoal_episode_is_success"
# Only under SubgoalCurriculum, in a reset's info: how the attempt started.
CURRICULUM_START: Final = "curriculum_start"
# Only at a game cut short (truncated), and only the kinds that configure(final_subgoals=)
# asked for: the subgoals its last state allows, {kind: names}, kinds of SUBGOAL_CHOICES.
# A meta-controller bootstraps from that state, which a VecEnv's auto-reset leaves behind.
FINAL_SUBGOALS: Final = "final_subgoals"
INFO_KEYS: Final = (
    EXTRINSIC_REWARD,
    SUBGOAL,
    SUBGOAL_OUTCOME,
    SUBGOAL_ACHIEVED,
    DEVIATION,
    SUBGOAL_TIMEOUT,
    SUBGOAL_STEPS,
    IS_SUCCESS,
    PLAN,
    PLAN_STATUS,
    GAME_EPISODE,
    HINDSIGHT_GOALS,
    HINDSIGHT_REWARDS,
    SUBGOAL_EPISODE_IS_SUCCESS,
    CURRICULUM_START,
    FINAL_SUBGOALS,
)
"""Every key a PRL env (or a wrapper of the package around one) may write into ``info``."""

# ------------------------------------------------------------------ reset options
RESET_GAME: Final = "reset_game"
"""``env.reset(options={RESET_GAME: True})``: a real reset, whatever the game's state."""
RESET_OPTIONS: Final = (RESET_GAME,)

# ------------------------------------------------------------------ observation keys
OBSERVATION: Final = "observation"
ACHIEVED_GOAL: Final = "achieved_goal"
DESIRED_GOAL: Final = "desired_goal"
GOAL_KEYS: Final = (OBSERVATION, ACHIEVED_GOAL, DESIRED_GOAL)


class SubgoalOutcome(str, Enum):
    """How a step ended the subgoal attempt it was part of (``info["subgoal_outcome"]``)."""

    ACHIEVED = "achieved"  # the subgoal holds: the intrinsic reward is paid
    DEVIATED = "deviated"  # the symbolic state changed into something else: a failure
    TIMEOUT = "timeout"  # the attempt ran out of steps
    GAME_OVER = "game_over"  # the game ended while the attempt was still undecided

    @property
    def ends_attempt(self) -> bool:
        """Whether this outcome counts as an attempt at the subgoal (game over does not)."""
        return self is not SubgoalOutcome.GAME_OVER

    def __str__(self) -> str:
        return self.value


ATTEMPT_OUTCOMES: Final = (SubgoalOutcome.ACHIEVED, SubgoalOutcome.DEVIATED, SubgoalOutcome.TIMEOUT)
"""The outcomes that count as one attempt at a subgoal (a tuple: compare, do not hash:
an ``str`` Enum member hashes by its name, not its value)."""


def attempt_outcome(info: Mapping[str, Any]) -> SubgoalOutcome | None:
    """The outcome of the subgoal attempt this step ended, or None if it ended none.

    :raises ValueError: on an outcome that is not a :class:`SubgoalOutcome` value.
    """
    value = info.get(SUBGOAL_OUTCOME)
    if value is None:
        return None
    outcome = SubgoalOutcome(value)
    return outcome if outcome.ends_attempt else None


class _GameEpisodeExtras(TypedDict, total=False):
    restores: int  # snapshot restores during the game (a curriculum's, evaluate_games(start=))


class GameEpisode(_GameEpisodeExtras):
    """``info["game_episode"]``, on the last step of a game (not of a controller episode)."""

    r: float  # the game's extrinsic return
    l: int  # noqa: E741  (Monitor's name) the game's length in agent steps
    is_success: bool  # the planning goal held at its end
    truncated: bool  # the base env's time limit (or max_game_steps) ended it
    plan_length: int  # the plan's length at the game's start
    replans: int  # plans made after the first one


# ------------------------------------------------------------------ who may call what
@runtime_checkable
class Predictor(Protocol):
    """Anything that acts: an SB3 model, or a policy wrapped around one."""

    def predict(
        self, observation: np.ndarray | dict[str, np.ndarray], *, deterministic: bool = ...
    ) -> tuple[Any, tuple[np.ndarray, ...] | None]:
        """An action (or a batch) for ``observation``, and a recurrent state (or None).

        The action is the env's own kind (SB3 answers an ndarray, a scripted player an
        int), so it is not narrowed here.
        """
        ...


@runtime_checkable
class SubgoalChooser(Protocol):
    """A learned meta-controller (HDQN): it chooses every subgoal of a single env itself.

    A game loop calls :meth:`choose_subgoal` after every ``reset()`` of a PRL env.
    """

    def choose_subgoal(
        self, env: gym.Env, observation: dict[str, np.ndarray], deterministic: bool = True
    ) -> tuple[dict[str, np.ndarray], str]:
        """Set the subgoal of ``env``; return the observation with it, and its name."""
        ...


class GroundActionView(Protocol):
    """A ground action as an algorithm reads it (a :class:`~sb3_prl.planning.GroundAction`)."""

    @property
    def name(self) -> str:
        """E.g. ``(pickup c1-2)``: what ``info["subgoal"]`` says while it is the subgoal."""
        ...

    @property
    def preconditions(self) -> frozenset[str]:
        """The fluent facts that must hold for the action to apply."""
        ...


class TaskView(Protocol):
    """The task a PRL env plans on, as an algorithm reads it (a
    :class:`~sb3_prl.planning.GroundedTask`)."""

    @property
    def facts(self) -> tuple[str, ...]:
        """The grounded fluent facts, in the goal encoding's slot order."""
        ...

    @property
    def fact_index(self) -> Mapping[str, int]:
        """Each fact's slot."""
        ...

    @property
    def actions(self) -> Sequence[GroundActionView]:
        """Every ground action, sorted by name."""
        ...

    def find_action(self, name: str) -> GroundActionView | None:
        """The action called ``name``, in any case and spacing, or None."""
        ...


class SubgoalView(Protocol):
    """The subgoal being attempted, as an algorithm reads it (a
    :class:`~sb3_prl.planning.subgoals.Subgoal`)."""

    @property
    def name(self) -> str:
        """``info["subgoal"]``: its action's name, or ``(goal)`` for the planning goal."""
        ...


@runtime_checkable
class SubgoalEnv(Protocol):
    """What an algorithm may read or call on a PRL env, also through a VecEnv's
    ``get_attr``/``env_method`` (the names in :data:`SUBGOAL_ENV_MEMBERS`)."""

    end_on_subgoal: bool
    reward_mode: str

    @property
    def task(self) -> TaskView:
        """The task being planned on (it changes with the layout, under a ``problem_fn``)."""
        ...

    @property
    def subgoal(self) -> SubgoalView:
        """The current subgoal (its ``name`` is ``info["subgoal"]``)."""
        ...

    def set_subgoal(self, subgoal: str) -> dict[str, np.ndarray]:
        """Replace the planner's subgoal right after ``reset()``; the new observation."""
        ...

    def candidate_subgoals(self) -> list[str]:
        """The applicable actions that start some optimal plan."""
        ...

    def task_subgoals(self, applicable: bool = True) -> list[str]:
        """The current task's ground actions (only those applicable now by default)."""
        ...


SUBGOAL_ENV_MEMBERS: Final = (
    "task",
    "subgoal",
    "end_on_subgoal",
    "reward_mode",
    "set_subgoal",
    "candidate_subgoals",
    "task_subgoals",
)
"""The members of :class:`SubgoalEnv`, as VecEnv methods want them: by name."""
SET_SUBGOAL: Final = "set_subgoal"
CANDIDATE_SUBGOALS: Final = "candidate_subgoals"
TASK_SUBGOALS: Final = "task_subgoals"
SUBGOAL_CHOICES: Final[dict[str, tuple[str, tuple[bool, ...]]]] = {
    "candidates": (CANDIDATE_SUBGOALS, ()),
    "applicable": (TASK_SUBGOALS, (True,)),
    "all": (TASK_SUBGOALS, (False,)),
}
"""The kinds of subgoal list a :class:`SubgoalEnv` gives, each as the member that gives it
and that member's arguments: the planner's candidates, the task's actions applicable
now, all of the task's actions. Asked of a live env, and named in ``FINAL_SUBGOALS``."""
