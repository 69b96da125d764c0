"""Does a refactor change what the package does? Greedy headline games and seeded random play.

Run it once on each checkout and compare the two records: the headline model
(models/montezuma-prl-dqn) plays greedy games from real resets with
:func:`~sb3_prl.core.evaluation.evaluate_games` (scores, lengths, subgoal attempts), and
seeded uniform random play on the key-door grid and on Montezuma hashes every
observation, reward and subgoal. Equal records mean the same behaviour::

    python benchmarks/investigations/same_behaviour.py --label new
    PYTHONPATH=OLD_CHECKOUT python benchmarks/investigations/same_behaviour.py --label old

Writes benchmarks/results/same_behaviour_<label>.json and prints the record.
"""

from __future__ import annotations

import hashlib
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import sb3_prl
from sb3_prl.common import contract as keys

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import parse_args

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "benchmarks" / "results"


@dataclass
class Args:
    label: str = "new"  # the checkout's name in the record's file name
    games: int = 10  # greedy headline games, seeds 0..games-1
    random_steps: int = 3_000  # steps of seeded random play per env


def random_play(env_id: str, steps: int) -> dict[str, Any]:
    """A hash of every observation, reward and subgoal of seeded uniform random play."""
    env = gym.make(env_id)
    env.action_space.seed(0)
    obs, info = env.reset(seed=0)
    digest, total = hashlib.sha256(), 0.0
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        for key in sorted(obs):
            digest.update(np.asarray(obs[key]).tobytes())
        digest.update(np.float64(reward).tobytes())
        digest.update(str(info.get(keys.SUBGOAL)).encode())
        total += float(reward)
        if terminated or truncated:
            obs, info = env.reset()
    env.close()
    return {"hash": digest.hexdigest()[:16], "reward": total}


def main(args: Args) -> None:
    from sb3_prl.core.evaluation import evaluate_games
    from sb3_prl.run.publish import load_published

    model, env = load_published(ROOT / "models" / "montezuma-prl-dqn")
    games = evaluate_games(model, env, n_games=args.games, seed=0)
    record = {
        "version": sb3_prl.__version__,
        "greedy_rewards": games.rewards,
        "greedy_lengths": games.lengths,
        "greedy_subgoal_attempts": games.subgoal_attempts,
        "random_keydoor": random_play("sb3_prl/KeyDoor-PRL-v0", args.random_steps),
        "random_montezuma": random_play("sb3_prl/MontezumaRevenge-PRL-v0", args.random_steps),
        "command": "python benchmarks/investigations/same_behaviour.py " + " ".join(sys.argv[1:]),
    }
    out = RESULTS / f"same_behaviour_{args.label}.json"
    out.write_text(json.dumps(record, indent=2) + "\n")
    print(json.dumps({k: v for k, v in record.items() if k != "greedy_subgoal_attempts"}))


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
