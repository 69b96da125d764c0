"""The larger, partially observed MiniGrid tasks: memory for the controller, and baselines.

Trains one method with one observation on the training variants of a family (layout
seeds 0-199 by default), then plays 100 unseen layouts (seeds 1000-1099) of each test
variant, greedily and with ε = 0.05, with the package's game loop
(:func:`sb3_prl.core.evaluation.evaluate_games`). A test variant not among the training
ones is a zero-shot record.

Methods: ``prl-dqn`` (stock SB3 DQN under PlannerGuidedWrapper), ``dqn`` (flat DQN on the
game's reward), ``ppo`` and ``recurrent-ppo`` (sb3-contrib's RecurrentPPO, an LSTM
policy: the SB3-native memory baseline), the last three on the flat game. The
observation's memory (``--memory``): ``none`` (EgocentricFeatures alone), ``map`` (plus
an egocentric crop of the map of what was seen so far in the game), ``stack`` (the last
four feature vectors); see :mod:`sb3_prl.envs.minigrid_memory`.

    python benchmarks/minigrid/minigrid_large.py --family keycorridor --train S4R3 --test S4R3 \\
        --method prl-dqn --memory map --steps 300000 --seed 0

Appends one record per (test env id, method, seed) to
benchmarks/results/minigrid_large.json (a record with the same train set, test set,
method, memory, steps and seed is replaced), each with its training curve (success of
the last 100 training games) and the exact command; ``--plot`` redraws
benchmarks/results/minigrid_large_{family}.png from every record.
"""

from __future__ import annotations

import json
import shlex
import sys
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_prl.common.contract import GAME_EPISODE
from sb3_prl.core.evaluation import evaluate_games
from sb3_prl.envs.minigrid_base import make_base_env
from sb3_prl.envs.minigrid_doorkey import make_doorkey_prl_env
from sb3_prl.envs.minigrid_keycorridor import make_keycorridor_prl_env
from sb3_prl.envs.minigrid_memory import memory_name
from sb3_prl.studies.generalize_setup import DOORKEY_DQN, GAMMAS

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import parse_args

OUT = Path(__file__).resolve().parents[1] / "results" / "minigrid_large.json"

# The zero-shot study's DQN settings (docs/results.md) at PRL's gamma, for every DQN
# method here.
DQN_PARAMS: dict[str, Any] = {**DOORKEY_DQN, "gamma": GAMMAS["prl-dqn"]}
# rl-zoo3's MiniGrid PPO settings (8 envs, 128-step rollouts), for PPO and RecurrentPPO.
PPO_PARAMS: dict[str, Any] = {
    "n_steps": 128,
    "batch_size": 64,
    "gae_lambda": 0.95,
    "gamma": 0.99,
    "n_epochs": 10,
    "ent_coef": 0.0,
    "learning_rate": 2.5e-4,
    "clip_range": 0.2,
}
PPO_ENVS = 8


@dataclass
class Args:
    family: Literal["keycorridor", "doorkey"] = "keycorridor"  # the MiniGrid family
    train: str = (
        "S4R3"  # training variants, comma-separated (KeyCorridor S3R1..S6R3, DoorKey 5..16)
    )
    test: str = "S4R3"  # test variants, comma-separated
    method: Literal["prl-dqn", "dqn", "ppo", "recurrent-ppo"] = "prl-dqn"  # what learns
    memory: Literal["none", "map", "stack", "visits"] = "none"  # the observation's memory
    map_size: int = 13  # side of the seen map's egocentric crop (memory map)
    stack: int = 4  # feature vectors stacked (memory stack)
    steps: int = 300_000  # agent steps of training
    seed: int = 0  # training seed
    train_seeds: int = 200  # layouts seeds 0..N-1 are trained on
    test_seeds: int = 1000  # first of the 100 unseen test layouts
    games: int = 100  # test games per variant and evaluation mode
    max_subgoal_steps: int = 100  # PRL controller episode limit
    plot: bool = True  # redraw the family's PNG from every record
    out: Path = OUT  # the JSON the records go to (the PNG beside it)


