"""Training throughput on Montezuma's RAM observation: each PRL lever next to flat DQN.

Every configuration trains the same DQN (same hyperparameters, one torch thread) for
``--steps`` steps, in turn, in one process, so the ratios compare like with like on a
shared, noisy machine: run it with nothing else on the CPU. The ratio is each
configuration's steps/s over plain SB3 DQN's on ALE's own RAM Box with ``MlpPolicy``
(``dqn-box``: the run a user would compare with; target 0.95). ``dqn`` is the same
flat DQN on the PRL env's Dict of one key, which separates the Dict path's cost. Each
configuration runs ``--repeats`` times, interleaved, and the median is kept; the
``paired`` ratio is the median of the ratios within each repeat, whose runs follow each
other, which a machine whose speed drifts between repeats moves less.
``prl-eps+nstep+ddqn+polyak`` has the algorithmic levers of zoo_configs/prl_dqn.yml (ε
per subgoal, 3-step returns, Double DQN targets, Polyak target updates; the shared
settings below otherwise), ``prl-eps+nstep+ddqn`` the same with DQN's target copies;
``+polyak16`` averages about as fast (tau 0.02) at every fourth gradient step.
``+fused`` gives Adam torch's fused kernel (``optimizer_kwargs={"fused": True}``, an
opt-in of ``policy_kwargs``): the same update to float rounding in a few calls instead
of a dozen per weight tensor; ``dqn-box+fused`` is plain DQN with it, so that the
levers' own cost is measured apart from the optimizer's.
``+subproc2`` runs it on two envs in a ``SubprocVecEnv``, one process each, with two
gradient steps per rollout so that updates per transition stay the same: it needs two
free cores.

Whole-run ratios swing by several percent from one run to the next, more than a cheap
lever costs. So each DQN configuration's per-step bookkeeping, its ``_on_step`` (the
target update and the ε schedule: the part Polyak updates change), is also timed alone,
``--calls`` times on a trained model, in microseconds per environment step.

A gradient step is timed alone too (each one minibatch sample and one update, on the
first trained model of each configuration), and the minibatch sample within it, in
``--rounds`` rounds of ``--calls`` // 100 steps, interleaved over the configurations,
the median kept: the levers that change the update (Double DQN's second forward pass,
n-step returns' Dict sampling, the goals in the network's input) show there, apart from
the environment's side.

``--profile N`` runs each configuration once more for N steps under cProfile and
records where its time goes: the environment's step (emulator, detector, planner,
wrappers), the replay buffer's add and sample, the gradient step, the target update,
the action choice and the deep copies of infos and observations that SB3 makes. The
parts nest (a sample is inside the gradient step), so they do not sum to the whole.

    python benchmarks/speed/bench_throughput.py

Writes benchmarks/results/throughput.json.
"""

from __future__ import annotations

import cProfile
import json
import pstats
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch
from gymnasium.wrappers import FilterObservation
from stable_baselines3 import DQN
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import SubprocVecEnv

from sb3_prl.common import contract as keys
from sb3_prl.envs.montezuma import make_montezuma_base_env, make_montezuma_env
from sb3_prl.learn.curriculum import SubgoalCurriculum
from sb3_prl.learn.dqn import PRLDQN

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import comma_list, parse_args

RESULTS = Path(__file__).resolve().parents[1] / "results"
CONFIGS = (
    "dqn-box",
    "dqn-box+fused",
    "dqn",
    "prl-dqn",
    "prl-eps",
    "prl-eps+nstep",
    "prl-eps+curriculum",
    "prl-eps+curriculum+nstep",
    "prl-eps+nstep+ddqn",
    "prl-eps+nstep+ddqn+polyak",
    "prl-eps+nstep+ddqn+polyak16",
    "prl-eps+nstep+ddqn+polyak+fused",
    "prl-eps+nstep+ddqn+subproc2",
)


BASE = "dqn-box"  # the run a user compares with: SB3's DQN on ALE's own RAM Box


@dataclass
class Args:
    steps: int = 25_000  # training steps per configuration and repeat
    repeats: int = 3  # runs per configuration, interleaved; the median is kept
    configs: str = comma_list(",".join(CONFIGS), choices=CONFIGS)  # "dqn-box" sets the ratio
    out: str = str(RESULTS / "throughput.json")  # the JSON record
    calls: int = 20_000  # DQN._on_step calls timed per configuration (0: skip)
    profile: int = 0  # steps of one more run per configuration under cProfile (0: skip)
    rounds: int = 10  # interleaved rounds of --calls // 100 gradient steps timed alone (0: skip)


HYPER: dict[str, Any] = {
    "learning_rate": 1e-4,
    "buffer_size": 100_000,
    "learning_starts": 1_000,
    "batch_size": 64,
    "train_freq": 4,
    "target_update_interval": 2_000,
    "policy_kwargs": {"net_arch": [256, 256]},
    "seed": 0,
    "device": "cpu",
}


