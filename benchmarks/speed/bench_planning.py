"""How much planning costs: replan latency by path, and the wrapper's overhead per step.

Replan paths, on every bundled domain (and larger key-door grids), from states reached by
random symbolic walks from the problem's initial state:

- advanced: the observed state is the one the plan predicted (no search);
- cache hit: a deviation into a state planned from before;
- pyperplan: an uncached in-process search on the task grounded once;
- fast-downward: a subprocess per replan with a problem file written for the state,
  the way the paper plans.

The wrapper's overhead is measured side by side with the raw key-door env, random
actions, interleaved repeats; the ratio is what to compare across machines.

Run: ``python benchmarks/speed/bench_planning.py`` (writes benchmarks/results/planning.json).
"""

from __future__ import annotations

import json
import platform
import random
import statistics
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from sb3_prl import bundled_domains, domain_files
from sb3_prl.core.wrapper import PlannerGuidedWrapper
from sb3_prl.envs.keydoor import KeyDoorEnv, keydoor_atoms, keydoor_problem_file
from sb3_prl.planning import (
    FastDownwardPlanner,
    GroundedTask,
    PlannerNotFoundError,
    PlanTracker,
    PyperplanPlanner,
    State,
)

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import parse_args

RESULTS = Path(__file__).resolve().parents[1] / "results"


@dataclass
class Args:
    states: int = 30  # sampled states per domain
    fd_calls: int = 10  # Fast Downward calls per domain (each is a subprocess)
    steps: int = 20_000  # env steps per overhead repeat
    repeats: int = 5  # overhead runs, raw and wrapped interleaved; the median is kept
    seed: int = 0  # of the random walks and the random actions
    out: str = str(RESULTS / "planning.json")  # the JSON record


def sample_states(task: GroundedTask, n: int, rng: random.Random) -> list[State]:
    """Distinct states from random walks over the grounded actions, goal states excluded."""
    states: list[State] = []
    seen: set[State] = set()
    for _ in range(50 * n):
        state = task.default_state
        for _ in range(rng.randint(0, 12)):
            applicable = [a for a in task.actions if a.applicable(state)]
            if not applicable:
                break
            state = rng.choice(applicable).apply(state)
        if state not in seen and not task.goal_reached(state):
            seen.add(state)
            states.append(state)
        if len(states) == n:
            break
    return states


def median_us(samples: list[float]) -> float:
    return statistics.median(samples) * 1e6


def bench_replans(name: str, task: GroundedTask, args: Args, rng: random.Random) -> dict:
    states = sample_states(task, args.states, rng)
    planner = PyperplanPlanner()
    searched, advanced, cached = [], [], []
    tracker = PlanTracker(task, planner, cache_size=4096)
    for state in states:
        tracker.reset()
        start = time.perf_counter()
        tracker.update(state)  # uncached: a search
        searched.append(time.perf_counter() - start)
        if tracker.plan is None or tracker.predicted_next_state is None:
            continue
        predicted = tracker.predicted_next_state
        start = time.perf_counter()
        tracker.update(predicted)
        advanced.append(time.perf_counter() - start)
        tracker.reset()
        start = time.perf_counter()
        tracker.update(state)  # planned before: a cache hit
        cached.append(time.perf_counter() - start)
    row = {
        "domain": name,
        "facts": len(task.facts),
        "actions": len(task.actions),
        "states": len(states),
        "advanced_us": median_us(advanced),
        "cache_hit_us": median_us(cached),
        "pyperplan_us": median_us(searched),
        "fast_downward_us": None,
        "fd_over_pyperplan": None,
    }
    try:
        fd = FastDownwardPlanner()
    except PlannerNotFoundError:
        return row
    fd_times = []
    for state in states[: args.fd_calls]:
        start = time.perf_counter()
        plan = fd.solve(task, state)
        fd_times.append(time.perf_counter() - start)
        ours = planner.solve(task, state)
        assert (plan is None) == (ours is None) and (plan is None or plan.cost == ours.cost)
    row["fast_downward_us"] = median_us(fd_times)
    row["fd_over_pyperplan"] = row["fast_downward_us"] / row["pyperplan_us"]
    return row


