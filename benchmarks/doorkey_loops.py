"""Why greedy policies fail on unseen DoorKey layouts: every failed game, classified.

MiniGrid is deterministic and so is a greedy policy. The wrapper's observation is a
function of the grid state (the agent's cell, heading, what it carries, the door) and
the subgoal, so the first time that pair repeats in a game the agent is in a cycle it
cannot leave but by a subgoal's step limit, after which the replan asks for the same
subgoal from a state it has already looped in. (A cycle may span attempts: turning to
face the key ends one, turning away ends the next.) This
script trains PRL-DQN the way benchmarks/generalize.py does (or loads a saved model),
plays the test layouts greedily and reports, per failed game:

- ``loop``: a state repeated; the cycle's actions (``left,right``:
  the agent turns back and forth; ``forward``: it walks into a wall, or a closed door)
  and the subgoal it was trying;
- ``no-loop``: the game ended (its step limit) without a repeated state: the agent
  wandered.

    python benchmarks/doorkey_loops.py --seed 0 --steps 150000 --size 8

Writes benchmarks/results/doorkey_loops.json (one record per training seed and test
size) and prints a table of cycle kinds.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path
from typing import Any, cast

import torch
from minigrid.minigrid_env import MiniGridEnv
from stable_baselines3 import DQN

sys.path.insert(0, str(Path(__file__).resolve().parent))
from generalize import (
    GeneralizeConfig,
    _prl_env,
    method_gamma,
    observation_name,
    train_method,
)

from sb3_prl.envs.minigrid_base import LEFT, RIGHT
from sb3_prl.wrapper import find_prl_wrapper

ACTION_NAMES = ("left", "right", "forward", "pickup", "drop", "toggle", "done")


def grid_state(env: Any) -> tuple[Any, ...]:
    """What the observation is a function of: cell, heading, carried object, door."""
    base = cast(MiniGridEnv, env.unwrapped)
    carrying = None if base.carrying is None else base.carrying.type
    doors = tuple(
        (obj.is_locked, obj.is_open)
        for obj in base.grid.grid
        if obj is not None and obj.type == "door"
    )
    return (tuple(int(v) for v in base.agent_pos), int(base.agent_dir), carrying, doors)


def cycle_kind(actions: list[int]) -> str:
    """A cycle's actions as a sorted name pattern: ``left,right``, ``forward``, ..."""
    turns_only = all(a in (LEFT, RIGHT) for a in actions)
    if turns_only and len(set(actions)) == 1 and len(actions) == 4:
        return "spin"
    return ",".join(ACTION_NAMES[a] for a in sorted(set(actions)))


def play(model: Any, env: Any, seed: int, limit: int) -> dict[str, Any]:
    """One greedy game from layout ``seed``: success, and the first loop if any."""
    prl = find_prl_wrapper(env)
    assert prl is not None
    obs, info = env.reset(seed=seed)
    seen: dict[tuple[Any, ...], int] = {}
    actions: list[int] = []
    loop: dict[str, Any] | None = None
    for step in range(limit):
        state = (*grid_state(env), info["subgoal"])
        action = int(model.predict(obs, deterministic=True)[0])
        if loop is None and state in seen:
            cycle = actions[seen[state] :]
            loop = {"step": step, "subgoal": info["subgoal"], "cycle": cycle_kind(cycle)}
            loop["length"] = len(cycle)
        seen[state] = len(actions)  # where the cycle would begin in this attempt
        actions.append(action)
        obs, _, terminated, truncated, info = env.step(action)
        if "game_episode" in info:
            return {"seed": seed, "success": bool(info["is_success"]), "loop": loop}
        if terminated or truncated:
            obs, info = env.reset()  # the next attempt of the same game
    return {"seed": seed, "success": False, "loop": loop}


def portable_args(argv: list[str]) -> list[str]:
    """The arguments with file paths cut to their names: a record names no machine."""
    return [Path(a).name if "/" in a else a for a in argv]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0, help="training seed")
    parser.add_argument("--steps", type=int, default=150_000)
    parser.add_argument("--size", type=int, default=8, help="test DoorKey size")
    parser.add_argument("--near", type=int, default=3, help="the observation's one-hot window")
    parser.add_argument("--gamma", type=float, default=None, help="PRL-DQN's gamma (0.95)")
    parser.add_argument("--view-size", type=int, default=7, help="MiniGrid's agent_view_size")
    parser.add_argument("--test-seeds", default="1000-1099")
    parser.add_argument("--model", default=None, help="a saved PRL-DQN zip instead of training")
    parser.add_argument("--save", default=None, help="save the trained model here")
    parser.add_argument("--out", default="benchmarks/results/doorkey_loops.json")
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = GeneralizeConfig(
        methods=("prl-dqn",),
        steps=args.steps,
        seed=args.seed,
        near=args.near,
        prl_gamma=args.gamma,
        view_size=args.view_size,
    )
    if args.model:
        model = DQN.load(args.model, device="cpu")
    else:
        model, _ = train_method("prl-dqn", config)
        if args.save:
            model.save(args.save)
    first, _, last = args.test_seeds.partition("-")
    seeds = range(int(first), int(last or first) + 1)
    env = _prl_env(args.size, config, None)
    limit = 10 * args.size**2  # MiniGrid's DoorKey limit
    games = [play(model, env, s, limit + 1) for s in seeds]
    failed = [g for g in games if not g["success"]]
    kinds = Counter(g["loop"]["cycle"] if g["loop"] else "no-loop" for g in failed)
    subgoals = Counter(g["loop"]["subgoal"] for g in failed if g["loop"])
    record = {
        "seed": args.seed,
        "steps": args.steps,
        "observation": observation_name(args.near, args.view_size),
        "gamma": method_gamma("prl-dqn", config),
        "test_set": f"DoorKey-{args.size}x{args.size} seeds {args.test_seeds}",
        "greedy_success_rate": 1 - len(failed) / len(games),
        "failed": len(failed),
        "cycle_kinds": dict(kinds.most_common()),
        "loop_subgoals": dict(subgoals.most_common()),
        "games": games,
        "command": "python benchmarks/doorkey_loops.py " + " ".join(portable_args(sys.argv[1:])),
    }
    out = Path(args.out)
    records = json.loads(out.read_text()) if out.exists() else []

    def key(r: dict[str, Any]) -> tuple[Any, ...]:
        return (r["seed"], r["test_set"], r.get("observation"), r["steps"], r.get("gamma", 0.95))

    records = [r for r in records if key(r) != key(record)]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps([*records, record], indent=2) + "\n", encoding="utf-8")
    print(f"greedy success {record['greedy_success_rate']:.0%}; failed {len(failed)}")
    for kind, n in kinds.most_common():
        print(f"  {kind:<24}{n:>4}")
    for subgoal, n in subgoals.most_common():
        print(f"  {subgoal:<40}{n:>4}")


if __name__ == "__main__":
    main()
