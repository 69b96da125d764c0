"""Montezuma's Revenge level 1 under PRL: the domain, its default goal, named goals, and W
on the emulator, checked by replaying benchmarks/results/montezuma_level1/paths.json
(action sequences found by the level's Go-Explore-style mapping, each verified there)."""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("ale_py")

from sb3_prl.envs.montezuma import make_montezuma_base_env
from sb3_prl.envs.montezuma_level1 import (
    DEFAULT_GOAL,
    DOORS,
    INVENTORY_BITS,
    MONSTERS,
    PLACES,
    THINGS,
    Level1Problem,
    MontezumaLevel1Atoms,
    goal_facts,
    goal_names,
    level1_problem_text,
    make_montezuma_level1_env,
    room_of,
)
from sb3_prl.planning import GroundedTask
from sb3_prl.planning.domains import domain_files
from sb3_prl.planning.planners import PyperplanPlanner

PATHS = json.loads(
    (
        Path(__file__).resolve().parents[1] / "benchmarks/results/montezuma_level1/paths.json"
    ).read_text()
)
MAP_TOOL_BITS = {"amulet": 0x01, "sword": 0x20, "torch": 0x80}  # the map README's ram[65]
EXACT = {"frameskip": 4, "repeat_action_probability": 0.0}  # as the paths were recorded


def task_for(goal: Any = None) -> GroundedTask:
    domain, universe = domain_files("montezuma-level1")
    return GroundedTask(domain, universe, problem_text=level1_problem_text(goal))


def plan_of(goal: Any = None) -> list[str]:
    task = task_for(goal)
    plan = PyperplanPlanner().solve(task, task.default_state)
    assert plan is not None
    return plan.names()


def rooms_visited(plan: list[str]) -> list[int]:
    """The rooms a plan walks through, in order, from the places its actions reach."""
    rooms = [1]
    for action in plan:
        name, *args = action.strip("()").split()
        if name in ("move", "leave-room", "pass-door") and room_of(args[-1]) != rooms[-1]:
            rooms.append(room_of(args[-1]))
    return rooms


def test_the_default_goal_is_the_torch_route_of_3800_points() -> None:
    plan = plan_of()
    assert len(plan) == 32
    assert plan[:2] == ["(move r1-start r1-key)", "(take-key key-1 r1-key keys-0 keys-1)"]
    assert plan[-1] == "(take-tool torch r5-torch)"
    assert rooms_visited(plan) == [1, 2, 6, 7, 13, 12, 11, 5]
    taken = [a.split()[1] for a in plan if a.startswith(("(take-", "(open-door"))]
    assert taken == ["key-1", "door-1-right", "key-7", "door-5-right", "torch"]
    # Each door uses up the key before it: the count goes 0 -> 1 -> 0 -> 1 -> 0.
    counts = [a.split()[-1].rstrip(")") for a in plan if "keys-" in a]
    assert counts == ["keys-1", "keys-0", "keys-1", "keys-0"]
    points = sum(THINGS[n][3] if n in THINGS else 300 for n in taken)
    assert points == 3800 >= 2500


def test_the_shipped_problem_is_the_generated_one_and_fits_the_size_limit() -> None:
    domain, universe = domain_files("montezuma-level1")
    assert universe.read_text() == level1_problem_text()
    assert len(universe.read_bytes()) < 10_000 and len(domain.read_bytes()) < 10_000
    assert task_for().goal == frozenset(DEFAULT_GOAL)


@pytest.mark.parametrize(
    ("goal", "last", "rooms"),
    [
        ("room-19", "(leave-room r11-d r19-u)", [1, 0, 4, 10, 11, 19]),
        ("sword", "(take-tool sword r6-l)", [1, 2, 6]),
        ("spider-4", "(kill spider-4 r4-m)", [1, 2, 6, 7, 13, 12, 11, 10, 4]),
        (["(taken jewel-0)"], "(take-jewel jewel-0 r0-jewel)", [1, 0]),
    ],
)
def test_a_named_goal_or_a_list_of_facts_plans(goal: Any, last: str, rooms: Any) -> None:
    plan = plan_of(goal)
    assert plan[-1] == last
    if rooms is not None:
        assert rooms_visited(plan) == rooms


