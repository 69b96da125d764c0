"""Why greedy play fails on the larger MiniGrid tasks where ε-greedy play wins: every
failed game of a benchmarks/minigrid/minigrid_large.py model, replayed and classified.

A greedy policy is deterministic, and so is MiniGrid. With a memory observation the
observation is a function of the grid state, the subgoal *and* what the memory holds,
so the first time all of that repeats in a game the policy is in a cycle it can leave
only by a subgoal's step limit (the loop finder of
benchmarks/investigations/doorkey_loops.py, with the observation itself in the state).
For each failed game this records:

- ``loop``: the first exact repeat (step, subgoal, the cycle's actions), or None;
- ``stuck``: the subgoal tried last (the one the game ran out of steps on), its attempts
  and how many subgoals were achieved before it;
- ``seen``: whether the thing that subgoal names (the key, the ball, a door) was ever in
  the agent's view in the game, from the seen map (memory ``map``/``visits`` only).

    python benchmarks/investigations/minigrid_large_loops.py \\
        --run-dir runs/minigrid_large/keycorridor-S4R3-prl-dqn-map13-2000000-s0 --memory map

The model is the run folder's trained ``model.zip``, else its newest checkpoint (or
``--model``). Writes
benchmarks/results/minigrid_large_loops.json (one record per model and test set; a
record of the same model step and settings is replaced) and prints a table of where
the greedy games stop.
"""

from __future__ import annotations

import hashlib
import json
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from minigrid.core.constants import OBJECT_TO_IDX
from minigrid.envs import KeyCorridorEnv
from stable_baselines3 import DQN

from sb3_prl.common.contract import OBSERVATION, Predictor
from sb3_prl.core.evaluation import evaluate_games
from sb3_prl.core.wrapper import find_prl_wrapper
from sb3_prl.envs.minigrid_keycorridor import KeyCorridorLayout
from sb3_prl.envs.minigrid_memory import SeenMap
from sb3_prl.run.run_folder import checkpoints

HERE = Path(__file__).resolve()
sys.path.insert(0, str(HERE.parents[1]))  # benchmarks/: script_args
sys.path.insert(0, str(HERE.parents[1] / "minigrid"))  # the harness's env and names
sys.path.insert(0, str(HERE.parent))  # doorkey_loops's grid state and cycle names
import minigrid_large
from doorkey_loops import cycle_kind, grid_state, portable_args
from script_args import parse_args

OUT = HERE.parents[1] / "results" / "minigrid_large_loops.json"


@dataclass
class Args:
    run_dir: Path | None = None  # a minigrid_large.py run folder: its newest checkpoint
    model: Path | None = None  # or a saved DQN zip
    family: str = "keycorridor"  # the MiniGrid family (keycorridor, doorkey)
    test: str = "S4R3"  # the test variant
    memory: str = "map"  # the observation's memory, as the model was trained
    map_size: int = 13  # the seen map's crop (memory map, visits)
    stack: int = 4  # feature vectors stacked (memory stack)
    max_subgoal_steps: int = 100  # the controller episode limit, as trained
    test_seeds: int = 1000  # the first of the unseen layouts
    games: int = 100  # games played greedily
    out: Path = OUT  # the JSON the record goes to


class GameWatcher:
    """A model's greedy policy that watches one game: the first exact repeat of (grid
    state, subgoal, observation), and each subgoal attempt in order."""

    def __init__(self, model: Predictor, env: gym.Env) -> None:
        prl = find_prl_wrapper(env)
        assert prl is not None
        self.model, self.env, self.prl = model, env, prl
        self.seen: dict[tuple[Any, ...], int] = {}
        self.actions: list[int] = []
        self.loop: dict[str, Any] | None = None
        self.attempts: list[str] = []  # the subgoal of each step, run-length encoded below
        self.achieved = 0

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[int, None]:
        subgoal = self.prl.subgoal.name
        if not self.attempts or self.attempts[-1] != subgoal:
            self.attempts.append(subgoal)
        digest = hashlib.blake2b(np.ascontiguousarray(observation[OBSERVATION]).tobytes())
        state = (*grid_state(self.env), subgoal, digest.hexdigest())
        action = int(self.model.predict(observation, deterministic=True)[0])
        step = len(self.actions)
        if self.loop is None and state in self.seen:
            cycle = self.actions[self.seen[state] :]
            self.loop = {"step": step, "subgoal": subgoal, "cycle": cycle_kind(cycle)}
            self.loop["length"] = len(cycle)
        self.seen[state] = step
        self.actions.append(action)
        return action, None


