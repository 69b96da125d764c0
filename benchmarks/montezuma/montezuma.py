"""Montezuma's Revenge, room 1: methods x protocols x seeds, judged by greedy games.

Each run trains one method under one training protocol on one seed, and measures the
*policy* the only honest way: whole games from real resets, greedy, sticky actions on,
no restores (a curve of ``--eval-games`` games every ``--eval-freq`` steps, and
``--final-eval-games`` at the end, greedy and at ε = 0.05). Training games are logged too
(one CSV row per game: real reset to door, game over or time limit).

Methods: ``prl-dqn`` (stock SB3 DQN on the PRL env), ``prl-eps`` (sb3_prl.learn.PRLDQN: ε per
subgoal), ``dqn`` (flat DQN, extrinsic reward, one game per episode), ``hdqn`` and
``sorl-style`` (sb3_prl.learn.HDQN, learned or planner-proposing meta-controller), and
``ppo-rnd`` (flat PPO with sb3_prl.learn.rnd.RNDReward's novelty bonus, ``--ppo-envs``
envs in one process: the flat exploration method a user would pick instead).
Protocols: ``standard`` (every attempt follows the game) and ``curriculum``
(sb3_prl.learn.curriculum.SubgoalCurriculum: archived starts per subgoal; every step counts).

Each run writes, as it goes, under ``--out-dir`` (benchmarks/results/montezuma/):
``<run>_games.csv`` (a row per training game), ``<run>_eval.csv`` (the greedy curve),
``<run>_model.zip`` (the policy at the last evaluation, then the final one) and, when it
ends, ``<run>.json``. ``--summarize`` merges every run there into
benchmarks/results/montezuma_summary.json and draws montezuma_eval.png (greedy door rate
vs steps) and montezuma_train.png (100-game average training reward vs games), the mean
over seeds with a min-max band. Two runs at once on 2 cores::

    python benchmarks/montezuma/montezuma.py --methods prl-eps --protocols curriculum --seeds 0 &
    python benchmarks/montezuma/montezuma.py --methods prl-eps --protocols curriculum --seeds 1 &
    wait; python benchmarks/montezuma/montezuma.py --summarize

Pixel run (84x84 frames, NatureCNN; for a GPU)::

    python benchmarks/montezuma/montezuma.py --obs pixels --device cuda --methods prl-eps
"""

from __future__ import annotations

import csv
import json
import sys
import time
from dataclasses import asdict, dataclass
from functools import partial
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
import torch
from gymnasium.wrappers import FilterObservation
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.utils import LinearSchedule

from sb3_prl.common import contract as keys
from sb3_prl.common.errors import ConfigError
from sb3_prl.core.evaluation import evaluate_games
from sb3_prl.envs.montezuma import make_montezuma_env
from sb3_prl.learn.callbacks import SubgoalMetricsCallback
from sb3_prl.learn.curriculum import SubgoalCurriculum
from sb3_prl.learn.dqn import PRLDQN, decayed_learning_rate
from sb3_prl.run.hyperparams import learning_rate

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import comma_list, parse_args

RESULTS = Path(__file__).resolve().parents[1] / "results"
WINDOW = 100
METHODS = ("prl-eps", "prl-dqn", "dqn", "hdqn", "sorl-style", "ppo-rnd")
FLAT = ("dqn", "ppo-rnd")  # extrinsic reward only, on the RAM observation alone
PROTOCOLS = ("standard", "curriculum")
EVAL_EPSILON = 0.05  # DQN's evaluation ε (Mnih et al., 2015), reported beside greedy


