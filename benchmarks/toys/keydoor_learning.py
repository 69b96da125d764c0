"""PRL-DQN against flat DQN on the key-door grid: same hyperparameters, same budget.

Stock SB3 DQN with training.KEYDOOR_DQN on ``sb3_prl/KeyDoor-PRL-v0`` (PRL) and on the
plain ``KeyDoorEnv`` (flat), each seed trained for ``steps`` agent steps, then 50 games
with the greedy policy on the same evaluation seeds.

Run: ``python benchmarks/toys/keydoor_learning.py``
(writes benchmarks/results/keydoor_learning.json).
"""

from __future__ import annotations

import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import gymnasium as gym
import torch
from stable_baselines3 import DQN

import sb3_prl  # noqa: F401  (registers the sb3_prl/ ids)
from sb3_prl.core.evaluation import evaluate_games
from sb3_prl.envs.keydoor import KeyDoorEnv
from sb3_prl.run.config import KEYDOOR_DQN

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import comma_list, parse_args

RESULTS = Path(__file__).resolve().parents[1] / "results"


@dataclass
class Args:
    seeds: str = comma_list("0,1,2", item=int)  # training seeds, one run per method each
    steps: int = 3_000  # agent steps of training per run
    games: int = 50  # greedy games per trained model, on the same seeds


def success(make_env, policy: str, seed: int, args: Args) -> float:  # type: ignore[no-untyped-def]
    model = DQN(policy, make_env(), seed=seed, **KEYDOOR_DQN).learn(args.steps)
    return evaluate_games(model, make_env(), n_games=args.games, seed=1_000).success_rate


def main(args: Args) -> None:
    torch.set_num_threads(1)
    rows = []
    for seed in (int(s) for s in args.seeds.split(",")):
        prl = success(lambda: gym.make("sb3_prl/KeyDoor-PRL-v0"), "MultiInputPolicy", seed, args)
        flat = success(KeyDoorEnv, "MlpPolicy", seed, args)
        rows.append({"seed": seed, "prl_dqn_success": prl, "flat_dqn_success": flat})
        print(f"seed {seed}: PRL-DQN {prl:.0%}, flat DQN {flat:.0%} after {args.steps} steps")
    record = {
        "command": "python benchmarks/toys/keydoor_learning.py " + " ".join(sys.argv[1:]),
        "args": asdict(args),
        "hyperparams": KEYDOOR_DQN,
        "results": rows,
    }
    (RESULTS / "keydoor_learning.json").write_text(json.dumps(record, indent=2))


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
