"""Montezuma room 1, the PRL paper's Figure 4: a death after the key, then straight to a door.

The player takes the key, dies (a fatal fall off the left platform) and respawns on the
start platform still holding it. A fixed option hierarchy would walk the whole route
again; the planner replans from the respawned state and sends the player straight to a
door: ``(move start-platform left-ledge)``, ``(move left-ledge left-door)``,
``(open-door left-door)``.

This script builds that state in the emulator (the stored 400-point path up to the key,
then the fall, with sticky actions off), snapshots it, and plays a trained policy from it
``--games`` times (each game a real reset, then a restore of the snapshot; sticky actions
back on, so the games differ): how often a door opens, in how many steps, and with which
plan. Then the same policy plays the same number of whole games from real resets, for
comparison. Greedy, and at ε = 0.05. Every game is played by the package's game loop,
:func:`sb3_prl.core.evaluation.evaluate_games` (its ``start`` and ``epsilon``).

    python benchmarks/investigations/montezuma_respawn.py \
        --model benchmarks/results/montezuma/RUN_model.zip

Writes benchmarks/results/montezuma_respawn.json.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import DQN

from sb3_prl.common import contract as keys
from sb3_prl.core.evaluation import GameEvaluation, evaluate_games
from sb3_prl.core.snapshots import PRLState
from sb3_prl.core.wrapper import find_prl_wrapper
from sb3_prl.envs.montezuma import make_montezuma_env

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import parse_args

RESULTS = Path(__file__).resolve().parents[1] / "results"
PATH_FILE = Path(__file__).resolve().parents[2] / "tests" / "data" / "montezuma_path.json"
RIGHT = 3
STEPS_AFTER_KEY = 12  # route actions after the key's step: standing on the left platform


@dataclass
class Args:
    model: str = ""  # a trained PRL model's zip (benchmarks/montezuma/montezuma.py saves one)
    games: int = 100  # games per start and policy
    max_steps: int = 1_500  # a game that has not opened a door by then counts as failed
    eps: float = 0.05  # the ε of the noisy policy (a random action at that rate)
    repeat_action_probability: float = 0.25  # sticky actions while playing
    seed: int = 0  # of the sticky actions and the random actions
    out: str = str(RESULTS / "montezuma_respawn.json")  # the JSON record


def make_env(args: Args) -> gym.Env:
    """The PRL env of room 1; a game ends, failed, ``max_steps`` after its start."""
    return make_montezuma_env(
        ale_kwargs={"repeat_action_probability": args.repeat_action_probability},
        scale_ram=True,
        max_subgoal_steps=200,
        max_game_steps=args.max_steps,
    )


def respawn_with_key(env: gym.Env, seed: int) -> tuple[PRLState, list[str]]:
    """The game just after a death that followed the key: a snapshot there, and the plan
    from a fresh game's start.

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
        _, info = env.reset(seed=int(path["seed"]))
        start_plan = list(info[keys.PLAN])
        for action in actions:
            *_, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                _, info = env.reset()
                state = prl.source.state
                if "(has-key)" in state and "(alive)" in state and info["lives"] < 5:
                    return prl.get_state(), start_plan
        raise RuntimeError("the fall after the key did not end in a respawn with the key")
    finally:
        ale.setFloat("repeat_action_probability", sticky)
        env.reset(seed=seed)


def summary(games: GameEvaluation, plan: Sequence[str]) -> dict[str, Any]:
    """A block of games: door rate, steps to a door, the plan every game began with (one
    snapshot, or the one room's real reset, always plans the same)."""
    doors = [length for length, won in zip(games.lengths, games.successes, strict=True) if won]
    return {
        "games": games.n_games,
        "door_rate": games.success_rate,
        "mean_steps_to_door": float(np.mean(doors)) if doors else None,
        "plans": {" ".join(plan): games.n_games},
    }


def main(args: Args) -> dict[str, Any]:
    torch.set_num_threads(1)
    if not args.model:
        raise SystemExit(
            "--model: a trained PRL model's zip (benchmarks/montezuma/montezuma.py saves one)"
        )
    env = make_env(args)
    model = DQN.load(args.model, device="cpu")
    snapshot, start_plan = respawn_with_key(env, args.seed)
    plan = list(snapshot.plan_names)
    results: dict[str, Any] = {"respawn_plan": plan}
    print(f"plan from the respawn with the key: {plan}")
    print(f"{'start':<10}{'policy':<10}{'games':>6}{'door':>7}{'steps to door':>15}")
    for start_name, start, first_plan in (
        ("respawn", snapshot, plan),
        ("reset", None, start_plan),
    ):
        for policy, eps in (("greedy", 0.0), (f"eps {args.eps}", args.eps)):
            games = evaluate_games(
                model,
                env,
                args.games,
                seed=None,  # one stream of sticky actions, seeded once by respawn_with_key
                start=start,
                epsilon=eps,
                epsilon_seed=args.seed,
            )
            record = summary(games, first_plan)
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
        "command": "python benchmarks/investigations/montezuma_respawn.py "
        + " ".join(sys.argv[1:]),
    }
    Path(args.out).write_text(json.dumps(out, indent=2))
    print(f"wrote {args.out}")
    return out


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