@dataclass
class Args:
    methods: str = comma_list("prl-eps", choices=METHODS)  # the learners (module docstring)
    protocols: str = comma_list("curriculum", choices=PROTOCOLS)  # how training games go
    seeds: str = comma_list("0", item=int)  # one run per method, protocol and seed
    steps: int = 1_000_000  # agent steps of training per run
    obs: Literal["ram", "pixels"] = "ram"  # RAM bytes (CPU, MLP) or 84x84 frames (NatureCNN)
    detector: Literal["ram", "pixels"] = "ram"  # what reads the atoms: RAM bytes or the screen
    device: str = "auto"  # torch device of the networks: auto, cpu, cuda, cuda:1, ...
    repeat_action_probability: float = 0.25  # sticky actions; ALE/MontezumaRevenge-v5's default
    frameskip: int = 4  # emulator frames per agent step
    max_game_steps: int = 27_000  # a training game's limit: ALE v5's 108,000 frames
    max_subgoal_steps: int = 200  # agent steps an attempt at a subgoal may take
    learning_rate: str = "1e-4"  # Adam's, every method: a number or lin_X (X to 0)
    learning_rate_decay: str = ""  # FINAL,FRACTION: the rate decays to FINAL over FRACTION
    buffer_size: int = 200_000  # transitions the replay buffer keeps
    learning_starts: int = 10_000  # agent steps of random play before learning
    batch_size: int = 64  # transitions per gradient step
    gamma: float = 0.99  # the discount of every method
    exploration_fraction: float = 0.2  # DQN's global schedule (prl-dqn, dqn, h-DQN)
    exploration_final_eps: float = 0.05  # where that schedule ends; prl-eps: each subgoal's floor
    anneal_attempts: int = 500  # prl-eps: attempts over which a subgoal's ε anneals
    anneal_on: Literal["attempts", "successes"] = "attempts"  # prl-eps: what anneals ε
    restore_prob: float = 0.5  # curriculum: after a failure, restore an archived start
    restart_prob: float = 0.0  # curriculum: after a failure, restart the game
    rehearsal: float = 0.1  # curriculum: weight floor of a mastered subgoal
    focus: Literal["plan", "all"] = "plan"
    """curriculum: restore subgoals of real-reset plans, or all subgoals"""
    timeout_terminates: bool = False  # a subgoal timeout is a failure, not a truncation
    n_steps: int = 1  # n-step returns (sb3_prl.learn.buffers.DictNStepReplayBuffer) when > 1
    double_q: bool = False  # prl-eps: Double DQN targets (PRLDQN(double_q=True))
    target_update_interval: int = 2_000  # agent steps between two target-network updates
    tau: float = 1.0  # the target's update: 1 copies, < 1 is a Polyak average (DQN's tau)
    fused_adam: bool = False  # Adam's fused kernel: the same update to rounding, less time
    ppo_envs: int = 8  # ppo-rnd: envs of its rollouts (one process, as DQN's one env)
    rnd_coef: float = 1.0  # ppo-rnd: weight of the normalised novelty bonus
    keep_eval_models: bool = False  # save the model at every point of the curve, to replay dips
    step_penalty: float = 0.0  # PRL methods: subtracted from the intrinsic reward every step
    eval_freq: int = 25_000  # agent steps between two points of the greedy curve
    eval_games: int = 10  # greedy games per point of the curve
    final_eval_games: int = 100  # greedy games at the end (half as many at eps 0.05)
    eval_max_game_steps: int = 1_500  # an eval game's limit: a door in ~320 steps or never
    out_dir: str = str(RESULTS / "montezuma")  # where the runs' CSVs, models and records go
    n_envs: int = 1  # > 1: SubprocVecEnv, one process per env (more cores)
    threads: int = 1  # torch threads: one is fastest for these small nets on 2 cores
    variant: str = ""  # a label for these settings, part of the run's name (e.g. "nstep3")
    summarize: bool = False  # train nothing: merge the runs in --out-dir, table and plots


