"""The larger, partially observed MiniGrid tasks: memory for the controller, and baselines.

Trains one method with one observation on the training variants of a family (layout
seeds 0-199 by default), then plays 100 unseen layouts (seeds 1000-1099) of each test
variant, greedily and with ε = 0.05, with the package's game loop
(:func:`sb3_prl.core.evaluation.evaluate_games`). A test variant not among the training
ones is a zero-shot record.

Methods: ``prl-dqn`` (stock SB3 DQN under PlannerGuidedWrapper), ``prl-recipe``
(PRLDQN with the levers of the Montezuma recipe, zoo_configs/prl_dqn.yml: ε per subgoal
with a 0.01 floor, terminal subgoal timeouts, 3-step returns, Double DQN, Polyak
targets; the rest as prl-dqn), ``dqn`` (flat DQN on the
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
the last 100 training games), its evaluation curve (``--eval-every``: greedy and
ε 0.05 success on ``--eval-games`` unseen layouts, with the steps and wall time) and the
exact command; ``--plot`` redraws benchmarks/results/minigrid_large_{family}.png from
every record.

A DQN run (prl-dqn, prl-recipe, dqn) keeps checkpoints in its run folder (``--run-dir``, by default
runs/minigrid_large/<its settings>/): the model and its replay buffer every
``--checkpoint-min`` minutes of wall time and on Ctrl-C or SIGTERM
(:class:`sb3_prl.run.run_folder.RunCheckpoints`), both curves as they grow, and the
trained model (``model.zip``, for benchmarks/investigations/minigrid_large_loops.py). The same
command run again continues from the newest checkpoint, with the exploration schedule
and learning rate where they were, so a run of millions of steps can span any number of
interruptions; ``--no-resume`` starts afresh.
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
from sb3_prl.common.errors import TrainingStopped
from sb3_prl.core.evaluation import evaluate_games
from sb3_prl.envs.minigrid_base import make_base_env
from sb3_prl.envs.minigrid_doorkey import make_doorkey_prl_env
from sb3_prl.envs.minigrid_keycorridor import make_keycorridor_prl_env
from sb3_prl.envs.minigrid_memory import memory_name
from sb3_prl.envs.minigrid_obstructedmaze import make_obstructedmaze_prl_env
from sb3_prl.learn import PRLDQN, DictNStepReplayBuffer
from sb3_prl.run.run_folder import RunCheckpoints, checkpoints, save_model, stop_with_checkpoint
from sb3_prl.studies.generalize_setup import DOORKEY_DQN, GAMMAS

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import parse_args

OUT = Path(__file__).resolve().parents[1] / "results" / "minigrid_large.json"
RUNS = Path("runs") / "minigrid_large"

# The zero-shot study's DQN settings (docs/results.md) at PRL's gamma, for every DQN
# method here.
DQN_PARAMS: dict[str, Any] = {**DOORKEY_DQN, "gamma": GAMMAS["prl-dqn"]}
# The Montezuma recipe's levers (zoo_configs/prl_dqn.yml) on top of DQN_PARAMS: the
# learning rate, buffer, batch and network stay MiniGrid's.
RECIPE_PARAMS: dict[str, Any] = {
    **DQN_PARAMS,
    "target_update_interval": 4,
    "tau": 0.005,
    "exploration_final_eps": 0.01,
    "replay_buffer_class": DictNStepReplayBuffer,
    "replay_buffer_kwargs": {"n_steps": 3, "gamma": DQN_PARAMS["gamma"]},
    "subgoal_exploration": {"anneal_attempts": 500, "final_eps": 0.01},
    "double_q": True,
}
RECIPE_ENV: dict[str, Any] = {"timeout_terminates": True}
DQN_METHODS = ("prl-dqn", "prl-recipe", "dqn")
PRL_METHODS = ("prl-dqn", "prl-recipe")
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
    family: Literal["keycorridor", "doorkey", "obstructedmaze"] = "keycorridor"
    """the MiniGrid family (variants: KeyCorridor S3R1..S6R3, DoorKey 5..16, ObstructedMaze
    1Dlhb, 2Dlh, 2Dlhb-v1, 1Q-v1, ...)"""
    train: str = (
        "S4R3"  # training variants, comma-separated (KeyCorridor S3R1..S6R3, DoorKey 5..16)
    )
    test: str = "S4R3"  # test variants, comma-separated
    method: Literal["prl-dqn", "prl-recipe", "dqn", "ppo", "recurrent-ppo"] = "prl-dqn"
    """what learns"""
    advantage_learning: float = 0.0
    """prl-recipe's advantage-learning alpha (PRLDQN's; its records' method gets -al<alpha>)"""
    memory: Literal["none", "map", "stack", "visits"] = "none"  # the observation's memory
    map_size: int = 13  # side of the seen map's egocentric crop (memory map)
    stack: int = 4  # feature vectors stacked (memory stack)
    steps: int = 300_000  # agent steps of training
    seed: int = 0  # training seed
    train_seeds: int = 200  # layouts seeds 0..N-1 are trained on
    test_seeds: int = 1000  # first of the 100 unseen test layouts
    games: int = 100  # test games per variant and evaluation mode
    max_subgoal_steps: int = 100  # PRL controller episode limit
    eval_every: int = 0  # agent steps between evaluations during training (0: none)
    eval_games: int = 50  # unseen layouts per evaluation during training, each mode
    checkpoint_min: float = 10.0  # minutes of wall time between checkpoints (DQN methods)
    resume: bool = True  # continue from the run folder's newest checkpoint, if any
    run_dir: Path | None = None  # the run folder (default: runs/minigrid_large/<settings>)
    plot: bool = True  # redraw the family's PNG from every record
    out: Path = OUT  # the JSON the records go to (the PNG beside it)

    def label(self) -> str:
        """The method as records name it: prl-recipe with advantage learning gets -alA."""
        if self.method == "prl-recipe" and self.advantage_learning:
            return f"prl-recipe-al{self.advantage_learning:g}"
        return self.method

    def folder(self) -> Path:
        """The run folder: one per family, variants, method, memory, steps and seed."""
        if self.run_dir is not None:
            return self.run_dir
        memory = memory_name(self.memory, self.map_size, self.stack).replace(" ", "")
        name = f"{self.family}-{self.train}-{self.label()}-{memory}-{self.steps}-s{self.seed}"
        return RUNS / name.replace(",", "+")


