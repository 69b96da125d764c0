"""Every step is in exactly one game, whatever the curriculum does.

A game is counted three times over: the PRL wrapper's ``game_episode``, the row of the
Monitor on the base env, and (in SB3) ``info["episode"]``. Restores, restarts and
continued games must leave all three summing to the steps taken, and a game's
``restores`` to the restores made during it.
"""

from __future__ import annotations

from functools import partial
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import DQN
from stable_baselines3.common.monitor import Monitor, load_results

from sb3_prl.core.wrapper import find_prl_wrapper
from sb3_prl.envs.keydoor import make_keydoor_prl_env
from sb3_prl.learn.curriculum import SubgoalCurriculum

SETTINGS = {  # restore_prob, restart_prob
    "restore only": (1.0, 0.0),
    "restart only": (0.0, 0.5),
    "continue only": (0.0, 0.0),
    "mostly restore, some restarts": (0.9, 0.1),
}


def make_env(restore_prob: float, restart_prob: float, monitor_dir: Path) -> SubgoalCurriculum:
    """Short games (30 steps) and short attempts (3 steps): many of every kind of start."""
    monitor_dir.mkdir(parents=True, exist_ok=True)
    prl = make_keydoor_prl_env(
        max_steps=30, max_subgoal_steps=3, monitor_file=str(monitor_dir / "game")
    )
    return SubgoalCurriculum(prl, restore_prob=restore_prob, restart_prob=restart_prob, seed=0)


def play_until_a_game_ends(env: gym.Env, min_steps: int) -> tuple[int, list[dict[str, Any]]]:
    """Random play for ``min_steps`` steps, then on to the end of the game in progress,
    so that no step is left in an unfinished game; the steps taken and the games."""
    env.action_space.seed(0)
    env.reset(seed=0)
    steps, games = 0, []
    while True:
        *_, terminated, truncated, info = env.step(env.action_space.sample())
        steps += 1
        if "game_episode" in info:
            games.append(info["game_episode"])
            if steps >= min_steps:
                return steps, games
        if terminated or truncated:
            env.reset()


@pytest.mark.parametrize(("restore_prob", "restart_prob"), SETTINGS.values(), ids=SETTINGS)
def test_game_lengths_and_restores_sum_to_what_was_played(
    restore_prob: float, restart_prob: float, tmp_path: Path
) -> None:
    env = make_env(restore_prob, restart_prob, tmp_path)
    steps, games = play_until_a_game_ends(env, min_steps=2_000)
    env.close()
    assert sum(game["l"] for game in games) == steps
    assert sum(game.get("restores", 0) for game in games) == env.restores
    assert load_results(str(tmp_path))["l"].sum() == steps  # Monitor's rows: the same games
    assert (env.restores > 500) == (restore_prob > 0)
    assert (env.starts["restart"] > 50) == (restart_prob > 0)


def test_a_restart_ends_the_game_on_the_step_whose_attempt_failed(tmp_path: Path) -> None:
    env = make_env(0.0, 1.0, tmp_path)
    env.reset(seed=0)
    for _ in range(3):  # pickup, off the key: nothing happens, the attempt times out
        *_, terminated, truncated, info = env.step(4)
    assert info["subgoal_outcome"] == "timeout" and (terminated or truncated)
    assert info["game_episode"]["l"] == info["episode"]["l"] == 3  # PRL's and Monitor's
    assert info["game_episode"]["truncated"] and "restores" not in info["game_episode"]
    _, info = env.reset()
    assert info["curriculum_start"] == "restart"
    assert env.unwrapped.steps == 0  # type: ignore[attr-defined]  # a real reset of the game


def test_end_game_reports_the_game_once_and_the_next_reset_is_real() -> None:
    prl = find_prl_wrapper(make_keydoor_prl_env(max_subgoal_steps=50))
    assert prl is not None
    prl.reset(seed=0)
    for _ in range(3):
        *_, info = prl.step(4)  # pickup, away from the key: nothing happens
    game = prl.end_game(info)
    assert info["game_episode"] == game and game["l"] == 3 and game["truncated"]
    monitor = prl.env
    assert isinstance(monitor, Monitor) and monitor.get_episode_lengths() == [3]
    with pytest.raises(RuntimeError, match="in progress"):
        prl.end_game(info)
    prl.reset()
    *_, info = prl.step(4)
    assert "game_episode" not in info and monitor.get_total_steps() == 4


def test_stock_dqn_logs_restarted_games_as_sb3_episodes(tmp_path: Path) -> None:
    env = make_env(0.0, 0.5, tmp_path)
    model = DQN("MultiInputPolicy", env, learning_starts=10_000, seed=0)
    model.learn(1_000)
    monitor = env.prl.env
    assert isinstance(monitor, Monitor)
    games = monitor.get_episode_lengths()
    assert model.ep_info_buffer is not None
    assert [episode["l"] for episode in model.ep_info_buffer] == games[-100:]  # SB3 saw them
    assert sum(games) + len(monitor.rewards) == 1_000  # finished games + the one in progress
    assert len(games) > 100  # restarts end games long before their 30-step limit


