"""What each shortcut around SB3's per-step paths would save in a Montezuma run of PRLDQN.

PRLDQN calls SB3's own paths: ``policy.predict`` for greedy actions,
``policy.set_training_mode`` and ``policy.parameters()`` around each gradient step,
``polyak_update`` for the target network, ``DQN._store_transition`` (a ``deepcopy`` of
the new observation) and one forward pass per network for Double DQN's next values.
Each has a shorter path with the same numbers (an earlier PRLDQN had them all): the
Dict observation copied into tensors and sent straight to the Q-network, the modules'
``training`` flags written on modules listed once, one ``torch._foreach`` call per
operation over the weights, the observation copied array by array, and the next
features computed once for both networks. The greedy action's shortcut is timed three
ways: with the flags written as above; with SB3's ``set_training_mode(False)`` at each
call; and with it only where a gradient step has left train mode on (one call in
``train_freq``, simulated by setting the policy's flag), PRLDQN's. A shortcut is worth
its code only where it saves a noticeable share of a run, 2% or more of an env step.

So the recipe of zoo_configs/prl_dqn.yml trains on ``sb3_prl/MontezumaRevenge-PRL-v0``
(``learning_starts`` lowered so that gradient steps run from the start; one torch
thread), and in each of ``--rounds`` rounds: it trains ``--steps`` more steps (the
time per environment step of the whole run), then each part runs ``--calls`` times by
SB3's path and by the shortcut, in turn (A/B, A/B, ...). The medians over the rounds
are kept. A part's saving per environment step is its saving per call times its calls
per environment step (greedy actions: 1 - ε at the recipe's floor of 0.01, where
most of a 1M-step run's subgoals are; a stored transition: 1; the others: one
per gradient step or target update, 1 / ``train_freq`` and 1 / ``target_update_interval``).

    python benchmarks/speed/bench_prldqn_shortcuts.py

Writes benchmarks/results/prldqn_shortcuts.json.
"""

from __future__ import annotations

import copy
import json
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import DQN
from stable_baselines3.common.utils import polyak_update

import sb3_prl.envs  # noqa: F401  (registers the envs)
from sb3_prl.learn.dqn import PRLDQN
from sb3_prl.run.hyperparams import zoo_hyperparams

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import parse_args

RESULTS = Path(__file__).resolve().parents[1] / "results"
ENV_ID = "sb3_prl/MontezumaRevenge-PRL-v0"


@dataclass
class Args:
    rounds: int = 7  # interleaved rounds; the median of each measurement is kept
    steps: int = 1_000  # training steps per round (the whole-run time per env step)
    calls: int = 1_000  # calls of each part, by each path, per round
    warmup: int = 3_000  # training steps before the first round
    seed: int = 0  # the training seed
    out: str = str(RESULTS / "prldqn_shortcuts.json")  # the JSON record


def recipe(seed: int) -> PRLDQN:
    """zoo_configs/prl_dqn.yml's Montezuma recipe, gradient steps from step 1,000."""
    hyper = zoo_hyperparams(ENV_ID, "prl_dqn")
    env_kwargs = hyper.pop("env_kwargs", {})
    for key in ("n_timesteps", "policy"):
        hyper.pop(key, None)
    hyper["learning_starts"] = 1_000
    env = gym.make(ENV_ID, **env_kwargs)
    return PRLDQN("MultiInputPolicy", env, seed=seed, device="cpu", **hyper)


def plain_flag_modules(model: DQN) -> list[th.nn.Module]:
    """The modules whose flag ``policy.set_training_mode`` sets: the online network's
    and the policy's own (the target network stays in eval mode)."""
    return [*model.q_net.modules(), model.policy]


