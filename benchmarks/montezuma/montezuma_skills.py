"""Montezuma's Revenge, room 1, one skill at a time: which edges of the place graph are hard?

The plan from the start has 20 subgoals (``(move start-platform rope)`` first). This
harness trains each of them *alone*: a fresh SB3 DQN whose every episode is one attempt
at that subgoal from the same start (a snapshot of the game where the subgoal's attempt
begins on a known route), until its greedy policy succeeds in 90% of attempts or the
budget runs out. Next to it, a random policy's success from the same start: a skill a
random policy already solves half the time is cheap, one it never solves is where a
whole-game learner stalls. Whole games (benchmarks/montezuma/montezuma.py) mix all of this up.

Where the starts come from. tests/data/montezuma_path.json is a 320-step action path
that opens a door, deterministic only with sticky actions off; replayed through the PRL
env it begins an attempt at every subgoal but the last (the path takes the right door,
the plan the left one: a tie), so from the start of ``(move start-platform left-ledge)``
a short detour (:data:`LEFT_DOOR_DETOUR`) jumps onto the left ledge and walks to the left
door instead. Training and
evaluation must run with sticky actions on (``repeat_action_probability`` 0.25, as
benchmarks/montezuma/montezuma.py evaluates), so each env replays the route with ALE's sticky
actions switched off for the replay only, snapshots every attempt start, and switches
them back on with a seeded real reset (ALE applies the setting when it loads the ROM).
An ALE snapshot is the emulator without its random generator, so a restored attempt
replays the same start with fresh sticky-action draws: the attempts differ, as games do.
tests/test_montezuma_skills.py checks that the restored emulator is the replay's, byte
for byte, and that sticky actions are on after the switch. (An ALE state cloned in a
sticky-0 env also restores byte for byte into a separate sticky-0.25 env; but a PRL
snapshot holds its own env's plan tracker, so each env here makes its own starts.)

Read the numbers with two caveats. A start is where one route's attempt began, often
mid-motion (6 of the 20 in the air, skill 8 in the key jump's arc; skill 17 on the
ladder's last rungs): a skill's difficulty is from there, not from anywhere it could
begin. And ε anneals over 30% of ``--max-steps-per-skill``, so steps to 90% depend on
that budget: compare skills under one.

Output, rewritten after every skill (a crash loses nothing): ``--out`` (JSON, one
record per skill, with the command) and a CSV beside it. The full run, 19 skills::

    python benchmarks/montezuma/montezuma_skills.py --skills all

Random policy only (cheap, a few seconds a skill)::

    python benchmarks/montezuma/montezuma_skills.py --skills all --random-only \
        --out benchmarks/results/montezuma_skills_random.json
"""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback

from sb3_prl.common import contract as keys
from sb3_prl.common.contract import SubgoalOutcome, attempt_outcome
from sb3_prl.core.snapshots import PRLState
from sb3_prl.core.wrapper import PlannerGuidedWrapper, find_prl_wrapper
from sb3_prl.envs.montezuma import make_montezuma_env
from sb3_prl.learn.buffers import DictNStepReplayBuffer

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import comma_list, parse_args

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "benchmarks" / "results"
PATH_FILE = ROOT / "tests" / "data" / "montezuma_path.json"

UP, LEFT, LEFTFIRE = 2, 4, 12
SKILLS = 20  # subgoals of the plan from the game's start (tests/test_montezuma_skills.py)
DETOUR_FROM = "(move start-platform left-ledge)"
LEFT_DOOR_DETOUR: tuple[int, ...] = (UP,) * 15 + (LEFT,) * 2 + (LEFTFIRE,) + (LEFT,) * 8
"""From the start of :data:`DETOUR_FROM` on the path: finish the climb onto the start
platform, walk to x ~70 (a jump from x 77, where the path jumps right, falls short on the
left) and jump onto the left ledge (one subgoal), then walk to the left door (the next;
found by trying 0..7 steps left before the jump at sticky 0: only 2 and 3 land)."""