def test_a_bad_goal_name_is_refused_with_the_valid_ones() -> None:
    with pytest.raises(ValueError, match=r"unknown goal 'room-16'.*room-19.*torch.*door-5-left"):
        goal_facts("room-16")  # never reached, so not in the model
    with pytest.raises(ValueError, match=r"unknown goal 'sord'"):
        make_montezuma_level1_env(goal="sord")
    with pytest.raises(ValueError, match="empty"):
        goal_facts([])
    assert "room-19" in goal_names() and "torch" in goal_names()


def test_the_problem_covers_every_fact_w_can_produce() -> None:
    facts = set(task_for().facts)
    produced = {f"(at {place})" for place in PLACES} | {"(alive)", "(dead)"}
    produced |= {f"(keys keys-{n})" for n in range(3)}
    produced |= {f"(has {tool})" for tool in INVENTORY_BITS}
    for name in THINGS:
        produced |= {f"(present {name})", f"({'killed' if name in MONSTERS else 'taken'} {name})"}
    produced |= {f"({state} {door})" for door in DOORS for state in ("open", "closed")}
    assert produced <= facts
    # Every named goal's task has no fact that the goal encoding (the universe) lacks.
    for name in ["room-23", "amulet", "door-17-left", "monster-18"]:
        assert set(task_for(name).facts) <= facts


def replay(actions: list[int]) -> tuple[gym.Env, MontezumaLevel1Atoms, list[str]]:
    env = make_montezuma_base_env("ram", ale_kwargs=EXACT)
    env.reset(seed=0)
    atoms = MontezumaLevel1Atoms()
    seen = atoms(env)
    for action in actions:
        env.step(action)
        seen = atoms(env)
    return env, atoms, seen


@pytest.mark.parametrize("room", ["0", "6", "19", "23"])
def test_replayed_paths_give_the_room_and_inventory_that_ram_and_the_map_hold(room: str) -> None:
    path = PATHS["rooms"][room]
    env, _, seen = replay(path["actions"])
    ram = env.unwrapped.ale.getRAM()  # type: ignore[attr-defined]
    assert int(ram[3]) == path["end"]["room"] == int(room)
    (place,) = [atom for atom in seen if atom.startswith("(at ")]
    assert room_of(place[4:-1]) == int(room)
    inventory = path["end"]["inventory"]
    assert int(ram[65]) == inventory
    held = {atom[5:-1] for atom in seen if atom.startswith("(has ")}
    assert held == {tool for tool, bit in MAP_TOOL_BITS.items() if inventory & bit}
    keys = bin(inventory & 0x06).count("1")
    assert f"(keys keys-{keys})" in seen
    # Room 1's key and a door opened on every path out of room 1 (400 points in all).
    assert "(taken key-1)" in seen and ("(open door-1-left)" in seen) != (
        "(open door-1-right)" in seen
    )
    env.close()


@pytest.mark.parametrize(
    ("room", "old_place", "new_place"),
    [("12", "(at r13-l)", "(at r12-r)"), ("22", "(at r21-r)", "(at r22-l)")],
)
def test_the_frame_the_room_changes_on_is_read_as_the_old_room(
    room: str, old_place: str, new_place: str
) -> None:
    path = PATHS["rooms"][room]  # ended on that frame, so one NOOP was added
    assert path["extended_by_a_noop"]
    env, atoms, seen = replay(path["actions"][:-1])
    assert int(env.unwrapped.ale.getRAM()[3]) == int(room)  # type: ignore[attr-defined]
    # x and y are still the old room's exit, which lies in a rectangle of the new room
    assert old_place in seen
    env.step(path["actions"][-1])
    assert new_place in atoms(env)
    env.close()


def test_a_lost_life_puts_the_player_back_at_the_rooms_entry() -> None:
    env, atoms, seen = replay(PATHS["rooms"]["4"]["actions"])  # arrived from room 0 above
    assert "(at r4-u)" in seen
    while "(dead)" not in seen:  # down the ladder, onto the spider at its foot
        env.step(5)  # DOWN
        seen = atoms(env)
    assert "(at r4-m)" in seen and env.unwrapped.ale.getRAM()[58] == 4  # type: ignore[attr-defined]
    while "(dead)" in seen:
        env.step(5)  # DOWN held through the death animation
        seen = atoms(env)
    assert "(at r4-u)" in seen and "(alive)" in seen
    env.close()


