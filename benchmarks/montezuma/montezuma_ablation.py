"""Montezuma ablation: the best configuration, one lever removed per row, from run CSVs.

Each row reads the greedy evaluation curves (``<run>_eval.csv``, 10 greedy games from
real resets every 25k steps) that benchmarks/montezuma/montezuma.py writes as it trains, so a run
still going, or cut short, counts up to where it got. Per row: greedy door rate at 250k
and 500k steps (per seed), steps to the first evaluation at >= 90%, and the weakest skill
(greedy success per attempt in the final 100 games) where the run has finished.

    python benchmarks/montezuma/montezuma_ablation.py      # prints the table, writes the JSON

Writes benchmarks/results/montezuma_ablation.json. A row lists only the seeds run so
far; "-" is a point the run has not reached.
"""

from __future__ import annotations

import csv
import itertools
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import comma_list, parse_args

RESULTS = Path(__file__).resolve().parents[1] / "results"
RUN = "python benchmarks/montezuma/montezuma.py"
BEST = "--timeout-terminates --n-steps 3 --gamma 0.95"
# the standard-protocol recipe that prl_dqn.yml ships, less its eps floor
TARGETS = "--double-q --tau 0.005 --target-update-interval 4"
ROWS = [
    # (row, run name without the seed, the command of one seed)
    (
        "best (curriculum, eps per subgoal, terminal timeouts, 3-step, gamma 0.95, ledges)",
        "prl-eps+tt+nstep3+ledges+g95_curriculum",
        f"{RUN} --methods prl-eps --protocols curriculum {BEST} "
        "--variant tt+nstep3+ledges+g95 --steps 1000000 --seeds S",
    ),
    (
        "- curriculum (standard protocol, no restores)",
        "prl-eps+tt+nstep3+ledges+g95_standard",
        f"{RUN} --methods prl-eps --protocols standard {BEST} "
        "--variant tt+nstep3+ledges+g95 --steps 1000000 --seeds S",
    ),
    (
        "- curriculum, + Double DQN targets (a lever tried against the late dips)",
        "prl-eps+tt+nstep3+ledges+g95+ddqn_standard",
        f"{RUN} --methods prl-eps --protocols standard {BEST} "
        "--double-q --variant tt+nstep3+ledges+g95+ddqn --steps 1000000 --seeds S",
    ),
    (
        "- curriculum, + Double DQN, + Polyak targets (tau 0.005), + eps floor 0.01 per subgoal",
        "prl-eps+tt+nstep3+ledges+g95+ddqn+polyak+floor01_standard",
        f"{RUN} --methods prl-eps --protocols standard {BEST} {TARGETS} "
        "--exploration-final-eps 0.01 "
        "--variant tt+nstep3+ledges+g95+ddqn+polyak+floor01 --steps 1000000 --seeds S",
    ),
    (
        "the same, learning rate 2e-4 (1e-4 above): a lever for the Figure 5 measure",
        "prl-eps+tt+nstep3+ledges+g95+ddqn+polyak+floor01+lr2e-4_standard",
        f"{RUN} --methods prl-eps --protocols standard {BEST} {TARGETS} "
        "--exploration-final-eps 0.01 "
        "--learning-rate 0.0002 --variant tt+nstep3+ledges+g95+ddqn+polyak+floor01+lr2e-4 "
        "--steps 1000000 --seeds S",
    ),
    (
        "the same, learning rate lin_2e-4 (2e-4 decayed linearly to 0 over the run)",
        "prl-eps+tt+nstep3+ledges+g95+ddqn+polyak+floor01+lin2e-4_standard",
        f"{RUN} --methods prl-eps --protocols standard {BEST} {TARGETS} "
        "--exploration-final-eps 0.01 "
        "--learning-rate lin_2e-4 --variant tt+nstep3+ledges+g95+ddqn+polyak+floor01+lin2e-4 "
        "--steps 1000000 --seeds S",
    ),
    (
        "the same, learning rate lin_2e-4_1e-4_0.3 (2e-4 down to 1e-4 by 300k, then 1e-4)",
        "prl-eps+tt+nstep3+ledges+g95+ddqn+polyak+floor01+lin2to1e-4at300k_standard",
        f"{RUN} --methods prl-eps --protocols standard {BEST} {TARGETS} "
        "--exploration-final-eps 0.01 --learning-rate 2e-4 --learning-rate-decay 1e-4,0.3 "
        "--variant tt+nstep3+ledges+g95+ddqn+polyak+floor01+lin2to1e-4at300k "
        "--steps 1000000 --seeds S",
    ),
    (
        "the same, learning rate lin_2e-4_5e-5_0.5 (2e-4 down to 5e-5 by 500k, then 5e-5)",
        "prl-eps+tt+nstep3+ledges+g95+ddqn+polyak+floor01+lin2to5e-5at500k_standard",
        f"{RUN} --methods prl-eps --protocols standard {BEST} {TARGETS} "
        "--exploration-final-eps 0.01 --learning-rate 2e-4 --learning-rate-decay 5e-5,0.5 "
        "--variant tt+nstep3+ledges+g95+ddqn+polyak+floor01+lin2to5e-5at500k "
        "--steps 1000000 --seeds S",
    ),
    (
        "the same (decayed rate) with Adam's fused kernel (the same update to float rounding)",
        "prl-eps+tt+nstep3+ledges+g95+ddqn+polyak+floor01+lin2to1e-4at300k+fusedadam_standard",
        f"{RUN} --methods prl-eps --protocols standard {BEST} {TARGETS} "
        "--exploration-final-eps 0.01 --learning-rate 2e-4 --learning-rate-decay 1e-4,0.3 "
        "--fused-adam "
        "--variant tt+nstep3+ledges+g95+ddqn+polyak+floor01+lin2to1e-4at300k+fusedadam "
        "--steps 1000000 --seeds S",
    ),
    (
        "the same (decayed rate) with a replay buffer of 500k transitions (200k above)",
        "prl-eps+tt+nstep3+ledges+g95+ddqn+polyak+floor01+lin2to1e-4at300k+buf500k_standard",
        f"{RUN} --methods prl-eps --protocols standard {BEST} {TARGETS} "
        "--exploration-final-eps 0.01 --learning-rate 2e-4 --learning-rate-decay 1e-4,0.3 "
        "--buffer-size 500000 "
        "--variant tt+nstep3+ledges+g95+ddqn+polyak+floor01+lin2to1e-4at300k+buf500k "
        "--steps 1000000 --seeds S",
    ),
    (
        "the same, learning rate 2e-4 and eps floor 0 per subgoal (a mastered skill is greedy)",
        "prl-eps+tt+nstep3+ledges+g95+ddqn+polyak+floor0+lr2e-4_standard",
        f"{RUN} --methods prl-eps --protocols standard {BEST} {TARGETS} "
        "--exploration-final-eps 0.0 "
        "--learning-rate 0.0002 --variant tt+nstep3+ledges+g95+ddqn+polyak+floor0+lr2e-4 "
        "--steps 600000 --seeds S",
    ),
    (
        "the shipped recipe with W read from the screen (detector pixels; RAM observation)",
        "prl-eps+tt+nstep3+ledges+g95+ddqn+polyak+floor01+pxdet_standard",
        f"{RUN} --methods prl-eps --protocols standard {BEST} {TARGETS} "
        "--exploration-final-eps 0.01 "
        "--detector pixels --variant tt+nstep3+ledges+g95+ddqn+polyak+floor01+pxdet "
        "--steps 500000 --seeds S",
    ),
    (
        "the same, the pixel detector with its ladder-top fix (the row above had none)",
        "prl-eps+tt+nstep3+ledges+g95+ddqn+polyak+floor01+pxdet-ladderfix_standard",
        f"{RUN} --methods prl-eps --protocols standard {BEST} {TARGETS} "
        "--exploration-final-eps 0.01 "
        "--detector pixels --variant tt+nstep3+ledges+g95+ddqn+polyak+floor01+pxdet-ladderfix "
        "--steps 500000 --seeds S",
    ),
    (
        "prl_dqn.yml's recipe (the decayed rate) with W read from the screen (pixels; RAM obs)",
        "prl-eps+tt+nstep3+ledges+g95+ddqn+polyak+floor01+lin2to1e-4at300k+pxdet_standard",
        f"{RUN} --methods prl-eps --protocols standard {BEST} {TARGETS} "
        "--exploration-final-eps 0.01 --learning-rate 2e-4 --learning-rate-decay 1e-4,0.3 "
        "--detector pixels "
        "--variant tt+nstep3+ledges+g95+ddqn+polyak+floor01+lin2to1e-4at300k+pxdet "
        "--steps 1000000 --seeds S",
    ),
    (
        "the same, the pixel detector reading each step's first frame too (and the landing "
        "and walk rules)",
        "prl-eps+tt+nstep3+ledges+g95+ddqn+polyak+floor01+lin2to1e-4at300k+pxfirst_standard",
        f"{RUN} --methods prl-eps --protocols standard {BEST} {TARGETS} "
        "--exploration-final-eps 0.01 --learning-rate 2e-4 --learning-rate-decay 1e-4,0.3 "
        "--detector pixels "
        "--variant tt+nstep3+ledges+g95+ddqn+polyak+floor01+lin2to1e-4at300k+pxfirst "
        "--steps 1000000 --seeds S",
    ),
    # One lever removed from the standard-protocol configuration without Double DQN (no
    # restores; prl_dqn.yml now adds Double DQN, Polyak and the 0.01 floor), 500k steps.
    (
        "- curriculum - eps per subgoal (stock DQN's global schedule)",
        "prl-dqn+tt+nstep3+ledges+g95_standard",
        f"{RUN} --methods prl-dqn --protocols standard {BEST} "
        "--variant tt+nstep3+ledges+g95 --steps 500000 --seeds S",
    ),
    (
        "- curriculum - terminal timeouts (a timeout truncates)",
        "prl-eps+nstep3+ledges+g95_standard",
        f"{RUN} --methods prl-eps --protocols standard --n-steps 3 "
        "--gamma 0.95 --variant nstep3+ledges+g95 --steps 500000 --seeds S",
    ),
    (
        "- curriculum - n-step returns (1-step)",
        "prl-eps+tt+ledges+g95_standard",
        f"{RUN} --methods prl-eps --protocols standard "
        "--timeout-terminates --gamma 0.95 --variant tt+ledges+g95 --steps 500000 --seeds S",
    ),
    (
        "- curriculum - gamma 0.95 (gamma 0.99)",
        "prl-eps+tt+nstep3+ledges_standard",
        f"{RUN} --methods prl-eps --protocols standard "
        "--timeout-terminates --n-steps 3 --variant tt+nstep3+ledges --steps 500000 --seeds S",
    ),
    (
        "- gamma 0.95 (gamma 0.99)",
        "prl-eps+tt+nstep3+ledges_curriculum",
        f"{RUN} --methods prl-eps --protocols curriculum "
        "--timeout-terminates --n-steps 3 --variant tt+nstep3+ledges --seeds S",
    ),
]
ROWS += [  # the baselines, in the same harness, budget and evaluation
    (
        "baseline: h-DQN (learned meta-controller, same env, gamma 0.95)",
        "hdqn+tt+g95_standard",
        f"{RUN} --methods hdqn --protocols standard "
        "--timeout-terminates --gamma 0.95 --variant tt+g95 --steps 1000000 --seeds S",
    ),
    (
        "baseline: sorl-style (planner proposes, meta learns which, gamma 0.95)",
        "sorl-style+tt+g95_standard",
        f"{RUN} --methods sorl-style --protocols standard "
        "--timeout-terminates --gamma 0.95 --variant tt+g95 --steps 1000000 --seeds S",
    ),
    (
        "baseline: flat DQN, gamma 0.95 (extrinsic reward, RAM observation)",
        "dqn+g95_standard",
        f"{RUN} --methods dqn --protocols standard --gamma 0.95 "
        "--variant g95 --steps 1000000 --seeds S",
    ),
    (
        "baseline: PPO + RND novelty bonus (8 envs, RAM observation)",
        "ppo-rnd_standard",
        f"{RUN} --methods ppo-rnd --protocols standard --gamma 0.99 --steps 1000000 --seeds S",
    ),
]
NOT_RUN = [
    "- ledges (the old place graph): no switch brings the old graph back; its models "
    "no longer load with the bundled domain (20 atoms, now 22)",
]


