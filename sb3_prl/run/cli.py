"""The ``sb3-prl`` command: train, evaluate and publish PRL agents; plan a PDDL task."""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from sb3_prl.common.errors import CheckpointWriteError, ConfigError, TrainingStopped
from sb3_prl.planning import GroundedTask, PlanningError, make_planner
from sb3_prl.run.defaults import (
    DEFAULT_CHECKPOINT_MINUTES,
    DEFAULT_EVAL_FREQ_GAMES,
    DEFAULT_EVAL_GAMES,
    DEFAULT_KEEP_CHECKPOINTS,
)


def _json_arg(text: str) -> dict:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as error:
        raise argparse.ArgumentTypeError(f"not valid JSON: {text!r} ({error})") from error
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object, got {text!r}")
    return value


def _threads_arg(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        help="torch threads (default 1: PRL's small networks run fastest on one; "
        "torch's default of one per core made 20k steps 4x slower on 2 cores)",
    )


def _model_source_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", default=None, help="the env id: needed for a bare model zip")
    parser.add_argument(
        "--env-kwargs", type=_json_arg, default={}, help="JSON object, over the folder's"
    )
    parser.add_argument("--algo", default=None, help="dqn, hdqn or prl_dqn (default: the run's)")
    parser.add_argument("--policy", default=None, help="default: the run's")
    parser.add_argument(
        "--gym-packages",
        nargs="+",
        default=[],
        metavar="MODULE",
        help="modules to import first (they register envs); the folder may import atoms "
        "and wrappers from them",
    )
    parser.add_argument(
        "--trust",
        action="store_true",
        help="unpickle the zip's entries and import what its config names (only for "
        "models from people you trust)",
    )


