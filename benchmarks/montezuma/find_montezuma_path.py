"""Find a deterministic action sequence through Montezuma's Revenge room 1: key, then right door.

A small Go-Explore-style search (Ecoffet et al., 2019): the emulator state is cloned
into an archive of cells, one cell per (room, x // 8, y // 8, inventory, objects)
of the RAM, keeping only the best trajectory into each cell (more reward, then
fewer steps). Each iteration restores a cell chosen mostly among the rarely chosen
ones of the highest reward tier and explores from it with repeated random actions.
Losing a life ends an exploration: the stored path must reach the door with all lives.
The emulator and the search's random generator are both seeded, so a run that reaches
the target within its time budget (about 3 s with the defaults) is exactly repeatable.

Run:  python benchmarks/montezuma/find_montezuma_path.py  (--help lists the settings)
It writes tests/data/montezuma_path.json, which tests/test_montezuma.py replays.
"""

from __future__ import annotations

import json
import math
import random
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym

from sb3_prl.envs.montezuma import ENV_ID, RAM_BYTES, make_montezuma_base_env

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import parse_args

REPO = Path(__file__).resolve().parents[2]


@dataclass
class Args:
    seed: int = 0  # of the emulator and of the search
    frameskip: int = 4  # emulator frames per agent step
    repeat_action_probability: float = 0.0  # sticky actions off: the path must replay exactly
    target_reward: float = 400.0
    """Stop as soon as one trajectory collects this much (key 100 + right door 300)."""
    time_budget_s: float = 110.0  # give up (keeping the best trajectory) after this long
    explore_steps: int = 40
    """Agent steps of random exploration from a restored cell."""
    repeat_action: float = 0.9
    """Chance to keep the previous random action: long runs cross gaps, short ones jitter."""
    cell_size: int = 8  # a cell's side, in the RAM's units of the player's x and y
    actions: tuple[int, ...] = (0, 1, 2, 3, 4, 5, 11, 12)
    """NOOP, FIRE, UP, RIGHT, LEFT, DOWN, RIGHTFIRE, LEFTFIRE: enough for room 1."""
    output: Path = REPO / "tests" / "data" / "montezuma_path.json"  # the path file written


@dataclass
class Cell:
    state: Any
    actions: list[int]
    reward: float
    chosen: int = 0


@dataclass
class Archive:
    cells: dict[tuple[int, ...], Cell] = field(default_factory=dict)

    def offer(self, key: tuple[int, ...], state: Any, actions: list[int], reward: float) -> bool:
        """Keep the trajectory if it is the first or a better one into its cell."""
        old = self.cells.get(key)
        if old is None or (reward, -len(actions)) > (old.reward, -len(old.actions)):
            chosen = 0 if old is None else old.chosen
            self.cells[key] = Cell(state, list(actions), reward, chosen)
            return True
        return False

    def choose(self, rng: random.Random) -> Cell:
        """Prefer the highest reward tier (progress) and, in it, cells seldom chosen."""
        best = max(cell.reward for cell in self.cells.values())
        cells = list(self.cells.values())
        weights = [
            (1.0 if cell.reward == best else 0.05) / math.sqrt(1 + cell.chosen) for cell in cells
        ]
        return rng.choices(cells, weights)[0]


def cell_key(ram: Any, size: int) -> tuple[int, ...]:
    return (
        int(ram[RAM_BYTES["room"]]),
        int(ram[RAM_BYTES["player_x"]]) // size,
        int(ram[RAM_BYTES["player_y"]]) // size,
        int(ram[RAM_BYTES["inventory"]]),
        int(ram[RAM_BYTES["objects"]]),
    )


def base_env(args: Args) -> gym.Env:
    """The bare RAM game, with the search's frameskip and sticky actions."""
    ale_kwargs = {
        "frameskip": args.frameskip,
        "repeat_action_probability": args.repeat_action_probability,
    }
    return make_montezuma_base_env("ram", ale_kwargs=ale_kwargs)


def replay(args: Args, actions: list[int]) -> tuple[float, list[tuple[int, float]]]:
    """Replay from reset; return the total reward and the (step, reward) of each reward."""
    env = base_env(args)
    env.reset(seed=args.seed)
    total, rewards = 0.0, []
    for step, action in enumerate(actions):
        _, reward, terminated, truncated, _ = env.step(action)
        if reward:
            total += float(reward)
            rewards.append((step, float(reward)))
        if terminated or truncated:
            break
    env.close()
    return total, rewards


def main(args: Args) -> None:
    rng = random.Random(args.seed)
    env = base_env(args)
    env.reset(seed=args.seed)
    ale = env.unwrapped.ale  # type: ignore[attr-defined]
    lives = int(ale.getRAM()[RAM_BYTES["lives"]])
    archive = Archive()
    archive.offer(cell_key(ale.getRAM(), args.cell_size), ale.cloneState(), [], 0.0)

    start, steps, iteration, found = time.perf_counter(), 0, 0, None
    while found is None and time.perf_counter() - start < args.time_budget_s:
        iteration += 1
        cell = archive.choose(rng)
        cell.chosen += 1
        ale.restoreState(cell.state)
        actions, reward = list(cell.actions), cell.reward
        action = rng.choice(args.actions)
        for _ in range(args.explore_steps):
            if rng.random() > args.repeat_action:
                action = rng.choice(args.actions)
            _, step_reward, terminated, truncated, _ = env.step(action)
            steps += 1
            actions.append(action)
            reward += float(step_reward)
            ram = ale.getRAM()
            if terminated or truncated or ram[RAM_BYTES["lives"]] < lives:
                break
            archive.offer(cell_key(ram, args.cell_size), ale.cloneState(), actions, reward)
            if reward >= args.target_reward:
                found = actions
                break
        if iteration % 500 == 0:
            best = max(archive.cells.values(), key=lambda c: (c.reward, -len(c.actions)))
            print(
                f"{time.perf_counter() - start:6.1f}s  iter {iteration:6d}  steps {steps:7d}  "
                f"cells {len(archive.cells):5d}  best reward {best.reward:5.0f}"
            )
    env.close()
    if found is None:
        best = max(archive.cells.values(), key=lambda c: (c.reward, -len(c.actions)))
        print(f"target not reached; keeping the best trajectory (reward {best.reward})")
        found = best.actions

    total, rewards = replay(args, found)
    print(f"replayed {len(found)} actions: reward {total}, rewards at {rewards}")
    key_step = next((step for step, reward in rewards if reward == 100.0), None)
    door_step = next((step for step, reward in rewards if reward == 300.0), None)
    header = {
        "env_id": ENV_ID,
        "generated_by": "benchmarks/montezuma/find_montezuma_path.py",
        "seed": args.seed,
        "frameskip": args.frameskip,
        "repeat_action_probability": args.repeat_action_probability,
        "total_reward": total,
        "key_step": key_step,
        "door_step": door_step,
        "note": "key_step, door_step: 0-based index into actions of the step that pays the reward",
    }
    # One line for the actions keeps the file small and its settings readable.
    text = json.dumps(header, indent=2)[:-2] + f',\n  "actions": {json.dumps(found)}\n}}\n'
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(text)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