def env_id(family: str, variant: str) -> str:
    if family == "doorkey":
        return f"MiniGrid-DoorKey-{variant}x{variant}-v0"
    if family == "obstructedmaze":  # 2Dlh, or 1Q-v1 where v1 is the one to play
        return f"MiniGrid-ObstructedMaze-{variant}{'' if '-v' in variant else '-v0'}"
    return f"MiniGrid-KeyCorridor{variant}-v0"


PRL_FACTORIES: dict[str, Callable[..., gym.Env]] = {
    "keycorridor": make_keycorridor_prl_env,
    "doorkey": make_doorkey_prl_env,
    "obstructedmaze": make_obstructedmaze_prl_env,
}


def make_env(args: Args, variant: str, seeds: range | None) -> gym.Env:
    """The method's env of one variant: PRL for the PRL methods, the flat game otherwise."""
    memory: dict[str, Any] = {"memory": args.memory, "map_size": args.map_size}
    memory |= {"stack": args.stack} | (RECIPE_ENV if args.method == "prl-recipe" else {})
    if args.method not in PRL_METHODS:
        return make_base_env(env_id(args.family, variant), seeds=seeds, **memory)
    make = PRL_FACTORIES[args.family]
    kwargs = {"env_id": env_id(args.family, variant)}
    return make(**kwargs, seeds=seeds, max_subgoal_steps=args.max_subgoal_steps, **memory)