def make_env(method: str, protocol: str, args: Args, *, evaluation: bool = False) -> gym.Env:
    common: dict[str, Any] = {
        "obs": args.obs,
        "detector": args.detector,
        "ale_kwargs": {
            "repeat_action_probability": args.repeat_action_probability,
            "frameskip": args.frameskip,
            "max_num_frames_per_episode": args.max_game_steps * args.frameskip,
        },
        "scale_ram": True,
        "max_subgoal_steps": args.max_subgoal_steps,
        "max_game_steps": args.eval_max_game_steps if evaluation else args.max_game_steps,
    }
    if method not in FLAT:
        common["timeout_terminates"] = args.timeout_terminates
        common["step_penalty"] = args.step_penalty
    if method in FLAT:
        # The same game and observation, extrinsic reward only, one game per episode;
        # the wrapper is kept only to end the game at the door as PRL's games end.
        env = make_montezuma_env(**common, reward_mode="extrinsic", end_on_subgoal=False)
        return FilterObservation(env, [keys.OBSERVATION])
    env = make_montezuma_env(**common)
    if protocol == "curriculum" and not evaluation:
        env = SubgoalCurriculum(
            env,
            restore_prob=args.restore_prob,
            restart_prob=args.restart_prob,
            rehearsal=args.rehearsal,
            focus=args.focus,
        )
    return env


def make_model(method: str, env: gym.Env, args: Args, seed: int) -> Any:
    hyper: dict[str, Any] = {
        "learning_rate": run_learning_rate(args),
        "buffer_size": args.buffer_size,
        "learning_starts": args.learning_starts,
        "batch_size": args.batch_size,
        "gamma": args.gamma,
        "train_freq": 4,
        "target_update_interval": args.target_update_interval,
        "tau": args.tau,
        "exploration_fraction": args.exploration_fraction,
        "exploration_final_eps": args.exploration_final_eps,
        "seed": seed,
        "device": args.device,
        "policy_kwargs": {"net_arch": [256, 256]} if args.obs == "ram" else {},
    }
    if args.fused_adam:
        hyper["policy_kwargs"]["optimizer_kwargs"] = {"fused": True}
    if args.n_steps > 1:
        from sb3_prl.learn.buffers import DictNStepReplayBuffer

        hyper["replay_buffer_class"] = DictNStepReplayBuffer
        hyper["replay_buffer_kwargs"] = {"n_steps": args.n_steps, "gamma": args.gamma}
    if method == "prl-eps":
        exploration = {
            "anneal_attempts": args.anneal_attempts,
            "anneal_on": args.anneal_on,
            "final_eps": args.exploration_final_eps,
        }
        return PRLDQN(
            "MultiInputPolicy",
            env,
            subgoal_exploration=exploration,
            double_q=args.double_q,
            **hyper,
        )
    if method in ("prl-dqn", "dqn"):
        return DQN("MultiInputPolicy", env, **hyper)
    if method == "ppo-rnd":  # rl-zoo's Atari PPO settings, the same network and lr range
        from stable_baselines3 import PPO

        return PPO(
            "MultiInputPolicy",
            env,
            n_steps=128,
            batch_size=256,
            n_epochs=4,
            learning_rate=2.5e-4,
            clip_range=0.1,
            ent_coef=0.01,
            gamma=args.gamma,
            seed=seed,
            device=args.device,
            policy_kwargs=hyper["policy_kwargs"],
        )
    from sb3_prl.learn.hdqn import HDQN

    meta = "planner" if method == "sorl-style" else "learned"
    return HDQN("HDQNPolicy", env, meta=meta, **hyper)