def parts(model: PRLDQN) -> dict[str, tuple[Callable[[], Any], Callable[[], Any], float]]:
    """Each part: SB3's path, the shortcut, and its calls per environment step."""
    policy, online, target = model.policy, model.q_net, model.q_net_target
    modules = plain_flag_modules(model)
    weights = list(policy.parameters())
    online_weights, target_weights = list(online.parameters()), list(target.parameters())
    obs = {key: np.array(value) for key, value in model._last_obs.items()}  # type: ignore[union-attr]
    batch = model.replay_buffer.sample(model.batch_size)  # type: ignore[union-attr]
    per_gradient_step = model.gradient_steps / model.train_freq.frequency
    floor = model.subgoal_exploration.final_eps if model.subgoal_exploration else 0.0
    per_target_update = 1 / max(model.target_update_interval // model.n_envs, 1)

    def set_flags(mode: bool) -> None:
        for module in modules:
            module.__dict__["training"] = mode

    def greedy_sb3() -> None:
        policy.predict(obs, deterministic=True)

    def greedy_cut() -> None:
        tensors = {key: th.as_tensor(np.array(value)) for key, value in obs.items()}
        set_flags(False)
        with th.no_grad():
            online(tensors).argmax(dim=1).numpy()

    def greedy_cut_sb3_mode() -> None:
        tensors = {key: th.as_tensor(np.array(value)) for key, value in obs.items()}
        policy.set_training_mode(False)
        with th.no_grad():
            online(tensors).argmax(dim=1).numpy()

    calls = iter(range(sys.maxsize))
    every = max(round(1 / per_gradient_step), 1)

    def greedy_prldqn() -> None:
        if next(calls) % every == 0:
            policy.training = True  # as a gradient step leaves it
        model.predict(obs, deterministic=True)

    def modes_sb3() -> None:  # train() switches to train mode and lists the weights to clip
        policy.set_training_mode(True)
        list(policy.parameters())  # (the switch back to eval mode is predict's)

    def modes_cut() -> None:
        set_flags(True)
        _ = weights

    def polyak_sb3() -> None:
        polyak_update(online.parameters(), target.parameters(), model.tau)
        polyak_update(model.batch_norm_stats, model.batch_norm_stats_target, 1.0)

    def polyak_cut() -> None:
        with th.no_grad():
            data = [weight.data for weight in target_weights]
            th._foreach_mul_(data, 1 - model.tau)
            th._foreach_add_(data, [weight.data for weight in online_weights], alpha=model.tau)

    def next_sb3() -> None:
        with th.no_grad():
            online(batch.next_observations), target(batch.next_observations)

    def next_cut() -> None:
        with th.no_grad():
            features = online.extract_features(batch.next_observations, online.features_extractor)
            online.q_net(features), target.q_net(features)

    stored = store_parts(model)
    return {
        "greedy, flags written": (greedy_sb3, greedy_cut, 1 - floor),
        "greedy, SB3's eval-mode switch each call": (greedy_sb3, greedy_cut_sb3_mode, 1 - floor),
        "greedy, eval switch after a gradient step": (greedy_sb3, greedy_prldqn, 1 - floor),
        "train/eval mode switches + weights to clip": (modes_sb3, modes_cut, per_gradient_step),
        "Polyak target update": (polyak_sb3, polyak_cut, per_target_update),
        "stored transition (deepcopy of the obs)": (*stored, 1.0),
        "Double DQN next values (two extractors)": (next_sb3, next_cut, per_gradient_step),
    }


def store_parts(model: PRLDQN) -> tuple[Callable[[], Any], Callable[[], Any]]:
    """SB3's ``_store_transition`` and the array-by-array copy, into a scratch buffer of
    the model's class (the run's own buffer and last observation are left as they are)."""
    buffer = copy.deepcopy(model.replay_buffer)
    last_obs, last_original = model._last_obs, model._last_original_obs
    action = np.zeros((1, 1), dtype=np.int64)
    new_obs = {key: np.array(value) for key, value in last_obs.items()}  # type: ignore[union-attr]
    rewards, dones = np.zeros(1, dtype=np.float32), np.zeros(1, dtype=bool)
    infos: list[dict[str, Any]] = [{}]

    def sb3() -> None:
        DQN._store_transition(model, buffer, action, new_obs, rewards, dones, infos)  # type: ignore[arg-type]
        model._last_obs, model._last_original_obs = last_obs, last_original

    def cut() -> None:
        next_obs = {key: value.copy() for key, value in new_obs.items()}
        for i, done in enumerate(dones):
            terminal = infos[i].get("terminal_observation")
            if done and terminal is not None:
                for key, value in next_obs.items():
                    value[i] = terminal[key]
        buffer.add(last_obs, next_obs, action, rewards, dones, infos)  # type: ignore[arg-type]

    return sb3, cut


def time_us(call: Callable[[], Any], calls: int) -> float:
    start = time.perf_counter()
    for _ in range(calls):
        call()
    return (time.perf_counter() - start) / calls * 1e6


def main(args: Args) -> None:
    th.set_num_threads(1)
    model = recipe(args.seed)
    model.learn(args.warmup)
    steps_us: list[float] = []
    times: dict[str, dict[str, list[float]]] = {}
    per_step: dict[str, float] = {}
    for _ in range(args.rounds):
        start = time.perf_counter()
        model.learn(args.steps, reset_num_timesteps=False)
        steps_us.append((time.perf_counter() - start) / args.steps * 1e6)
        for name, (sb3, cut, calls_per_step) in parts(model).items():
            row = times.setdefault(name, {"sb3": [], "shortcut": []})
            row["sb3"].append(time_us(sb3, args.calls))
            row["shortcut"].append(time_us(cut, args.calls))
            per_step[name] = calls_per_step
    step_us = statistics.median(steps_us)
    rows = []
    for name, row in times.items():
        sb3_us, cut_us = statistics.median(row["sb3"]), statistics.median(row["shortcut"])
        saved = (sb3_us - cut_us) * per_step[name]
        rows.append(
            {
                "part": name,
                "sb3_us_per_call": round(sb3_us, 1),
                "shortcut_us_per_call": round(cut_us, 1),
                "calls_per_env_step": round(per_step[name], 3),
                "saved_us_per_env_step": round(saved, 1),
                "share_of_env_step": round(saved / step_us, 4),
            }
        )
    print(f"a training step of the recipe: {step_us:.0f} us (median of {args.rounds} rounds)")
    print(f"{'part':<46}{'SB3 us':>8}{'cut us':>8}{'calls':>7}{'saved us':>10}{'share':>8}")
    for row in rows:
        print(
            f"{row['part']:<46}{row['sb3_us_per_call']:>8.1f}{row['shortcut_us_per_call']:>8.1f}"
            f"{row['calls_per_env_step']:>7.2f}{row['saved_us_per_env_step']:>10.1f}"
            f"{row['share_of_env_step']:>8.1%}"
        )
    record = {
        "command": "python benchmarks/speed/bench_prldqn_shortcuts.py " + " ".join(sys.argv[1:]),
        "settings": {**asdict(args), "out": _portable(args.out)},
        "machine": "shared: other processes ran on the same cores; the A/B pairs share each round",
        "torch_threads": th.get_num_threads(),
        "env_step_us": round(step_us, 1),
        "env_step_us_per_round": [round(value, 1) for value in steps_us],
        "parts": rows,
        "per_round_us": times,
    }
    Path(args.out).write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {args.out}")


def _portable(path: str | Path) -> str:
    """A path inside the checkout as a relative one, so the record names no machine."""
    resolved, root = Path(path).resolve(), RESULTS.parents[1]
    return str(resolved.relative_to(root)) if resolved.is_relative_to(root) else str(path)


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
