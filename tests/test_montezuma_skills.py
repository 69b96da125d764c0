"""benchmarks/montezuma/montezuma_skills.py's building blocks: starts, restores, sticky
actions, baseline.

The harness trains each subgoal of room 1 alone from where the stored route begins its
attempt. Its numbers mean something only if each start is at the right subgoal, a
restore puts the replay's emulator back byte for byte, sticky actions are really on
after a replay made with them off, a seeded random baseline repeats, and a success that
ends the game still leaves the next attempt at the same start.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest
from benchmark_scripts import load_script

pytest.importorskip("ale_py")

ROOT = Path(__file__).resolve().parents[1]
ALTERNATE = [3, 4] * 10  # RIGHT, LEFT, ...: a repeated previous action shows at once


@pytest.fixture(scope="module")
def harness() -> ModuleType:
    """The benchmark is a script, not a package module: load it by path, once."""
    return load_script("montezuma_skills.py", "montezuma_skills")


@pytest.fixture(scope="module")
def sticky(harness: ModuleType) -> Iterator[tuple[Any, list[Any]]]:
    """A sticky-actions env (the harness's settings) and its starts along the route."""
    env = harness.make_env(harness.Args())
    starts = harness.skill_starts(env, seed=0)
    yield env, starts
    env.close()


def test_the_kth_start_begins_the_plans_kth_subgoal(sticky: tuple[Any, list[Any]]) -> None:
    _, starts = sticky
    plan = list(starts[0].snapshot.plan_names)  # the whole plan, from the game's start
    assert len(plan) == 20
    assert [s.subgoal for s in starts] == plan
    assert [s.index for s in starts] == list(range(20))
    assert starts[0].subgoal == "(move start-platform rope)"
    assert starts[-1].subgoal == "(open-door left-door)"  # reached by the detour
    assert all(a.step < b.step for a, b in itertools.pairwise(starts))


@pytest.mark.parametrize("k", [0, 7, 19])
def test_a_restored_start_is_the_replays_emulator_at_that_subgoal(
    harness: ModuleType, sticky: tuple[Any, list[Any]], k: int
) -> None:
    env, starts = sticky
    obs, info = harness.StartFrom(env, starts[k]).reset()
    assert info["subgoal"] == starts[k].subgoal
    ram = env.unwrapped.ale.getRAM()
    np.testing.assert_array_equal(ram, starts[k].ram)
    np.testing.assert_allclose(obs["observation"], ram / 255.0, atol=1e-6)


def _trajectories(harness: ModuleType, env: Any, start: Any, attempts: int = 6) -> set[tuple]:
    """The player's x along the same actions, replayed from the same start."""
    skill = harness.StartFrom(env, start)
    seen = set()
    for _ in range(attempts):
        skill.reset()
        xs = []
        for action in ALTERNATE:
            _, _, terminated, truncated, _ = skill.step(action)
            xs.append(int(env.unwrapped.ale.getRAM()[42]))
            if terminated or truncated:
                break
        seen.add(tuple(xs))
    return seen


def test_sticky_actions_are_back_on_after_the_replay(
    harness: ModuleType, sticky: tuple[Any, list[Any]]
) -> None:
    """Restored attempts differ with sticky actions on, and only then."""
    env, starts = sticky
    assert env.unwrapped.ale.getFloat("repeat_action_probability") == 0.25
    assert len(_trajectories(harness, env, starts[0])) > 1
    plain = harness.make_env(harness.Args(repeat_action_probability=0.0))
    assert len(_trajectories(harness, plain, harness.skill_starts(plain, seed=0)[0])) == 1
    plain.close()


def test_random_policy_reaches_the_rope_about_a_third_of_the_time(
    harness: ModuleType, sticky: tuple[Any, list[Any]]
) -> None:
    """Seeded, so repeatable: 0.38 over these 100 attempts (0.32 over the smoke run's 200)."""
    env, starts = sticky
    result = harness.random_success(env, starts[0], attempts=100, seed=0)
    assert result.attempts == 100
    assert 0.28 <= result.success <= 0.48
    assert result.mean_success_steps is not None and 8 <= result.mean_success_steps <= 30
    assert result == harness.random_success(env, starts[0], attempts=100, seed=0)


def test_a_success_that_ends_the_game_leaves_the_next_attempt_at_the_door(
    harness: ModuleType, sticky: tuple[Any, list[Any]]
) -> None:
    """StartFrom only restores: opening the door ends the PRL game (the planning goal),
    not the ALE one, so Monitor must not ask for a real reset before the next attempt."""
    env, starts = sticky
    skill = harness.StartFrom(env, starts[19])
    skill.reset(seed=0)
    ends = []
    for _ in range(10):
        skill.reset()
        while True:
            _, _, terminated, truncated, info = skill.step(skill.action_space.sample())
            if terminated or truncated:
                ends.append("game_episode" in info)
                break
    assert any(ends)  # some attempts opened the door and so ended the game
    _, info = skill.reset()
    assert info["subgoal"] == "(open-door left-door)"
    np.testing.assert_array_equal(env.unwrapped.ale.getRAM(), starts[19].ram)


def test_main_writes_a_record_per_skill(harness: ModuleType, tmp_path: Path) -> None:
    """A tiny run of the last skill (an untrained net often opens the door already)."""
    out = tmp_path / "skills.json"
    args = harness.Args(
        skills="19",
        max_steps_per_skill=600,
        eval_freq=300,
        eval_attempts=3,
        random_attempts=5,
        learning_starts=100,
        buffer_size=1_000,
        out=str(out),
    )
    records = harness.main(args)
    assert json.loads(out.read_text()) == records
    (record,) = records
    assert record["index"] == 19 and record["subgoal"] == "(open-door left-door)"
    assert 0 < record["steps"] <= 600 and record["command"].startswith("python benchmarks/")
    assert (record["steps_to_90"] is None) == (record["best_greedy"] < 0.9)
    assert out.with_suffix(".csv").read_text().startswith("index,subgoal,")
