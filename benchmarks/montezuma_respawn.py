"""Montezuma room 1, the PRL paper's Figure 4: a death after the key, then straight to a door.

The player takes the key, dies (a fatal fall off the left platform) and respawns on the
start platform still holding it. A fixed option hierarchy would walk the whole route
again; the planner replans from the respawned state and sends the player straight to a
door: ``(move start-platform left-ledge)``, ``(move left-ledge left-door)``,
``(open-door left-door)``.

This script builds that state in the emulator (the stored 400-point path up to the key,
then the fall, with sticky actions off), snapshots it, and plays a trained policy from it
``--games`` times (each a restore; sticky actions back on, so the attempts differ): how
often a door opens, in how many steps, and with which plan. Then the same policy plays
the same number of whole games from real resets, for comparison. Greedy, and at ε = 0.05.

    python benchmarks/montezuma_respawn.py --model benchmarks/results/montezuma/RUN_model.zip

Writes benchmarks/results/montezuma_respawn.json.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import DQN

from sb3_prl.envs.montezuma import make_montezuma_env
from sb3_prl.wrapper import PlannerGuidedWrapper, PRLState, find_prl_wrapper

RESULTS = Path(__file__).resolve().parent / "results"
PATH_FILE = Path(__file__).resolve().parents[1] / "tests" / "data" / "montezuma_path.json"
RIGHT = 3
STEPS_AFTER_KEY = 12  # route actions after the key's step: standing on the left platform


@dataclass
class Args:
    model: str = ""
    games: int = 100
    max_steps: int = 1_500  # a play that has not opened a door by then counts as failed
    eps: float = 0.05
    repeat_action_probability: float = 0.25
    seed: int = 0
    out: str = str(RESULTS / "montezuma_respawn.json")


def make_env(args: Args) -> gym.Env:
    return make_montezuma_env(
        ale_kwargs={"repeat_action_probability": args.repeat_action_probability},
        scale_ram=True,
        max_subgoal_steps=200,
    )


def respawn_with_key(env: gym.Env, seed: int) -> tuple[PRLState, list[str]]:
    """The game just after a death that followed the key: a snapshot and the plan there.

    Replays the stored path with sticky actions off (a seeded reset reloads the ROM with
    the new setting), walks off the left platform, and waits for the respawn; then puts
    the env's sticky actions back and leaves it at a fresh game.
    """
    prl = find_prl_wrapper(env)
    assert prl is not None
    ale = env.unwrapped.ale  # type: ignore[attr-defined]
    sticky = ale.getFloat("repeat_action_probability")
    path = json.loads(PATH_FILE.read_text())
    actions = path["actions"][: path["key_step"] + 1 + STEPS_AFTER_KEY] + [RIGHT] * 200
    ale.setFloat("repeat_action_probability", 0.0)
    try:
        env.reset(seed=int(path["seed"]))
        for action in actions:
            *_, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                _, info = env.reset()
                state = prl.state
                if "(has-key)" in state and "(alive)" in state and info["lives"] < 5:
                    return prl.get_state(), list(info["plan"])
        raise RuntimeError("the fall after the key did not end in a respawn with the key")
    finally:
        ale.setFloat("repeat_action_probability", sticky)
        env.reset(seed=seed)


def play(
    model: Any,
    env: gym.Env,
    prl: PlannerGuidedWrapper,
    start: PRLState | None,
    args: Args,
    eps: float,
    rng: np.random.Generator,
) -> dict[str, Any]:
    """One play until a door opens, the game ends or ``max_steps``: from a snapshot or a reset."""
    if start is None:
        obs, info = env.reset(options={"reset_game": True})
    else:
        obs, info = prl.restore(start)
    plan = tuple(info["plan"])
    for step in range(1, args.max_steps + 1):
        action, _ = model.predict(obs, deterministic=True)
        if rng.random() < eps:
            action = env.action_space.sample()
        obs, _, terminated, truncated, info = env.step(action)
        if "game_episode" in info:
            return {"door": bool(info["is_success"]), "steps": step, "plan": plan}
        if terminated or truncated:
            obs, info = env.reset()
    return {"door": False, "steps": args.max_steps, "plan": plan}


def summary(plays: list[dict[str, Any]]) -> dict[str, Any]:
    doors = [p["steps"] for p in plays if p["door"]]
    return {
        "games": len(plays),
        "door_rate": len(doors) / len(plays),
        "mean_steps_to_door": float(np.mean(doors)) if doors else None,
        "plans": {" ".join(plan): n for plan, n in Counter(p["plan"] for p in plays).items()},
    }


def main(args: Args) -> dict[str, Any]:
    torch.set_num_threads(1)
    if not args.model:
        raise SystemExit("--model: a trained PRL model's zip (benchmarks/montezuma.py saves one)")
    env = make_env(args)
    env.action_space.seed(args.seed)
    prl = find_prl_wrapper(env)
    assert prl is not None
    model = DQN.load(args.model, device="cpu")
    snapshot, plan = respawn_with_key(env, args.seed)
    rng = np.random.default_rng(args.seed)
    results: dict[str, Any] = {"respawn_plan": plan}
    print(f"plan from the respawn with the key: {plan}")
    print(f"{'start':<10}{'policy':<10}{'games':>6}{'door':>7}{'steps to door':>15}")
    for start_name, start in (("respawn", snapshot), ("reset", None)):
        for policy, eps in (("greedy", 0.0), (f"eps {args.eps}", args.eps)):
            plays = [play(model, env, prl, start, args, eps, rng) for _ in range(args.games)]
            record = summary(plays)
            results[f"{start_name}/{policy}"] = record
            steps = record["mean_steps_to_door"]
            print(
                f"{start_name:<10}{policy:<10}{record['games']:>6}{record['door_rate']:>7.0%}"
                f"{'-' if steps is None else f'{steps:.0f}':>15}"
            )
    env.close()
    out = {
        **results,
        "settings": {**asdict(args), "out": Path(args.out).name},
        "note": "respawn: restores of one snapshot (key held, 4 lives, just respawned on the "
        "start platform); reset: whole games from real resets; sticky actions on in both",
        "command": "python benchmarks/montezuma_respawn.py " + " ".join(sys.argv[1:]),
    }
    Path(args.out).write_text(json.dumps(out, indent=2))
    print(f"wrote {args.out}")
    return out


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for f in fields(Args):
        parser.add_argument(
            f"--{f.name.replace('_', '-')}", type=type(f.default), default=f.default
        )
    main(Args(**vars(parser.parse_args())))
