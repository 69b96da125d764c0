"""Zero-shot generalisation: train on some layouts, test on unseen ones and larger grids.

The study the PRL paper leaves as future work, on MiniGrid DoorKey (``--env doorkey``),
KeyCorridor and UnlockPickup. Each method trains once, with one budget of agent steps, on
a set of small layouts (by default DoorKey-5x5 and 6x6, seeds 0-199; KeyCorridorS3R1 and
S3R2), and is then played with no further training on held-out seeds of the same sizes
and on larger grids (DoorKey 8x8 and 16x16; KeyCorridorS3R3 and S4R3; UnlockPickup has
one size, so unseen seeds only):

- ``prl-dqn``: SB3's DQN under PlannerGuidedWrapper (planner subgoals, intrinsic reward);
- ``dqn``: SB3's DQN on the same observation with the game's own (extrinsic) reward;
- ``hdqn``: h-DQN (:class:`sb3_prl.hdqn.HDQN`, a learned meta-controller), where the
  package has it;
- ``random`` (not run by default): uniformly random actions on the flat env, no
  training: how often the game is won by chance, the floor under every other row.

All three see the same observation, features of the egocentric 7x7 view that read the
same at every distance and on every grid
(:class:`sb3_prl.envs.minigrid_base.EgocentricFeatures`); PRL's symbolic places have one
size on every grid too, so one network runs on every test set unchanged. Every game is
played by the package's one game loop, :func:`sb3_prl.evaluation.evaluate_games`.

An experiment, not part of the library: run it from a source checkout, either way::

    python benchmarks/generalize.py --steps 100000      # writes benchmarks/results/
    sb3-prl generalize --steps 100000                   # the same, through the CLI

Every record of the result names the command that made it.
"""

from __future__ import annotations

import argparse
import ast
import json
import sys
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3 import DQN
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import DummyVecEnv

from sb3_prl.common.contract import GAME_EPISODE, SubgoalChooser
from sb3_prl.evaluation import evaluate_games
from sb3_prl.hdqn import HDQN

METHODS = ("prl-dqn", "dqn", "hdqn")  # run by default
ALL_METHODS = (*METHODS, "random")

# Shared by the three methods; gamma is per method (GAMMAS): PRL's subgoals are a few
# steps away, flat DQN's one reward is a whole game away.
DOORKEY_DQN: dict[str, Any] = {
    "learning_rate": 5e-4,
    "buffer_size": 100_000,
    "learning_starts": 2_000,
    "batch_size": 64,
    "train_freq": 4,
    "target_update_interval": 1_000,
    "exploration_fraction": 0.3,
    "exploration_final_eps": 0.05,
    "policy_kwargs": {"net_arch": [256, 256]},
}
GAMMAS: dict[str, float | None] = {"prl-dqn": 0.95, "hdqn": 0.95, "dqn": 0.99, "random": None}


@dataclass
class GeneralizeConfig:
    """One study: what to train on, what to test on, which methods, what budget."""

    env: str = "doorkey"  # a key of FAMILIES
    train_sizes: tuple[int | str, ...] = (5, 6)  # the family's variants (DoorKey: sizes)
    train_seeds: tuple[int, int] = (0, 200)  # range(start, stop)
    test_sizes: tuple[int | str, ...] = (5, 6, 8, 16)
    test_seeds: tuple[int, int] = (1000, 1100)
    methods: tuple[str, ...] = METHODS
    steps: int = 100_000
    seed: int = 0
    max_subgoal_steps: int = 100
    near: int = 3  # the observation's one-hot window around the agent (EgocentricFeatures)
    prl_gamma: float | None = None  # PRL-DQN's and h-DQN's gamma instead of GAMMAS
    view_size: int = 7  # MiniGrid's agent_view_size
    epsilon: float = 0.05
    hyperparams: dict[str, Any] = field(default_factory=lambda: dict(DOORKEY_DQN))
    overrides: dict[str, Any] = field(default_factory=dict)  # on top of hyperparams
    out: str = "benchmarks/results/generalization.json"
    plot: str | None = "benchmarks/results/generalization_{env}.png"  # see write_results
    command: str = ""

    @property
    def family(self) -> Family:
        if self.env not in FAMILIES:
            raise ValueError(f"unknown env {self.env!r}; choose from {sorted(FAMILIES)}")
        return FAMILIES[self.env]

    def train_set(self) -> str:
        variants = "+".join(self.family.variant(v) for v in self.train_sizes)
        return f"{self.family.prefix}{variants} seeds {_seed_range(self.train_seeds)}"

    def test_set(self, size: int | str) -> str:
        variant = self.family.variant(size)
        return f"{self.family.prefix}{variant} seeds {_seed_range(self.test_seeds)}"