@dataclass
class Args:
    out_dir: str = str(RESULTS / "montezuma")  # where montezuma.py wrote the runs
    seeds: str = comma_list("0,1,2,3,4,5,6,7,8,9,10,11", item=int)  # the seeds to look for


def _curve(path: Path) -> list[tuple[int, float]]:
    with path.open() as handle:
        return [(int(r["step"]), float(r["door_rate"])) for r in csv.DictReader(handle)]


def _at(curve: list[tuple[int, float]], step: int) -> float | None:
    return next((rate for s, rate in curve if s == step), None)


def stability(curve: list[tuple[int, float]]) -> tuple[int | None, float | None]:
    """Issue's test of a stable policy: the step of the third 10-game evaluation in a row
    at >= 90%, and the lowest evaluation after it (stable when that is >= 70%)."""
    run = 0
    for i, (step, rate) in enumerate(curve):
        run = run + 1 if rate >= 0.9 else 0
        if run == 3:
            after = [r for _, r in curve[i + 1 :]]
            return step, (min(after) if after else None)
    return None, None


def games_to_average(out: Path, name: str, seed: int, target: float = 400.0) -> int | None:
    """The paper's Figure 5 measure: the game at which the 100-game training average
    first reaches ``target``."""
    path = out / f"{name}_s{seed}_games.csv"
    if not path.is_file():
        return None
    with path.open() as handle:
        rewards = [float(r["reward"]) for r in csv.DictReader(handle)]
    for i in range(len(rewards)):
        window = rewards[max(0, i - 99) : i + 1]
        if sum(window) / len(window) >= target:
            return i + 1
    return None


