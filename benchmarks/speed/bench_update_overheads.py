"""What one gradient step of the Montezuma recipe spends around the arithmetic, part by part.

Two measurements, each alone on one torch thread, interleaved rounds, the median kept:

- **Mode switches and the clipped weights.** SB3's path switches the policy to train
  mode, lists ``policy.parameters()`` for gradient clipping and, at the next greedy
  action, switches back to eval mode; PRLDQN sets the same flags on modules listed once
  and clips over weights listed once. Both timed on one trained model (the recipe's
  levers of bench_throughput.py, ``prl-eps+nstep+ddqn+polyak``), per gradient step.
- **The replay sample and the stored transition.** The recipe's 3-step Dict sample
  with ``DictNStepReplayBuffer``'s slot gather (``np.take``) against NumPy's two-array
  indexing, which SB3's n-step code asks for (per gradient step); and PRLDQN's
  ``_store_transition`` (a Dict observation copied array by array) against SB3's
  (``deepcopy``), per env step. Both on the same trained model's buffer, filled to
  its 100,000 transitions with copies of the ones it holds.
- **Adam's implementations** on the recipe's Q-network (172 inputs, 256, 256, 18
  actions), one step after a batch of 64: torch's default on CPU (a loop over the
  tensors), ``foreach=True`` and ``fused=True``; and whether each ends on the default's
  weights to the bit after ``--adam-steps`` steps (only bit-identical variants can
  replace the default without new seeds).

    python benchmarks/speed/bench_update_overheads.py

Writes benchmarks/results/update_overheads.json.
"""

from __future__ import annotations

import copy
import json
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from bench_throughput import build  # run as a script, this folder is on sys.path
from stable_baselines3 import DQN

from sb3_prl.learn import buffers

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import parse_args

RESULTS = Path(__file__).resolve().parents[1] / "results"


@dataclass
class Args:
    rounds: int = 15  # interleaved rounds per measurement; the median is kept
    calls: int = 2_000  # calls per round of the mode-switch timing
    adam_steps: int = 300  # optimizer steps per Adam variant (timing and bit check)
    out: str = str(RESULTS / "update_overheads.json")  # the JSON record


def median_us(parts: dict[str, Callable[[], Any]], rounds: int, calls: int) -> dict[str, float]:
    """Microseconds a call of each part, interleaved over ``rounds``, the median."""
    times: dict[str, list[float]] = {name: [] for name in parts}
    for _ in range(rounds):
        for name, part in parts.items():
            start = time.perf_counter()
            for _ in range(calls):
                part()
            times[name].append((time.perf_counter() - start) / calls * 1e6)
    return {name: round(statistics.median(t), 2) for name, t in times.items()}


def mode_switches(args: Args) -> dict[str, float]:
    model = build("prl-eps+nstep+ddqn+polyak")[0]()
    model.learn(1_500)

    def sb3s() -> None:
        model.policy.set_training_mode(True)
        list(model.policy.parameters())
        model.policy.set_training_mode(False)

    def prldqns() -> None:
        model._set_training_mode(True)
        _ = model._listed().policy_weights  # what train() reads for clipping
        model._set_training_mode(False)

    result = median_us({"sb3": sb3s, "prldqn": prldqns}, args.rounds, args.calls)
    model.env.close()
    return result