class Progress(BaseCallback):
    """Logs training games and the greedy curve to CSV as they come: a crash loses nothing."""

    def __init__(self, run: str, args: Args, eval_env: gym.Env, out: Path) -> None:
        super().__init__()
        self.args, self.eval_env = args, eval_env
        self.games_file = (out / f"{run}_games.csv").open("w", newline="")
        self.eval_file = (out / f"{run}_eval.csv").open("w", newline="")
        self.games = csv.writer(self.games_file)
        self.evals = csv.writer(self.eval_file)
        self.games.writerow(["game", "step", "reward", "length", "success", "restores"])
        self.evals.writerow(
            ["step", "games", "door_rate", "mean_reward", "subgoals_per_game", "wall_s"]
        )
        self.rewards: list[float] = []
        self.game_steps: list[int] = []
        self.curve: list[dict[str, float]] = []
        self.start = time.perf_counter()
        self.eval_s = 0.0
        self.run, self.out = run, out

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            game = info.get(keys.GAME_EPISODE)
            if game is not None:
                self.rewards.append(float(game["r"]))
                self.game_steps.append(self.num_timesteps)
                self.games.writerow(
                    [
                        len(self.rewards),
                        self.num_timesteps,
                        game["r"],
                        game["l"],
                        int(game[keys.IS_SUCCESS]),
                        game.get("restores", 0),
                    ]
                )
                self.games_file.flush()
        n_envs = self.training_env.num_envs
        if (
            self.num_timesteps // self.args.eval_freq
            > (self.num_timesteps - n_envs) // self.args.eval_freq
        ):
            self.evaluate()
        return True

    def evaluate(self) -> None:
        began = time.perf_counter()
        result = evaluate_games(self.model, self.eval_env, self.args.eval_games, seed=None)
        self.eval_s += time.perf_counter() - began
        point = {
            "step": self.num_timesteps,
            "door_rate": result.success_rate,
            "mean_reward": result.mean_reward,
            "subgoals_per_game": reached_per_game(result),
        }
        skills = {"subgoal_success": result.subgoal_success}
        self.curve.append({**point, **skills, "subgoal_attempts": result.subgoal_attempts})
        self.model.save(self.out / f"{self.run}_model.zip")  # the latest policy, for replays
        if self.args.keep_eval_models:
            kept = self.out / f"{self.run}_models"
            kept.mkdir(exist_ok=True)
            self.model.save(kept / f"step_{self.num_timesteps}.zip")
        wall = round(time.perf_counter() - self.start)
        self.evals.writerow(
            [self.num_timesteps, self.args.eval_games, *list(point.values())[1:], wall]
        )
        self.eval_file.flush()
        recent = np.mean(self.rewards[-WINDOW:]) if self.rewards else 0.0
        print(
            f"  {self.run}: step {self.num_timesteps}, games {len(self.rewards)}, train avg "
            f"{recent:.1f}, greedy door rate {result.success_rate:.0%}, subgoals reached per "
            f"greedy game {point['subgoals_per_game']:.1f}, wall {wall} s",
            flush=True,
        )

    def _on_training_end(self) -> None:
        self.games_file.close()
        self.eval_file.close()


def portable(settings: dict[str, Any]) -> dict[str, Any]:
    """Settings with paths inside the repository made relative to it (no machine paths).

    Paths are compared as paths, not as strings: ``<checkout>out`` starts with the string
    ``<checkout>`` but lies beside it, and is kept as it is (a 1M-step run once lost its
    record at the very end to that mistake).
    """
    root = Path(__file__).resolve().parents[2]
    out = dict(settings)
    for key, value in settings.items():
        if isinstance(value, str) and Path(value).is_relative_to(root):
            out[key] = str(Path(value).relative_to(root))
    return out


def run_learning_rate(args: Args) -> float | LinearSchedule:
    """``--learning-rate``, decayed as ``--learning-rate-decay`` says (PRLDQN's
    ``learning_rate_decay``, given to every method as its schedule).

    :raises ConfigError: naming the flag and the value at fault.
    """
    rate = learning_rate(args.learning_rate, "--learning-rate")
    if not args.learning_rate_decay:
        return rate
    final, _, fraction = args.learning_rate_decay.partition(",")
    try:
        decay = {"final": float(final), "fraction": float(fraction)}
        return decayed_learning_rate(rate, decay)
    except ValueError as error:
        raise ConfigError(
            f"--learning-rate-decay={args.learning_rate_decay!r}: FINAL,FRACTION is needed "
            f"(a rate in (0, --learning-rate], a fraction in (0, 1]): {error}"
        ) from None


def settings_record(args: Args) -> dict[str, Any]:
    """The run's settings as its JSON keeps them: portable paths, and a learning rate
    that is a number stored as one (a ``lin_X`` schedule stays its string)."""
    settings = portable(asdict(args))
    rate = learning_rate(args.learning_rate, "--learning-rate")
    if isinstance(rate, float):
        settings["learning_rate"] = rate
    return settings


def reached_per_game(result: Any) -> float:
    """Subgoals a greedy game reached on average: how far along the plan play gets."""
    reached = sum(
        result.subgoal_success[k] * result.subgoal_attempts[k] for k in result.subgoal_attempts
    )
    return round(reached / max(1, result.n_games), 2)


