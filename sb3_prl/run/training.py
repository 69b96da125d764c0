"""One training run, from a config to a run folder that holds everything it made.

``runs/<name>/`` gets the model, the config used, the monitor CSV of game episodes,
checkpoints (model and replay buffer) on an interval, the learning-curve PNG and the
evaluation, and with ``eval_freq`` the greedy evaluations during training
(``evaluations.csv``, :mod:`~sb3_prl.run.game_eval`). ``sb3-prl train`` is a thin shell
over :func:`train`.

The run's parts have a module each, and their names are importable from here too, as
they always were: :mod:`~sb3_prl.run.config` (the config and its zoo defaults),
:mod:`~sb3_prl.run.envs` (making the env), :mod:`~sb3_prl.run.models` (building and
loading models), :mod:`~sb3_prl.run.run_folder` (checkpoints) and :mod:`~sb3_prl.run.lock`.
"""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import shutil
import time
import warnings
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.monitor import load_results
from stable_baselines3.common.off_policy_algorithm import OffPolicyAlgorithm

from sb3_prl.common.errors import ConfigError
from sb3_prl.core.evaluation import GameEvaluation, evaluate_games
from sb3_prl.learn.dqn import configure_prl
from sb3_prl.run.config import (
    TrainConfig,
    apply_zoo_defaults,
    default_policy,
)
from sb3_prl.run.envs import make_env
from sb3_prl.run.game_eval import EVALUATIONS_CSV, GameEvalCallback, read_evaluations
from sb3_prl.run.game_metrics import GameMetricsCallback
from sb3_prl.run.lock import run_lock
from sb3_prl.run.models import (
    build_model,
    load_model,
)
from sb3_prl.run.run_folder import (
    RunCheckpoints,
    checkpoints,
    cut_monitor_logs,
    restart_monitor_log,
    save_model,
    stop_with_checkpoint,
)
from sb3_prl.run.safe_load import ModelLoadError
from sb3_prl.run.zoo_files import zoo_entry

__all__ = ["RunExistsError", "TrainResult", "plot_learning_curve", "train"]


@dataclass
class TrainResult:
    """What :func:`train` returns.

    :param run_dir: the run folder (model.zip, config.yml, results.json, monitor CSVs).
    :param model: the trained model.
    :param evaluation: its greedy evaluation over whole games, as in results.json.
    :param wall_s: seconds spent in ``learn`` (with the evaluations of ``eval_freq``).
    """

    run_dir: Path
    model: BaseAlgorithm
    evaluation: GameEvaluation
    wall_s: float


def _load_checkpoint(run_dir: Path, config: TrainConfig, env: gym.Env) -> BaseAlgorithm:
    """The newest checkpoint that loads whole. Checkpoints are written atomically now, but
    an older run's (a kill during SB3's own save) or a damaged disk can leave a bad last
    one. One's own run: loaded trusted (its replay buffer is a pickle anyway)."""
    for step, model_zip, buffer in checkpoints(run_dir):
        try:
            model = load_model(model_zip, config.algo, env=env, trust=True)
            assert isinstance(model, OffPolicyAlgorithm)  # every algo of ALGOS is
            model.load_replay_buffer(buffer)
        except (ModelLoadError, EOFError, pickle.UnpicklingError, ValueError) as error:
            # A cut replay buffer (a plain pickle) is an EOFError or an UnpicklingError.
            warnings.warn(f"skipping unreadable checkpoint at step {step}: {error}", stacklevel=2)
            continue
        print(f"resuming {run_dir} from step {model.num_timesteps} ({model_zip.name})")
        return model
    raise FileNotFoundError(f"no readable checkpoint (model + replay buffer) in {run_dir}")


def run_checkpoints(config: TrainConfig, run_dir: Path, env: gym.Env) -> RunCheckpoints | None:
    """The run's checkpoints, by ``config.checkpoint_freq`` steps, else (None) by
    ``config.checkpoint_minutes``; None when ``checkpoint_freq`` is 0 (no checkpoints)."""
    if config.checkpoint_freq is not None and config.checkpoint_freq < 0:
        raise ConfigError(f"checkpoint_freq must be 0 or more, got {config.checkpoint_freq}")
    if config.checkpoint_freq == 0 or (
        config.checkpoint_freq is None and config.checkpoint_minutes <= 0
    ):
        return None
    return RunCheckpoints(
        config.checkpoint_freq or 0,
        run_dir,
        config.keep_checkpoints,
        env,
        every_s=60 * config.checkpoint_minutes,
    )


class RunExistsError(FileExistsError):
    """``sb3-prl train`` would overwrite a run: refused unless forced."""


def _holds_run(run_dir: Path) -> bool:
    return run_dir.is_dir() and any(run_dir.iterdir())