def _games(out: Path, name: str, seed: int) -> list[tuple[int, bool]]:
    """(step at its end, won) of each training game, [] if the run has no games file."""
    path = out / f"{name}_s{seed}_games.csv"
    if not path.is_file():
        return []
    with path.open() as handle:
        return [(int(r["step"]), r["success"] == "1") for r in csv.DictReader(handle)]


def exploration_cost(
    curve: list[tuple[int, float]], games: list[tuple[int, bool]]
) -> tuple[int, float | None]:
    """Training games played between two evaluations in a row at 100% greedy, and the
    share of them won: what exploration still costs once the greedy policy is perfect
    (a 100-game average of 400 needs 100 wins in a row)."""
    played = won = 0
    for (start, a), (end, b) in itertools.pairwise(curve):
        if a == 1.0 and b == 1.0:
            window = [w for step, w in games if start < step <= end]
            played, won = played + len(window), won + sum(window)
    return played, (won / played if played else None)


def seed_record(out: Path, name: str, seed: int) -> dict[str, Any] | None:
    path = out / f"{name}_s{seed}_eval.csv"
    if not path.is_file():
        return None
    curve = _curve(path)
    first_90 = next((s for s, rate in curve if rate >= 0.9), None)
    record: dict[str, Any] = {
        "seed": seed,
        "steps_reached": curve[-1][0] if curve else 0,
        "door_rate_250k": _at(curve, 250_000),
        "door_rate_500k": _at(curve, 500_000),
        "first_eval_at_90": first_90,
        "third_eval_in_a_row_at_90": stability(curve)[0],
        "lowest_eval_after_it": stability(curve)[1],
        "games_to_400_average": games_to_average(out, name, seed),
        # A game scores 400 at most here (it ends at the door), so an average of 400 is
        # 100 perfect games in a row; 390 is 97.5% of them perfect.
        "games_to_390_average": games_to_average(out, name, seed, target=390.0),
        "weakest_skill": None,
    }
    games = _games(out, name, seed)
    # The Figure 5 measure cannot come before the policy is good: the training game
    # that ended the step of the first greedy evaluation at >= 90%.
    record["game_of_first_eval_at_90"] = (
        sum(step <= first_90 for step, _ in games) if first_90 is not None and games else None
    )
    played, share = exploration_cost(curve, games)
    record["games_between_perfect_evals"] = played
    record["won_between_perfect_evals"] = share
    final = out / f"{name}_s{seed}.json"
    if final.is_file():
        success = json.loads(final.read_text()).get("eval_subgoal_success") or {}
        if success:
            skill = min(success, key=success.get)
            record["weakest_skill"] = {
                "subgoal": skill,
                "greedy_success": success[skill],
            }
            record["final_door_rate_100_games"] = json.loads(final.read_text())["eval_success"]
    return record