def replay_paths(args: Args) -> dict[str, dict[str, float]]:
    model = build("prl-eps+nstep+ddqn+polyak")[0]()
    model.learn(3_000)
    buffer = model.replay_buffer
    # A training run's buffer is full (200k transitions in the recipe): random reads then
    # miss the cache, which a 3,000-transition one hides. Fill it with copies of the rows.
    filled = buffer.pos
    for arrays in (buffer.observations, buffer.next_observations):
        for array in arrays.values():
            array[filled:] = np.resize(array[:filled], array[filled:].shape)
    for array in (buffer.actions, buffer.rewards, buffer.dones, buffer.timeouts):
        array[filled:] = np.resize(array[:filled], array[filled:].shape)
    buffer.pos, buffer.full = 0, True

    def numpys_indexing(rows: Any, index: Any) -> dict[str, Any]:
        return {key: array[index] for key, array in rows.arrays.items()}

    take = buffers._Rows.__getitem__

    def sample_numpy() -> None:
        buffers._Rows.__getitem__ = numpys_indexing  # type: ignore[method-assign]
        buffer.sample(model.batch_size)

    def sample_take() -> None:
        buffers._Rows.__getitem__ = take  # type: ignore[method-assign]
        buffer.sample(model.batch_size)

    step = model.env.step(model.predict(model._last_obs)[0])
    new_obs, rewards, dones, infos = step
    action = np.asarray(model.predict(model._last_obs)[0])

    def store_sb3() -> None:
        DQN._store_transition(model, buffer, action, new_obs, rewards, dones, infos)

    def store_prldqn() -> None:
        model._store_transition(buffer, action, new_obs, rewards, dones, infos)

    calls = max(args.calls // 4, 1)
    try:
        sample = median_us({"sb3": sample_numpy, "prldqn": sample_take}, args.rounds, calls)
    finally:
        buffers._Rows.__getitem__ = take  # type: ignore[method-assign]
    store = median_us({"sb3": store_sb3, "prldqn": store_prldqn}, args.rounds, calls)
    model.env.close()
    return {"sample_us_per_gradient_step": sample, "store_us_per_env_step": store}


def adam_variants(args: Args) -> dict[str, dict[str, Any]]:
    torch.manual_seed(0)
    layers = [torch.nn.Linear(172, 256), torch.nn.ReLU(), torch.nn.Linear(256, 256)]
    net = torch.nn.Sequential(*layers, torch.nn.ReLU(), torch.nn.Linear(256, 18))
    variants = {"default": {}, "foreach": {"foreach": True}, "fused": {"fused": True}}
    weights: dict[str, list[torch.Tensor]] = {}
    times: dict[str, list[float]] = {name: [] for name in variants}
    for _ in range(max(args.rounds // 5, 1)):
        for name, kwargs in variants.items():
            copy_ = copy.deepcopy(net)
            optimizer = torch.optim.Adam(copy_.parameters(), lr=2e-4, **kwargs)
            batches = torch.Generator().manual_seed(1)
            spent = 0.0
            for _ in range(args.adam_steps):
                loss = copy_(torch.randn(64, 172, generator=batches)).pow(2).mean()
                optimizer.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(copy_.parameters(), 10)
                start = time.perf_counter()
                optimizer.step()
                spent += time.perf_counter() - start
            times[name].append(spent / args.adam_steps * 1e6)
            weights[name] = [w.detach().clone() for w in copy_.parameters()]
    return {
        name: {
            "step_us": round(statistics.median(times[name]), 1),
            "same_weights_as_default": all(
                torch.equal(a, b) for a, b in zip(weights[name], weights["default"], strict=True)
            ),
        }
        for name in variants
    }


def main(args: Args) -> None:
    torch.set_num_threads(1)
    switches = mode_switches(args)
    replay = replay_paths(args)
    adam = adam_variants(args)
    print(f"{'per gradient step':<44}{'us':>8}")
    print(f"{'mode switches + listing, SB3':<44}{switches['sb3']:>8.1f}")
    print(f"{'mode switches + listing, PRLDQN':<44}{switches['prldqn']:>8.1f}")
    for part, label in (
        ("sample_us_per_gradient_step", "3-step Dict sample"),
        ("store_us_per_env_step", "stored transition (per env step)"),
    ):
        for who in ("sb3", "prldqn"):
            print(
                f"{label + ', ' + who.replace('sb3', 'SB3').replace('prldqn', 'PRLDQN'):<44}"
                f"{replay[part][who]:>8.1f}"
            )
    for name, row in adam.items():
        same = "same weights" if row["same_weights_as_default"] else "other weights"
        print(f"{'Adam ' + name + ' (' + same + ')':<44}{row['step_us']:>8.1f}")
    record = {
        "command": "python benchmarks/speed/bench_update_overheads.py " + " ".join(sys.argv[1:]),
        "mode_switches_us_per_gradient_step": switches,
        **replay,
        "adam_step_us": adam,
    }
    Path(args.out).write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