def prl_env(**kwargs: Any) -> gym.Env:
    return make_montezuma_env(scale_ram=True, max_subgoal_steps=200, **kwargs)


def build(config: str) -> tuple[Callable[[], Any], str]:
    """A factory of the model of one configuration, and what it means."""
    parts = set(config.split("+"))
    hyper = dict(HYPER)
    if "fused" in parts:  # Adam's fused kernel: the same update to float rounding
        hyper["policy_kwargs"] = {**HYPER["policy_kwargs"], "optimizer_kwargs": {"fused": True}}
    if config.startswith("dqn-box"):
        return (
            lambda: DQN("MlpPolicy", Monitor(make_montezuma_base_env(scale_ram=True)), **hyper),
            "plain SB3 DQN, MlpPolicy on ALE/MontezumaRevenge-v5's RAM Box, scaled to [0, 1]"
            + (", fused Adam" if "fused" in parts else ""),
        )
    if config == "dqn":
        return (
            lambda: DQN(
                "MultiInputPolicy",
                FilterObservation(
                    prl_env(reward_mode="extrinsic", end_on_subgoal=False), [keys.OBSERVATION]
                ),
                **hyper,
            ),
            "flat DQN, same RAM observation (Dict of one key)",
        )
    extra: dict[str, Any] = {}
    if "nstep" in parts:
        from sb3_prl.learn.buffers import DictNStepReplayBuffer

        extra = {
            "replay_buffer_class": DictNStepReplayBuffer,
            "replay_buffer_kwargs": {"n_steps": 3},
        }

    if "ddqn" in parts:
        extra["double_q"] = True
    if "polyak" in parts:  # a Polyak average at every gradient step
        extra.update(tau=0.005, target_update_interval=4)
    if "polyak16" in parts:  # about the same average, every fourth gradient step
        extra.update(tau=0.02, target_update_interval=16)

    def one_env() -> gym.Env:
        env: gym.Env = prl_env(max_game_steps=27_000)
        if "curriculum" in parts:
            env = SubgoalCurriculum(env, seed=0)
        return env

    def make() -> Any:
        env: Any = SubprocVecEnv([one_env, one_env]) if "subproc2" in parts else one_env()
        if "subproc2" in parts:
            extra["gradient_steps"] = 2  # the same updates per transition as one env
        if "prl-eps" in parts:
            return PRLDQN("MultiInputPolicy", env, subgoal_exploration={}, **{**hyper, **extra})
        return DQN("MultiInputPolicy", env, **{**hyper, **extra})

    return make, "PRL env, " + ", ".join(sorted(parts))


def on_step_us(model: Any, calls: int) -> float | None:
    """Microseconds of the model's ``_on_step`` (target update, ε schedule) per env step:
    SB3's for DQN, PRLDQN's own (the same target update in fewer calls) for PRLDQN."""
    if not isinstance(model, DQN) or calls <= 0:
        return None
    start = time.perf_counter()
    for _ in range(calls):
        model._on_step()
    return (time.perf_counter() - start) / calls * 1e6


def gradient_step_us(model: Any, calls: int) -> tuple[float | None, float | None]:
    """Microseconds of one gradient step (sample and update), and of its sample alone."""
    if not isinstance(model, DQN) or calls <= 0:
        return None, None
    start = time.perf_counter()
    model.train(gradient_steps=calls, batch_size=model.batch_size)
    step = (time.perf_counter() - start) / calls * 1e6
    assert model.replay_buffer is not None
    start = time.perf_counter()
    for _ in range(calls):
        model.replay_buffer.sample(model.batch_size, env=model._vec_normalize_env)
    return step, (time.perf_counter() - start) / calls * 1e6


PARTS: dict[str, tuple[tuple[str, str], ...]] = {
    # part: (path fragment, function name) of the functions whose cumulative time it is
    "env_step": (("vec_env/dummy_vec_env.py", "step_wait"), ("vec_env/base_vec_env.py", "step")),
    "buffer_add": (("buffers.py", "add"),),
    "buffer_sample": (("buffers.py", "sample"),),
    "train": (("dqn/dqn.py", "train"), ("sb3_prl/learn/dqn.py", "train")),
    "target_update": (
        ("common/utils.py", "polyak_update"),
        ("sb3_prl/learn/dqn.py", "_polyak_update"),
    ),
    "act": (("off_policy_algorithm.py", "_sample_action"),),
    "deepcopy": (("copy.py", "deepcopy"),),
}


def profile_parts(model: Any, steps: int) -> dict[str, float]:
    """Seconds of one ``learn(steps)`` under cProfile, in total and per part (PARTS).

    A part is the largest cumulative time of its functions, not their sum: an override
    that calls ``super()`` would otherwise count twice.
    """
    profiler = cProfile.Profile()
    profiler.enable()
    model.learn(steps)
    profiler.disable()
    stats: dict[Any, Any] = pstats.Stats(profiler).stats  # type: ignore[attr-defined]
    total = max(ct for (_, _, name), (_, _, _, ct, _) in stats.items() if name == "learn")
    parts = {"total": total}
    for part, functions in PARTS.items():
        parts[part] = max(
            (
                ct
                for (path, _, name), (_, _, _, ct, _) in stats.items()
                for fragment, function in functions
                if name == function and fragment in Path(path).as_posix()
            ),
            default=0.0,
        )
    return {part: round(seconds, 3) for part, seconds in parts.items()}


