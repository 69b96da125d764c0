"""Taxi: how many agent steps PRL-DQN and flat DQN need to reach the optimal return.

Both are SB3's DQN, trained side by side on Taxi (gymnasium 1.4's Taxi-v4, whose
default dynamics are Taxi-v3's), with the same one-hot observation. PRL-DQN learns the
planner's subgoals (one move, a pick-up, a drop-off) from the intrinsic reward; flat DQN
learns from Taxi's reward. Every ``eval_every`` steps the greedy policy plays the same
``eval_games`` episodes (seeds 0..n-1, with the package's game loop,
:func:`sb3_prl.core.evaluation.evaluate_games`), and its mean extrinsic return is
compared with the optimal mean return of those episodes (breadth-first search over
Taxi's transition table). A run stops once it is optimal on ``confirm`` evaluations in
a row, or at ``max_steps``.

    python benchmarks/toys/taxi.py                 # seed 0; writes benchmarks/results/taxi.json
    python benchmarks/toys/taxi.py --seeds=0,1,2   # one record per method and seed
"""

from __future__ import annotations

import json
import sys
import time
from collections import deque
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback

from sb3_prl.common.contract import Predictor
from sb3_prl.core.evaluation import evaluate_games
from sb3_prl.envs.taxi import ENV_ID, make_taxi_base_env, make_taxi_prl_env

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import comma_list, parse_args

PRL_DQN: dict[str, Any] = {
    "learning_rate": 1e-3,
    "buffer_size": 50_000,
    "learning_starts": 500,
    "batch_size": 64,
    "gamma": 0.9,  # a subgoal is one step away
    "train_freq": 1,
    "target_update_interval": 500,
    "exploration_fraction": 0.05,
    "exploration_final_eps": 0.05,
    "policy_kwargs": {"net_arch": [64, 64]},
}
FLAT_DQN: dict[str, Any] = {
    "learning_rate": 1e-3,
    "buffer_size": 100_000,
    "learning_starts": 1_000,
    "batch_size": 64,
    "gamma": 0.99,  # the +20 is a whole episode away
    "train_freq": 1,
    "target_update_interval": 1_000,
    "exploration_fraction": 0.1,
    "exploration_final_eps": 0.05,
    "policy_kwargs": {"net_arch": [128, 128]},
}


@dataclass
class Args:
    max_steps: int = 150_000  # a run's training budget in agent steps
    eval_every: int = 1_000  # agent steps between two greedy evaluations
    eval_games: int = 100  # greedy games per evaluation (seeds 0..n-1)
    confirm: int = 3  # optimal evaluations in a row that end a run
    seeds: str = comma_list("0", item=int)  # one run per method and seed
    out: str = "benchmarks/results/taxi.json"  # the JSON records


def optimal_return(state: int, env: gym.Env) -> float:
    """Taxi's best return from ``state``: 21 minus the fewest actions to a drop-off."""
    table: Any = env.unwrapped.get_wrapper_attr("P")
    depth = {state: 0}
    queue = deque([state])
    while queue:
        current = queue.popleft()
        for transitions in table[current].values():
            _, following, _, terminated = transitions[0]
            if terminated:
                return 21.0 - (depth[current] + 1)
            if following not in depth:
                depth[following] = depth[current] + 1
                queue.append(following)
    raise ValueError(f"no drop-off reachable from state {state}")


def optimal_mean(games: int) -> float:
    env = gym.make(ENV_ID)
    returns = [optimal_return(int(env.reset(seed=seed)[0]), env) for seed in range(games)]
    return float(np.mean(returns))


def greedy_return(model: Predictor, env: gym.Env, games: int) -> float:
    """Mean extrinsic return of the greedy policy over ``games`` games, seeds 0..games-1.

    On the PRL env a game spans many controller episodes; evaluate_games plays it whole.
    """
    return evaluate_games(model, env, games, seed=0).mean_reward


class OptimalityCallback(BaseCallback):
    """Evaluate every ``every`` steps; stop once optimal ``confirm`` times in a row."""

    def __init__(self, env: gym.Env, target: float, args: Args) -> None:
        super().__init__()
        self.env, self.target, self.args = env, target, args
        self.curve: list[tuple[int, float]] = []
        self.first_optimal: int | None = None
        self._streak = 0

    def _on_step(self) -> bool:
        if self.num_timesteps % self.args.eval_every:
            return True
        mean = greedy_return(self.model, self.env, self.args.eval_games)
        self.curve.append((self.num_timesteps, round(mean, 3)))
        optimal = mean >= self.target - 1e-9
        self._streak = self._streak + 1 if optimal else 0
        if optimal and self.first_optimal is None:
            self.first_optimal = self.num_timesteps
        if not optimal:
            self.first_optimal = None  # optimal means: and stays so
        return self._streak < self.args.confirm


def run(method: str, seed: int, args: Args, target: float) -> dict[str, Any]:
    prl = method == "prl-dqn"
    if prl:
        env = make_taxi_prl_env(max_subgoal_steps=20)
        eval_env = make_taxi_prl_env(max_subgoal_steps=20)
        model = DQN("MultiInputPolicy", env, seed=seed, **PRL_DQN)
    else:
        env = make_taxi_base_env()
        eval_env = make_taxi_base_env()
        model = DQN("MlpPolicy", env, seed=seed, **FLAT_DQN)
    callback = OptimalityCallback(eval_env, target, args)
    start = time.perf_counter()
    model.learn(args.max_steps, callback=callback)
    return {
        "method": method,
        "env": ENV_ID,
        "seed": seed,
        "steps_to_optimal": callback.first_optimal,
        "steps_trained": model.num_timesteps,
        "optimal_mean_return": round(target, 3),
        "final_mean_return": callback.curve[-1][1] if callback.curve else None,
        "episodes": args.eval_games,
        "train_wall_s": round(time.perf_counter() - start, 1),
        "curve": callback.curve,
        "hyperparams": PRL_DQN if prl else FLAT_DQN,
        "command": "python benchmarks/toys/taxi.py " + " ".join(sys.argv[1:]),
    }


def main(args: Args) -> None:
    torch.set_num_threads(1)
    target = optimal_mean(args.eval_games)
    print(f"optimal mean return over seeds 0-{args.eval_games - 1}: {target:.3f}")
    results = []
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    for seed in (int(s) for s in args.seeds.split(",")):
        for method in ("prl-dqn", "dqn"):
            result = run(method, seed, args, target)
            results.append(result)
            # written after every run, so a crash keeps the runs before it
            out.write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")
            print(
                f"{method} seed {seed}: optimal after {result['steps_to_optimal']} steps "
                f"(trained {result['steps_trained']}, final mean return "
                f"{result['final_mean_return']}, {result['train_wall_s']} s)"
            )
    print(f"wrote {args.out}; args {asdict(args)}")


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