@dataclass
class Args:
    skills: str = comma_list("all", choices=("all", *map(str, range(SKILLS))))  # by plan index
    max_steps_per_skill: int = 200_000  # a skill's training budget in agent steps
    eval_freq: int = 5_000  # greedy attempts every this many training steps
    eval_attempts: int = 20  # greedy attempts per evaluation
    target: float = 0.9  # greedy success that ends a skill's training
    random_attempts: int = 200  # the random policy's attempts per skill
    random_only: bool = False  # measure the random policy only, train nothing
    seed: int = 0  # of the sticky actions, the random policy and the networks
    repeat_action_probability: float = 0.25  # sticky actions; ALE/MontezumaRevenge-v5's default
    frameskip: int = 4  # emulator frames per agent step
    max_subgoal_steps: int = 200  # agent steps an attempt may take
    learning_rate: float = 1e-4  # DQN's Adam
    buffer_size: int = 100_000  # transitions the replay buffer keeps
    learning_starts: int = 2_000  # agent steps of random play before learning
    batch_size: int = 64  # transitions per gradient step
    gamma: float = 0.99  # the discount
    train_freq: int = 4  # agent steps per gradient step
    target_update_interval: int = 2_000  # agent steps between target network updates
    exploration_fraction: float = 0.3  # of the skill's budget: ε anneals 1 -> final eps
    exploration_final_eps: float = 0.05  # the ε that schedule ends at
    timeout_terminates: bool = False  # a subgoal timeout is a failure, not a truncation
    n_steps: int = 1  # n-step returns (sb3_prl.learn.buffers.DictNStepReplayBuffer) when > 1
    out: str = str(RESULTS / "montezuma_skills.json")  # the JSON records (a CSV beside it)
    threads: int = 1  # torch threads: one is fastest for these small nets on 2 cores


@dataclass(frozen=True)
class SkillStart:
    """Where the attempt at one plan subgoal begins on the route."""

    index: int  # the subgoal's position in the plan from the start
    subgoal: str
    step: int  # route actions taken before this attempt began
    snapshot: PRLState
    ram: np.ndarray  # the emulator's RAM there, to check a restore against


def make_env(args: Args) -> gym.Env:
    """The PRL env of room 1, RAM observations for an MLP, sticky actions as configured.

    No game time limit (``max_game_steps``): every attempt here is a restore, the ALE's
    own frame limit is rewound with the emulator, and a limit counted since the real
    reset would end every attempt once the game had run 27,000 steps of restores.
    """
    return make_montezuma_env(
        ale_kwargs={
            "repeat_action_probability": args.repeat_action_probability,
            "frameskip": args.frameskip,
        },
        scale_ram=True,
        max_subgoal_steps=args.max_subgoal_steps,
        max_game_steps=None,
        timeout_terminates=args.timeout_terminates,
    )


def route_actions() -> tuple[int, list[int]]:
    """The stored path's seed and actions (the detour is taken during the replay)."""
    path = json.loads(PATH_FILE.read_text())
    return int(path["seed"]), [int(a) for a in path["actions"]]


def skill_starts(env: gym.Env, seed: int) -> list[SkillStart]:
    """Replay the route with sticky actions off, snapshot each attempt start, switch back.

    Returns one start per subgoal of the plan from the game's start, in plan order; the
    env is left at a fresh game seeded with ``seed``, sticky actions as it was built.
    """
    prl = find_prl_wrapper(env)
    assert prl is not None
    ale = env.unwrapped.ale  # type: ignore[attr-defined]
    sticky = ale.getFloat("repeat_action_probability")
    path_seed, actions = route_actions()
    ale.setFloat("repeat_action_probability", 0.0)
    try:
        _, info = env.reset(seed=path_seed)  # a seeded reset reloads the ROM: 0.0 applies
        plan = list(info[keys.PLAN])
        starts: list[SkillStart] = []
        queue, step = list(actions), 0
        while True:
            index = len(starts)
            subgoal = info[keys.SUBGOAL]
            if subgoal != plan[index]:
                raise RuntimeError(
                    f"the route's attempt {index} is {subgoal}, the plan's {plan[index]}"
                )
            starts.append(SkillStart(index, subgoal, step, prl.get_state(), _ram(env)))
            if len(starts) == len(plan):
                break
            if subgoal == DETOUR_FROM:
                queue = list(LEFT_DOOR_DETOUR)
            terminated = truncated = False
            while queue and not (terminated or truncated):
                _, _, terminated, truncated, info = env.step(queue.pop(0))
                step += 1
            if not (terminated or truncated):
                raise RuntimeError(f"the route ends inside attempt {index} ({subgoal})")
            _, info = env.reset()
    finally:
        ale.setFloat("repeat_action_probability", sticky)
    env.reset(seed=seed)  # reloads the ROM: sticky actions are back, the RNG seeded
    return starts


def _ram(env: gym.Env) -> np.ndarray:
    return env.unwrapped.ale.getRAM().copy()  # type: ignore[attr-defined]