def _build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sb3-prl", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)

    train = commands.add_parser(
        "train",
        help="train PRL-DQN (default: the key-door env, 10,000 steps, into runs/<name>/)",
    )
    train.add_argument(
        "--env",
        default="sb3_prl/KeyDoor-PRL-v0",
        help="a gymnasium id (default: sb3_prl/KeyDoor-PRL-v0)",
    )
    train.add_argument("--algo", default="dqn", help="dqn, hdqn or prl_dqn")
    train.add_argument(
        "--policy", default=None, help="default: the zoo_configs entry's, else by observation"
    )
    train.add_argument(
        "--steps", type=int, default=None, help="agent steps (default: the entry's n_timesteps)"
    )
    train.add_argument("--seed", type=int, default=0, help="default 0")
    train.add_argument(
        "--name", default=None, help="run folder name under --runs-dir (default ALGO-ENV-seedS)"
    )
    train.add_argument("--runs-dir", default="runs", help="default: runs")
    train.add_argument("--env-kwargs", type=_json_arg, default={}, help="JSON object")
    train.add_argument(
        "--conf",
        default=None,
        metavar="FILE",
        help="a YAML of rl-zoo's format whose entry for --env replaces zoo_configs/<algo>.yml's",
    )
    train.add_argument(
        "--hyperparams",
        type=_json_arg,
        default={},
        help="JSON object, over the entry for --env (of --conf, else zoo_configs/<algo>.yml)",
    )
    train.add_argument(
        "--eval-games",
        type=int,
        default=DEFAULT_EVAL_GAMES,
        help=f"greedy games of the final evaluation (default {DEFAULT_EVAL_GAMES})",
    )
    train.add_argument(
        "--eval-freq",
        type=int,
        default=0,
        metavar="STEPS",
        help="every STEPS agent steps, greedy games on an env of their own, logged as "
        "eval/* and written to evaluations.csv and the learning curve (default 0: none)",
    )
    train.add_argument(
        "--eval-freq-games",
        type=int,
        default=DEFAULT_EVAL_FREQ_GAMES,
        help=f"games of each --eval-freq evaluation (default {DEFAULT_EVAL_FREQ_GAMES})",
    )
    train.add_argument(
        "--checkpoint-freq",
        type=int,
        default=None,
        metavar="STEPS",
        help="checkpoint (model and replay buffer) every STEPS steps; 0: no checkpoints "
        "(default: every --checkpoint-minutes)",
    )
    train.add_argument(
        "--checkpoint-minutes",
        type=float,
        default=DEFAULT_CHECKPOINT_MINUTES,
        help="minutes of wall time between checkpoints, and never more than 5%% of the "
        f"run's time (default {DEFAULT_CHECKPOINT_MINUTES:g}); Ctrl-C or SIGTERM writes one, "
        "then stops",
    )
    train.add_argument(
        "--keep-checkpoints",
        type=int,
        default=DEFAULT_KEEP_CHECKPOINTS,
        help=f"newest checkpoints kept on disk (default {DEFAULT_KEEP_CHECKPOINTS}; each "
        "holds the replay buffer)",
    )
    train.add_argument("--tensorboard-log", default=None)
    train.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    train.add_argument(
        "--gym-packages",
        nargs="+",
        default=[],
        metavar="MODULE",
        help="modules to import first, from the current folder too (they register --env)",
    )
    train.add_argument("--force", action="store_true", help="overwrite the run folder")
    _threads_arg(train)
    train.add_argument(
        "--resume", default=None, metavar="RUN_DIR", help="continue a run from its checkpoint"
    )

    evaluate = commands.add_parser(
        "evaluate",
        help="evaluate a model over whole games: a train, published or rl-zoo run folder, "
        "or a model zip",
    )
    evaluate.add_argument("model", help="a run folder, a published folder or a model zip")
    evaluate.add_argument("--games", type=int, default=DEFAULT_EVAL_GAMES)
    evaluate.add_argument("--seed", type=int, default=0, help="game i is seeded seed + i")
    evaluate.add_argument("--video", default=None, help="record the first games to this .mp4")
    evaluate.add_argument(
        "--video-games", type=int, default=1, help="how many games --video records"
    )
    evaluate.add_argument("--stochastic", action="store_true", help="sample actions")
    evaluate.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    _model_source_args(evaluate)
    _threads_arg(evaluate)

    publish = commands.add_parser("publish", help="build a Hugging Face model repo folder")
    publish.add_argument("run_dir", help="a train or rl-zoo run folder, or a model zip")
    publish.add_argument("--repo-id", required=True, help="ORG/NAME")
    publish.add_argument("--out", default=None, help="the folder to build (default hub/...)")
    publish.add_argument(
        "--games",
        type=int,
        default=None,
        help=f"evaluate over this many games (default: the run's own evaluation, else "
        f"{DEFAULT_EVAL_GAMES} games)",
    )
    publish.add_argument("--no-video", action="store_true")
    publish.add_argument("--video-games", type=int, default=1)
    publish.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    publish.add_argument("--push", action="store_true", help="upload with huggingface_hub")
    publish.add_argument("--token", default=None, help="default: HF_TOKEN / the cached login")
    _model_source_args(publish)
    _threads_arg(publish)

    zoo = commands.add_parser(
        "zoo",
        help="rl-zoo with sb3-prl's algorithms (hdqn, prl_dqn) and samplers registered; its "
        "enjoy loads the rl-zoo way, unpickling the zip: only for models you trust",
    )
    zoo.add_argument("zoo_command", choices=["train", "enjoy"])
    zoo.add_argument("zoo_args", nargs=argparse.REMAINDER, help="rl-zoo's own arguments")

    general = commands.add_parser(
        "generalize",
        help="the zero-shot MiniGrid study (DoorKey, KeyCorridor, UnlockPickup) of "
        "sb3_prl.studies.generalize; its own --help lists the options",
        add_help=False,
    )
    general.add_argument("generalize_args", nargs=argparse.REMAINDER, help="its options")

    plan = commands.add_parser(
        "plan",
        help="print a plan for a PDDL domain and problem",
    )
    plan.add_argument("domain")
    plan.add_argument("problem")
    plan.add_argument("--planner", default="pyperplan", choices=["pyperplan", "fast-downward"])
    plan.add_argument("--search", default=None, help="the planner's search (see its docs)")
    plan.add_argument("--heuristic", default=None, help="pyperplan heuristic")
    return parser


def _set_threads(threads: int) -> None:
    import torch

    torch.set_num_threads(max(1, threads))