@dataclass(frozen=True)
class Family:
    """A MiniGrid task family: its ids, its PRL env maker, how its variants are named.

    :param name: the record's ``env`` field, e.g. ``"MiniGrid-DoorKey"``.
    :param prefix: what train and test sets start with, e.g. ``"DoorKey-"``.
    :param variant: a variant (DoorKey: a size; KeyCorridor: ``"S3R1"``) as it is written
        in a train or test set, e.g. ``5`` -> ``"5x5"``.
    :param env_id: a variant's MiniGrid id.
    :param make_prl: ``make(env_id, seeds=..., max_subgoal_steps=...)``: the PRL env.
    :param train: the variants trained on by default (``--train-sizes``).
    :param test: the variants tested by default (``--test-sizes``).
    """

    name: str
    prefix: str
    variant: Callable[[int | str], str]
    env_id: Callable[[int | str], str]
    make_prl: Callable[..., gym.Env]
    train: str
    test: str


def _doorkey_prl(env_id: str, **kwargs: Any) -> gym.Env:
    from sb3_prl.envs.minigrid_doorkey import make_doorkey_prl_env

    return make_doorkey_prl_env(env_id=env_id, **kwargs)


def _keycorridor_prl(env_id: str, **kwargs: Any) -> gym.Env:
    from sb3_prl.envs.minigrid_keycorridor import make_keycorridor_prl_env

    return make_keycorridor_prl_env(env_id, **kwargs)


def _unlockpickup_prl(env_id: str, **kwargs: Any) -> gym.Env:
    from sb3_prl.envs.minigrid_unlockpickup import make_unlockpickup_prl_env

    return make_unlockpickup_prl_env(env_id, **kwargs)


FAMILIES: dict[str, Family] = {
    "doorkey": Family(
        "MiniGrid-DoorKey",
        "DoorKey-",
        lambda v: f"{v}x{v}",
        lambda v: f"MiniGrid-DoorKey-{v}x{v}-v0",
        _doorkey_prl,
        train="5,6",
        test="5,6,8,16",
    ),
    "keycorridor": Family(
        "MiniGrid-KeyCorridor",
        "KeyCorridor",
        str,  # S3R1, ..., S6R3
        lambda v: f"MiniGrid-KeyCorridor{v}-v0",
        _keycorridor_prl,
        train="S3R1,S3R2",
        test="S3R1,S3R2,S3R3,S4R3",
    ),
    "unlockpickup": Family(
        "MiniGrid-UnlockPickup",
        "UnlockPickup",
        lambda v: "",  # one size: the variant is a placeholder
        lambda v: "MiniGrid-UnlockPickup-v0",
        _unlockpickup_prl,
        train="",
        test="",
    ),
}
"""The families the study runs on (``--env``)."""


def _seed_range(seeds: tuple[int, int]) -> str:
    return f"{seeds[0]}-{seeds[1] - 1}"


