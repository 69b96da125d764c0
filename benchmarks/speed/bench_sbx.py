"""Would a JAX backend close the throughput gap? sbx's DQN next to SB3's, on Montezuma.

sbx (``pip install sbx-rl``) re-implements SB3's algorithms in JAX with SB3's API, for
Box observations and ``MlpPolicy`` only: no Dict observations, no custom buffers, no
subclass hooks. So it cannot run PRLDQN's recipe (ε per subgoal, n-step Dict replay,
Double DQN). What it can say is how much faster its DQN steps on the same two inputs:

- ``sb3-box`` / ``sbx-box``: plain DQN on ALE's RAM Box, scaled to [0, 1] (the run a
  user would compare with: bench_throughput.py's ``dqn-box``);
- ``sb3-prl`` / ``sbx-prl``: DQN on the PRL env with its Dict observation flattened
  (RAM, achieved and desired goals, as the recipe's network sees them), DQN's own ε.

Every configuration trains ``--steps`` steps with bench_throughput.py's shared
hyperparameters, one thread (torch's and XLA's), ``--repeats`` times interleaved in one
process; the median steps/s is kept and divided by ``sb3-box``'s. Run it with nothing
else on the CPU:

    python benchmarks/speed/bench_sbx.py

Writes benchmarks/results/throughput_sbx.json.
"""

from __future__ import annotations

import json
import os
import statistics
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import comma_list, parse_args

# One thread for XLA as for torch: set before JAX is imported.
os.environ.setdefault(
    "XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
)

import gymnasium as gym
import torch
from bench_throughput import HYPER as THROUGHPUT_HYPER
from gymnasium.wrappers import FlattenObservation
from stable_baselines3.common.monitor import Monitor

from sb3_prl.envs.montezuma import make_montezuma_base_env, make_montezuma_env

RESULTS = Path(__file__).resolve().parents[1] / "results"
CONFIGS = ("sb3-box", "sbx-box", "sb3-prl", "sbx-prl")
ROOT = RESULTS.parents[1]
# bench_throughput.py's shared settings (run as a script, this folder is on sys.path)
HYPER: dict[str, Any] = {k: v for k, v in THROUGHPUT_HYPER.items() if k != "device"}


@dataclass
class Args:
    steps: int = 10_000  # training steps per configuration and repeat
    repeats: int = 3  # runs per configuration, interleaved; the median is kept
    configs: str = comma_list(",".join(CONFIGS), choices=CONFIGS)  # "sb3-box" sets the ratio
    out: str = str(RESULTS / "throughput_sbx.json")  # the JSON record


def make_env(config: str) -> gym.Env:
    if config.endswith("-box"):
        return Monitor(make_montezuma_base_env(scale_ram=True))
    return FlattenObservation(make_montezuma_env(scale_ram=True, max_subgoal_steps=200))


def make_model(config: str) -> Any:
    if config.startswith("sbx"):
        from sbx import DQN
    else:
        from stable_baselines3 import DQN
    extra = {} if config.startswith("sbx") else {"device": "cpu"}
    return DQN("MlpPolicy", make_env(config), **HYPER, **extra)


def steps_per_s(config: str, steps: int) -> float:
    model = make_model(config)
    start = time.perf_counter()
    model.learn(steps)
    return steps / (time.perf_counter() - start)


def _portable(path: str) -> str:
    """``path`` relative to the repository when it lies inside it."""
    resolved = Path(path).resolve()
    return str(resolved.relative_to(ROOT)) if resolved.is_relative_to(ROOT) else path


def main(args: Args) -> None:
    torch.set_num_threads(1)
    configs = args.configs.split(",")
    runs: dict[str, list[float]] = {config: [] for config in configs}
    for repeat in range(args.repeats):
        for config in configs:
            runs[config].append(steps_per_s(config, args.steps))
            print(f"repeat {repeat}: {config} {runs[config][-1]:.0f} steps/s", flush=True)
    median = {config: statistics.median(values) for config, values in runs.items()}
    reference = median.get("sb3-box")
    print(f"{'config':10} {'steps/s':>8} {'ratio to sb3-box':>17}")
    for config in configs:
        ratio = f"{median[config] / reference:.2f}" if reference else "-"
        print(f"{config:10} {median[config]:8.0f} {ratio:>17}")
    record = {
        "command": "python benchmarks/speed/bench_sbx.py " + " ".join(sys.argv[1:]),
        "args": asdict(args) | {"configs": configs, "out": _portable(args.out)},
        "hyperparameters": HYPER,
        "steps_per_s_runs": runs,
        "steps_per_s": median,
        "ratio_to_sb3_box": {c: median[c] / reference for c in configs} if reference else None,
    }
    Path(args.out).write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