def _train(args: argparse.Namespace) -> int:
    from sb3_prl.run.config import TrainConfig, apply_zoo_defaults, load_config, zoo_steps
    from sb3_prl.run.envs import (
        EnvBuildError,
        check_env_id,
        factory_keywords,
        import_gym_packages,
    )
    from sb3_prl.run.training import train

    _set_threads(args.threads)
    if args.resume:
        config = load_config(args.resume)
        config.runs_dir = str(Path(args.resume).parent)
        config.name = Path(args.resume).name
        result = train(config, progress_bar=not args.no_progress, resume=True)
        _report(config, result)
        return 0
    import_gym_packages(list(args.gym_packages))
    check_env_id(args.env)  # a typo is said first, not after notes on its hyperparameters
    config = TrainConfig(
        env_id=args.env,
        algo=args.algo,
        policy=args.policy,
        total_timesteps=args.steps or zoo_steps(args.env, args.algo, args.conf),
        seed=args.seed,
        env_kwargs=args.env_kwargs,
        n_eval_games=args.eval_games,
        eval_freq=args.eval_freq,
        eval_freq_games=args.eval_freq_games,
        name=args.name,
        runs_dir=args.runs_dir,
        checkpoint_freq=args.checkpoint_freq,
        checkpoint_minutes=args.checkpoint_minutes,
        keep_checkpoints=args.keep_checkpoints,
        tensorboard_log=args.tensorboard_log,
        gym_packages=list(args.gym_packages),
    )
    apply_zoo_defaults(config, args.conf)  # with no entry, train's note says what that costs
    if "check_finite" in (factory_keywords(config.env_id) or ()):
        # A NaN from the env is named where it appears, not found as a NaN loss later.
        config.env_kwargs.setdefault("check_finite", True)
    config.hyperparams = {**(config.hyperparams or {}), **args.hyperparams}
    try:
        result = train(
            config, progress_bar=not args.no_progress, force=args.force, zoo_defaults=False
        )
    except EnvBuildError as error:
        if not args.env_kwargs:
            raise
        raise ConfigError(
            f"--env-kwargs {args.env_kwargs}: {error.env_id} could not be built: {error.detail}"
        ) from error
    _report(config, result)
    return 0


def _success_means(env: Any) -> str:
    """What a game's success is, in words: its planning goal, else the env's own flag."""
    from sb3_prl.core.wrapper import find_prl_wrapper

    prl = find_prl_wrapper(env)
    if prl is None:
        return "games the env reports as is_success"
    goal = " ".join(sorted(prl.source.task.goal))
    return f"games that reach the planning goal {goal}"


def _report(config: Any, result: Any) -> None:
    evaluation = result.evaluation
    print(
        f"trained {config.total_timesteps} steps in {result.wall_s:.1f} s; "
        f"evaluation over {evaluation.n_games} greedy games: success rate "
        f"{evaluation.success_rate:.0%} (games that reach the PDDL problem's goal), "
        f"reward {evaluation.mean_reward:.2f} ± {evaluation.std_reward:.2f}"
    )
    print(f"saved model, config, monitor CSV and learning curve in {result.run_dir}")


def _source(args: argparse.Namespace, path: str) -> Any:
    from sb3_prl.run.envs import check_env_id, import_gym_packages
    from sb3_prl.run.sources import open_model_source

    import_gym_packages(list(args.gym_packages))  # the user named them: trusted
    if args.env:  # a bare zip's --env: a typo said first, with the id it likely means
        check_env_id(args.env)
    return open_model_source(
        path,
        env_id=args.env,
        env_kwargs=args.env_kwargs,
        algo=args.algo,
        policy=args.policy,
        gym_packages=list(args.gym_packages),
        trust=args.trust,
    )


def _evaluate(args: argparse.Namespace) -> int:
    from sb3_prl.core.evaluation import evaluate_games
    from sb3_prl.run.video import VideoRecorder

    _set_threads(args.threads)
    source = _source(args, args.model)
    config = source.config
    env = source.make_env(**({"render_mode": "rgb_array"} if args.video else {}))
    model = source.load(env, trust=args.trust)
    fps = env.metadata.get("render_fps", 10)
    frames = VideoRecorder(args.video, fps=fps) if args.video else None
    try:
        result = evaluate_games(
            model,
            env,
            args.games,
            deterministic=not args.stochastic,
            seed=args.seed,
            group=config.subgoal_group,
            progress=not args.no_progress,
            frames=frames,
            frame_games=args.video_games,
        )
        codec = frames.close() if frames is not None else None
    except BaseException:
        if frames is not None:
            frames.discard()  # no half-written video
        raise
    print(f"{source.model_zip} ({source.kind}) on {config.env_id}, {result.n_games} games:")
    print(f"  extrinsic reward {result.mean_reward:.2f} ± {result.std_reward:.2f}")
    print(
        f"  success rate {result.success_rate:.0%} ({_success_means(env)}), "
        f"mean game length {result.mean_length:.1f}"
    )
    for subgoal, rate in result.subgoal_success.items():
        print(f"  subgoal {subgoal}: {rate:.0%} of {result.subgoal_attempts[subgoal]}")
    if codec is not None:
        shown = min(args.video_games, result.n_games)
        print(f"  video: {args.video} ({codec}, the first {shown} game{'s' * (shown != 1)})")
    return 0