def first_reaching(rewards: list[float], threshold: float) -> int | None:
    """The game (1-based) at which the 100-game average first reaches ``threshold``."""
    for i in range(len(rewards)):
        if np.mean(rewards[max(0, i + 1 - WINDOW) : i + 1]) >= threshold:
            return i + 1
    return None


def run(method: str, protocol: str, seed: int, args: Args, out: Path) -> dict[str, Any]:
    label = f"{method}+{args.variant}" if args.variant else method
    name = f"{label}_{protocol}_s{seed}"
    env: Any = make_env(method, protocol, args)
    if args.n_envs > 1:  # for bigger machines: one process per env, game stats from infos
        from stable_baselines3.common.vec_env import SubprocVecEnv

        env.close()
        env = SubprocVecEnv([partial(make_env, method, protocol, args)] * args.n_envs)
    if method == "ppo-rnd":
        from stable_baselines3.common.vec_env import DummyVecEnv

        from sb3_prl.learn.rnd import RNDReward

        env.close()
        env = RNDReward(
            DummyVecEnv([partial(make_env, method, protocol, args)] * args.ppo_envs),
            intrinsic_coef=args.rnd_coef,
            seed=seed,
        )
    eval_env = make_env(method, protocol, args, evaluation=True)
    eval_env.reset(seed=10_000 + seed)  # the eval games' own stream, apart from training
    model = make_model(method, env, args, seed)
    progress = Progress(name, args, eval_env, out)
    metrics = SubgoalMetricsCallback()
    start = time.perf_counter()
    model.learn(args.steps, callback=CallbackList([progress, metrics]))
    train_s = time.perf_counter() - start - progress.eval_s
    greedy = evaluate_games(model, eval_env, args.final_eval_games, seed=None)
    noisy = evaluate_games(
        model,
        eval_env,
        args.final_eval_games // 2,
        seed=None,  # the eval env's own stream goes on
        epsilon=EVAL_EPSILON,
        epsilon_seed=seed,
    )
    rewards = progress.rewards
    to_400 = first_reaching(rewards, 400)
    if args.n_envs > 1:
        restores = sum(env.get_attr("restores")) if protocol == "curriculum" else 0
        starts: dict[str, int] = {}
        if protocol == "curriculum":
            for env_starts in env.get_attr("starts"):
                for how, count in env_starts.items():
                    starts[how] = starts.get(how, 0) + count
    elif isinstance(env, SubgoalCurriculum):
        restores, starts = env.restores, dict(env.starts)
    else:
        restores, starts = 0, {}
    record = {
        "method": label,
        "protocol": protocol,
        "seed": seed,
        "steps": args.steps,
        "episodes": len(rewards),
        "episodes_to_100": first_reaching(rewards, 100),
        "episodes_to_400": to_400,
        "steps_to_400": progress.game_steps[to_400 - 1] if to_400 else None,
        "final_avg_reward": float(np.mean(rewards[-WINDOW:])) if rewards else 0.0,
        "eval_success": greedy.success_rate,
        "eval_mean_reward": greedy.mean_reward,
        "eval_success_eps005": noisy.success_rate,
        "eval_games_eps005": args.final_eval_games // 2,
        "eval_games": args.final_eval_games,
        "eval_subgoal_success": greedy.subgoal_success,
        "eval_subgoals_per_game": reached_per_game(greedy),
        "eval_curve": progress.curve,
        "restores": restores,
        "starts": starts,
        "wall_s": round(time.perf_counter() - start, 1),
        "train_s": round(train_s, 1),
        "steps_per_s": round(args.steps / train_s, 1),
        "subgoals": metrics.summary() if method not in FLAT else {},
        "exploration": model.subgoal_exploration.summary() if method == "prl-eps" else {},
        "settings": settings_record(args),
        "note": "eval: whole games from real resets, sticky actions on, no restores, a game "
        f"capped at {args.eval_max_game_steps} steps; training episodes are games (real "
        "reset to door, game over or time limit), restores included in their rewards",
        "command": "python benchmarks/montezuma/montezuma.py " + " ".join(sys.argv[1:]),
    }
    # The record first: it is what hours of training were for, and saving the model or
    # closing the envs may still fail.
    tmp = out / f"{name}.json.tmp"
    tmp.write_text(json.dumps(record, indent=2))
    tmp.replace(out / f"{name}.json")
    model.save(out / f"{name}_model.zip")
    env.close()
    eval_env.close()
    return record