def train(
    config: TrainConfig,
    progress_bar: bool = True,
    verbose: int = 0,
    resume: bool = False,
    force: bool = False,
    zoo_defaults: bool = True,
) -> TrainResult:
    """Train, evaluate and save one run; returns where it went and what it scored.

    With ``zoo_defaults``, the config is first filled from its env's entry in
    ``zoo_configs/<algo>.yml`` (:func:`~sb3_prl.run.config.apply_zoo_defaults`); pass
    False when the caller filled it already, from a file of its own (``sb3-prl train
    --conf``), whose entry replaces the shipped one whole. A run on SB3's default
    hyperparameters (no entry, none given) is told, in one line, what its replay buffer
    will take.

    A folder that already holds a run is refused (``force`` overwrites it). If the run
    fails before learning starts (a bad env id, a bad hyperparameter), nothing of it is
    left behind, and a forced-over run is put back. With ``resume``, the run continues
    from its newest checkpoint (model, replay buffer and step count), as after a crash;
    the games its monitor CSVs logged after that checkpoint are cut (see
    :func:`~sb3_prl.run.run_folder.cut_monitor_logs`), so no step is counted twice.

    While it runs, ``runs/<name>.lock`` holds its PID: a second train of the same folder
    is refused, ``force`` or not (:class:`~sb3_prl.run.lock.RunLockedError`). The
    newest ``config.keep_checkpoints`` checkpoints are kept, each written atomically; one
    that cannot be written (a full disk) stops the run with a
    :class:`~sb3_prl.run.run_folder.CheckpointWriteError` and leaves the one before it whole.
    """
    if config.keep_checkpoints < 1:
        raise ConfigError(f"keep_checkpoints must be at least 1, got {config.keep_checkpoints}")
    if config.eval_freq < 0 or (config.eval_freq and config.eval_freq_games < 1):
        raise ConfigError(
            f"eval_freq must be 0 (no evaluations) or more, with eval_freq_games at least 1: "
            f"got {config.eval_freq} and {config.eval_freq_games}"
        )
    with run_lock(Path(config.runs_dir) / config.run_name()):
        return _train_locked(config, progress_bar, verbose, resume, force, zoo_defaults)


def _train_locked(
    config: TrainConfig,
    progress_bar: bool,
    verbose: int,
    resume: bool,
    force: bool,
    zoo_defaults: bool,
) -> TrainResult:
    """:func:`train`, while its lock is held: from before config.yml to results.json."""
    run_dir = Path(config.runs_dir) / config.run_name()
    old: Path | None = None
    if not resume and _holds_run(run_dir):
        if not force:
            raise RunExistsError(
                f"{run_dir} already holds a run: pass --force to overwrite it, "
                f"--name for another run, or --resume {run_dir} to continue it"
            )
        old = run_dir.with_name(f".{run_dir.name}.replaced-{os.getpid()}")
        run_dir.rename(old)
    created = not run_dir.exists()
    try:
        found = checkpoints(run_dir) if resume else []
        if resume and not found:
            raise FileNotFoundError(
                f"no checkpoint (model + replay buffer) in {run_dir}/checkpoints"
            )
        if zoo_defaults and not resume:
            apply_zoo_defaults(config)  # its note is _sb3_defaults_note's, once the buffer is made
        run_dir.mkdir(parents=True, exist_ok=True)
        # A resumed run logs its games to a monitor CSV of its own, named by the step it
        # starts at: known once a checkpoint has loaded (the newest may be unreadable).
        start_step = found[0][0] if found else 0
        monitor_file = run_dir / f"train-from-{start_step}"
        env = make_env(config, monitor_file=str(monitor_file))
        if resume:
            model = _load_checkpoint(run_dir, config, env)
            start_step = model.num_timesteps
            cut_monitor_logs(run_dir, start_step, skip=Path(f"{monitor_file}.monitor.csv"))
        else:
            config.policy = config.policy or default_policy(env.observation_space)
            model = build_model(
                config,
                env,
                seed=config.seed,
                verbose=verbose,
                tensorboard_log=config.tensorboard_log,
            )
            if not config.hyperparams:
                print(_sb3_defaults_note(config, model))
            (run_dir / "config.yml").write_text(yaml.safe_dump(asdict(config), sort_keys=False))
        # The header names the env id: a factory's Monitor is made before gym.make's spec.
        restart_monitor_log(env, run_dir / f"train-from-{start_step}", config.env_id)
    except BaseException:
        if created and run_dir.exists():
            shutil.rmtree(run_dir)
        if old is not None:
            if run_dir.exists():
                shutil.rmtree(run_dir)
            old.rename(run_dir)
        raise
    if old is not None:
        shutil.rmtree(old)

    metrics = GameMetricsCallback(group=config.subgoal_group)
    callbacks: list[Any] = [metrics]
    saver = run_checkpoints(config, run_dir, env)
    if saver is not None:
        callbacks.append(saver)
    evaluator = game_eval_callback(config, run_dir)
    if evaluator is not None:
        callbacks.append(evaluator)
    start = time.perf_counter()
    try:
        with stop_with_checkpoint(saver) if saver is not None else contextlib.nullcontext():
            model.learn(
                config.total_timesteps - model.num_timesteps,
                callback=CallbackList(callbacks),
                progress_bar=progress_bar,
                reset_num_timesteps=not resume,
            )
        wall_s = time.perf_counter() - start
        save_model(model, run_dir / "model.zip", run_dir)
    finally:
        env.close()
        if evaluator is not None:
            evaluator.close()

    eval_env = make_env(config)
    configure_prl(eval_env, getattr(model, "prl_options", {}))  # as trained
    eval_seed = 10_000 + config.seed
    evaluation = evaluate_games(
        model, eval_env, config.n_eval_games, seed=eval_seed, group=config.subgoal_group
    )
    eval_env.close()
    results = {
        "env_id": config.env_id,
        "algo": config.algo,
        "total_timesteps": config.total_timesteps,
        "seed": config.seed,
        "train_wall_s": wall_s,
        "train_subgoals": metrics.summary(),
        "evaluation_seed": eval_seed,
        "evaluation": evaluation.to_dict(),
    }
    (run_dir / "results.json").write_text(json.dumps(results, indent=2))
    plot_learning_curve(run_dir, run_dir / "learning_curve.png")
    return TrainResult(run_dir, model, evaluation, wall_s)