def _publish(args: argparse.Namespace) -> int:
    from sb3_prl.run.publish import build_model_repo, push_model_repo

    _set_threads(args.threads)
    folder = build_model_repo(
        args.run_dir,
        args.repo_id,
        args.out,
        n_games=args.games,
        video=not args.no_video,
        video_games=args.video_games,
        source=_source(args, args.run_dir),
        trust=args.trust,
        progress=not args.no_progress,
    )
    print(f"built the model repository {args.repo_id} in {folder}")
    if args.push:
        print(f"pushed: {push_model_repo(folder, args.repo_id, args.token)}")
    return 0


def _zoo(args: argparse.Namespace) -> int:
    from sb3_prl.run.zoo import run_zoo

    return run_zoo(args.zoo_command, args.zoo_args)


def _generalize(args: argparse.Namespace) -> int:
    from sb3_prl.studies.generalize import main as generalize

    return generalize(args.generalize_args, prog="sb3-prl generalize")


def _plan(args: argparse.Namespace) -> int:
    task = GroundedTask(args.domain, args.problem)
    kwargs = {}
    if args.search:
        kwargs["search"] = args.search
    if args.heuristic:
        kwargs["heuristic"] = args.heuristic
    planner = make_planner(args.planner, **kwargs)
    start = time.perf_counter()
    plan = planner.solve(task, task.default_state)
    elapsed = time.perf_counter() - start
    print(f"{task!r}, planner {planner!r}")
    print(f"initial state: {' '.join(sorted(task.default_state))}")
    if plan is None:
        print(f"no plan: the goal {' '.join(sorted(task.goal))} is unreachable")
        return 1
    for number, action in enumerate(plan, start=1):
        print(f"{number:3d}. {action.name}")
    print(f"cost {plan.cost:g}, found in {elapsed * 1000:.1f} ms")
    return 0


@contextlib.contextmanager
def _stopped_like_ctrl_c() -> Iterator[None]:
    """SIGTERM (``kill``, a scheduler's stop) ends a command through its cleanups, as
    Ctrl-C does: a stopped ``evaluate --video`` or ``train`` leaves no half-written video
    or run folder behind (Python's default would end the process where it stands)."""
    if threading.current_thread() is not threading.main_thread():
        yield  # only the main thread may set a handler: the caller's own is kept
        return

    def stop(signum: int, _frame: object) -> None:
        raise SystemExit(128 + signum)  # the shell's status for a signal's stop

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: Sequence[str] | None = None) -> int:
    """The ``sb3-prl`` command; returns its exit status (2: the input cannot be used)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["generalize"]:  # every option is the script's own (argparse's
        # REMAINDER would not take a leading --option)
        args = argparse.Namespace(command="generalize", generalize_args=argv[1:])
    else:
        args = _build_parser().parse_args(argv)
    commands = {
        "train": _train,
        "plan": _plan,
        "evaluate": _evaluate,
        "publish": _publish,
        "zoo": _zoo,
        "generalize": _generalize,
    }
    try:
        with _stopped_like_ctrl_c():
            return commands[args.command](args)
    except TrainingStopped as stopped:  # asked for: its checkpoint is written
        print(f"sb3-prl {args.command}: {stopped}", file=sys.stderr)
        return 128 + stopped.signum
    except (
        PlanningError,
        ConfigError,
        FileNotFoundError,
        FileExistsError,  # a run folder held by another run, too
        CheckpointWriteError,  # a full disk
    ) as error:
        # What the user gave cannot be used: one line, no traceback. Anything else is a bug.
        print(f"sb3-prl {args.command}: error: {error}", file=sys.stderr)
        return 2
    except Exception as error:
        gym = sys.modules.get("gymnasium")
        if gym is None or not isinstance(error, gym.error.Error):
            raise
        hint = " (import the module that registers it: --gym-packages MODULE)"
        print(f"sb3-prl {args.command}: error: {error}{hint}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
