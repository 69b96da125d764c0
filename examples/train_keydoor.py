"""Train PRL-DQN on the key-door grid: the contract of sb3-prl in one readable file.

A planner reads the key-door PDDL domain, plans from the symbolic state that
``atoms()`` reads off the env, and hands the plan to a stock SB3 DQN one subgoal at a
time. Run: ``python examples/train_keydoor.py --total-timesteps 10000``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, fields

import gymnasium as gym
from stable_baselines3 import DQN
from stable_baselines3.common.monitor import Monitor

from sb3_prl import PlannerGuidedWrapper, domain_files, evaluate_games
from sb3_prl.run.hyperparams import zoo_hyperparams


@dataclass
class Args:
    total_timesteps: int = 10_000
    seed: int = 0
    planner: str = "pyperplan"  # or "fast-downward" (pip install "sb3-prl[fd]")
    eval_games: int = 20


def atoms(env: gym.Env, obs, info: dict) -> list[str]:
    """W: the fluent facts that hold now, read from the env's info."""
    x, y = info["agent"]
    facts = [f"(at c{x}-{y})"]
    if info["has_key"]:
        facts.append("(has-key)")
    else:
        kx, ky = info["key_pos"]
        facts.append(f"(key-at c{kx}-{ky})")
    if info["door_open"]:
        facts.append("(door-open)")
    return facts


def make_env(planner: str) -> gym.Env:
    domain, problem = domain_files("keydoor")
    # Monitor goes on the base env, so that SB3 logs whole games, not subgoals.
    base = Monitor(gym.make("sb3_prl/KeyDoor-v0"))
    return PlannerGuidedWrapper(base, domain=domain, problem=problem, atoms=atoms, planner=planner)


def main(args: Args) -> None:
    env = make_env(args.planner)
    # The hyperparameters live in one place, zoo_configs/dqn.yml (rl-zoo and
    # `sb3-prl train` read it too): gamma 0.9, as subgoals are a few steps away.
    hyperparams = zoo_hyperparams("sb3_prl/KeyDoor-PRL-v0", "dqn")
    model = DQN("MultiInputPolicy", env, seed=args.seed, **hyperparams)  # stock SB3
    model.learn(args.total_timesteps)
    result = evaluate_games(model, make_env(args.planner), n_games=args.eval_games)
    print(f"success rate {result.success_rate:.0%} over {result.n_games} games")
    for subgoal, rate in result.subgoal_success.items():
        print(f"  {subgoal}: {rate:.0%} of {result.subgoal_attempts[subgoal]} attempts")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    for f in fields(Args):
        parser.add_argument(
            f"--{f.name.replace('_', '-')}", type=type(f.default), default=f.default
        )
    main(Args(**vars(parser.parse_args())))
