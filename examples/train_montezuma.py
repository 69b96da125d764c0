"""Train PRL on Montezuma's Revenge, room 1: the shortest honest script.

A stock SB3 DQN learns, from the planner's subgoals, to move between the places of
room 1 (the RAM detector turns the emulator's RAM into atoms). Games are counted by
the Monitor on the base env. Run: ``python examples/train_montezuma.py --steps 1000000``
(about 30-40 minutes on two CPU cores; the benchmark, benchmarks/montezuma/montezuma.py, compares
it with flat DQN and h-DQN).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, fields

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import DQN

import sb3_prl  # noqa: F401  (registers sb3_prl/MontezumaRevenge-PRL-v0)
from sb3_prl.learn import SubgoalMetricsCallback
from sb3_prl.run.hyperparams import zoo_hyperparams
from sb3_prl.run.zoo_files import zoo_entry

ENV_ID = "sb3_prl/MontezumaRevenge-PRL-v0"


@dataclass
class Args:
    steps: int = 1_000_000
    seed: int = 0
    detector: str = "ram"  # or "pixels" (OpenCV on the screen)


def main(args: Args) -> None:
    torch.set_num_threads(1)  # small MLP: one thread is fastest on a laptop CPU
    # Everything from one source, zoo_configs/dqn.yml, which rl-zoo and `sb3-prl train`
    # read too (rl-zoo through `sb3-prl zoo`): the env's kwargs (scaled RAM, a 200-step
    # subgoal limit that fails the attempt) and DQN's (lr 1e-4, gamma 0.95, 3-step
    # returns, an MLP [256, 256], ...).
    entry, _ = zoo_entry(ENV_ID, "dqn")
    env_kwargs = {
        **(entry or {}).get("env_kwargs", {}),
        "obs": "ram",  # the 128 RAM bytes, scaled to [0, 1], for an MLP
        "detector": args.detector,
    }
    env = gym.make(ENV_ID, **env_kwargs)
    hyperparams = zoo_hyperparams(ENV_ID, "dqn")
    model = DQN(
        "MultiInputPolicy",
        env,
        seed=args.seed,
        verbose=1,  # SB3's logger: game rewards and the subgoal metrics below
        **hyperparams,
    )
    subgoals = SubgoalMetricsCallback()
    model.learn(args.steps, callback=subgoals, progress_bar=True)
    games = env.get_wrapper_attr("get_episode_rewards")()  # from the Monitor on the game
    print(f"{len(games)} games, mean reward of the last 100: {np.mean(games[-100:]):.1f}")
    for subgoal, stats in subgoals.summary().items():
        print(f"  {subgoal}: {stats['success_rate']:.0%} of {stats['attempts']} attempts")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    for f in fields(Args):
        parser.add_argument(f"--{f.name}", type=type(f.default), default=f.default)
    main(Args(**vars(parser.parse_args())))