def parse_seed_range(text: str) -> tuple[int, int]:
    """``"1000-1099"`` -> ``(1000, 1100)``: inclusive on the command line, a range inside."""
    start, _, stop = text.partition("-")
    first, last = int(start), int(stop or start)
    if last < first:
        raise ValueError(f"seed range {text!r} ends before it starts")
    return first, last + 1


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``["exploration_fraction=0.5"]`` -> ``{"exploration_fraction": 0.5}``.

    :raises ValueError: naming the item that is not ``KEY=VALUE`` with a Python literal.
    """
    overrides = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.isidentifier():
            raise ValueError(f"--set {item!r}: expected KEY=VALUE, e.g. exploration_fraction=0.5")
        try:
            overrides[key] = ast.literal_eval(text)
        except (ValueError, SyntaxError) as error:
            raise ValueError(f"--set {item!r}: {text!r} is not a Python literal") from error
    return overrides


def _prl_env(size: int | str, config: GeneralizeConfig, seeds: Sequence[int] | None) -> gym.Env:
    family = config.family
    return family.make_prl(
        family.env_id(size),
        seeds=seeds,
        max_subgoal_steps=config.max_subgoal_steps,
        near=config.near,
        view_size=config.view_size,
    )


def _flat_env(size: int | str, config: GeneralizeConfig, seeds: Sequence[int] | None) -> gym.Env:
    from sb3_prl.envs.minigrid_base import make_base_env

    return make_base_env(
        config.family.env_id(size), seeds=seeds, near=config.near, view_size=config.view_size
    )


ENV_MAKERS: dict[str, Callable[[int | str, GeneralizeConfig, Sequence[int] | None], gym.Env]] = {
    "prl-dqn": _prl_env,
    "hdqn": _prl_env,
    "dqn": _flat_env,
    "random": _flat_env,
}


def observation_name(near: int, view_size: int) -> str:
    """How a record names its observation (the 7x7 view unnamed, as the first records)."""
    view = f", view={view_size}" if view_size != 7 else ""
    return f"EgocentricFeatures(near={near}{view})"


def method_gamma(method: str, config: GeneralizeConfig) -> float | None:
    """GAMMAS' value for ``method``, or ``config.prl_gamma`` for the PRL methods, or a
    ``--set gamma=`` override for every trained method."""
    if method == "random":
        return None
    if "gamma" in config.overrides:
        return float(config.overrides["gamma"])
    if config.prl_gamma is not None and method in ("prl-dqn", "hdqn"):
        return config.prl_gamma
    return GAMMAS[method]


class Progress(BaseCallback):
    """Prints one line per ``every`` steps: games so far, the last 100 games' success
    rate and mean reward, steps per second. A game ends at the PRL wrapper's
    ``game_episode`` info, or (flat DQN) Monitor's ``episode``; MiniGrid pays only a won
    game, so a positive reward is a success."""

    def __init__(self, every: int, log: Callable[[str], None] = print) -> None:
        super().__init__()
        self.every, self.log = every, log
        self.rewards: deque[float] = deque(maxlen=100)
        self.games = 0
        self.curve: list[dict[str, float]] = []  # one point per line printed
        self.start = time.perf_counter()

    def _on_step(self) -> bool:
        for info in self.locals.get("infos", []):
            game = info.get(GAME_EPISODE, info.get("episode"))
            if game is not None:
                self.games += 1
                self.rewards.append(float(game["r"]))
        if self.num_timesteps % self.every < self.training_env.num_envs:
            rate = np.mean([r > 0 for r in self.rewards]) if self.rewards else 0.0
            mean = np.mean(self.rewards) if self.rewards else 0.0
            speed = self.num_timesteps / (time.perf_counter() - self.start)
            self.curve.append(
                {
                    "steps": self.num_timesteps,
                    "games": self.games,
                    "success_rate": round(float(rate), 3),
                    "mean_reward": round(float(mean), 4),
                }
            )
            self.log(
                f"  {self.num_timesteps} steps, {self.games} games, last 100: "
                f"success {rate:.0%}, reward {mean:.2f}; {speed:.0f} steps/s"
            )
        return True


class RandomActions:
    """The ``random`` method: a uniformly random action whatever it sees (seeded)."""

    def __init__(self, n_actions: int, seed: int) -> None:
        self.n_actions, self.rng = n_actions, np.random.default_rng(seed)

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[Any, None]:
        return np.asarray(self.rng.integers(self.n_actions)), None


def train_method(
    method: str, config: GeneralizeConfig, progress: Progress | None = None
) -> tuple[Any, float]:
    """Train ``method`` on the training layouts (one env per training size, side by side).

    :param progress: the callback that prints (and keeps) the training curve; default a
        fresh one, a line every 5% of the budget.
    """
    make = ENV_MAKERS[method]
    if method == "random":  # nothing to train
        space = make(config.train_sizes[0], config, None).action_space
        assert isinstance(space, gym.spaces.Discrete)
        return RandomActions(int(space.n), config.seed), 0.0
    seeds = range(*config.train_seeds)

    def env_of(size: int | str) -> Callable[[], gym.Env]:
        return lambda: make(size, config, seeds)

    venv = DummyVecEnv([env_of(size) for size in config.train_sizes])
    params = {**config.hyperparams, "gamma": method_gamma(method, config), **config.overrides}
    if method == "hdqn":
        model: BaseAlgorithm = HDQN("MultiInputPolicy", venv, seed=config.seed, **params)
    else:
        policy = "MlpPolicy" if method == "dqn" else "MultiInputPolicy"
        model = DQN(policy, venv, seed=config.seed, **params)
    start = time.perf_counter()
    if progress is None:
        progress = Progress(max(config.steps // 20, 1))
    model.learn(config.steps, callback=progress)
    wall_s = time.perf_counter() - start
    venv.close()
    return model, wall_s


class EpsilonGreedy:
    """A trained model's greedy action, or with probability ``epsilon`` a random one.

    The evaluation policy of DQN since Mnih et al. (2015), ε = 0.05: a greedy policy on
    an unseen layout can bump into the same wall for the rest of the game, and a little
    noise tells a policy that is lost from one that is stuck. Seeded, so runs repeat;
    the same for every method.

    :param model: anything with SB3's ``predict``.
    :param epsilon: the chance of a random action (0: greedy).
    :param n_actions: the size of the Discrete action space.
    :param seed: of the random actions.
    """

    def __init__(self, model: Any, epsilon: float, n_actions: int, seed: int = 0) -> None:
        self.model, self.epsilon, self.n_actions = model, epsilon, n_actions
        self.rng = np.random.default_rng(seed)

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[Any, None]:
        action, _ = self.model.predict(observation, deterministic=True)
        if self.epsilon and self.rng.random() < self.epsilon:
            action = np.asarray(self.rng.integers(self.n_actions))
        return action, None


def evaluate_method(
    method: str, model: Any, size: int | str, config: GeneralizeConfig, epsilon: float
) -> dict[str, float]:
    """Play the test seeds of ``size`` once each: success rate, reward, game length."""
    env = ENV_MAKERS[method](size, config, None)
    first, stop = config.test_seeds
    assert isinstance(env.action_space, gym.spaces.Discrete)
    policy = EpsilonGreedy(model, epsilon, int(env.action_space.n), seed=first)
    # h-DQN plays with both levels: its meta-controller (greedy) picks every subgoal,
    # the controller acts as ``policy`` says.
    meta = model if method == "hdqn" and isinstance(model, SubgoalChooser) else None
    games = evaluate_games(policy, env, stop - first, seed=first, meta=meta)
    env.close()
    return {
        "success_rate": games.success_rate,
        "mean_reward": games.mean_reward,
        "mean_length": games.mean_length,
    }


def run_generalization(
    config: GeneralizeConfig, log: Callable[[str], None] = print
) -> list[dict[str, Any]]:
    """Train every method once, test it on every test set, write the JSON (and plot).

    :return: one record per method x test set (the train set is the config's one).
    """
    methods = list(config.methods)
    unknown = set(methods) - set(ALL_METHODS)
    if unknown:
        raise ValueError(f"unknown methods {sorted(unknown)}; choose from {ALL_METHODS}")
    records = []
    for method in methods:
        log(f"{method}: training {config.steps} steps on {config.train_set()}")
        progress = Progress(max(config.steps // 20, 1), log)
        model, wall_s = train_method(method, config, progress)
        log(f"{method}: trained in {wall_s:.0f} s")
        for size in config.test_sizes:
            result = evaluate_method(method, model, size, config, config.epsilon)
            noisy = config.epsilon and method != "random"  # random: greedy is the same
            greedy = evaluate_method(method, model, size, config, 0.0) if noisy else result
            record = {
                "method": method,
                "env": config.family.name,
                "train_set": config.train_set(),
                "test_set": config.test_set(size),
                "success_rate": result["success_rate"],
                "mean_reward": round(result["mean_reward"], 4),
                "episodes": config.test_seeds[1] - config.test_seeds[0],
                "steps": 0 if method == "random" else config.steps,
                "command": config.command,
                "mean_length": result["mean_length"],
                "seed": config.seed,
                "train_wall_s": round(wall_s, 1),
                "evaluation": f"epsilon-greedy, epsilon={config.epsilon}",
                "observation": observation_name(config.near, config.view_size),
                "gamma": method_gamma(method, config),
                "greedy_success_rate": greedy["success_rate"],
                "greedy_mean_reward": round(greedy["mean_reward"], 4),
            }
            if progress.curve:  # training games: success of the last 100, every 5%
                record["train_curve"] = progress.curve
            if config.overrides:
                record["overrides"] = dict(config.overrides)
            records.append(record)
            log(
                f"  {record['test_set']}: success {record['success_rate']:.0%} "
                f"(greedy {record['greedy_success_rate']:.0%})"
            )
        write_results(records, config)  # after every method: a crash keeps the ones before
    return records


def write_results(records: list[dict[str, Any]], config: GeneralizeConfig) -> None:
    """The JSON list of records, and the PNG plot unless ``config.plot`` is None."""
    out = Path(config.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    kept = []
    if out.exists():  # other studies' records stay: seeds, envs, train sets, budgets
        ours = {_record_key(r) for r in records}
        kept = [r for r in json.loads(out.read_text()) if _record_key(r) not in ours]
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps([*kept, *records], indent=2) + "\n", encoding="utf-8")
    tmp.replace(out)
    if config.plot:  # every run on this family and observation so far, this one's included
        family, observation = config.family.name, records[0]["observation"]
        plot_results(
            [
                r
                for r in [*kept, *records]
                if r["env"] == family and r["observation"] == observation
            ],
            Path(config.plot.format(env=config.env)),
        )


def _record_key(record: dict[str, Any]) -> tuple[Any, ...]:
    """What one record measures: a rerun of the same replaces it."""
    fields = ("method", "env", "train_set", "test_set", "seed", "steps", "observation")
    overrides = tuple(sorted((k, repr(v)) for k, v in record.get("overrides", {}).items()))
    # the first records have no gamma: the method's default then
    gamma = record["gamma"] if "gamma" in record else GAMMAS.get(record["method"])
    return (*(record.get(f) for f in fields), gamma, overrides)


def format_table(records: list[dict[str, Any]]) -> str:
    """A Markdown table: one row per test set; per method, success (greedy) and reward."""
    methods = list(dict.fromkeys(r["method"] for r in records))
    tests = list(dict.fromkeys(r["test_set"] for r in records))
    cell = {(r["method"], r["test_set"]): r for r in records}
    header = "| test set | " + " | ".join(f"{m}: success (greedy), reward" for m in methods)
    lines = [header + " |", "|---|" + "---|" * len(methods)]
    for test in tests:
        row = [
            f"{cell[m, test]['success_rate']:.0%} ({cell[m, test]['greedy_success_rate']:.0%}), "
            f"{cell[m, test]['mean_reward']:.2f}"
            if (m, test) in cell
            else "-"
            for m in methods
        ]
        lines.append(f"| {test} | " + " | ".join(row) + " |")
    return "\n".join(lines)


def plot_results(records: list[dict[str, Any]], out: Path) -> None:
    """Grouped bars: success rate per test set, one bar per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def run(record: dict[str, Any]) -> str:  # one bar per training run
        if record["method"] == "random":
            return "random actions"
        gamma = record["gamma"] if "gamma" in record else GAMMAS.get(record["method"])
        steps, seed = record["steps"] // 1000, record["seed"]
        name = f"{record['method']} gamma {gamma}, {steps}k steps, seed {seed}"
        others = {k: v for k, v in record.get("overrides", {}).items() if k != "gamma"}
        return name + "".join(f", {k}={v}" for k, v in others.items())

    runs = list(dict.fromkeys(run(r) for r in records))
    tests = list(dict.fromkeys(r["test_set"] for r in records))
    cell = {(run(r), r["test_set"]): r for r in records}
    width = 0.8 / max(1, len(runs))
    fig, ax = plt.subplots(figsize=(10, 5))
    palette = [*plt.get_cmap("tab10").colors, *plt.get_cmap("Dark2").colors]  # type: ignore[attr-defined]
    for i, name in enumerate(runs):
        xs = np.arange(len(tests)) + (i - (len(runs) - 1) / 2) * width
        found = [cell.get((name, t)) for t in tests]
        noisy = [100 * r["success_rate"] if r else 0.0 for r in found]
        greedy = [
            100 * r.get("greedy_success_rate", r["success_rate"]) if r else 0.0 for r in found
        ]
        colour = palette[i % len(palette)]
        ax.bar(xs, noisy, width, label=name, color=colour, alpha=0.45)
        ax.bar(xs, greedy, width * 0.5, color=colour)
    ax.set_xticks(np.arange(len(tests)), [t.replace(" seeds ", "\nseeds ") for t in tests])
    ax.set_ylabel("success rate (%)")
    ax.set_ylim(0, 105)
    train_sets = sorted({r["train_set"] for r in records})
    ax.set_title(
        f"zero-shot, trained on {', '.join(train_sets)} (pale: epsilon 0.05; dark: greedy)",
        fontsize=9,
    )
    ax.legend(fontsize=7, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.16))
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="generalize",
        description="train on small MiniGrid layouts, test zero-shot on unseen/larger ones",
    )
    parser.add_argument("--steps", type=int, default=100_000, help="agent steps per method")
    parser.add_argument("--methods", default="prl-dqn,dqn,hdqn", help="comma-separated")
    parser.add_argument("--env", default="doorkey", choices=sorted(FAMILIES))
    parser.add_argument(
        "--train-sizes",
        default=None,
        help="variants, comma-separated: DoorKey sizes (default 5,6), KeyCorridor ones "
        "(default S3R1,S3R2); UnlockPickup has one",
    )
    parser.add_argument("--train-seeds", default="0-199", help="layout seeds, inclusive")
    parser.add_argument(
        "--test-sizes", default=None, help="default 5,6,8,16; KeyCorridor S3R1,S3R2,S3R3,S4R3"
    )
    parser.add_argument("--test-seeds", default="1000-1099", help="one game per seed")
    parser.add_argument("--seed", type=int, default=0, help="training seed")
    parser.add_argument(
        "--near", type=int, default=3, help="side of the observation's one-hot window (odd)"
    )
    parser.add_argument("--view-size", type=int, default=7, help="MiniGrid's agent_view_size (odd)")
    parser.add_argument(
        "--prl-gamma", type=float, default=None, help="PRL-DQN's and h-DQN's gamma (0.95)"
    )
    parser.add_argument(
        "--epsilon", type=float, default=0.05, help="random actions in tests (0: greedy)"
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a DQN hyperparameter of every method, e.g. exploration_fraction=0.5 "
        "(a Python literal; repeatable); recorded in each record's 'overrides'",
    )
    parser.add_argument("--out", default="benchmarks/results/generalization.json")
    parser.add_argument(
        "--plot",
        default="benchmarks/results/generalization_{env}.png",
        help="the PNG of every run on this env and observation so far ({env}: --env)",
    )
    parser.add_argument("--no-plot", action="store_true")
    return parser


