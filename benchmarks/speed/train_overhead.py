"""What ``sb3-prl train`` costs over the benchmark's own loop, on the Montezuma recipe.

Side by side, the same steps, interleaved (A, B, C, D, then again), each in a process
of its own on one thread:

- ``benchmark``: benchmarks/montezuma/montezuma.py with the recipe's settings (no evaluation in
  the timed part: its ``train_s``);
- ``train``: ``sb3-prl train --algo prl_dqn --env sb3_prl/MontezumaRevenge-PRL-v0``, as
  a user runs it (checkpoints every 10 minutes, ``check_finite`` on; its ``train_wall_s``);
- ``train-no-finite``: the same with ``--env-kwargs '{"check_finite": false}'``;
- ``train-ckpt-5k``: the same with ``--checkpoint-freq 5000``, the old default (the
  whole 200k buffer, 280 MB, written every 5,000 steps).

It also times ``check_finite``'s own check on a real observation, per step. Prints a
table and writes benchmarks/results/train_overhead.json. Run it on a quiet machine::

    python benchmarks/speed/train_overhead.py --steps 30000 --repeats 2
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
import timeit
from dataclasses import dataclass
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import parse_args

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "benchmarks" / "results"
ENV_ID = "sb3_prl/MontezumaRevenge-PRL-v0"
# zoo_configs/prl_dqn.yml's entry for the env, as benchmarks/montezuma/montezuma.py's flags.
RECIPE_FLAGS = [
    "--methods", "prl-eps", "--protocols", "standard", "--gamma", "0.95", "--n-steps", "3",
    "--double-q", "--tau", "0.005", "--target-update-interval", "4", "--timeout-terminates",
    "--exploration-final-eps", "0.01", "--anneal-attempts", "500",
    "--learning-rate", "2e-4", "--learning-rate-decay", "1e-4,0.3", "--buffer-size", "200000",
    "--learning-starts", "10000", "--batch-size", "64", "--max-subgoal-steps", "200",
]  # fmt: skip
VARIANTS = ("benchmark", "train", "train-no-finite", "train-ckpt-5k")


def run_variant(variant: str, steps: int, seed: int, work: Path) -> float:
    """Steps per second of one run's learning, as the run itself timed it."""
    out = work / f"{variant}-{time.monotonic_ns()}"
    if variant == "benchmark":
        command = [
            sys.executable,
            str(ROOT / "benchmarks" / "montezuma" / "montezuma.py"),
            *RECIPE_FLAGS,
        ]
        command += ["--seeds", str(seed), "--steps", str(steps), "--out-dir", str(out)]
        command += ["--eval-freq", str(10 * steps), "--final-eval-games", "2"]
        command += ["--eval-max-game-steps", "50"]
        subprocess.run(command, check=True, capture_output=True)
        (record,) = [json.loads(path.read_text()) for path in out.glob("*.json")]
        return steps / float(record["train_s"])
    command = ["sb3-prl", "train", "--algo", "prl_dqn", "--env", ENV_ID, "--steps", str(steps)]
    command += ["--seed", str(seed), "--eval-games", "1", "--no-progress"]
    command += ["--runs-dir", str(out), "--name", "run"]
    if variant == "train-no-finite":
        command += ["--env-kwargs", '{"check_finite": false}']
    if variant == "train-ckpt-5k":
        command += ["--checkpoint-freq", "5000"]
    subprocess.run(command, check=True, capture_output=True)
    results = json.loads((out / "run" / "results.json").read_text())
    return steps / float(results["train_wall_s"])


def check_finite_cost_us() -> float:
    """Microseconds of check_finite's test of one step's observation and reward."""
    import gymnasium as gym

    import sb3_prl  # noqa: F401  (registers the env ids)
    from sb3_prl.common.finite import check_step

    env = gym.make(ENV_ID, scale_ram=True)
    obs, _ = env.reset(seed=0)
    base_obs = env.unwrapped.ale.getRAM() / 255.0  # what the base env returns, scaled
    env.close()
    del obs
    number = 20_000
    seconds = timeit.timeit(lambda: check_step(base_obs, 0.0, 1), number=number)
    return 1e6 * seconds / number


@dataclass
class Args:
    steps: int = 30_000  # agent steps per run
    repeats: int = 2  # rounds of the four variants
    seed: int = 0  # every run's seed


def main() -> None:
    args = parse_args(Args, description=__doc__)
    rates: dict[str, list[float]] = {variant: [] for variant in VARIANTS}
    with tempfile.TemporaryDirectory() as work:
        for round_ in range(args.repeats):
            for variant in VARIANTS:
                rate = run_variant(variant, args.steps, args.seed, Path(work))
                rates[variant].append(rate)
                print(f"round {round_ + 1}: {variant:16s} {rate:7.1f} steps/s", flush=True)
    mean = {variant: sum(values) / len(values) for variant, values in rates.items()}
    check_us = check_finite_cost_us()
    record: dict[str, Any] = {
        "env_id": ENV_ID,
        "steps": args.steps,
        "repeats": args.repeats,
        "steps_per_s": rates,
        "mean_steps_per_s": mean,
        "ratio_to_benchmark": {v: mean[v] / mean["benchmark"] for v in VARIANTS},
        "check_finite_us_per_step": check_us,
        "check_finite_share_of_a_step": check_us * mean["train"] / 1e6,
        "command": "python benchmarks/speed/train_overhead.py " + " ".join(sys.argv[1:]),
    }
    print(f"\n{'variant':16s} {'steps/s':>8s} {'vs benchmark':>13s}")
    for variant in VARIANTS:
        print(f"{variant:16s} {mean[variant]:8.1f} {record['ratio_to_benchmark'][variant]:13.3f}")
    print(
        f"check_finite: {check_us:.1f} us a step, "
        f"{record['check_finite_share_of_a_step']:.2%} of a training step"
    )
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "train_overhead.json").write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {RESULTS / 'train_overhead.json'}")


if __name__ == "__main__":
    main()