class StartFrom(gym.Wrapper):
    """Every reset restores one skill's start: each episode is one attempt at that skill.

    A restore alone is enough after most attempts: a death ends the attempt (a deviation)
    long before the lives run out. Opening the door ends the PRL game (the planning goal),
    whose row Monitor then writes and after which it asks for a real reset, so that reset
    comes first there, and the restore after it. A seeded reset is a real one too, to
    seed the sticky actions.
    """

    def __init__(self, env: gym.Env, start: SkillStart) -> None:
        super().__init__(env)
        prl = find_prl_wrapper(env)
        assert prl is not None
        self.prl: PlannerGuidedWrapper = prl
        self.start = start
        self._game_over = False

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._game_over = keys.GAME_EPISODE in info
        return obs, float(reward), terminated, truncated, info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        if seed is not None or self._game_over:
            self.env.reset(seed=seed)
        self._game_over = False
        return self.prl.restore(self.start.snapshot)


@dataclass
class Attempts:
    """How a policy did over some attempts at a skill."""

    attempts: int
    success: float  # the fraction that reached the subgoal
    mean_success_steps: float | None  # steps of a successful attempt, on average


def run_attempts(env: gym.Env, act: Callable[[Any], Any], attempts: int) -> Attempts:
    """Play ``attempts`` attempts (episodes) of ``env`` choosing actions with ``act``."""
    steps_of_successes = []
    for _ in range(attempts):
        obs, _ = env.reset()
        while True:
            obs, _, terminated, truncated, info = env.step(act(obs))
            if terminated or truncated:
                if attempt_outcome(info) is SubgoalOutcome.ACHIEVED:
                    steps_of_successes.append(int(info[keys.SUBGOAL_STEPS]))
                break
    mean = float(np.mean(steps_of_successes)) if steps_of_successes else None
    return Attempts(attempts, len(steps_of_successes) / attempts, mean)


def random_success(env: gym.Env, start: SkillStart, attempts: int, seed: int) -> Attempts:
    """A uniform random policy's attempts from ``start``: seeded, so it is repeatable."""
    skill = StartFrom(env, start)
    skill.reset(seed=seed)  # seeds the sticky actions' RNG
    skill.action_space.seed(seed)
    return run_attempts(skill, lambda _: skill.action_space.sample(), attempts)


class GreedyUntil(BaseCallback):
    """Every ``eval_freq`` steps, greedy attempts from the start; stop at the target rate."""

    def __init__(self, eval_env: gym.Env, args: Args) -> None:
        super().__init__()
        self.eval_env, self.args = eval_env, args
        self.attempts = 0  # training attempts (episodes) so far
        self.curve: list[dict[str, float]] = []
        self.reached: dict[str, int] | None = None
        self.eval_s = 0.0

    def _on_step(self) -> bool:
        self.attempts += int(np.sum(self.locals["dones"]))
        if self.num_timesteps % self.args.eval_freq:
            return True
        began = time.perf_counter()
        greedy = run_attempts(
            self.eval_env,
            lambda obs: self.model.predict(obs, deterministic=True)[0],
            self.args.eval_attempts,
        )
        self.eval_s += time.perf_counter() - began
        self.curve.append({"step": self.num_timesteps, "greedy": greedy.success})
        print(f"    step {self.num_timesteps}: greedy {greedy.success:.0%}", flush=True)
        if greedy.success >= self.args.target:
            self.reached = {"steps": self.num_timesteps, "attempts": self.attempts}
            return False
        return True


def train_skill(
    start: SkillStart, eval_start: SkillStart, train_env: gym.Env, eval_env: gym.Env, args: Args
) -> dict[str, Any]:
    """Train a fresh DQN on one skill until greedy success reaches the target.

    ``start`` and ``eval_start`` are the same start, each snapshotted in its own env: a
    snapshot holds its env's plan tracker, so it is restored only into the env it came from.
    """
    replay: dict[str, Any] = {}
    if args.n_steps > 1:
        replay = {
            "replay_buffer_class": DictNStepReplayBuffer,
            "replay_buffer_kwargs": {"n_steps": args.n_steps, "gamma": args.gamma},
        }
    model = DQN(
        "MultiInputPolicy",
        StartFrom(train_env, start),
        **replay,
        learning_rate=args.learning_rate,
        buffer_size=args.buffer_size,
        learning_starts=args.learning_starts,
        batch_size=args.batch_size,
        gamma=args.gamma,
        train_freq=args.train_freq,
        target_update_interval=args.target_update_interval,
        exploration_fraction=args.exploration_fraction,
        exploration_final_eps=args.exploration_final_eps,
        policy_kwargs={"net_arch": [256, 256]},
        seed=args.seed + start.index,  # its own seed per skill: a rerun of one skill repeats
        device="cpu",
    )
    greedy = GreedyUntil(StartFrom(eval_env, eval_start), args)
    began = time.perf_counter()
    model.learn(args.max_steps_per_skill, callback=greedy)
    wall = time.perf_counter() - began
    train_s = wall - greedy.eval_s
    return {
        "steps_to_90": greedy.reached["steps"] if greedy.reached else None,
        "attempts_to_90": greedy.reached["attempts"] if greedy.reached else None,
        "best_greedy": max((p["greedy"] for p in greedy.curve), default=None),
        "steps": model.num_timesteps,
        "attempts": greedy.attempts,
        "greedy_curve": greedy.curve,
        "wall_s": round(wall, 1),
        "train_steps_per_s": round(model.num_timesteps / train_s, 1) if train_s else None,
    }