def main(argv: Sequence[str] | None = None, prog: str = "python benchmarks/generalize.py") -> int:
    """Run the study from command-line arguments; ``prog`` starts the recorded command."""
    import torch

    args = _parser().parse_args(argv)
    torch.set_num_threads(1)  # small networks: one thread is faster than contended cores

    family = FAMILIES[args.env]
    train = family.train if args.train_sizes is None else args.train_sizes
    test = family.test if args.test_sizes is None else args.test_sizes

    def sizes(text: str) -> tuple[int | str, ...]:
        parts = [part for part in text.split(",") if part] or [""]
        return tuple(int(part) if part.isdigit() else part for part in parts)

    overrides = parse_overrides(args.set)
    config = GeneralizeConfig(
        env=args.env,
        train_sizes=sizes(train),
        train_seeds=parse_seed_range(args.train_seeds),
        test_sizes=sizes(test),
        test_seeds=parse_seed_range(args.test_seeds),
        methods=tuple(m for m in args.methods.split(",") if m),
        steps=args.steps,
        seed=args.seed,
        near=args.near,
        prl_gamma=args.prl_gamma,
        view_size=args.view_size,
        epsilon=args.epsilon,
        overrides=overrides,
        out=args.out,
        plot=None if args.no_plot else args.plot,
        command=(
            f"{prog} --env {args.env} --steps {args.steps} --methods {args.methods} "
            f"--train-sizes '{train}' --train-seeds {args.train_seeds} "
            f"--test-sizes '{test}' --test-seeds {args.test_seeds} --seed {args.seed} "
            f"--near {args.near} --view-size {args.view_size} "
            + (f"--prl-gamma {args.prl_gamma} " if args.prl_gamma is not None else "")
            + f"--epsilon {args.epsilon}"
            + "".join(f" --set {item}" for item in args.set)
        ),
    )
    records = run_generalization(config)
    print(format_table(records))
    plot = config.plot.format(env=config.env) if config.plot else None
    print(f"wrote {config.out}" + (f" and {plot}" if plot else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