def main(args: Args) -> None:
    torch.set_num_threads(1)
    configs = args.configs.split(",")
    timings: dict[str, list[float]] = {c: [] for c in configs}
    bookkeeping: dict[str, float | None] = {}
    trained: dict[str, Any] = {}
    for _ in range(args.repeats):
        for config in configs:
            model = build(config)[0]()
            start = time.perf_counter()
            model.learn(args.steps)
            timings[config].append(args.steps / (time.perf_counter() - start))
            if len(timings[config]) == 1:
                bookkeeping[config] = on_step_us(model, args.calls)
                trained[config] = model  # its buffer serves the gradient steps below
            else:
                model.env.close()
    steps_us: dict[str, list[tuple[float, float]]] = {c: [] for c in configs}
    for _ in range(args.rounds):  # interleaved, as the whole runs: the machine drifts
        for config, model in trained.items():
            step, sample = gradient_step_us(model, args.calls // 100)
            if step is not None and sample is not None:
                steps_us[config].append((step, sample))
    updates = {
        config: (
            statistics.median(s for s, _ in rows) if rows else None,
            statistics.median(s for _, s in rows) if rows else None,
        )
        for config, rows in steps_us.items()
    }
    for model in trained.values():
        model.env.close()
    profiles: dict[str, dict[str, float]] = {}
    for config in configs if args.profile > 0 else ():
        model = build(config)[0]()
        profiles[config] = profile_parts(model, args.profile)
        model.env.close()
    base = statistics.median(timings[BASE]) if BASE in timings else None
    # Each repeat runs the configurations back to back: a ratio within one repeat sees
    # the machine as it was then, so their median is steadier than a ratio of medians.
    paired = {
        config: [rate / timings[BASE][i] for i, rate in enumerate(rates)] if BASE in timings else []
        for config, rates in timings.items()
    }
    records = []
    print(
        f"{'config':<32}{'steps/s':>9}{'ratio to ' + BASE:>18}{'paired':>8}{'_on_step us/step':>18}"
        f"{'gradient step us':>18}{'sample us':>11}"
    )
    for config in configs:
        rate = statistics.median(timings[config])
        ratio = rate / base if base else None
        records.append(
            {
                "config": config,
                "what": build(config)[1],
                "steps_per_s": round(rate, 1),
                "all_steps_per_s": [round(t, 1) for t in timings[config]],
                "ratio_to_dqn_box": None if ratio is None else round(ratio, 3),
                "paired_ratio_to_dqn_box": _round(
                    statistics.median(paired[config]) if paired[config] else None, 3
                ),
                "paired_ratios": [round(r, 3) for r in paired[config]],
                "on_step_us_per_step": _round(bookkeeping.get(config)),
                "on_step_share": _round(
                    None if bookkeeping.get(config) is None else bookkeeping[config] * rate / 1e6, 4
                ),
                "gradient_step_us": _round(updates.get(config, (None, None))[0]),
                "sample_us": _round(updates.get(config, (None, None))[1]),
                "profile_s": profiles.get(config),
            }
        )
        us = bookkeeping.get(config)
        step_us, sample_us = updates.get(config, (None, None))
        print(
            f"{config:<32}{rate:>9.0f}{ratio if ratio else float('nan'):>18.2f}"
            f"{statistics.median(paired[config]) if paired[config] else float('nan'):>8.2f}"
            f"{_or_nan(us):>18.1f}{_or_nan(step_us):>18.0f}{_or_nan(sample_us):>11.0f}"
        )
    if profiles:
        print(f"\nseconds of {args.profile} steps under cProfile (parts nest)")
        names = ["total", *PARTS]
        print(f"{'config':<32}" + "".join(f"{name:>14}" for name in names))
        for config, parts in profiles.items():
            print(f"{config:<32}" + "".join(f"{parts[name]:>14.2f}" for name in names))
    out = {
        "steps": args.steps,
        "profile_steps": args.profile,
        "repeats": args.repeats,
        "hyperparameters": {k: v for k, v in HYPER.items() if k != "policy_kwargs"},
        "records": records,
        "command": "python benchmarks/speed/bench_throughput.py " + " ".join(sys.argv[1:]),
    }
    Path(args.out).write_text(json.dumps(out, indent=2))
    print(f"wrote {args.out}")


def _or_nan(value: float | None) -> float:
    return float("nan") if value is None else value


def _round(value: float | None, digits: int = 1) -> float | None:
    return None if value is None else round(value, digits)


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