def _sb3_defaults_note(config: TrainConfig, model: BaseAlgorithm) -> str:
    """The one line for a run on SB3's default hyperparameters: what its replay buffer
    takes, and how to choose them. SB3's 1,000,000 steps of the key-door's observations
    are 756 MB, in memory and in every checkpoint (a user's first run made two of 844 MB)."""
    entry, path = zoo_entry(config.env_id, config.algo)
    reason = (
        f"{path.name} has no entry for {config.env_id}"
        if entry is None
        else f"no hyperparameters were given for {config.env_id}"
    )
    note = f"note: {reason}: {config.algo} runs with SB3's default hyperparameters"
    buffer = getattr(model, "replay_buffer", None)
    if buffer is not None:
        checkpointed = config.checkpoint_freq != 0 and (
            config.checkpoint_freq is not None or config.checkpoint_minutes > 0
        )
        where = "in memory and in each checkpoint" if checkpointed else "in memory"
        note += (
            f", whose replay buffer of {buffer.buffer_size:,} steps takes about "
            f"{_size(_array_bytes(vars(buffer)))} {where}"
        )
    return (
        f"{note}; write an entry for it in a YAML of rl-zoo's format and pass --conf FILE, "
        """or pass --hyperparams '{"buffer_size": 50000, ...}'"""
    )


def _array_bytes(values: Any) -> int:
    """Bytes of the numpy arrays among ``values`` (a buffer's attributes, a Dict
    observation's arrays): what the buffer holds, and what its pickle writes."""
    if isinstance(values, np.ndarray):
        return int(values.nbytes)
    if isinstance(values, dict):
        return sum(_array_bytes(value) for value in values.values())
    return 0


def _size(n_bytes: int) -> str:
    return f"{n_bytes / 1e9:.1f} GB" if n_bytes >= 1e9 else f"{n_bytes / 1e6:,.0f} MB"


def game_eval_callback(config: TrainConfig, run_dir: Path) -> GameEvalCallback | None:
    """The run's evaluations during training (``config.eval_freq``; None for 0): on an
    env of their own made as the final evaluation's, seeded as its first games."""
    if not config.eval_freq:
        return None
    return GameEvalCallback(
        lambda: make_env(config),
        config.eval_freq,
        config.eval_freq_games,
        run_dir / EVALUATIONS_CSV,
        seed=10_000 + config.seed,
        group=config.subgoal_group,
    )


def plot_learning_curve(run_dir: Path, out: Path, window: int = 20) -> None:
    """Game reward against steps, from the run's monitor CSV (SB3's own reader), and
    with ``evaluations.csv`` (``--eval-freq``) the greedy evaluations beside it: their
    mean reward on the same axes, their success rate in a panel below."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    frame = load_results(str(run_dir))
    evaluations = read_evaluations(run_dir)
    panels = 1 if evaluations is None else 2
    fig, axes = plt.subplots(panels, 1, figsize=(6, 3.5 * panels), sharex=True, squeeze=False)
    ax = axes[0, 0]
    if len(frame):
        steps = frame["l"].cumsum()
        mean = frame["r"].rolling(window, min_periods=1).mean()
        ax.plot(steps, mean, label=f"training games (mean of {window})")
    ax.set_ylabel(f"game reward (mean of {window})")
    if evaluations is not None:
        games = int(evaluations["n_games"].max()) if len(evaluations) else 0
        greedy = f"greedy games (mean of {games})"
        ax.plot(evaluations["timesteps"], evaluations["mean_reward"], "o-", label=greedy)
        ax.set_ylabel("game reward")
        ax.legend()
        success = axes[1, 0]
        success.plot(evaluations["timesteps"], evaluations["success_rate"], "o-", color="C1")
        success.set_ylabel("greedy success rate")
        success.set_ylim(-0.05, 1.05)
    axes[-1, 0].set_xlabel("agent steps")
    ax.set_title(run_dir.name)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
