"""Gymnasium's Taxi under PRL: the decoded state as atoms, the destination as the layout.

Taxi's discrete state packs the taxi's row and column, the passenger's place (one of
four landmarks, or in the taxi) and the destination; ``env.unwrapped.decode`` unpacks
it. The atoms are ``(taxi-at cR-C)`` and ``(passenger-at cR-C)`` or ``(in-taxi)``; the
map's walls are static ``(adjacent ...)`` facts. The destination is the goal,
``(passenger-at DEST)``: it is fixed for an episode and redrawn at each reset, so the
wrapper's ``problem_fn`` (:func:`taxi_problem_text`) writes the problem for it, and the
four possible problems are grounded once each. Their 30 fluent facts are the same, so
the goal encoding does not depend on the destination.

Subgoals are single moves between cells, a pick-up and a drop-off: the planner finds the
shortest route (breadth-first search, optimal for unit costs), and the controller only
has to learn which action moves to the next cell, so PRL's return is optimal as soon as
the controller is. The DQN observation is the decoded state, one-hot
(:class:`TaxiOneHot`): row, column, passenger place and destination, 19 values.

gymnasium 1.4 registers ``Taxi-v4`` only (v3 is refused as outdated); v4 changed only the
optional rainy and fickle-passenger dynamics, so the default, deterministic game is
Taxi-v3's.

>>> env = make_taxi_prl_env()
>>> obs, info = env.reset(seed=0)
>>> len(env.encoding.facts), obs["observation"].shape, info["plan"][-1]
(30, (19,), '(drop-off c4-0)')
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.envs.toy_text.taxi import TaxiEnv

from sb3_prl.core.wrapper import PlannerGuidedWrapper

ENV_ID = "Taxi-v4"
ROWS = COLUMNS = 5
# Taxi's action ids.
SOUTH, NORTH, EAST, WEST, PICKUP, DROPOFF = range(6)


def cell_name(row: int, column: int) -> str:
    """PDDL name of a taxi cell: ``c<row>-<column>``."""
    return f"c{row}-{column}"


def _decoded(env: gym.Env) -> tuple[int, int, int, int]:
    base: Any = env.unwrapped
    row, column, passenger, destination = base.decode(base.s)
    return int(row), int(column), int(passenger), int(destination)


def taxi_atoms(env: gym.Env, obs: Any, info: dict[str, Any]) -> list[str]:
    """W for Taxi: where the taxi is, and where the passenger is (or that they ride)."""
    base: Any = env.unwrapped
    row, column, passenger, _ = _decoded(env)
    facts = [f"(taxi-at c{row}-{column})"]
    if passenger < len(base.locs):
        pass_row, pass_column = base.locs[passenger]
        facts.append(f"(passenger-at c{pass_row}-{pass_column})")
    else:
        facts.append("(in-taxi)")
    return facts


def adjacent_cells(env: gym.Env) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """Pairs of cells one move apart, read off the map (``|`` is a wall)."""
    desc = cast(TaxiEnv, env.unwrapped).desc
    pairs = []
    for row in range(ROWS):
        for column in range(COLUMNS):
            if row + 1 < ROWS:
                pairs += [((row, column), (row + 1, column)), ((row + 1, column), (row, column))]
            if column + 1 < COLUMNS and desc[1 + row, 2 * column + 2] == b":":
                pairs += [((row, column), (row, column + 1)), ((row, column + 1), (row, column))]
    return pairs


def taxi_problem_text(env: gym.Env, destination: int | None = None) -> str:
    """The problem of the episode the env holds now: its destination is the goal.

    The wrapper's ``problem_fn``, so the text depends on the destination alone (it is
    the key of the wrapper's task cache: four destinations, four groundings). The fluent
    ``:init`` facts are placeholders that atoms() replaces (the taxi in the middle, the
    passenger at the first other landmark); with them the text is a complete problem.

    :param destination: a landmark index instead of the episode's destination.
    """
    base: Any = env.unwrapped
    drawn = _decoded(env)[3] if destination is None else destination
    dest_row, dest_column = base.locs[drawn]
    cells = " ".join(cell_name(r, c) for r in range(ROWS) for c in range(COLUMNS))
    waiting = next(loc for index, loc in enumerate(base.locs) if index != drawn)
    init = ["(taxi-at c2-2)", f"(passenger-at {cell_name(*waiting)})"]
    init += [f"(landmark {cell_name(*loc)})" for loc in base.locs]
    init += [f"(adjacent {cell_name(*a)} {cell_name(*b)})" for a, b in adjacent_cells(env)]
    lines = "\n".join(f"    {fact}" for fact in init)
    return (
        "(define (problem taxi)\n"
        "  (:domain taxi)\n"
        f"  (:objects {cells} - cell)\n"
        f"  (:init\n{lines})\n"
        f"  (:goal (passenger-at {cell_name(dest_row, dest_column)})))\n"
    )


class TaxiOneHot(gym.ObservationWrapper):
    """Taxi's state as a one-hot vector: row (5), column (5), passenger (5), destination (4).

    The packed integer means nothing to a network; decoded and one-hot, each part is an
    input of its own. Needs ``env.unwrapped.decode`` (gymnasium's Taxi).
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.observation_space = spaces.Box(0.0, 1.0, shape=(19,), dtype=np.float32)

    def observation(self, observation: Any) -> np.ndarray:
        taxi = cast(TaxiEnv, self.env.unwrapped)
        row, column, passenger, destination = taxi.decode(int(observation))
        vector = np.zeros(19, dtype=np.float32)
        vector[[row, 5 + column, 10 + passenger, 15 + destination]] = 1.0
        return vector


def make_taxi_base_env(
    env_id: str = ENV_ID,
    monitor_file: str | None = None,
    render_mode: str | None = None,
    **env_kwargs: Any,
) -> gym.Env:
    """``Monitor(TaxiOneHot(Taxi))``: the flat-DQN env (the TimeLimit of 200 included)."""
    from stable_baselines3.common.monitor import Monitor

    env = gym.make(env_id, render_mode=render_mode, **env_kwargs)
    return Monitor(TaxiOneHot(env), monitor_file)


def make_taxi_prl_env(
    env_id: str = ENV_ID,
    monitor_file: str | None = None,
    render_mode: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
    domain: str | Path = "taxi",
    problem: str | Path = "taxi",
    **wrapper_kwargs: Any,
) -> gym.Env:
    """``PlannerGuidedWrapper(Monitor(TaxiOneHot(Taxi)))``, the destination as the layout.

    :param env_kwargs: arguments of ``gym.make(env_id)`` (``is_rainy`` and the like).
    :param domain: the PDDL domain, the bundled one by default (a published folder
        brings its own); likewise ``problem``.
    :param wrapper_kwargs: PlannerGuidedWrapper's.
    """
    base = make_taxi_base_env(env_id, monitor_file, render_mode, **(env_kwargs or {}))
    return PlannerGuidedWrapper(
        base, domain, problem, taxi_atoms, problem_fn=taxi_problem_text, **wrapper_kwargs
    )
