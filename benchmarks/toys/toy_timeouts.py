"""Is a subgoal timeout a failure (``timeout_terminates=True``) or a truncation? The toys' say.

On Montezuma the recipe counts a timed-out attempt as a failure: its last step is
terminal, so no value is bootstrapped past it. The issue asks whether that is a general
lever, fit to be the wrapper's default. Here stock SB3 DQN with each toy's zoo
hyperparameters trains on the PRL env with a subgoal limit short enough to fire
(the key-door grid's default limit, 500 steps, is longer than a 100-step game, so no
attempt there ever times out), with the lever off and on, on the same seeds; then
``--games`` greedy games from real resets judge each model.

    python benchmarks/toys/toy_timeouts.py

Writes benchmarks/results/toy_timeouts.json.
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback

import sb3_prl  # noqa: F401  (registers the sb3_prl/ ids)
from sb3_prl.common import contract as keys
from sb3_prl.core.evaluation import evaluate_games
from sb3_prl.run.hyperparams import zoo_hyperparams

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import comma_list, parse_args

RESULTS = Path(__file__).resolve().parents[1] / "results"
ENV_ID = "sb3_prl/KeyDoor-PRL-v0"


@dataclass
class Args:
    seeds: str = comma_list("0,1,2,3,4", item=int)  # training seeds, both settings each
    budgets: str = comma_list("2000,5000", item=int)  # agent steps at which models are judged
    max_subgoal_steps: int = 12  # the attempt limit: a subgoal is 2-8 steps away on 7x7
    games: int = 50  # greedy games per judged model, from real resets
    out: str = str(RESULTS / "toy_timeouts.json")  # the JSON record


class Timeouts(BaseCallback):
    """Counts the attempts that timed out in training: the lever only acts on those."""

    def __init__(self) -> None:
        super().__init__()
        self.timeouts = 0

    def _on_step(self) -> bool:
        self.timeouts += sum(bool(info.get(keys.SUBGOAL_TIMEOUT)) for info in self.locals["infos"])
        return True


def judged(seed: int, terminates: bool, args: Args) -> dict[str, Any]:
    """One seed under one setting: greedy success at each budget, and the timeouts seen."""
    hyper = zoo_hyperparams(ENV_ID, "dqn")

    def make() -> gym.Env:
        return gym.make(
            ENV_ID, max_subgoal_steps=args.max_subgoal_steps, timeout_terminates=terminates
        )

    model = DQN("MultiInputPolicy", make(), seed=seed, device="cpu", **hyper)
    counter, done, row = Timeouts(), 0, {"seed": seed, "timeout_terminates": terminates}
    for budget in (int(b) for b in args.budgets.split(",")):
        model.learn(budget - done, callback=counter, reset_num_timesteps=done == 0)
        done = budget
        games = evaluate_games(model, make(), n_games=args.games, seed=1_000)
        row[f"success_{budget}"] = games.success_rate
        row[f"mean_length_{budget}"] = games.mean_length
    row["training_timeouts"] = counter.timeouts
    return row


def main(args: Args) -> None:
    torch.set_num_threads(1)
    began = time.perf_counter()
    rows = []
    budgets = [int(b) for b in args.budgets.split(",")]
    for seed in (int(s) for s in args.seeds.split(",")):
        for terminates in (False, True):
            row = judged(seed, terminates, args)
            rows.append(row)
            print(
                f"seed {seed}, timeout_terminates={terminates}: "
                + ", ".join(f"{row[f'success_{b}']:.0%} at {b}" for b in budgets)
                + f" ({row['training_timeouts']} timeouts in training)",
                flush=True,
            )
    summary = {}
    print(f"\n{'timeout_terminates':<20}" + "".join(f"{'mean @' + str(b):>14}" for b in budgets))
    for terminates in (False, True):
        mine = [r for r in rows if r["timeout_terminates"] is terminates]
        means = {b: statistics.mean(r[f"success_{b}"] for r in mine) for b in budgets}
        summary[str(terminates)] = {str(b): round(m, 3) for b, m in means.items()}
        print(f"{terminates!s:<20}" + "".join(f"{m:>14.0%}" for m in means.values()))
    record = {
        "command": "python benchmarks/toys/toy_timeouts.py " + " ".join(sys.argv[1:]),
        "env_id": ENV_ID,
        "args": {k: v for k, v in asdict(args).items() if k != "out"},
        "mean_success": summary,
        "results": rows,
        "seconds": round(time.perf_counter() - began, 1),
    }
    Path(args.out).write_text(json.dumps(record, indent=2))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
