"""The zero-shot generalisation study: train on some layouts, test on unseen and larger ones.

The study the PRL paper leaves as future work, on MiniGrid DoorKey (``--env doorkey``),
KeyCorridor and UnlockPickup. Each method trains once, with one budget of agent steps, on
a set of small layouts (by default DoorKey-5x5 and 6x6, seeds 0-199; KeyCorridorS3R1 and
S3R2), and is then played with no further training on held-out seeds of the same sizes
and on larger grids (DoorKey 8x8 and 16x16; KeyCorridorS3R3 and S4R3; UnlockPickup has
one size, so unseen seeds only):

- ``prl-dqn``: SB3's DQN under PlannerGuidedWrapper (planner subgoals, intrinsic reward);
- ``dqn``: SB3's DQN on the same observation with the game's own (extrinsic) reward;
- ``hdqn``: h-DQN (:class:`sb3_prl.learn.hdqn.HDQN`, a learned meta-controller);
- ``random`` (not run by default): uniformly random actions on the flat env, no
  training: how often the game is won by chance, the floor under every other row.

All three see the same observation, features of the egocentric 7x7 view that read the
same at every distance and on every grid
(:class:`sb3_prl.envs.minigrid_base.EgocentricFeatures`); PRL's symbolic places have one
size on every grid too, so one network runs on every test set unchanged. Every game is
played by the package's one game loop, :func:`sb3_prl.core.evaluation.evaluate_games`.

The study's parts: :mod:`~sb3_prl.studies.generalize_setup` (config, families, envs),
:mod:`~sb3_prl.studies.generalize_methods` (training and playing a method) and
:mod:`~sb3_prl.studies.generalize_records` (the JSON, table and plot). Run it either way::

    sb3-prl generalize --steps 100000                   # writes benchmarks/results/
    python benchmarks/minigrid/generalize.py --steps 100000      # the same, from a checkout

Every record of the result names the command that made it.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from typing import Any

from sb3_prl.studies.generalize_methods import Progress, evaluate_method, train_method
from sb3_prl.studies.generalize_records import format_table, write_results
from sb3_prl.studies.generalize_setup import (
    ALL_METHODS,
    FAMILIES,
    RECORD_OBSERVATION,
    GeneralizeConfig,
    method_gamma,
    observation_name,
    parse_overrides,
    parse_seed_range,
)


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
                RECORD_OBSERVATION: observation_name(config.near, config.view_size),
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


def main(argv: Sequence[str] | None = None, prog: str = "sb3-prl generalize") -> int:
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