def steps_per_second(env, steps: int, seed: int) -> float:  # type: ignore[no-untyped-def]
    env.reset(seed=seed)
    env.action_space.seed(seed)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def bench_overhead(args: Args) -> dict:
    domain, problem = domain_files("keydoor")
    raw = KeyDoorEnv()
    wrapped = PlannerGuidedWrapper(KeyDoorEnv(), domain, problem, keydoor_atoms)
    raw_sps, wrapped_sps = [], []
    for repeat in range(args.repeats):  # interleaved, so drift hits both alike
        raw_sps.append(steps_per_second(raw, args.steps, args.seed + repeat))
        wrapped_sps.append(steps_per_second(wrapped, args.steps, args.seed + repeat))
    raw_us = 1e6 / statistics.median(raw_sps)
    wrapped_us = 1e6 / statistics.median(wrapped_sps)
    return {
        "env": "sb3_prl/KeyDoor-v0 (7x7), random actions",
        "raw_us_per_step": raw_us,
        "wrapped_us_per_step": wrapped_us,
        "overhead_us_per_step": wrapped_us - raw_us,
        "speed_ratio": statistics.median(wrapped_sps) / statistics.median(raw_sps),
        "searches": wrapped.tracker.searches,
        "cache_hits": wrapped.tracker.cache_hits,
    }


def main(args: Args) -> None:
    rng = random.Random(args.seed)
    tasks = {name: GroundedTask(*domain_files(name)) for name in bundled_domains()}
    for size in (11, 15):
        tasks[f"keydoor-{size}"] = GroundedTask(
            domain_files("keydoor")[0], keydoor_problem_file(size)
        )
    rows = [bench_replans(name, task, args, rng) for name, task in tasks.items()]
    overhead = bench_overhead(args)

    print(
        f"{'domain':<22}{'facts':>6}{'acts':>6}{'advanced':>11}{'cache hit':>11}"
        f"{'pyperplan':>12}{'fast-dw':>12}{'FD/pyp':>8}"
    )
    for r in rows:
        fd = f"{r['fast_downward_us'] / 1000:9.1f} ms" if r["fast_downward_us"] else "   missing"
        ratio = f"{r['fd_over_pyperplan']:7.0f}x" if r["fd_over_pyperplan"] else "      -"
        print(
            f"{r['domain']:<22}{r['facts']:>6}{r['actions']:>6}{r['advanced_us']:8.1f} us"
            f"{r['cache_hit_us']:8.1f} us{r['pyperplan_us'] / 1000:9.2f} ms{fd}{ratio}"
        )
    print(
        f"\nwrapper overhead on {overhead['env']}: raw {overhead['raw_us_per_step']:.1f} us, "
        f"wrapped {overhead['wrapped_us_per_step']:.1f} us per step -> "
        f"+{overhead['overhead_us_per_step']:.1f} us (speed ratio {overhead['speed_ratio']:.2f})"
    )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    record = {
        "command": "python benchmarks/speed/bench_planning.py " + " ".join(sys.argv[1:]),
        "args": {k: v for k, v in asdict(args).items() if k != "out"},
        "python": platform.python_version(),
        "machine": platform.machine(),
        "replans": rows,
        "overhead": overhead,
        "targets": {
            "overhead_us_per_step_max": 50,
            "fd_over_pyperplan_min": 20,
            "overhead_met": overhead["overhead_us_per_step"] <= 50,
            "fd_ratio_met": all(
                r["fd_over_pyperplan"] is None or r["fd_over_pyperplan"] >= 20 for r in rows
            ),
        },
    }
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps(record, indent=2))
    tmp.replace(out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