def summarize(out: Path) -> list[dict[str, Any]]:
    """Merge every finished run into one summary, a table and two PNGs."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    records = [json.loads(p.read_text()) for p in sorted(out.glob("*.json"))]
    (out.parent / "montezuma_summary.json").write_text(json.dumps(records, indent=2))
    print(
        f"{'method':<22}{'protocol':<12}{'seed':>5}{'steps':>9}{'games':>7}{'to 400':>8}"
        f"{'final avg':>10}{'greedy':>8}{'eps .05':>8}{'restores':>9}{'steps/s':>8}"
    )

    def pct(value: float | None) -> str:
        return "-" if value is None else f"{value:.0%}"

    for r in records:
        rate = r.get("steps_per_s")
        print(
            f"{r['method']:<22}{r['protocol']:<12}{r['seed']:>5}{r['steps']:>9}{r['episodes']:>7}"
            f"{r['episodes_to_400'] or '-':>8}{r['final_avg_reward']:>10.1f}"
            f"{pct(r['eval_success']):>8}{pct(r['eval_success_eps005']):>8}{r['restores']:>9}"
            f"{'-' if rate is None else f'{rate:.0f}':>8}"
        )
    for kind, x, y, xlabel, ylabel in (
        ("eval", "step", "door_rate", "agent steps", "greedy games opening a door"),
        (
            "eval_reward",
            "step",
            "mean_reward",
            "agent steps",
            "greedy mean reward (key 100, door 300)",
        ),
        ("train", "game", "avg", "training games", f"{WINDOW}-game average training reward"),
    ):
        fig, ax = plt.subplots(figsize=(7, 4))
        groups: dict[str, list[pd.Series]] = {}
        for path in sorted(out.glob(f"*_{'games' if kind == 'train' else 'eval'}.csv")):
            method, protocol, _seed = path.stem.rsplit("_", 1)[0].split("_")
            frame = pd.read_csv(path)
            if frame.empty:
                continue
            if kind == "train":
                frame["avg"] = frame["reward"].rolling(WINDOW, min_periods=1).mean()
            groups.setdefault(f"{method} ({protocol})", []).append(frame.set_index(x)[y])
        for label, series in groups.items():
            table = pd.concat(series, axis=1).sort_index().ffill(limit_area="inside")
            ax.plot(table.index, table.mean(axis=1), label=f"{label}, {len(series)} seeds")
            ax.fill_between(table.index, table.min(axis=1), table.max(axis=1), alpha=0.2)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title("Montezuma's Revenge, room 1 (mean over seeds, min-max band)")
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out.parent / f"montezuma_{kind}.png", dpi=110)
        plt.close(fig)
    print(f"wrote {out.parent}/montezuma_summary.json and montezuma_{{eval,eval_reward,train}}.png")
    return records


def main(args: Args) -> None:
    torch.set_num_threads(args.threads)
    try:  # a bad value fails before any run
        run_learning_rate(args)
    except ConfigError as error:
        raise SystemExit(f"montezuma.py: {error}") from None
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if args.summarize:
        summarize(out)
        return
    for method in args.methods.split(","):
        for protocol in args.protocols.split(","):
            for seed in (int(s) for s in args.seeds.split(",")):
                print(f"{method}, {protocol}, seed {seed}: {args.steps} steps", flush=True)
                r = run(method, protocol, seed, args, out)
                print(
                    f"{method} {protocol} seed {seed}: greedy door rate {r['eval_success']:.0%}"
                    f" (eps 0.05: {r['eval_success_eps005']:.0%}), {r['episodes']} games, "
                    f"{r['restores']} restores, {r['steps_per_s']:.0f} steps/s",
                    flush=True,
                )


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
