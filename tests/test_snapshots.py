"""Snapshots: a restored PRL game continues exactly as the saved one did, and stays one game."""

from __future__ import annotations

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import FrameStackObservation

from sb3_prl.core.snapshots import restore_env_state, save_env_state, supports_snapshots
from sb3_prl.envs.keydoor import DOWN, LEFT, PICKUP, RIGHT, UP, KeyDoorEnv, make_keydoor_prl_env

PATH = json.loads((Path(__file__).parent / "data" / "montezuma_path.json").read_text())


def test_a_restored_keydoor_game_replays_the_same_steps() -> None:
    env = make_keydoor_prl_env()
    env.reset(seed=0)
    for action in (UP, UP, LEFT):
        env.step(action)
    obs, info = env.reset()  # a new attempt, the game goes on
    snapshot = env.get_state()
    first = [env.step(a)[0]["observation"].copy() for a in (LEFT, UP, PICKUP, RIGHT)]
    restored_obs, restored_info = env.restore(snapshot)
    np.testing.assert_array_equal(restored_obs["observation"], obs["observation"])
    np.testing.assert_array_equal(restored_obs["desired_goal"], obs["desired_goal"])
    assert restored_info["subgoal"] == info["subgoal"]
    again = [env.step(a)[0]["observation"].copy() for a in (LEFT, UP, PICKUP, RIGHT)]
    np.testing.assert_array_equal(np.array(first), np.array(again))


def test_a_restore_continues_the_game_and_its_time_limit() -> None:
    """Every step counts: the base env's step counter and the game's length go on."""
    env = make_keydoor_prl_env(max_steps=12)
    env.reset(seed=0)
    snapshot = env.get_state()
    steps, game = 0, None
    while game is None:
        *_, terminated, truncated, info = env.step(DOWN)
        steps += 1
        game = info.get("game_episode")
        if (terminated or truncated) and game is None:
            env.restore(snapshot)
    assert steps == 12
    assert game["l"] == 12 and game["truncated"]


def test_max_game_steps_ends_a_game_counted_from_its_real_reset() -> None:
    env = make_keydoor_prl_env(max_steps=1000, max_game_steps=7)
    env.reset(seed=0)
    snapshot = env.get_state()
    for step in range(1, 8):
        *_, truncated, info = env.step(DOWN)
        env.restore(snapshot) if step < 7 else None
    assert truncated and info["game_episode"]["l"] == 7 and info["game_episode"]["truncated"]


def test_stateful_wrappers_are_restored_with_the_env() -> None:
    env = FrameStackObservation(KeyDoorEnv(), 3)
    env.reset(seed=0)
    env.step(UP)
    saved, stacked = save_env_state(env), env.step(UP)[0].copy()
    env.step(RIGHT)
    env.step(RIGHT)
    restore_env_state(env, saved)
    np.testing.assert_array_equal(env.step(UP)[0], stacked)


def test_an_env_without_snapshots_is_refused_by_name() -> None:
    env = gym.make("CartPole-v1")
    assert not supports_snapshots(env)
    with pytest.raises(TypeError, match="CartPoleEnv cannot be snapshotted"):
        save_env_state(env)


def test_get_state_needs_a_game_in_progress() -> None:
    with pytest.raises(RuntimeError, match="call reset"):
        make_keydoor_prl_env().get_state()


@pytest.fixture(scope="module")
def montezuma():  # type: ignore[no-untyped-def]
    pytest.importorskip("ale_py")
    from sb3_prl.envs.montezuma import make_montezuma_env

    env = make_montezuma_env(ale_kwargs={"repeat_action_probability": 0.0}, max_game_steps=27_000)
    yield env
    env.close()


def test_a_restored_montezuma_attempt_replays_the_emulator_exactly(montezuma) -> None:  # type: ignore[no-untyped-def]
    env, actions = montezuma, PATH["actions"]
    env.reset(seed=0)
    for action in actions[:40]:
        if env.step(action)[2]:
            env.reset()
    snapshot = env.get_state()
    ram = []
    for action in actions[40:80]:
        env.step(action)
        ram.append(env.unwrapped.ale.getRAM().copy())
    env.restore(snapshot)
    for action, expected in zip(actions[40:80], ram, strict=True):
        env.step(action)
        np.testing.assert_array_equal(env.unwrapped.ale.getRAM(), expected)


def test_a_montezuma_restore_keeps_the_sticky_place(montezuma) -> None:  # type: ignore[no-untyped-def]
    """The emulator's frame counter goes back on a restore, which alone would look like a
    new episode and wipe the detector's places; the snapshot puts them back."""
    env, actions = montezuma, PATH["actions"]
    env.reset(seed=0)
    for action in actions[:60]:
        if env.step(action)[2]:
            env.reset()
    for action in actions[60:]:
        if _on_a_place(env) is False and _on_a_place(env, after_noop=True) is False:
            break  # between places, and still so one no-op later: only memory knows
        if env.step(action)[2]:
            env.reset()
    else:
        pytest.fail("the path never leaves the places")
    held = {f for f in env.source.state if f.startswith("(at ")}
    assert held
    snapshot = env.get_state()
    for action in actions[:5]:
        env.step(action)
    env.restore(snapshot)
    env.step(0)  # the detector now runs on the rewound frame counter
    assert {f for f in env.source.state if f.startswith("(at ")} == held


def _on_a_place(env, after_noop: bool = False) -> bool:  # type: ignore[no-untyped-def]
    from sb3_prl.envs.montezuma import PLACES

    ale = env.unwrapped.ale
    if after_noop:
        saved = ale.cloneState()
        ale.act(0)
    ram = ale.getRAM()
    x, y = int(ram[42]), int(ram[43])
    if after_noop:
        ale.restoreState(saved)
    return any(x0 <= x <= x1 and y0 <= y <= y1 for x0, y0, x1, y1 in PLACES.values())