def write(records: list[dict[str, Any]], out: Path) -> None:
    """The JSON (every field) and a CSV of the flat fields, replaced atomically."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(records, indent=2))
    tmp.replace(out)
    columns = [k for k, v in records[0].items() if not isinstance(v, list | dict)]
    tmp = out.with_suffix(".csv.tmp")
    with tmp.open("w", newline="") as f:
        writer = csv.DictWriter(f, columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(records)
    tmp.replace(out.with_suffix(".csv"))


def print_row(r: dict[str, Any]) -> None:
    """One row of the table; a dash where nothing was measured (``--random-only``)."""

    def pct(x: float | None) -> str:
        return "-" if x is None else f"{x:.0%}"

    trained = r["steps"] is not None
    reached = r["steps_to_90"] is not None
    random_steps = r["random_mean_success_steps"]
    steps_to_90 = r["steps_to_90"] if reached else "not reached" if trained else "-"
    print(
        f"{r['index']:>3} {r['subgoal']:<44}{pct(r['random_success']):>8}"
        f"{'-' if random_steps is None else f'{random_steps:.0f}':>8}"
        f"{steps_to_90:>13}"
        f"{r['attempts_to_90'] if reached else '-':>9}{pct(r['best_greedy']):>8}"
        f"{r['steps'] if trained else '-':>9}",
        flush=True,
    )


def source_version() -> str:
    """The commit the numbers came from, ``+dirty`` if the tree had changes (sb3_prl's
    detectors decide what counts as reaching a place, so a result names its code)."""
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=ROOT,
            capture_output=True,
            text=True,
        ).stdout.strip()
    except OSError:
        return "unknown"
    return (commit or "unknown") + ("+dirty" if dirty else "")


def main(args: Args) -> list[dict[str, Any]]:
    torch.set_num_threads(args.threads)
    out = Path(args.out)
    train_env, eval_env = make_env(args), make_env(args)
    starts = skill_starts(train_env, args.seed)
    eval_starts = skill_starts(eval_env, 10_000 + args.seed)  # its own sticky-action stream
    wanted = args.skills.split(",")
    chosen = range(len(starts)) if "all" in wanted else [int(k) for k in wanted]
    command = "python benchmarks/montezuma/montezuma_skills.py " + " ".join(sys.argv[1:])
    version = source_version()
    records: list[dict[str, Any]] = []
    for k in chosen:
        start = starts[k]
        print(f"skill {k}: {start.subgoal} (route step {start.step})", flush=True)
        rnd = random_success(eval_env, eval_starts[k], args.random_attempts, args.seed)
        record: dict[str, Any] = {
            "index": k,
            "subgoal": start.subgoal,
            "route_step": start.step,
            "random_success": rnd.success,
            "random_attempts": rnd.attempts,
            "random_mean_success_steps": rnd.mean_success_steps,
            "steps_to_90": None,
            "attempts_to_90": None,
            "best_greedy": None,
            "steps": None,
        }
        if not args.random_only:
            eval_env.reset(seed=20_000 + args.seed + k)  # greedy attempts: their own stream
            record |= train_skill(start, eval_starts[k], train_env, eval_env, args)
        record |= {"settings": asdict(args), "source": version, "command": command}
        records.append(record)
        write(records, out)
        if not args.random_only:
            print_row(record)
    print(
        f"{'':>3} {'subgoal':<44}"
        f"{'random':>8}{'r.steps':>8}{'steps to 90':>13}{'attempts':>9}{'best':>8}{'steps':>9}"
    )
    for r in records:
        print_row(r)
    print(f"wrote {out} and {out.with_suffix('.csv')}")
    train_env.close()
    eval_env.close()
    return records


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
