"""Evaluate a trained agent over whole games, not controller episodes.

A PRL-wrapped env ends an episode at every subgoal; what a user wants to know is how
often the *game* is won and what it scores. A game ends where the wrapper reports
``game_episode`` in info (a real end of the base env, or the planning goal reached).

:func:`evaluate_games` is the package's one game loop: ``sb3-prl train``, ``evaluate``
and ``publish`` and the benchmarks all play their games with it. Two variants of the
protocol are arguments of it, not loops of their own: ε-greedy play (``epsilon``, the
evaluation policy of DQN since Mnih et al., 2015, reported beside the greedy one) and
games that begin at a snapshot (``start``, e.g. Montezuma right after a death with the
key held), each still counted from a real reset.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import gymnasium as gym
import numpy as np

from sb3_prl.common import contract as keys
from sb3_prl.common.contract import Predictor, SubgoalChooser, SubgoalOutcome, attempt_outcome
from sb3_prl.common.statistics import SubgoalStatistics
from sb3_prl.core.wrapper import find_prl_wrapper

if TYPE_CHECKING:
    from sb3_prl.core.snapshots import PRLState
    from sb3_prl.core.wrapper import PlannerGuidedWrapper


def subgoal_group(name: str, group: str = "action") -> str:
    """The key under which a subgoal's statistics are kept.

    ``"action"`` keeps the ground action, e.g. ``(move rope right-ladder-top)``;
    ``"schema"`` keeps its name only, e.g. ``move``, for domains with many cells.
    """
    if group == "schema":
        return name.strip("()").split()[0] if name.strip("()") else name
    return name


class FrameSink(Protocol):
    """Where rendered frames go: a list, or a video writer that keeps none of them."""

    def append(self, frame: np.ndarray, /) -> None: ...


@dataclass
class GameEvaluation:
    """What :func:`evaluate_games` measured.

    :param n_games: games played.
    :param mean_reward: mean extrinsic return per game.
    :param std_reward: its standard deviation.
    :param success_rate: the share of games that ended with the planning goal (or the
        base env's ``is_success``) holding.
    :param mean_length: mean game length in agent steps.
    :param subgoal_success: per subgoal (see :func:`subgoal_group`), the share of its
        attempts that reached it.
    :param subgoal_attempts: per subgoal, its attempts.
    :param rewards: every game's extrinsic return, in order.
    :param lengths: every game's length, in order (a won game's: its steps to the goal).
    :param successes: whether each game was won, in order.
    """

    n_games: int
    mean_reward: float
    std_reward: float
    success_rate: float
    mean_length: float
    subgoal_success: dict[str, float] = field(default_factory=dict)
    subgoal_attempts: dict[str, int] = field(default_factory=dict)
    rewards: list[float] = field(default_factory=list)
    lengths: list[int] = field(default_factory=list)
    successes: list[bool] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """The fields as a plain dict (results.json)."""
        return asdict(self)


def evaluate_games(
    model: Predictor,
    env: gym.Env,
    n_games: int = 20,
    deterministic: bool = True,
    seed: int | None = 0,
    group: str = "action",
    progress: bool = False,
    frames: FrameSink | None = None,
    frame_games: int | None = None,
    meta: SubgoalChooser | None = None,
    epsilon: float = 0.0,
    epsilon_seed: int | None = None,
    start: PRLState | None = None,
) -> GameEvaluation:
    """Play ``n_games`` whole games with ``model`` and report rewards and success.

    Works on a PRL-wrapped env (games span many controller episodes) and on a flat env.
    Game ``i`` is seeded with ``seed + i`` (or not at all if ``seed`` is None), so two
    models compared with the same seed meet the same starts.

    :param model: what acts: an SB3 model, or anything with its ``predict``.
    :param env: a single env (not a VecEnv).
    :param deterministic: greedy actions (and greedy subgoal choices).
    :param group: the key of subgoal statistics, see :func:`subgoal_group`.
    :param progress: show a progress bar.
    :param frames: if given, ``env.render()`` frames are appended to it (for videos: a
        list, or a writer that keeps none, such as ``sb3_prl.run.video.VideoRecorder``):
        a game of ``n`` steps gives ``n + 1`` frames, the one after its reset and one
        after each step, so a video ends on what the last step did.
    :param frame_games: render only the first ``frame_games`` games (None: all): a
        video of one game need not slow the other games down.
    :param meta: the meta-controller that chooses every subgoal after each reset of a
        PRL env; default ``model`` itself if it is a
        :class:`~sb3_prl.common.contract.SubgoalChooser` (HDQN), else the planner.
    :param epsilon: the chance, at every step, that a uniformly random action replaces
        the model's: a greedy policy can bump into one wall for the rest of a game, and
        a little noise tells a policy that is lost from one that is stuck (DQN reports
        ε = 0.05). The subgoal choices of ``meta`` stay as they are. Needs a Discrete
        action space.
    :param epsilon_seed: the seed of those random draws (one stream over all games);
        default ``seed``, so two models compared with one seed meet the same noise.
    :param start: a snapshot (:meth:`~sb3_prl.core.wrapper.PlannerGuidedWrapper.get_state`)
        at which every game begins, restored right after the game's real reset: each
        game is counted from there (its length, return and step limit), and, as an ALE
        snapshot leaves the emulator's random generator (sticky actions) where it is,
        the games differ as real ones do. Needs a PRL env.
    :raises ValueError: for ``epsilon`` outside [0, 1] or on a non-Discrete action
        space, or a ``start`` on an env without a PRL wrapper.
    """
    prl = find_prl_wrapper(env)
    if meta is None and isinstance(model, SubgoalChooser):
        meta = model
    if prl is None:
        meta = None  # a flat env has no subgoals to choose
        if start is not None:
            raise ValueError("start= restores a PRL snapshot: the env has no PRL wrapper")
    # SB3 answers one observation with a 0-d array; an env indexing a table with its
    # action (Taxi's) needs a plain int, as a VecEnv would hand it.
    discrete = isinstance(env.action_space, gym.spaces.Discrete)
    explore = _epsilon_greedy(
        env.action_space, epsilon, seed if epsilon_seed is None else epsilon_seed
    )
    rewards: list[float] = []
    lengths: list[int] = []
    successes: list[bool] = []
    statistics: SubgoalStatistics[str] = SubgoalStatistics()
    from tqdm.auto import tqdm  # here: tqdm.auto probes for notebooks, a tenth of a second

    for game in tqdm(range(n_games), desc="evaluate", unit="game", disable=not progress):
        obs, _ = _begin_game(env, None if seed is None else seed + game, prl, start)
        if meta is not None:
            obs, _ = meta.choose_subgoal(env, obs, deterministic=deterministic)
        total, length = 0.0, 0
        sink = frames if frame_games is None or game < frame_games else None
        while True:
            if sink is not None:
                sink.append(np.asarray(env.render()))
            action, _ = model.predict(obs, deterministic=deterministic)
            if explore is not None:
                action = explore(action)
            if discrete:
                action = int(action)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(info.get(keys.EXTRINSIC_REWARD, reward))
            length += 1
            outcome = attempt_outcome(info)
            if outcome is not None:
                key = subgoal_group(info[keys.SUBGOAL], group)
                statistics.record(key, outcome is SubgoalOutcome.ACHIEVED)
            game_over = keys.GAME_EPISODE in info if prl is not None else terminated or truncated
            if game_over:
                successes.append(bool(info.get(keys.IS_SUCCESS, False)))
                if sink is not None:  # the frame after the final step: its score, its door
                    sink.append(np.asarray(env.render()))
                break
            if terminated or truncated:
                obs, _ = env.reset()
                if meta is not None:
                    obs, _ = meta.choose_subgoal(env, obs, deterministic=deterministic)
        rewards.append(total)
        lengths.append(length)
    subgoals = statistics.summary()
    return GameEvaluation(
        n_games=n_games,
        mean_reward=float(np.mean(rewards)),
        std_reward=float(np.std(rewards)),
        success_rate=float(np.mean(successes)),
        mean_length=float(np.mean(lengths)),
        subgoal_success={name: row["success_rate"] for name, row in subgoals.items()},
        subgoal_attempts={name: int(row["attempts"]) for name, row in subgoals.items()},
        rewards=rewards,
        lengths=lengths,
        successes=successes,
    )


def _epsilon_greedy(
    space: gym.Space[Any], epsilon: float, seed: int | None
) -> Callable[[Any], Any] | None:
    """What turns the model's action into ε-greedy's, or None for plain play.

    One generator answers both questions of a step, whether to explore and which action
    then, so a seed fixes the whole sequence of a set of games.
    """
    if not 0.0 <= epsilon <= 1.0:
        raise ValueError(f"epsilon is a probability, got {epsilon}")
    if not epsilon:
        return None
    if not isinstance(space, gym.spaces.Discrete):
        raise ValueError(f"epsilon needs a Discrete action space, got {space}")
    rng, first, n_actions = np.random.default_rng(seed), int(space.start), int(space.n)

    def explore(action: Any) -> Any:
        return first + rng.integers(n_actions) if rng.random() < epsilon else action

    return explore


def _begin_game(
    env: gym.Env, seed: int | None, prl: PlannerGuidedWrapper | None, start: PRLState | None
) -> tuple[Any, dict[str, Any]]:
    """A game's first observation: a real reset, then the ``start`` snapshot if any.

    With a start the reset is forced to be real (``reset_game``) even where a game is
    in progress, so that the game's counters and step limit begin at the restore.
    """
    if start is None or prl is None:
        return env.reset(seed=seed)
    env.reset(seed=seed, options={keys.RESET_GAME: True})
    return prl.restore(start)