def env_id(family: str, variant: str) -> str:
    if family == "doorkey":
        return f"MiniGrid-DoorKey-{variant}x{variant}-v0"
    return f"MiniGrid-KeyCorridor{variant}-v0"


def make_env(args: Args, variant: str, seeds: range | None) -> gym.Env:
    """The method's env of one variant: PRL for prl-dqn, the flat game otherwise."""
    memory = {"memory": args.memory, "map_size": args.map_size, "stack": args.stack}
    if args.method != "prl-dqn":
        return make_base_env(env_id(args.family, variant), seeds=seeds, **memory)
    make: Callable[..., gym.Env] = (
        make_keycorridor_prl_env if args.family == "keycorridor" else make_doorkey_prl_env
    )
    kwargs = {"env_id": env_id(args.family, variant)}
    return make(**kwargs, seeds=seeds, max_subgoal_steps=args.max_subgoal_steps, **memory)


class Curve(BaseCallback):
    """Success of the last 100 training games, every ``every`` agent steps."""

    def __init__(self, every: int) -> None:
        super().__init__()
        self.every, self.next = every, every
        self.wins: deque[bool] = deque(maxlen=100)
        self.points: list[dict[str, float]] = []
        self.start = time.perf_counter()

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            game = info.get(GAME_EPISODE, info.get("episode"))
            if game is not None:
                self.wins.append(float(game["r"]) > 0)
        if self.num_timesteps >= self.next:
            self.next += self.every
            rate = float(np.mean(self.wins)) if self.wins else 0.0
            speed = self.num_timesteps / (time.perf_counter() - self.start)
            self.points.append({"steps": self.num_timesteps, "train_success": round(rate, 3)})
            print(f"  {self.num_timesteps} steps: last 100 games {rate:.0%}, {speed:.0f} steps/s")
        return True


class RecurrentPlayer:
    """RecurrentPPO as a plain ``predict(obs)``: its LSTM state is kept between calls
    and cleared whenever the env it watches starts a new game (a flat env: any reset)."""

    def __init__(self, model: Any, starts: GameStarts) -> None:
        self.model, self.starts, self.state = model, starts, None

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[Any, None]:
        start = np.array([self.starts.fresh])
        self.starts.fresh = False
        action, self.state = self.model.predict(
            observation, state=self.state, episode_start=start, deterministic=deterministic
        )
        return action, None


class GameStarts(gym.Wrapper):
    """Flags every reset, for :class:`RecurrentPlayer`."""

    fresh = True

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self.fresh = True
        return self.env.reset(**kwargs)


