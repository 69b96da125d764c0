"""Why greedy policies fail on unseen DoorKey layouts: every failed game, classified.

MiniGrid is deterministic and so is a greedy policy. The wrapper's observation is a
function of the grid state (the agent's cell, heading, what it carries, the door) and
the subgoal, so the first time that pair repeats in a game the agent is in a cycle it
cannot leave but by a subgoal's step limit, after which the replan asks for the same
subgoal from a state it has already looped in. (A cycle may span attempts: turning to
face the key ends one, turning away ends the next.) This
script trains PRL-DQN the way benchmarks/minigrid/generalize.py does (or loads a saved model),
plays the test layouts greedily and reports, per failed game:

- ``loop``: a state repeated; the cycle's actions (``left,right``:
  the agent turns back and forth; ``forward``: it walks into a wall, or a closed door)
  and the subgoal it was trying;
- ``no-loop``: the game ended (its step limit) without a repeated state: the agent
  wandered.

The games are played by the package's game loop, :func:`sb3_prl.core.evaluation.evaluate_games`;
the loop finder is the policy it plays, which watches every state it acts in.

    python benchmarks/investigations/doorkey_loops.py --seed 0 --steps 150000 --size 8

Writes benchmarks/results/doorkey_loops.json (one record per training seed and test
size) and prints a table of cycle kinds.
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import gymnasium as gym
import torch
from minigrid.minigrid_env import MiniGridEnv
from stable_baselines3 import DQN

from sb3_prl.common.contract import Predictor
from sb3_prl.core.evaluation import evaluate_games
from sb3_prl.core.wrapper import find_prl_wrapper
from sb3_prl.envs.minigrid_base import LEFT, RIGHT
from sb3_prl.studies.generalize_methods import train_method
from sb3_prl.studies.generalize_setup import (
    GeneralizeConfig,
    method_gamma,
    observation_name,
    prl_env,
)

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import parse_args

ACTION_NAMES = ("left", "right", "forward", "pickup", "drop", "toggle", "done")


@dataclass
class Args:
    seed: int = 0  # training seed
    steps: int = 150_000  # agent steps of training
    size: int = 8  # test DoorKey size
    near: int = 3  # the observation's one-hot window
    gamma: float | None = None  # PRL-DQN's gamma (None: the study's, 0.95)
    view_size: int = 7  # MiniGrid's agent_view_size
    test_seeds: str = "1000-1099"  # the test layouts' seeds, first-last inclusive
    model: str | None = None  # a saved PRL-DQN zip instead of training
    save: str | None = None  # save the trained model here
    out: str = "benchmarks/results/doorkey_loops.json"  # records, one per seed and test set


def grid_state(env: Any) -> tuple[Any, ...]:
    """What the observation is a function of: cell, heading, carried object, door."""
    base = cast(MiniGridEnv, env.unwrapped)
    carrying = None if base.carrying is None else base.carrying.type
    doors = tuple(
        (obj.is_locked, obj.is_open)
        for obj in base.grid.grid
        if obj is not None and obj.type == "door"
    )
    return (tuple(int(v) for v in base.agent_pos), int(base.agent_dir), carrying, doors)


def cycle_kind(actions: list[int]) -> str:
    """A cycle's actions as a sorted name pattern: ``left,right``, ``forward``, ..."""
    turns_only = all(a in (LEFT, RIGHT) for a in actions)
    if turns_only and len(set(actions)) == 1 and len(actions) == 4:
        return "spin"
    return ",".join(ACTION_NAMES[a] for a in sorted(set(actions)))


class LoopFinder:
    """A model's greedy policy that notes the first state of a game it acts in twice.

    A state is the grid state (:func:`grid_state`) and the subgoal being tried. The
    loop is only noted; the game goes on to its own end (its step limit, as a rule).
    One finder watches one game.
    """

    def __init__(self, model: Predictor, env: gym.Env) -> None:
        prl = find_prl_wrapper(env)
        assert prl is not None
        self.model, self.env, self.prl = model, env, prl
        self.seen: dict[tuple[Any, ...], int] = {}  # a state -> the step it was last met
        self.actions: list[int] = []
        self.loop: dict[str, Any] | None = None

    def predict(self, observation: Any, deterministic: bool = True) -> tuple[int, None]:
        subgoal = self.prl.subgoal.name
        state = (*grid_state(self.env), subgoal)
        action = int(self.model.predict(observation, deterministic=True)[0])
        step = len(self.actions)
        if self.loop is None and state in self.seen:
            cycle = self.actions[self.seen[state] :]
            self.loop = {
                "step": step,
                "subgoal": subgoal,
                "cycle": cycle_kind(cycle),
                "length": len(cycle),
            }
        self.seen[state] = step  # where the cycle would begin in this attempt
        self.actions.append(action)
        return action, None


def play(model: Predictor, env: gym.Env, seed: int) -> dict[str, Any]:
    """One greedy game from layout ``seed``: success, and the first loop if any."""
    finder = LoopFinder(model, env)
    game = evaluate_games(finder, env, n_games=1, seed=seed)
    return {"seed": seed, "success": game.successes[0], "loop": finder.loop}


def portable_args(argv: list[str]) -> list[str]:
    """The arguments with file paths cut to their names: a record names no machine."""
    return [Path(a).name if "/" in a else a for a in argv]


def main(args: Args) -> None:
    torch.set_num_threads(1)
    config = GeneralizeConfig(
        methods=("prl-dqn",),
        steps=args.steps,
        seed=args.seed,
        near=args.near,
        prl_gamma=args.gamma,
        view_size=args.view_size,
    )
    if args.model:
        model = DQN.load(args.model, device="cpu")
    else:
        model, _ = train_method("prl-dqn", config)
        if args.save:
            model.save(args.save)
    first, _, last = args.test_seeds.partition("-")
    seeds = range(int(first), int(last or first) + 1)
    env = prl_env(args.size, config, None)
    games = [play(model, env, s) for s in seeds]
    failed = [g for g in games if not g["success"]]
    kinds = Counter(g["loop"]["cycle"] if g["loop"] else "no-loop" for g in failed)
    subgoals = Counter(g["loop"]["subgoal"] for g in failed if g["loop"])
    record = {
        "seed": args.seed,
        "steps": args.steps,
        "observation": observation_name(args.near, args.view_size),
        "gamma": method_gamma("prl-dqn", config),
        "test_set": f"DoorKey-{args.size}x{args.size} seeds {args.test_seeds}",
        "greedy_success_rate": 1 - len(failed) / len(games),
        "failed": len(failed),
        "cycle_kinds": dict(kinds.most_common()),
        "loop_subgoals": dict(subgoals.most_common()),
        "games": games,
        "command": "python benchmarks/investigations/doorkey_loops.py "
        + " ".join(portable_args(sys.argv[1:])),
    }
    out = Path(args.out)
    records = json.loads(out.read_text()) if out.exists() else []

    def key(r: dict[str, Any]) -> tuple[Any, ...]:
        observation = r.get("observation")
        return (r["seed"], r["test_set"], observation, r["steps"], r.get("gamma", 0.95))

    records = [r for r in records if key(r) != key(record)]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps([*records, record], indent=2) + "\n", encoding="utf-8")
    print(f"greedy success {record['greedy_success_rate']:.0%}; failed {len(failed)}")
    for kind, n in kinds.most_common():
        print(f"  {kind:<24}{n:>4}")
    for subgoal, n in subgoals.most_common():
        print(f"  {subgoal:<40}{n:>4}")


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