def seen_map(env: gym.Env) -> SeenMap | None:
    """The seen map in ``env``'s chain (memory ``map``/``visits``), else None."""
    while not isinstance(env, SeenMap):
        if not isinstance(env, gym.Wrapper):
            return None
        env = env.env
    return env


def target_seen(env: gym.Env, subgoal: str | None) -> bool | None:
    """Whether the thing ``subgoal`` (a ground action) is about was in the agent's view
    this game: the key or the ball anywhere on the seen map, a door at its own cell (a
    KeyCorridor door by its name). None where the subgoal names none, or without a map."""
    memory = seen_map(env)
    words = (subgoal or "").strip("()").split()
    kind = next((word for word in ("key", "ball", "door") if word in (words or [""])[0]), None)
    if memory is None or kind is None:
        return None
    codes = memory.codes[..., 0]
    if kind != "door" or not isinstance(memory.base, KeyCorridorEnv):
        return bool((codes == OBJECT_TO_IDX[kind]).any())
    layout = KeyCorridorLayout.find(memory.base)
    cells = [cell for cell, (name, _) in layout.door_at.items() if name in words[1:]]
    return any(codes[x, y] == OBJECT_TO_IDX["door"] for x, y in cells)


def play(model: Any, env: gym.Env, seed: int) -> dict[str, Any]:
    """One greedy game from layout ``seed``, watched."""
    watcher = GameWatcher(model, env)
    game = evaluate_games(watcher, env, n_games=1, seed=seed)
    stuck = watcher.attempts[-1] if watcher.attempts else None
    return {
        "seed": seed,
        "success": bool(game.successes[0]),
        "steps": len(watcher.actions),
        "loop": watcher.loop,
        "stuck": stuck,
        "stuck_attempts": sum(name == stuck for name in watcher.attempts),
        "subgoals_tried": len(watcher.attempts),
        "seen": target_seen(env, stuck),
    }


def mean(values: list[int]) -> float | None:
    return round(float(np.mean(values)), 1) if values else None


def load(args: Args) -> tuple[Any, str]:
    """The model, and what it is (its file name and step) for the record."""
    if args.model is not None:
        return DQN.load(args.model, device="cpu"), args.model.name
    assert args.run_dir is not None, "give --run-dir or --model"
    if (args.run_dir / "model.zip").is_file():  # the run ended: its trained model
        model = DQN.load(args.run_dir / "model.zip", device="cpu")
        return model, f"{args.run_dir.name} step {model.num_timesteps}"
    found = checkpoints(args.run_dir)
    if not found:
        raise SystemExit(f"{args.run_dir}: no model.zip and no checkpoint")
    step, model_zip, _ = found[0]
    return DQN.load(model_zip, device="cpu"), f"{args.run_dir.name} step {step}"


def main(args: Args) -> None:
    torch.set_num_threads(1)
    model, name = load(args)
    harness = minigrid_large.Args(
        family=args.family,  # type: ignore[arg-type]
        memory=args.memory,  # type: ignore[arg-type]
        map_size=args.map_size,
        stack=args.stack,
        max_subgoal_steps=args.max_subgoal_steps,
    )
    env = minigrid_large.make_env(harness, args.test, None)
    games = [play(model, env, args.test_seeds + i) for i in range(args.games)]
    failed = [g for g in games if not g["success"]]
    stuck = Counter(str(g["stuck"]).split()[0].strip("(") for g in failed)
    loops = Counter(g["loop"]["cycle"] if g["loop"] else "no-loop" for g in failed)
    seen = Counter({True: "seen", False: "never seen", None: "-"}[g["seen"]] for g in failed)
    record = {
        "model": name,
        "test": minigrid_large.env_id(args.family, args.test),
        "memory": args.memory,
        "greedy_success": 1 - len(failed) / len(games),
        "failed": len(failed),
        "stuck_on": dict(stuck.most_common()),
        "cycles": dict(loops.most_common()),
        "target_seen": dict(seen.most_common()),
        "mean_subgoals_tried_failed": mean([g["subgoals_tried"] for g in failed]),
        "games": games,
        "command": "python benchmarks/investigations/minigrid_large_loops.py "
        + " ".join(portable_args(sys.argv[1:])),
    }
    old = json.loads(args.out.read_text()) if args.out.exists() else []
    kept = [r for r in old if (r["model"], r["test"]) != (record["model"], record["test"])]
    args.out.write_text(json.dumps([*kept, record], indent=1) + "\n")
    print(f"{name} on {record['test']}: greedy {record['greedy_success']:.0%}")
    for title, counts in (("stuck on", stuck), ("cycle", loops), ("target", seen)):
        print(f"| {title} | failed games |\n|---|---|")
        for key, n in counts.most_common():
            print(f"| {key} | {n} |")


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
