"""Do the pixel and RAM detectors of Montezuma's room 1 agree, deaths and respawns included?

Random play (uniform actions, sticky actions 0.25, the ALE defaults), fresh games after
each game over, so the sample is full of falls, skull touches and respawns: the frames
the stored 400-point path never shows. Each step, one ``MontezumaAtoms("ram")`` and one
``MontezumaAtoms("pixels")`` read the same emulator, and the step counts as agreed when
both give the same set of atoms. The RAM detector is the reference (it reads the game's
own variables); the target is >= 99% agreement on every seed.

Run:  python benchmarks/montezuma_detector_agreement.py
(writes benchmarks/results/montezuma_detector_agreement.json)
"""

from __future__ import annotations

import json
import sys
import time
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from sb3_prl.envs.montezuma import RAM_BYTES, MontezumaAtoms, make_montezuma_base_env
from sb3_prl.run.script_args import comma_list, parse_args

RESULTS = Path(__file__).resolve().parent / "results"


@dataclass
class Args:
    seeds: str = comma_list("0,1,2,3,4", item=int)  # one random play per seed
    steps: int = 20_000
    """Agent steps per seed (frameskip 4): ~20 s of one core per seed."""
    repeat_action_probability: float = 0.25  # sticky actions, ALE v5's default
    top: int = 5
    """How many of the most frequent disagreements to keep per seed, for diagnosis."""


def play(seed: int, args: Args) -> dict:
    """One seed's random play: steps, games, deaths, agreement and what differed."""
    env = make_montezuma_base_env("ram", repeat_action_probability=args.repeat_action_probability)
    env.reset(seed=seed)
    ale = env.unwrapped.ale
    ram_atoms, pixel_atoms = MontezumaAtoms("ram"), MontezumaAtoms("pixels")
    ram_atoms(env), pixel_atoms(env)  # as the PRL wrapper does at every reset
    actions = np.random.default_rng(seed).integers(0, env.action_space.n, args.steps)
    lives = int(ale.getRAM()[RAM_BYTES["lives"]])
    agreed, deaths, games = 0, 0, 1
    differences: Counter[str] = Counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(int(action))
        ram, pixels = set(ram_atoms(env)), set(pixel_atoms(env))
        if ram == pixels:
            agreed += 1
        else:  # e.g. "ram-only (at rope) | pixels-only (at start-platform)"
            differences[
                f"ram-only {' '.join(sorted(ram - pixels))} | "
                f"pixels-only {' '.join(sorted(pixels - ram))}"
            ] += 1
        now = int(ale.getRAM()[RAM_BYTES["lives"]])
        deaths += now < lives
        lives = now
        if terminated or truncated:  # game over: a fresh game, as training plays them
            env.reset()
            ram_atoms(env), pixel_atoms(env)
            lives, games = int(ale.getRAM()[RAM_BYTES["lives"]]), games + 1
    env.close()
    return {
        "seed": seed,
        "steps": args.steps,
        "games": games,
        "deaths": deaths,
        "agreement": agreed / args.steps,
        "top_disagreements": differences.most_common(args.top),
    }


def main(args: Args) -> None:
    start = time.perf_counter()
    rows = []
    print(f"{'seed':>4} {'steps':>7} {'games':>5} {'deaths':>6} {'agreement':>10}")
    for seed in (int(s) for s in args.seeds.split(",")):
        row = play(seed, args)
        rows.append(row)
        print(
            f"{seed:>4} {row['steps']:>7} {row['games']:>5} {row['deaths']:>6} "
            f"{row['agreement']:>9.2%}"
        )
    total = sum(r["agreement"] * r["steps"] for r in rows) / sum(r["steps"] for r in rows)
    worst = min(r["agreement"] for r in rows)
    print(f"all seeds: {total:.2%} of steps agree; the worst seed {worst:.2%}")
    record = {
        "command": " ".join(["python benchmarks/montezuma_detector_agreement.py", *sys.argv[1:]]),
        "args": asdict(args),
        "agreement_all_seeds": total,
        "target_min_per_seed": 0.99,
        "seconds": time.perf_counter() - start,
        "results": rows,
    }
    out = RESULTS / "montezuma_detector_agreement.json"
    out.write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
