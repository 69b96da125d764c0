"""Taxi under PRL: atoms, the domain's plans, the destination as the layout, the benchmark."""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

import gymnasium as gym
import numpy as np
import pytest
from benchmark_scripts import load_script
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import sb3_prl.envs  # noqa: F401  (registers the sb3_prl/ ids)
from sb3_prl.envs.taxi import (
    DROPOFF,
    EAST,
    ENV_ID,
    NORTH,
    PICKUP,
    SOUTH,
    WEST,
    TaxiOneHot,
    make_taxi_prl_env,
    taxi_atoms,
    taxi_problem_text,
)
from sb3_prl.planning import GroundedTask, make_planner
from sb3_prl.planning.domains import domain_files

ROOT = Path(__file__).resolve().parents[1]


def load_benchmark() -> ModuleType:
    """benchmarks/toys/taxi.py is a script, not a package module: load it by path, once."""
    return load_script("taxi.py", "taxi_benchmark")


def taxi_at(row: int, column: int, passenger: int, destination: int) -> gym.Env:
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    env.unwrapped.s = env.unwrapped.encode(row, column, passenger, destination)
    return env


@pytest.mark.parametrize(
    ("state", "facts"),
    [
        ((0, 0, 1, 2), ["(taxi-at c0-0)", "(passenger-at c0-4)"]),  # passenger at G
        ((3, 1, 4, 0), ["(taxi-at c3-1)", "(in-taxi)"]),
        ((4, 3, 3, 1), ["(taxi-at c4-3)", "(passenger-at c4-3)"]),  # at B, the taxi too
    ],
)
def test_atoms_decode_the_state(state: tuple[int, int, int, int], facts: list[str]) -> None:
    assert taxi_atoms(taxi_at(*state), None, {}) == facts


def test_one_hot_observation() -> None:
    wrapped = TaxiOneHot(gym.make(ENV_ID))
    vector = wrapped.observation(wrapped.unwrapped.encode(2, 3, 4, 1))
    assert vector.shape == (19,) and vector.sum() == 4
    assert np.flatnonzero(vector).tolist() == [2, 5 + 3, 10 + 4, 15 + 1]


def test_shipped_problem_plans_the_optimal_route() -> None:
    task = GroundedTask(*domain_files("taxi"))
    plan = make_planner("pyperplan").solve(task, task.default_state)
    assert plan is not None
    names = [action.name for action in plan]
    assert names[-1] == "(drop-off c0-4)" and "(pick-up c0-0)" in names
    # Middle (2, 2) to R (0, 0), then to G (0, 4): 4 + 8 moves around the walls, pick-up, drop.
    assert len(names) == 14
    assert len(task.facts) == 30


def test_every_destination_grounds_the_same_facts() -> None:
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    domain, problem = domain_files("taxi")
    universe = GroundedTask(domain, problem).facts
    for destination in range(4):
        text = taxi_problem_text(env, destination)
        assert GroundedTask(domain, "taxi.pddl", problem_text=text).facts == universe


def test_destination_is_the_layout_grounded_once_each() -> None:
    env = make_taxi_prl_env()
    destinations = set()
    for seed in range(12):
        obs, info = env.reset(seed=seed)
        destinations.add(int(env.unwrapped.decode(env.unwrapped.s)[3]))
        assert obs["desired_goal"].shape == (30,)
    assert env.source.groundings == len(destinations) > 1
    before = env.source.groundings
    for seed in range(12):  # the same destinations again: no grounding at all
        env.reset(seed=seed)
    assert env.source.groundings == before
    obs, _ = env.reset(seed=3)
    destination = env.unwrapped.locs[env.unwrapped.decode(env.unwrapped.s)[3]]
    assert env.task.goal == {"(passenger-at c{}-{})".format(*destination)}


def scripted_action(subgoal: str, taxi: tuple[int, int]) -> int:
    """The Taxi action that does one plan step: a move to the next cell, or a pick-up."""
    name, *args = subgoal.strip("()").split()
    if name == "pick-up":
        return PICKUP
    if name == "drop-off":
        return DROPOFF
    row, column = (int(part) for part in args[1][1:].split("-"))
    moves = {(1, 0): SOUTH, (-1, 0): NORTH, (0, 1): EAST, (0, -1): WEST}
    return moves[(row - taxi[0], column - taxi[1])]


@pytest.mark.parametrize("seed", range(8))
def test_following_the_plan_earns_the_optimal_return(seed: int) -> None:
    benchmark = load_benchmark()
    env = make_taxi_prl_env()
    obs, info = env.reset(seed=seed)
    best = benchmark.optimal_return(int(env.unwrapped.s), env)
    total = 0.0
    for _ in range(200):
        taxi = tuple(int(v) for v in env.unwrapped.decode(env.unwrapped.s)[:2])
        obs, reward, terminated, truncated, info = env.step(scripted_action(info["subgoal"], taxi))
        total += info["extrinsic_reward"]
        assert reward == 1.0 and terminated and not info["deviation"]
        if "game_episode" in info:
            break
        obs, info = env.reset()
    assert info["is_success"] and total == best


def test_registered_id_passes_the_checkers() -> None:
    env = gym.make("sb3_prl/Taxi-PRL-v0")
    gym_check_env(env.unwrapped)
    sb3_check_env(env, warn=True)


def test_benchmark_evaluation_scores_a_perfect_controller_at_the_optimum() -> None:
    benchmark = load_benchmark()
    env = make_taxi_prl_env()

    class Scripted:
        """Carries out the wrapper's current subgoal on the one env being evaluated."""

        def predict(self, obs: dict, deterministic: bool = True) -> tuple[np.ndarray, None]:
            taxi = tuple(int(v) for v in env.unwrapped.decode(env.unwrapped.s)[:2])
            return np.array(scripted_action(env.subgoal.name, taxi)), None

    assert benchmark.greedy_return(Scripted(), env, 3) == benchmark.optimal_mean(3)
    # and a controller that never moves is scored below it (the check can fail)
    idle = make_taxi_prl_env(max_subgoal_steps=5)
    assert benchmark.greedy_return(AlwaysNorth(), idle, 3) < benchmark.optimal_mean(3)


class AlwaysNorth:
    def predict(self, obs: dict, deterministic: bool = True) -> tuple[np.ndarray, None]:
        return np.array(1), None  # north until the top row, for ever: never a drop-off