class Curve(BaseCallback):
    """Success of the last 100 training games every ``every`` agent steps, and (every
    ``eval_every`` steps) greedy and ε 0.05 success on unseen layouts, both written to
    ``path`` as they come: a resumed run reads them back (:meth:`resume`) and keeps the
    points up to its checkpoint."""

    def __init__(self, args: Args, every: int, path: Path) -> None:
        super().__init__()
        self.args, self.every, self.path = args, every, path
        self.next_point, self.next_eval = every, args.eval_every or -1
        self.wins: deque[bool] = deque(maxlen=100)
        self.points: list[dict[str, float]] = []
        self.evals: list[dict[str, float]] = []
        self.wall_before = 0.0  # training wall time of the runs this one resumes
        self.start = time.perf_counter()

    def resume(self, step: int) -> None:
        """Take back the curves of an earlier run up to ``step`` (its checkpoint)."""
        if not self.path.is_file():
            return
        saved = json.loads(self.path.read_text())
        self.points = [p for p in saved["points"] if p["steps"] <= step]
        self.evals = [p for p in saved["evals"] if p["steps"] <= step]
        kept = [p for p in saved["points"] if p["steps"] <= step]
        self.wins.extend(kept[-1]["wins"] if kept else [])
        self.wall_before = float(kept[-1]["wall_s"]) if kept else 0.0
        self.next_point = (step // self.every + 1) * self.every
        if self.args.eval_every:
            self.next_eval = (step // self.args.eval_every + 1) * self.args.eval_every

    def wall_s(self) -> float:
        """Training wall time so far, over every resumed part (evaluations included)."""
        return self.wall_before + time.perf_counter() - self.start

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            game = info.get(GAME_EPISODE, info.get("episode"))
            if game is not None:
                self.wins.append(float(game["r"]) > 0)
        step = self.num_timesteps
        if step >= self.next_point:
            self.next_point += self.every
            rate = float(np.mean(self.wins)) if self.wins else 0.0
            self.points.append(
                {
                    "steps": step,
                    "train_success": round(rate, 3),
                    "wall_s": round(self.wall_s(), 1),
                    "wins": list(self.wins),
                }
            )
            print(f"  {step} steps: last 100 games {rate:.0%}, {self.wall_s():.0f} s", flush=True)
            self._write()
        if 0 < self.next_eval <= step:
            self.next_eval += self.args.eval_every
            self._evaluate(step)
        return True

    def _evaluate(self, step: int) -> None:
        row: dict[str, float] = {"steps": step}
        for variant in (v for v in self.args.test.split(",") if v):
            for name, eps in (("greedy", 0.0), ("eps005", 0.05)):
                rate = evaluate(self.args, self.model, variant, eps, self.args.eval_games)
                row[f"{variant}_{name}"] = rate
        row["wall_s"] = round(self.wall_s(), 1)
        self.evals.append(row)
        print(f"  {step} steps, evaluation: {row}", flush=True)
        self._write()

    def _write(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        partial = self.path.with_suffix(".partial")
        partial.write_text(json.dumps({"points": self.points, "evals": self.evals}))
        partial.replace(self.path)

    def curve(self) -> list[dict[str, float]]:
        """The training curve as a record keeps it (without the games behind each point)."""
        return [{k: v for k, v in p.items() if k != "wins"} for p in self.points]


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


def train(args: Args, variants: list[str]) -> tuple[Any, Curve]:
    """Train the method; a DQN method resumes from, and keeps, the run folder's checkpoints."""
    seeds = range(args.train_seeds)
    copies = PPO_ENVS // len(variants) if args.method.endswith("ppo") else 1
    makers = [
        (lambda v=variant: make_env(args, v, seeds)) for variant in variants for _ in range(copies)
    ]
    venv = DummyVecEnv(makers)
    folder = args.folder()
    curve = Curve(args, max(args.steps // 30, 1), folder / "curves.json")
    model: Any
    found = checkpoints(folder) if args.resume and args.method in DQN_METHODS else []
    algo = PRLDQN if args.method == "prl-recipe" else DQN
    if found:
        step, model_zip, buffer = found[0]
        model = algo.load(model_zip, env=venv, device="cpu")
        model.load_replay_buffer(buffer)
        curve.resume(step)
        print(f"  resumed from the checkpoint of step {step} in {folder}", flush=True)
    elif args.method in DQN_METHODS:
        policy = "MultiInputPolicy" if args.method in PRL_METHODS else "MlpPolicy"
        params = RECIPE_PARAMS if args.method == "prl-recipe" else DQN_PARAMS
        if args.advantage_learning:
            if args.method != "prl-recipe":
                raise SystemExit("--advantage-learning is prl-recipe's (PRLDQN's) option")
            params = {**params, "advantage_learning": args.advantage_learning}
        model = algo(policy, venv, seed=args.seed, **params)
    elif args.method == "ppo":
        model = PPO("MlpPolicy", venv, seed=args.seed, **PPO_PARAMS)
    else:
        from sb3_contrib import RecurrentPPO

        model = RecurrentPPO("MlpLstmPolicy", venv, seed=args.seed, **PPO_PARAMS)
    if args.method not in DQN_METHODS:
        model.learn(args.steps, callback=curve)
        return model, curve
    again = "the same command (python benchmarks/minigrid/minigrid_large.py ...)"
    keeper = RunCheckpoints(
        0, folder, keep=1, every_s=60 * args.checkpoint_min, resume_command=again
    )
    with stop_with_checkpoint(keeper):
        model.learn(
            args.steps - model.num_timesteps,
            callback=[curve, keeper],
            reset_num_timesteps=not found,  # a resumed schedule runs on to args.steps
        )
    save_model(model, folder / "model.zip", folder)  # the trained model, for replays
    return model, curve


def evaluate(args: Args, model: Any, variant: str, epsilon: float, games: int) -> float:
    """Success over ``games`` unseen layouts of ``variant`` (from seed ``test_seeds`` on)."""
    env = make_env(args, variant, None)
    player = model
    if args.method == "recurrent-ppo":
        env = starts = GameStarts(env)
        player = RecurrentPlayer(model, starts)
    played = evaluate_games(player, env, games, seed=args.test_seeds, epsilon=epsilon)
    env.close()
    return played.success_rate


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
                greedy = [
                    (row["steps"], value)
                    for row in r.get("eval_curve", [])
                    for key, value in row.items()
                    if key.endswith("_greedy")
                    and env_id(family, key.removesuffix("_greedy")) == r["test"]
                ]
                if greedy:  # the evaluations during training: greedy, dashed
                    axis.plot(*zip(*greedy, strict=True), "--", marker=".", color=colour)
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
    fig.suptitle(
        "lines: last 100 training games; dashed: greedy during training (50 unseen layouts); "
        "dots: greedy on 100 unseen layouts",
        fontsize=9,
    )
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
        f"{args.label()} ({memory_name(args.memory, args.map_size, args.stack)}) "
        f"on {train_variants}, {args.steps} steps, seed {args.seed}"
    )
    try:
        model, curve = train(args, train_variants)
    except TrainingStopped as stopped:
        print(stopped)
        return 128 + stopped.signum
    wall_s = curve.wall_s()
    records = []
    for variant in (v for v in args.test.split(",") if v):
        greedy, noisy = (evaluate(args, model, variant, eps, args.games) for eps in (0.0, 0.05))
        records.append(
            {
                "family": args.family,
                "train": [env_id(args.family, v) for v in train_variants],
                "test": env_id(args.family, variant),
                "zero_shot": variant not in train_variants,
                "method": args.label(),
                "memory": memory_name(args.memory, args.map_size, args.stack),
                "seed": args.seed,
                "steps": args.steps,
                "train_layouts": f"0-{args.train_seeds - 1}",
                "test_layouts": f"{args.test_seeds}-{args.test_seeds + args.games - 1}",
                "greedy_success": greedy,
                "eps005_success": noisy,
                "train_wall_s": round(wall_s, 1),
                "curve": curve.curve(),
                "eval_curve": curve.evals,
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
