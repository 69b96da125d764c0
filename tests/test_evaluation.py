"""evaluate_games, the one game loop: greedy or ε-greedy play, from real resets or a snapshot.

Every protocol a benchmark reports is an argument of it (``epsilon``, ``start``), so no
script needs a game loop of its own, and every game is counted the same way.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

from sb3_prl.core.evaluation import evaluate_games
from sb3_prl.core.wrapper import PlannerGuidedWrapper, find_prl_wrapper
from sb3_prl.envs.keydoor import OPEN, PICKUP, UP, KeyDoorEnv, make_keydoor_prl_env

STEPS = {(0, -1): UP, (1, 0): 1, (0, 1): 2, (-1, 0): 3}  # (dx, dy) -> the move's action


class Scripted:
    """Carries out the planner's current subgoal: a perfect controller of the key-door grid."""

    def __init__(self, env: gym.Env) -> None:
        prl = find_prl_wrapper(env)
        assert prl is not None
        self.prl: PlannerGuidedWrapper = prl

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[int, None]:
        name = self.prl.subgoal.name.strip("()").split()
        if name[0] in ("pickup", "open"):
            return (PICKUP if name[0] == "pickup" else OPEN), None
        x, y = self.prl.unwrapped.agent  # type: ignore[attr-defined]
        tx, ty = (int(v) for v in name[2].lstrip("c").split("-"))
        return STEPS[tx - x, ty - y], None


class AlwaysUp:
    """A greedy policy with one action: whatever else is played came from ε."""

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[int, None]:
        return UP, None


class ActionLog(gym.Wrapper):
    """Remembers every action the env was given."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.actions: list[int] = []

    def step(self, action: Any) -> Any:
        self.actions.append(int(action))
        return self.env.step(action)


class EpsilonGreedyWrapper:
    """How the studies played ε-greedy before evaluate_games had ``epsilon``: the model
    wrapped, one seeded generator deciding and drawing the random action."""

    def __init__(self, model: Any, epsilon: float, n_actions: int, seed: int) -> None:
        self.model, self.epsilon, self.n_actions = model, epsilon, n_actions
        self.rng = np.random.default_rng(seed)

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[Any, None]:
        action, _ = self.model.predict(observation, deterministic=True)
        if self.rng.random() < self.epsilon:
            action = np.asarray(self.rng.integers(self.n_actions))
        return action, None


def test_epsilon_replaces_the_greedy_action_at_its_rate_and_repeats_with_its_seed() -> None:
    def actions(**kwargs: Any) -> list[int]:
        env = ActionLog(KeyDoorEnv(max_steps=400))
        evaluate_games(AlwaysUp(), env, n_games=5, seed=0, **kwargs)
        return env.actions

    noisy = actions(epsilon=0.2)
    # A random action is UP one time in six, so 5/6 of the draws show.
    assert np.mean([a != UP for a in noisy]) == pytest.approx(0.2 * 5 / 6, abs=0.03)
    assert actions(epsilon=0.2) == noisy  # seeded by `seed`
    assert actions(epsilon=0.2, epsilon_seed=1) != noisy
    assert set(actions()) == {UP}  # greedy by default


def test_epsilon_play_is_the_wrapper_the_studies_used_game_for_game() -> None:
    env = make_keydoor_prl_env()
    player = Scripted(env)
    wrapped = evaluate_games(EpsilonGreedyWrapper(player, 0.3, 6, seed=7), env, 5, seed=7)
    built_in = evaluate_games(player, env, 5, seed=7, epsilon=0.3)
    assert built_in.lengths == wrapped.lengths and built_in.rewards == wrapped.rewards
    assert built_in.mean_length > evaluate_games(player, env, 5, seed=7).mean_length


def test_games_from_a_snapshot_begin_there_and_are_counted_from_the_restore() -> None:
    env = make_keydoor_prl_env()
    player = Scripted(env)
    prl = player.prl
    obs, _ = env.reset(seed=0)
    to_key = 0  # the perfect player's steps from the start to holding the key
    while "(has-key)" not in prl.source.state:
        *_, terminated, truncated, _ = env.step(player.predict(obs)[0])
        to_key += 1
        if terminated or truncated:
            obs, _ = env.reset()
    snapshot = prl.get_state()  # the start of the attempt after the pick-up
    (whole,) = evaluate_games(player, env, n_games=1, seed=0).lengths
    env.reset()
    env.step(UP)  # a game left in progress: a game from the snapshot still resets for real

    rest = evaluate_games(player, env, n_games=3, seed=None, start=snapshot)

    assert rest.successes == [True] * 3
    assert rest.lengths == [whole - to_key] * 3  # every game from the snapshot, whatever seed
    monitor = prl.env  # SB3's Monitor on the base env counts the same games
    assert monitor.get_episode_lengths()[-3:] == rest.lengths  # type: ignore[attr-defined]


def test_a_snapshot_start_needs_a_prl_env_and_epsilon_a_probability() -> None:
    snapshot = make_keydoor_prl_env()
    snapshot.reset(seed=0)
    state = find_prl_wrapper(snapshot).get_state()  # type: ignore[union-attr]
    with pytest.raises(ValueError, match="no PRL wrapper"):
        evaluate_games(AlwaysUp(), KeyDoorEnv(), n_games=1, start=state)
    with pytest.raises(ValueError, match="epsilon is a probability"):
        evaluate_games(AlwaysUp(), KeyDoorEnv(), n_games=1, epsilon=1.5)
