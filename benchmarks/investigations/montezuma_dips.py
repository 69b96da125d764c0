"""Which skill breaks when a Montezuma greedy curve dips, and when? Replays kept models.

``benchmarks/montezuma/montezuma.py --keep-eval-models`` saves the model at every point of the
greedy curve (``<run>_models/step_<N>.zip``). This script plays ``--games`` greedy games
from real resets with each of them (sticky actions on, the curve's 1,500-step cap, the
eval stream's seed) and reports, per model, the door rate and the greedy success per
attempt of every subgoal. The skill that broke is the one with the most failed
attempts (a subgoal tried once and missed once says less than one missed 60 times).
It replays ``prl-eps`` runs on the RAM observation with montezuma.py's default
evaluation settings (sticky actions 0.25, frameskip 4, 200-step subgoals, 1,500-step
games); ``--seed`` is the eval stream's, 10,000 + the run's seed in montezuma.py.

    python benchmarks/investigations/montezuma_dips.py \
        --run prl-eps+tt+nstep3+ledges+g95_standard_s0

Writes benchmarks/results/montezuma_dips_<run>.json and prints a table.
"""

from __future__ import annotations

import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import torch

from sb3_prl.core.evaluation import evaluate_games
from sb3_prl.envs.montezuma import make_montezuma_env
from sb3_prl.learn.dqn import PRLDQN

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import parse_args

RESULTS = Path(__file__).resolve().parents[1] / "results"


@dataclass
class Args:
    run: str = ""  # the run's name, e.g. prl-eps+tt+nstep3+ledges+g95_standard_s0
    models_dir: str = str(RESULTS / "montezuma")  # where <run>_models/ lies
    games: int = 20  # greedy games per kept model
    every: int = 1  # replay every k-th kept model (1: all)
    steps: str = ""  # or only these training steps (comma list; empty: all)
    seed: int = 10_000  # the eval games' stream: montezuma.py's is 10,000 + the run's seed
    out: str = ""  # the JSON record (default: results/montezuma_dips_<run>.json)


def kept_models(folder: Path) -> list[tuple[int, Path]]:
    """The kept models of a run, by training step."""
    found = []
    for path in folder.glob("step_*.zip"):
        match = re.fullmatch(r"step_(\d+)\.zip", path.name)
        if match:
            found.append((int(match.group(1)), path))
    return sorted(found)


def main(args: Args) -> None:
    if not args.run:
        raise SystemExit("montezuma_dips.py: --run names the run (its <run>_models/ folder)")
    folder = Path(args.models_dir) / f"{args.run}_models"
    models = kept_models(folder)[:: args.every]
    if args.steps:
        wanted = {int(s) for s in args.steps.split(",")}
        models = [(step, path) for step, path in kept_models(folder) if step in wanted]
    if not models:
        raise SystemExit(f"montezuma_dips.py: no step_<N>.zip in {folder}")
    torch.set_num_threads(1)
    env = make_montezuma_env(
        ale_kwargs={
            "repeat_action_probability": 0.25,
            "frameskip": 4,
            "max_num_frames_per_episode": 1_500 * 4,
        },
        scale_ram=True,
        max_subgoal_steps=200,
        max_game_steps=1_500,
    )
    rows = []
    for step, path in models:
        model = PRLDQN.load(path, device="cpu")
        env.reset(seed=args.seed)
        result = evaluate_games(model, env, args.games, seed=None)
        skills = {k: round(v, 3) for k, v in result.subgoal_success.items()}
        attempts = result.subgoal_attempts
        failures = {k: round(attempts[k] * (1 - skills[k])) for k in skills}
        weakest = max(failures, key=lambda k: failures[k]) if failures else None
        rows.append(
            {
                "step": step,
                "door_rate": result.success_rate,
                "most_failed": weakest,
                "its_failures": failures.get(weakest) if weakest else None,
                "its_success": skills.get(weakest) if weakest else None,
                "subgoal_success": skills,
                "subgoal_attempts": result.subgoal_attempts,
            }
        )
        print(
            f"step {step:>8}: door {result.success_rate:>4.0%}, most failed {weakest} "
            f"({failures.get(weakest, 0)} of {attempts.get(weakest, 0)} attempts failed)",
            flush=True,
        )
    record = {
        "command": "python benchmarks/investigations/montezuma_dips.py " + " ".join(sys.argv[1:]),
        "run": args.run,
        "games": args.games,
        "rows": rows,
    }
    out = Path(args.out) if args.out else RESULTS / f"montezuma_dips_{args.run}.json"
    out.write_text(json.dumps(record, indent=2))
    print(f"wrote {out}")


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