def test_games_are_counted_right_in_subprocesses(tmp_path: Path) -> None:
    """Each game's length and restores, as counted from the outside (steps, and resets
    that say ``restore``), is the game's ``game_episode`` and its Monitor row."""
    from stable_baselines3.common.vec_env import SubprocVecEnv

    settings = [SETTINGS["mostly restore, some restarts"], SETTINGS["restart only"]]
    dirs = [tmp_path / str(i) for i in range(len(settings))]
    env = SubprocVecEnv(
        [partial(make_env, *s, d) for s, d in zip(settings, dirs, strict=True)],
        start_method="spawn",
    )
    env.seed(0)
    env.reset()
    n = env.num_envs
    steps, restores = [0] * n, [0] * n  # in the game in progress
    counted: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    reported: list[list[tuple[int, int]]] = [[] for _ in range(n)]
    for _ in range(600):
        *_, dones, infos = env.step(np.array([env.action_space.sample() for _ in range(n)]))
        for i, info in enumerate(infos):
            steps[i] += 1
            if "game_episode" in info:
                game = info["game_episode"]
                reported[i].append((game["l"], game.get("restores", 0)))
                counted[i].append((steps[i], restores[i]))
                steps[i], restores[i] = 0, 0
            if dones[i] and env.reset_infos[i]["curriculum_start"] == "restore":
                restores[i] += 1
    made = env.get_attr("restores")
    env.close()
    assert reported == counted
    for i, directory in enumerate(dirs):
        rows = load_results(str(directory))["l"].tolist()
        assert rows == [length for length, _ in reported[i]]
        assert sum(rows) + steps[i] == 600
        assert sum(r for _, r in reported[i]) + restores[i] == made[i]
    assert made[0] > 100 and len(reported[1]) > 50


class PlaysOnAfterTheDoor(gym.Wrapper):
    """The grid goes on after its door opens, as ALE's Montezuma goes on after its door:
    only the PRL wrapper's planning goal ends a won game."""

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, _, truncated, info = self.env.step(action)
        return obs, reward, False, truncated, info


def make_plays_on_env(monitor_file: Path, **wrapper_kwargs: Any) -> gym.Env:
    from sb3_prl.core.wrapper import PlannerGuidedWrapper
    from sb3_prl.envs.keydoor import KeyDoorEnv, keydoor_atoms, keydoor_problem_file
    from sb3_prl.planning.domains import domain_files

    base = Monitor(PlaysOnAfterTheDoor(KeyDoorEnv(7, max_steps=100)), str(monitor_file))
    domain, problem = domain_files("keydoor")[0], keydoor_problem_file(7)
    return PlannerGuidedWrapper(base, domain, problem, keydoor_atoms, **wrapper_kwargs)


@pytest.mark.parametrize("max_game_steps", [None, 40], ids=["goal ends it", "step cap too"])
def test_a_game_the_wrapper_ends_writes_its_monitor_row(
    max_game_steps: int | None, tmp_path: Path
) -> None:
    """Won games (the planning goal ends them, the base env would go on) and games cut by
    ``max_game_steps`` each leave one Monitor row, with their reward, as SB3 sees them."""
    env = make_plays_on_env(tmp_path / "game", max_subgoal_steps=20, max_game_steps=max_game_steps)
    model = DQN("MultiInputPolicy", env, learning_starts=10_000, seed=0)
    model.learn(3_000)
    monitor, prl = env.env, find_prl_wrapper(env)
    assert isinstance(monitor, Monitor) and prl is not None
    in_progress = 0 if prl.games.over else prl.games.length
    rows = load_results(str(tmp_path))
    assert rows["l"].sum() + in_progress == model.num_timesteps == 3_000
    won = rows[rows["r"] > 0]
    assert len(won) >= 2 and set(won["r"]) == {1.0}  # the door's reward, in its row
    assert model.ep_info_buffer is not None
    assert [e["l"] for e in model.ep_info_buffer] == rows["l"].tolist()[-100:]  # SB3 saw them
    if max_game_steps is not None:
        assert rows["l"].max() <= max_game_steps and (rows["l"] == max_game_steps).sum() > 10


def test_won_montezuma_games_are_in_the_monitor_csv(tmp_path: Path) -> None:
    """ALE goes on after room 1's door; the headline model's won games must still be rows."""
    pytest.importorskip("ale_py")
    from sb3_prl.core.evaluation import evaluate_games
    from sb3_prl.run.publish import load_published

    headline = Path(__file__).resolve().parents[1] / "models" / "montezuma-prl-dqn"
    model, env = load_published(headline, monitor_file=str(tmp_path / "games"))
    result = evaluate_games(model, env, n_games=2, seed=0)
    env.close()
    rows = load_results(str(tmp_path))
    assert result.rewards == [400.0, 400.0]
    assert rows["r"].tolist() == result.rewards and rows["l"].tolist() == result.lengths