def main(args: Args) -> None:
    out = Path(args.out_dir)
    seeds = [int(s) for s in args.seeds.split(",")]
    table = []
    for row, name, command in ROWS:
        found = [r for r in (seed_record(out, name, s) for s in seeds) if r is not None]
        table.append({"row": row, "run": name, "command": command, "seeds": found})

    def pct(value: float | None) -> str:
        return "-" if value is None else f"{value:.0%}"

    def num(value: int | None) -> str:
        return "-" if value is None else str(value)

    print(
        f"{'row':<48} {'seed':>4} {'reached':>8} {'250k':>5} {'500k':>5} {'>=90% at':>9} "
        f"{'3x90% at':>9} {'low after':>9} {'games to 400':>12}"
    )
    for entry in table:
        if not entry["seeds"]:
            print(f"{entry['row'][:48]:<48} not run yet: {entry['command']}")
        for r in entry["seeds"]:
            print(
                f"{entry['row'][:48]:<48} {r['seed']:>4} {r['steps_reached']:>8} "
                f"{pct(r['door_rate_250k']):>5} {pct(r['door_rate_500k']):>5} "
                f"{num(r['first_eval_at_90']):>9} {num(r['third_eval_in_a_row_at_90']):>9} "
                f"{pct(r['lowest_eval_after_it']):>9} {num(r['games_to_400_average']):>12}"
            )
    record = {
        "note": "greedy door rate of 10 games from real resets every 25k steps, sticky "
        "actions on; a row with no seeds has not been run yet, and rows with no command "
        "to run are listed under not_run",
        "rows": table,
        "not_run": NOT_RUN,
    }
    (RESULTS / "montezuma_ablation.json").write_text(json.dumps(record, indent=2) + "\n")
    print(f"wrote {RESULTS / 'montezuma_ablation.json'}")


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