def train(args: Args, variants: list[str]) -> tuple[Any, Curve, float]:
    seeds = range(args.train_seeds)
    copies = PPO_ENVS // len(variants) if args.method.endswith("ppo") else 1
    makers = [
        (lambda v=variant: make_env(args, v, seeds)) for variant in variants for _ in range(copies)
    ]
    venv = DummyVecEnv(makers)
    model: Any
    if args.method.endswith("dqn"):
        policy = "MultiInputPolicy" if args.method == "prl-dqn" else "MlpPolicy"
        model = DQN(policy, venv, seed=args.seed, **DQN_PARAMS)
    elif args.method == "ppo":
        model = PPO("MlpPolicy", venv, seed=args.seed, **PPO_PARAMS)
    else:
        from sb3_contrib import RecurrentPPO

        model = RecurrentPPO("MlpLstmPolicy", venv, seed=args.seed, **PPO_PARAMS)
    curve = Curve(max(args.steps // 30, 1))
    start = time.perf_counter()
    model.learn(args.steps, callback=curve)
    return model, curve, time.perf_counter() - start


def evaluate(args: Args, model: Any, variant: str, epsilon: float) -> float:
    env = make_env(args, variant, None)
    player = model
    if args.method == "recurrent-ppo":
        env = starts = GameStarts(env)
        player = RecurrentPlayer(model, starts)
    games = evaluate_games(player, env, args.games, seed=args.test_seeds, epsilon=epsilon)
    env.close()
    return games.success_rate


def save(records: list[dict[str, Any]], out: Path = OUT) -> None:
    old = json.loads(out.read_text()) if out.exists() else []
    key = ("train", "test", "method", "memory", "steps", "seed")
    new = {tuple(json.dumps(r[k]) for k in key) for r in records}
    kept = [r for r in old if tuple(json.dumps(r[k]) for k in key) not in new]
    out.write_text(json.dumps(kept + records, indent=1) + "\n")


def plot(family: str, out: Path = OUT) -> Path:
    """Training success against agent steps, one line per record's run, and the greedy
    test successes as points at the end."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    records = [r for r in json.loads(out.read_text()) if r["family"] == family]
    tests = sorted({r["test"] for r in records})
    fig, axes = plt.subplots(1, len(tests), figsize=(max(6, 5 * len(tests)), 4.5), squeeze=False)
    for axis, test in zip(axes[0], tests, strict=True):
        for r in (r for r in records if r["test"] == test):
            label = f"{r['method']} {r['memory']} s{r['seed']}" + (" (0-shot)" * r["zero_shot"])
            if not r["zero_shot"]:
                xs = [p["steps"] for p in r["curve"]]
                line = axis.plot(xs, [p["train_success"] for p in r["curve"]], label=label)[0]
                colour = line.get_color()
            else:
                colour = None
            axis.scatter(
                [r["steps"]],
                [r["greedy_success"]],
                marker="o",
                color=colour,
                label=None if not r["zero_shot"] else label,
            )
        axis.set(title=test, xlabel="agent steps", ylabel="success", ylim=(-0.02, 1.02))
        axis.legend(fontsize=6)
    fig.suptitle("lines: last 100 training games; dots: greedy on 100 unseen layouts", fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    path = out.with_name(f"minigrid_large_{family}.png")
    fig.savefig(path, dpi=90)
    return path


def main() -> int:
    args = parse_args(Args, description=__doc__)
    torch.set_num_threads(1)
    train_variants = [v for v in args.train.split(",") if v]
    command = "python benchmarks/minigrid/minigrid_large.py " + shlex.join(sys.argv[1:])
    print(
        f"{args.method} ({memory_name(args.memory, args.map_size, args.stack)}) "
        f"on {train_variants}, {args.steps} steps, seed {args.seed}"
    )
    model, curve, wall_s = train(args, train_variants)
    records = []
    for variant in (v for v in args.test.split(",") if v):
        greedy, noisy = (evaluate(args, model, variant, eps) for eps in (0.0, 0.05))
        records.append(
            {
                "family": args.family,
                "train": [env_id(args.family, v) for v in train_variants],
                "test": env_id(args.family, variant),
                "zero_shot": variant not in train_variants,
                "method": args.method,
                "memory": memory_name(args.memory, args.map_size, args.stack),
                "seed": args.seed,
                "steps": args.steps,
                "train_layouts": f"0-{args.train_seeds - 1}",
                "test_layouts": f"{args.test_seeds}-{args.test_seeds + args.games - 1}",
                "greedy_success": greedy,
                "eps005_success": noisy,
                "train_wall_s": round(wall_s, 1),
                "curve": curve.points,
                "command": command,
            }
        )
        print(f"  {variant}: greedy {greedy:.0%}, epsilon 0.05 {noisy:.0%}")
    save(records, args.out)
    print(
        "| test | method | memory | seed | steps | greedy | ε 0.05 |\n|---|---|---|---|---|---|---|"
    )
    for r in records:
        print(
            f"| {r['test']} | {r['method']} | {r['memory']} | {r['seed']} | {r['steps']} "
            f"| {r['greedy_success']:.0%} | {r['eps005_success']:.0%} |"
        )
    if args.plot:
        print(f"wrote {args.out} and {plot(args.family, args.out)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
