"""Does PRL-DQN learn the key-door env at least as fast with HDQNPolicy as with MultiInputPolicy?

Every variant trains SB3's DQN with the same hyperparameters (``KEYDOOR_DQN``), budget
and seeds; at each checkpoint of the one run the current model plays 20 whole games
(deterministic, the same seeded starts for every variant) and the game success rate is
recorded. The HDQN variants (``HDQN-learned``, ``HDQN-planner``, not in the default run)
compare the two-level baseline on the same footing, playing with their own
meta-controller.

Run from the repository root:  python benchmarks/toys/keydoor_policies.py
It prints a table per grid size and writes benchmarks/results/keydoor_policies.json
(about 2.5 minutes on 2 cores; with ``--variants MultiInputPolicy HDQNPolicy
HDQNPolicy-per_subgoal``, as the stored results were made, 3.5). The baselines::

    python benchmarks/toys/keydoor_policies.py --sizes 7 --variants MultiInputPolicy \\
        HDQN-learned HDQN-planner --output benchmarks/results/keydoor_hdqn.json
"""

from __future__ import annotations

import json
import platform
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import DQN
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback

import sb3_prl  # noqa: F401  (registers the sb3_prl/ ids)
from sb3_prl.core.evaluation import evaluate_games
from sb3_prl.learn.hdqn import HDQN, HDQNPolicy
from sb3_prl.run.config import KEYDOOR_DQN

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import parse_args

Variant = Literal[
    "MultiInputPolicy", "HDQNPolicy", "HDQNPolicy-per_subgoal", "HDQN-learned", "HDQN-planner"
]
VARIANTS: dict[Variant, dict[str, Any]] = {
    "MultiInputPolicy": {"algo": DQN, "policy": "MultiInputPolicy"},
    "HDQNPolicy": {"algo": DQN, "policy": HDQNPolicy},
    "HDQNPolicy-per_subgoal": {"algo": DQN, "policy": HDQNPolicy, "heads": "per_subgoal"},
    "HDQN-learned": {"algo": HDQN, "policy": "HDQNPolicy", "meta": "learned"},
    "HDQN-planner": {"algo": HDQN, "policy": "HDQNPolicy", "meta": "planner"},
}


@dataclass
class Args:
    env_id: str = "sb3_prl/KeyDoor-PRL-v0"  # the PRL env every variant trains on
    sizes: tuple[int, ...] = (7, 11)
    """Grid sizes; the 7x7 default is solved by every policy within 1k steps, so 11x11
    (longer plans, twice the cells) is where they can differ."""
    variants: tuple[Variant, ...] = ("MultiInputPolicy", "HDQNPolicy")
    """The target pair; add ``HDQNPolicy-per_subgoal`` for the per-fact heads."""
    seeds: tuple[int, ...] = (0, 1, 2)  # training seeds, one run per variant and size each
    checkpoints: tuple[int, ...] = (1_000, 1_500, 2_000, 3_000, 5_000)
    """Agent steps at which the model is evaluated; the last one is the budget (learning
    starts at 500 steps, exploration ends at 30% of the budget)."""
    n_eval_games: int = 20  # games per evaluation, the same seeded starts for every variant
    torch_threads: int = 1
    """Tiny networks: one thread is several times faster than two contended ones."""
    output: Path = Path("benchmarks/results/keydoor_policies.json")  # the JSON report


class EvaluateAt(BaseCallback):
    """Plays evaluation games whenever training passes one of the checkpoints."""

    def __init__(self, checkpoints: tuple[int, ...], evaluate: Any) -> None:
        super().__init__()
        self.pending = sorted(checkpoints)
        self.evaluate = evaluate
        self.success: dict[int, float] = {}

    def _on_step(self) -> bool:
        if self.pending and self.num_timesteps >= self.pending[0]:
            self.success[self.pending.pop(0)] = self.evaluate(self.model)
        return True


def make_model(args: Args, variant: Variant, size: int, seed: int) -> BaseAlgorithm:
    spec = VARIANTS[variant]
    hyperparams = dict(KEYDOOR_DQN)
    if "heads" in spec:
        hyperparams["policy_kwargs"] = {
            **hyperparams.get("policy_kwargs", {}),
            "heads": spec["heads"],
        }
    extra = {"meta": spec["meta"]} if "meta" in spec else {}
    env = gym.make(args.env_id, size=size)
    return spec["algo"](spec["policy"], env, seed=seed, **hyperparams, **extra)


def run(args: Args, variant: Variant, size: int, seed: int) -> dict[str, Any]:
    eval_env = gym.make(args.env_id, size=size)

    def evaluate(model: BaseAlgorithm) -> float:
        # the same seeded starts for every variant and training seed; an HDQN model
        # chooses its subgoals itself (evaluate_games asks it)
        return evaluate_games(model, eval_env, args.n_eval_games, seed=10_000).success_rate

    model = make_model(args, variant, size, seed)
    callback = EvaluateAt(args.checkpoints, evaluate)
    start = time.perf_counter()
    model.learn(max(args.checkpoints), callback=callback)
    return {"success": callback.success, "wall_s": time.perf_counter() - start}


def summarise(args: Args, runs: dict[int, dict[str, Any]]) -> dict[str, Any]:
    return {
        "per_seed": {
            str(seed): {str(k): v for k, v in r["success"].items()} for seed, r in runs.items()
        },
        "mean": {
            str(k): float(np.mean([r["success"][k] for r in runs.values()]))
            for k in args.checkpoints
        },
        "wall_s": float(np.mean([r["wall_s"] for r in runs.values()])),
    }


def print_table(args: Args, size: int, results: dict[str, Any]) -> None:
    print(
        f"\n{size}x{size} key-door: game success rate, mean over seeds {list(args.seeds)} "
        f"({args.n_eval_games} games each)"
    )
    header = f"{'variant / steps':<24}" + "".join(f"{k:>8}" for k in args.checkpoints)
    print(header + f"{'train s/run':>13}")
    for variant, result in results.items():
        cells = "".join(f"{result['mean'][str(k)]:>8.2f}" for k in args.checkpoints)
        print(f"{variant:<24}{cells}{result['wall_s']:>13.1f}")


def main(args: Args) -> dict[str, Any]:
    th.set_num_threads(args.torch_threads)
    results: dict[str, dict[str, Any]] = {}
    for size in args.sizes:
        results[f"size{size}"] = {}
        for variant in args.variants:
            runs = {}
            for seed in args.seeds:
                runs[seed] = run(args, variant, size, seed)
                print(f"{size}x{size} {variant} seed {seed}: {runs[seed]['success']}")
            results[f"size{size}"][variant] = summarise(args, runs)
    for size in args.sizes:
        print_table(args, size, results[f"size{size}"])

    report = {
        "args": {**asdict(args), "output": str(args.output), "hyperparams": KEYDOOR_DQN},
        "machine": {"python": platform.python_version(), "torch": th.__version__},
        "results": results,
    }
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(json.dumps(report, indent=2))
    return report


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