def test_a_respawn_seen_outside_every_rectangle_is_at_the_entry() -> None:
    # The best-score path's first 313 steps end on room 1's right ledge, key in hand;
    # walking left falls into the gap, fatally.
    env, atoms, seen = replay(PATHS["best_score"]["actions"][:313])
    assert "(at r1-right-ledge)" in seen
    while "(dead)" not in seen:
        env.step(4)  # LEFT
        seen = atoms(env)
    while "(dead)" in seen:
        env.step(5)  # DOWN held: first seen alive on the ladder below the start platform
        seen = atoms(env)
    ram = env.unwrapped.ale.getRAM()  # type: ignore[attr-defined]
    assert (int(ram[42]), int(ram[43])) == (77, 225)  # in no rectangle
    assert "(at r1-start)" in seen  # where room 1 was entered: the reset's start
    env.close()


class FakeAle:
    """The two calls W makes, on a RAM that the test writes."""

    def __init__(self) -> None:
        self.ram, self.frame = np.zeros(128, np.uint8), 0

    def getEpisodeFrameNumber(self) -> int:
        return self.frame

    def getRAM(self, buffer: np.ndarray) -> None:
        buffer[:] = self.ram


def test_the_respawn_place_is_the_last_room_entry() -> None:
    env = type("FakeEnv", (), {})()
    env.unwrapped, env.ale = env, FakeAle()
    atoms = MontezumaLevel1Atoms()

    def frame(room: int, x: int, y: int, dying: int = 0) -> list[str]:
        env.ale.ram[[3, 42, 43, 55]] = room, x, y, dying
        env.ale.frame += 4
        return atoms(env)  # type: ignore[arg-type]

    assert "(at r4-u)" in frame(4, 77, 254)  # entered room 4 from room 0 above
    assert "(at r4-m)" in frame(4, 77, 235)
    assert "(dead)" in frame(4, 77, 220, dying=12)  # killed by the spider
    assert "(at r4-u)" in frame(4, 77, 200)  # alive again, seen in no rectangle
    assert "(at r5-l)" in frame(5, 1, 235)  # the next room's entry replaces it
    frame(5, 60, 235, dying=12)
    assert "(at r5-l)" in frame(5, 40, 200)


def _replay_under_prl(steps: int) -> tuple[list[str], dict[str, Any]]:
    env = make_montezuma_level1_env(ale_kwargs=EXACT)
    _, info = env.reset(seed=0)
    subgoals = [info["subgoal"]]
    for action in PATHS["best_score"]["actions"][:steps]:
        _, _, terminated, truncated, info = env.step(action)
        if info["subgoal"] != subgoals[-1]:
            subgoals.append(info["subgoal"])
        if terminated or truncated:
            if info.get("is_success"):
                break
            _, info = env.reset()
    env.close()
    return subgoals, info


def test_the_next_subgoal_follows_the_best_score_path_out_of_room_1() -> None:
    subgoals, _ = _replay_under_prl(330)  # the key, the right door, room 2 (about 2 s)
    assert subgoals == [
        "(move r1-start r1-key)",
        "(take-key key-1 r1-key keys-0 keys-1)",
        "(move r1-key r1-start)",
        "(move r1-start r1-right-ledge)",
        "(open-door door-1-right r1-right-ledge keys-1 keys-0)",
        "(pass-door door-1-right r1-right-ledge r1-r)",
        "(leave-room r1-r r2-l)",
        "(move r2-l r2-m)",
    ]


def test_the_best_score_path_reaches_the_default_goal_at_the_torch() -> None:
    subgoals, info = _replay_under_prl(1324)
    assert info["is_success"]
    assert subgoals[-1] == "(take-tool torch r5-torch)"
    # Its detours (the sword, the amulet in room 19) were deviations, replanned.
    assert "(open-door door-5-right r5-doors keys-1 keys-0)" in subgoals


def test_the_id_passes_the_env_checkers() -> None:
    from gymnasium.utils.env_checker import check_env as gym_check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    import sb3_prl  # noqa: F401  (registers the ids)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        env = gym.make("sb3_prl/MontezumaRevenge-Level1-PRL-v0", max_subgoal_steps=50)
        gym_check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env, warn=False)
    obs, info = env.reset(seed=0)
    assert info["subgoal"] == "(move r1-start r1-key)"
    # The problem written from the RAM at the reset is the shipped one.
    assert Level1Problem()(env) == level1_problem_text()
    assert np.asarray(obs["desired_goal"]).shape == (len(task_for().facts),)
    env.close()
