"""Memory in the MiniGrid observation: the seen-so-far map and the stacked features.

The map must hold only what the agent saw (checked against MiniGrid's own visibility,
computed independently at every step), belong to the game (kept over a subgoal's
reset, cleared at a new game) and repeat with a seed, like every other observation.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from minigrid.core.constants import OBJECT_TO_IDX
from minigrid.minigrid_env import MiniGridEnv
from stable_baselines3.common.env_checker import check_env

from sb3_prl.common import contract as keys
from sb3_prl.envs.minigrid_base import FORWARD, LEFT, RIGHT, make_base_env
from sb3_prl.envs.minigrid_doorkey import make_doorkey_prl_env
from sb3_prl.envs.minigrid_keycorridor import make_keycorridor_prl_env
from sb3_prl.envs.minigrid_memory import MAP_CHANNELS, SeenMap

FEATURES = 210  # EgocentricFeatures of the 3x3 window: 9 * 20 + 5 * 6


def seen_map_of(env: gym.Env) -> SeenMap:
    while not isinstance(env, SeenMap):
        env = env.env  # type: ignore[attr-defined]
    return env


def visible_cells(base: MiniGridEnv) -> set[tuple[int, int]]:
    """The world cells MiniGrid shows the agent now, the agent's own excepted, found
    with MiniGrid's own ``relative_coords`` and visibility mask (not the wrapper's
    inverse transform)."""
    _, vis_mask = base.gen_obs_grid()
    cells = set()
    for x in range(base.width):
        for y in range(base.height):
            view = base.relative_coords(x, y)
            if view is not None and vis_mask[view] and (x, y) != tuple(base.agent_pos):
                cells.add((x, y))
    return cells


def map_cells(seen: SeenMap) -> set[tuple[int, int]]:
    xs, ys = np.nonzero(seen.codes[..., 0])
    return {(int(x), int(y)) for x, y in zip(xs, ys, strict=True)}


def test_the_map_holds_only_cells_that_were_in_view() -> None:
    env = make_base_env("MiniGrid-DoorKey-8x8-v0", memory="map")
    env.reset(seed=3)
    base = env.unwrapped
    assert isinstance(base, MiniGridEnv)
    seen = seen_map_of(env)
    # The constructed case: seed 3 starts in the top-left corner facing the top wall,
    # so the map is the two top rows of the key room and nothing else.
    assert tuple(base.agent_pos) == (1, 1) and base.agent_dir == 3
    assert map_cells(seen) == {(x, y) for x in range(5) for y in (0, 1)} - {(1, 1)}
    goal_x, goal_y = 6, 6
    assert seen.codes[goal_x, goal_y, 0] == 0  # behind the wall: never in view
    # A random walk through FourRooms, where a gap in a wall shows a cell that a step
    # later hides again, well inside the view.
    env = make_base_env("MiniGrid-FourRooms-v0", memory="map", max_steps=1000)
    env.reset(seed=0)
    base, seen = env.unwrapped, seen_map_of(env)
    assert isinstance(base, MiniGridEnv)
    ever_visible = visible_cells(base)
    rng = np.random.default_rng(0)
    for _ in range(300):
        remembered = map_cells(seen)
        _, _, terminated, truncated, _ = env.step(int(rng.choice([LEFT, RIGHT, FORWARD, FORWARD])))
        assert not (terminated or truncated)  # one game: the map is never cleared here
        ever_visible |= visible_cells(base)
        assert remembered <= map_cells(seen) <= ever_visible  # kept once seen, never more
    for x, y in map_cells(seen):  # what it holds is what is there (nothing here moves)
        obj = base.grid.get(x, y)
        assert seen.codes[x, y, 0] == OBJECT_TO_IDX[obj.type if obj else "empty"]


def test_the_crop_is_egocentric_with_the_agent_in_the_centre() -> None:
    env = make_base_env("MiniGrid-DoorKey-8x8-v0", memory="map", map_size=5)
    obs, _ = env.reset(seed=3)  # at (1, 1) facing the top wall, as above
    crop = obs[FEATURES : FEATURES + 25 * len(MAP_CHANNELS)].reshape(5, 5, -1)
    wall = MAP_CHANNELS.index("wall")
    assert crop[1, :, wall].all()  # one row ahead: the top wall
    assert crop[0, :, wall].all()  # two rows ahead: off the grid, drawn as wall
    assert crop[2, 3:, 0].all() and not crop[2, 3:, wall].any()  # floor to the right
    assert not crop[3:, 2:, 0].any()  # behind the agent: never seen
    obs, *_ = env.step(RIGHT)  # now facing along the top row: floor ahead
    crop = obs[FEATURES : FEATURES + 25 * len(MAP_CHANNELS)].reshape(5, 5, -1)
    assert crop[:2, 2, 0].all() and not crop[:2, 2, wall].any()
    assert crop[:, 1, wall].all()  # the top wall is now on the left


def _play_until(env: gym.Env, rng: np.random.Generator, game_over: bool) -> dict[str, Any]:
    """Random moves until a controller episode ends with (or without) the game."""
    while True:
        _, _, terminated, truncated, info = env.step(int(rng.choice([LEFT, RIGHT, FORWARD])))
        if terminated or truncated:
            if (keys.GAME_EPISODE in info) == game_over:
                return info
            env.reset()


@pytest.mark.parametrize("memory", ["map", "stack"])
def test_memory_persists_across_subgoals_and_clears_at_a_new_game(memory: str) -> None:
    env = make_doorkey_prl_env(size=8, memory=memory, max_subgoal_steps=5, max_steps=60)
    env.reset(seed=3)
    rng = np.random.default_rng(1)
    _play_until(env, rng, game_over=False)
    before = env.unwrapped.step_count  # type: ignore[attr-defined]
    if memory == "map":
        kept = seen_map_of(env).codes.copy()
    obs, _ = env.reset()  # a subgoal's reset: the same game goes on
    assert env.unwrapped.step_count == before  # type: ignore[attr-defined]
    if memory == "map":
        np.testing.assert_array_equal(seen_map_of(env).codes, kept)
    else:  # the stack still holds the frames before the reset, not the padding
        frames = obs["observation"].reshape(4, -1)
        assert not all(np.array_equal(frames[0], frame) for frame in frames[1:])
    _play_until(env, rng, game_over=True)
    obs, _ = env.reset()  # a new game
    assert env.unwrapped.step_count == 0  # type: ignore[attr-defined]
    if memory == "map":
        assert map_cells(seen_map_of(env)) == visible_cells(env.unwrapped)  # type: ignore[arg-type]
    else:  # padded with the first frame
        frames = obs["observation"].reshape(4, -1)
        assert all(np.array_equal(frames[0], frame) for frame in frames[1:])


@pytest.mark.parametrize("memory", ["map", "stack"])
def test_memory_repeats_with_a_seed(memory: str) -> None:
    def play(seed: int) -> np.ndarray:
        env = make_keycorridor_prl_env("MiniGrid-KeyCorridorS4R3-v0", memory=memory)
        obs, _ = env.reset(seed=seed)
        rng, frames = np.random.default_rng(seed), [obs["observation"]]
        for _ in range(120):
            obs, _, terminated, truncated, _ = env.step(int(rng.integers(3)))
            frames.append(obs["observation"])
            if terminated or truncated:
                obs, _ = env.reset()
                frames.append(obs["observation"])
        return np.stack(frames)

    np.testing.assert_array_equal(play(5), play(5))
    assert not np.array_equal(play(5), play(6))


@pytest.mark.parametrize(("memory", "size"), [("map", FEATURES + 13**2 * 9 + 35), ("stack", 840)])
def test_memory_observations_pass_sb3s_checker(memory: str, size: int) -> None:
    env = make_doorkey_prl_env(size=8, memory=memory)
    assert env.observation_space["observation"].shape == (size,)  # type: ignore[index]
    check_env(env)


def test_bad_memory_options_are_refused() -> None:
    with pytest.raises(ValueError, match="memory must be one of"):
        make_base_env("MiniGrid-DoorKey-5x5-v0", memory="lstm")
    with pytest.raises(ValueError, match="map_size must be odd"):
        make_base_env("MiniGrid-DoorKey-5x5-v0", memory="map", map_size=4)


def test_visits_show_a_turn_in_place_coming_round_and_a_new_game_clears_them() -> None:
    """memory="visits": a greedy loop (turning on the spot) changes the observation."""
    from sb3_prl.envs.minigrid_memory import AHEAD_VISITS, POSE_VISITS

    env = make_base_env("MiniGrid-DoorKey-8x8-v0", memory="visits")
    size = len(POSE_VISITS) + len(AHEAD_VISITS)
    plain = make_base_env("MiniGrid-DoorKey-8x8-v0", memory="map")
    assert env.observation_space.shape[0] == plain.observation_space.shape[0] + size
    obs, _ = env.reset(seed=0)
    assert list(obs[-size:][: len(POSE_VISITS)]) == [0, 0, 0]  # the first look from here
    for _ in range(4):  # left four times: the same cell and heading again
        obs, *_ = env.step(0)
    assert list(obs[-size:][: len(POSE_VISITS)]) == [1, 0, 0]  # seen twice
    for _ in range(8):
        obs, *_ = env.step(0)
    assert list(obs[-size:][: len(POSE_VISITS)]) == [1, 1, 0]  # four times: >= 2 and >= 3
    obs, _ = env.reset(seed=0)
    assert list(obs[-size:][: len(POSE_VISITS)]) == [0, 0, 0]  # a new game
