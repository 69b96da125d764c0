"""A game counted as a game: :class:`GameBook` inside the wrapper, GameStatistics outside.

Many controller episodes make one game. The game's counters live in one piece, which
reports the game once, as ``info["game_episode"]`` on its last step.
"""

from __future__ import annotations

import pytest

from sb3_prl.core.games import GameBook, GameStatistics
from sb3_prl.envs.keydoor import PICKUP, make_keydoor_prl_env


def test_a_book_counts_the_steps_of_one_game_and_reports_it_once() -> None:
    book = GameBook(max_game_steps=3)
    book.start(replans=1, plan_length=8)
    assert [book.step(reward) for reward in (0.0, 1.0, 0.5)] == [False, False, True]
    info: dict = {}
    game = book.finish(info, is_success=False, truncated=True, replans=3)
    assert info["game_episode"] is game
    assert game == {
        "r": 1.5,
        "l": 3,
        "is_success": False,
        "truncated": True,
        "plan_length": 8,
        "replans": 2,  # plans made after the first one
    }
    assert book.over


def test_a_restore_goes_on_with_the_same_game_and_is_counted_in_it() -> None:
    env = make_keydoor_prl_env(max_steps=12, max_subgoal_steps=50)
    env.reset(seed=0)
    start = env.get_state()
    for _ in range(5):
        env.step(PICKUP)  # off the key: nothing happens
    env.restore(start)
    env.restore(start)
    for _ in range(6):
        *_, info = env.step(PICKUP)
    assert "game_episode" not in info
    *_, info = env.step(PICKUP)
    game = info["game_episode"]
    assert game["l"] == 12 and game["restores"] == 2  # every step, and both restores
    env.reset()
    for _ in range(12):
        *_, info = env.step(PICKUP)
    assert "restores" not in info["game_episode"]  # a game without restores says nothing


def test_end_game_needs_a_game_in_progress() -> None:
    env = make_keydoor_prl_env()
    with pytest.raises(RuntimeError, match="end_game"):
        env.end_game({})


def test_game_statistics_keeps_is_success_only_where_a_game_ends() -> None:
    env = GameStatistics(make_keydoor_prl_env(max_steps=6, max_subgoal_steps=2))
    env.reset(seed=0)
    for _ in range(2):
        *_, info = env.step(PICKUP)  # the attempt times out, the game goes on
    assert "is_success" not in info and info["subgoal_episode_is_success"] is False
    env.reset()
    for _ in range(4):
        *_, info = env.step(PICKUP)
    assert "game_episode" in info and info["is_success"] is False
