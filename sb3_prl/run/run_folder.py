"""A run folder's housekeeping: checkpoints that survive a crash or a full disk, and
monitor CSVs that agree with the checkpoint a run resumes from (one run at a time is
:mod:`sb3_prl.run.lock`'s job).

- :class:`RunCheckpoints` is SB3's :class:`CheckpointCallback` (its file names, the
  model and its replay buffer) written atomically, the last few kept, and saved once the
  step's transition is in the buffer.
- :func:`cut_monitor_logs` cuts the monitor CSVs back to a checkpoint's step on resume:
  without it, the games played after the checkpoint would be counted twice.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import json
import os
import re
import shutil
import signal
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import gymnasium as gym
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import CheckpointCallback
from stable_baselines3.common.monitor import Monitor, ResultsWriter

from sb3_prl.common.errors import CheckpointWriteError, TrainingStopped

DISK_FULL = {errno.ENOSPC, errno.EFBIG, getattr(errno, "EDQUOT", errno.ENOSPC)}
_STEP = re.compile(r"model_\D*?(\d+)_steps")  # every file of a checkpoint, any algorithm's


# ----------------------------------------------------------------------- checkpoints
def checkpoints(run_dir: Path) -> list[tuple[int, Path, Path]]:
    """Checkpoints whose model and replay buffer both exist, newest first: (step, zip, pkl)."""
    found = []
    for model_zip in (run_dir / "checkpoints").glob("model_*_steps.zip"):
        match = re.fullmatch(r"model_(\d+)_steps\.zip", model_zip.name)
        if match is None:
            continue
        buffer = run_dir / "checkpoints" / f"model_replay_buffer_{match[1]}_steps.pkl"
        if buffer.is_file():
            found.append((int(match[1]), model_zip, buffer))
    return sorted(found, reverse=True)


# A checkpoint writes the whole (preallocated) replay buffer: the Montezuma recipe's is
# 280 MB and takes seconds. Timed checkpoints keep that under this share of the run.
MAX_CHECKPOINT_SHARE = 0.05


class RunCheckpoints(CheckpointCallback):
    """SB3's :class:`CheckpointCallback` with the model and its replay buffer, made safe
    to resume from after a kill or a full disk, and cheap.

    - *When*: every ``save_freq`` steps, or (``save_freq=0``) every ``every_s`` seconds of
      wall time and never sooner than 20 times the last write took, so that writing
      checkpoints costs at most :data:`MAX_CHECKPOINT_SHARE` of the run. Each at the first
      rollout boundary once it is due: SB3 calls ``on_step`` before it stores the step's
      transition, so a checkpoint saved there lacks it and every resume lost one.
    - *On SIGINT or SIGTERM* (:meth:`request_stop`, wired by
      :func:`stop_with_checkpoint`): a checkpoint at the next rollout boundary, then
      :class:`TrainingStopped`. So a stopped run resumes with nothing lost, however long
      ago the last timed checkpoint was; only ``kill -9`` falls back on that one.
    - *How*: each checkpoint is written into ``checkpoints/.partial-<step>/`` and its files
      are moved in with ``os.replace`` (the model zip last, which completes it), so a kill
      or a full disk never leaves a cut file where :func:`checkpoints` looks.
    - *How many*: the last ``keep``; older ones (and ones from an abandoned, later history)
      are deleted once the new one is whole.
    - The game in progress (its steps and reward so far) is saved beside it, for
      :func:`cut_monitor_logs`.

    :param save_freq: steps between checkpoints; 0: by wall time (``every_s``).
    :param run_dir: the run folder; checkpoints go to ``run_dir/checkpoints``.
    :param keep: how many checkpoints to keep (at least 1).
    :param env: the training env, whose logging Monitor the game in progress is read from.
    :param every_s: seconds of wall time between checkpoints when ``save_freq`` is 0.
    :param clock: the wall clock, in seconds (a test's own).
    :param resume_command: what a stopped run's messages tell the user to run to
        continue (default ``sb3-prl train --resume RUN_DIR``; a script its own command).
    :raises CheckpointWriteError: in one line, when a checkpoint cannot be written.
    """

    def __init__(
        self,
        save_freq: int,
        run_dir: Path,
        keep: int = 2,
        env: gym.Env | None = None,
        every_s: float = 0.0,
        clock: Callable[[], float] = time.monotonic,
        resume_command: str | None = None,
    ):
        super().__init__(
            max(1, save_freq),
            str(run_dir / "checkpoints"),
            name_prefix="model",
            save_replay_buffer=True,
        )
        if keep < 1:
            raise ValueError(f"keep must be at least 1, got {keep}")
        if save_freq < 0 or every_s < 0 or (save_freq == 0 and every_s <= 0):
            raise ValueError(
                f"checkpoints need save_freq > 0 or every_s > 0, got {save_freq} and {every_s}"
            )
        self.run_dir = run_dir
        self.keep = keep
        self.monitor_env = env
        self.by_steps = save_freq > 0
        self.every_s = every_s
        self.clock = clock
        self.resume_command = resume_command or f"sb3-prl train --resume {run_dir}"
        self.write_s: list[float] = []  # how long each checkpoint took to write
        self._saved_at = 0
        self._due_at = 0.0  # time.monotonic() of the next timed checkpoint
        self._stop_signal: int | None = None

    def _init_callback(self) -> None:
        super()._init_callback()
        for partial in Path(self.save_path).glob(".partial-*"):  # a killed save's; ours now
            shutil.rmtree(partial, ignore_errors=True)

    def _on_training_start(self) -> None:
        self._saved_at = self.model.num_timesteps  # a resumed run's checkpoint is the last
        self._due_at = self.clock() + self.every_s

    def _on_step(self) -> bool:
        return True  # the step's transition is not in the buffer yet: save at the boundary

    def _on_rollout_start(self) -> None:
        if self._stop_signal is not None:
            self._stop()
        self._save_if_due()

    def _on_training_end(self) -> None:
        self._save_if_due()

    def request_stop(self, signum: int) -> None:
        """Write a checkpoint at the next rollout boundary, then stop the run (from a
        signal handler: it only sets a flag)."""
        self._stop_signal = signum

    def _stop(self) -> None:
        step = self.model.num_timesteps
        if step != self._saved_at:
            self.save_checkpoint(step)
            self._saved_at = step
        name = signal.Signals(self._stop_signal or signal.SIGINT).name
        left = (
            f"the checkpoint of step {step} is whole: continue with {self.resume_command}"
            if any(found[0] == step for found in checkpoints(self.run_dir))
            else "no checkpoint was written"
        )
        raise TrainingStopped(f"stopped by {name} at step {step}; {left}", self._stop_signal or 2)

    def _save_if_due(self) -> None:
        step = self.model.num_timesteps
        if step == self._saved_at:
            return
        if self.by_steps:
            due = step // self.save_freq > self._saved_at // self.save_freq
        else:
            due = self.clock() >= self._due_at
        if due:
            start = self.clock()
            self.save_checkpoint(step)
            self._saved_at = step
            took = self.clock() - start
            self.write_s.append(took)
            self._due_at = self.clock() + max(self.every_s, took / MAX_CHECKPOINT_SHARE)

    def save_checkpoint(self, step: int) -> None:
        """Write the checkpoint of ``step``, then delete all but the last ``keep``."""
        self.num_timesteps = step  # names the files, as SB3's _checkpoint_path does
        folder = Path(self.save_path)
        partial = folder / f".partial-{step}"
        shutil.rmtree(partial, ignore_errors=True)
        model_zip = partial / Path(self._checkpoint_path(extension="zip")).name
        buffer = partial / Path(self._checkpoint_path("replay_buffer_", extension="pkl")).name
        game = in_progress_game(self.monitor_env) if self.monitor_env is not None else None
        target = partial
        try:
            partial.mkdir(parents=True)
            if game is not None:
                target = partial / Path(self._checkpoint_path("monitor_", extension="json")).name
                target.write_text(json.dumps({"step": step, **game}))
            target = buffer
            self.model.save_replay_buffer(buffer)  # type: ignore[attr-defined]
            target = model_zip
            self.model.save(model_zip)
            parts = sorted(partial.iterdir(), key=lambda path: path == model_zip)
            for path in parts:
                target = path
                _fsync(path)
            for path in parts:  # the zip last: a checkpoint is whole once it is in
                target = folder / path.name
                os.replace(path, target)
            _fsync_folder(folder)
        except OSError as error:
            failure = CheckpointWriteError(self._failure(folder / target.name, step, error))
            failure.errno = error.errno  # (a filename would change its one-line message)
            raise failure from error
        finally:
            shutil.rmtree(partial, ignore_errors=True)
        prune_checkpoints(self.run_dir, step, self.keep)

    def _failure(self, path: Path, step: int, error: OSError) -> str:
        what = f"the checkpoint of step {step}"
        return write_failure(path, what, self.run_dir, step, error, self.resume_command)


def write_failure(
    path: Path, what: str, run_dir: Path, step: int, error: OSError, resume: str | None = None
) -> str:
    """One line: the file, what failed, and what is left to resume from (the newest
    whole checkpoint before ``step``, and ``resume``: the command that continues)."""
    code = errno.errorcode.get(error.errno or 0, "")
    cause = "the disk is full" if error.errno in DISK_FULL else "it cannot be written"
    before = [found for found in checkpoints(run_dir) if found[0] < step]
    left = (
        f"the checkpoint of step {before[0][0]} is whole: free space, then "
        f"{resume or f'sb3-prl train --resume {run_dir}'}"
        if before
        else "there is no earlier checkpoint to resume from"
    )
    return (
        f"{path}: {cause} ({error.strerror or error}{', ' + code if code else ''}): "
        f"{what} was not written; {left}"
    )


def save_model(model: BaseAlgorithm, path: Path, run_dir: Path) -> None:
    """``model.save(path)`` whole or not at all (a partial file beside it, then
    ``os.replace``); a full disk is a :class:`CheckpointWriteError` in one line."""
    partial = path.with_name(f".{path.stem}.partial.zip")
    try:
        model.save(partial)
        _fsync(partial)
        os.replace(partial, path)
    except OSError as error:
        what = f"the model of step {model.num_timesteps}"
        failure = CheckpointWriteError(
            write_failure(path, what, run_dir, model.num_timesteps + 1, error)
        )
        failure.errno = error.errno
        raise failure from error
    finally:
        partial.unlink(missing_ok=True)


@contextlib.contextmanager
def stop_with_checkpoint(checkpointer: RunCheckpoints) -> Iterator[None]:
    """While training: SIGINT (Ctrl-C) or SIGTERM asks ``checkpointer`` for a checkpoint
    and a stop at the next rollout boundary, a few steps on; a second one stops at once
    (KeyboardInterrupt), as if the first had not been caught. The handlers before are
    put back after. Only the main thread may set handlers: elsewhere nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    stopping = False

    def stop(signum: int, _frame: object) -> None:
        nonlocal stopping
        if stopping:
            raise KeyboardInterrupt
        stopping = True
        checkpointer.request_stop(signum)
        name = signal.Signals(signum).name
        print(f"{name}: writing a checkpoint, then stopping (again to stop now)", flush=True)

    previous = {signum: signal.signal(signum, stop) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def prune_checkpoints(run_dir: Path, step: int, keep: int) -> None:
    """Keep the ``keep`` newest whole checkpoints up to ``step``; delete every other
    checkpoint file: older ones, orphans of a killed save, and those of steps after
    ``step`` (a history abandoned when the run resumed from an earlier one)."""
    kept = {found for found, *_ in checkpoints(run_dir) if found <= step}
    kept = set(sorted(kept, reverse=True)[:keep])
    for path in (run_dir / "checkpoints").glob("model_*"):
        match = _STEP.match(path.name)
        if match is not None and int(match[1]) not in kept and path.is_file():
            path.unlink()


def _fsync(path: Path) -> None:
    """Flush a file's bytes to the disk: a rename is only as durable as what it renames."""
    handle = os.open(path, os.O_RDONLY)
    try:
        os.fsync(handle)
    finally:
        os.close(handle)


def _fsync_folder(folder: Path) -> None:
    """Flush a folder's entries (the renames into it). Windows cannot open a folder, and
    some file systems refuse to flush one: their renames are as durable as they get."""
    with contextlib.suppress(OSError):
        _fsync(folder)


# ----------------------------------------------------------------------- monitor CSVs
def logging_monitors(env: gym.Env) -> list[Monitor]:
    """The Monitors in ``env``'s wrapper chain that write a CSV."""
    found = []
    layer: Any = env
    while layer is not None:
        if isinstance(layer, Monitor) and layer.results_writer is not None:
            found.append(layer)
        layer = layer.env if isinstance(layer, gym.Wrapper) else None
    return found


def restart_monitor_log(env: gym.Env, monitor_file: Path, env_id: str) -> None:
    """Start the env's monitor CSV afresh at ``monitor_file``, its header naming ``env_id``.

    An env factory puts its Monitor on an env that ``gym.make`` has not given a spec yet,
    so SB3 writes ``"env_id": "None"``; and a resumed run knows the step its CSV starts
    at only once the checkpoint is loaded. Only before the env's first game is logged.
    """
    for monitor in logging_monitors(env):
        writer = monitor.results_writer
        assert writer is not None and not monitor.get_episode_lengths(), "a game was logged"
        old = Path(writer.file_handler.name)
        writer.close()
        monitor.results_writer = ResultsWriter(
            str(monitor_file),
            header={"t_start": monitor.t_start, "env_id": env_id},
            extra_keys=monitor.reset_keywords + monitor.info_keywords,
        )
        if Path(monitor.results_writer.file_handler.name) != old:
            old.unlink(missing_ok=True)


def in_progress_game(env: gym.Env) -> dict[str, Any] | None:
    """The game the env's logging Monitor is in: ``{"monitor_csv", "game_steps",
    "game_reward", "t"}`` (no steps between games); None without a logging Monitor."""
    monitors = logging_monitors(env)
    if not monitors:
        return None
    monitor = monitors[0]
    assert monitor.results_writer is not None
    rewards = [] if monitor.needs_reset else monitor.rewards
    return {
        "monitor_csv": Path(monitor.results_writer.file_handler.name).name,
        "game_steps": len(rewards),
        "game_reward": round(sum(rewards), 6),
        "t": round(time.time() - monitor.t_start, 6),
    }


def monitor_logs(run_dir: Path) -> list[tuple[int, Path]]:
    """The run's ``train-from-<step>.monitor.csv`` files: (step, path), oldest first."""
    found = []
    for path in run_dir.glob("train-from-*.monitor.csv"):
        match = re.fullmatch(r"train-from-(\d+)\.monitor\.csv", path.name)
        if match is not None:
            found.append((int(match[1]), path))
    return sorted(found)


def cut_monitor_logs(run_dir: Path, step: int, skip: Path | None = None) -> int:
    """Cut the run's monitor CSVs back to ``step``, the checkpoint a run resumes from, so
    that no game is counted twice; returns the steps the CSVs then hold.

    ``train-from-<s>.monitor.csv`` logs games from step ``s`` on: its games that ended by
    ``step`` stay, the rest go, and CSVs started at ``step`` or later are deleted. The
    game in progress at the checkpoint is abandoned by the resume (the env is reset), so
    it is logged as a game cut short: its steps and reward up to the checkpoint, as saved
    beside it (blank extra columns). Then the CSVs' lengths sum to ``step`` (less for a
    checkpoint from before this module), never more.

    :param skip: the CSV the resumed run has opened already: left alone.
    """
    game = _read_game(run_dir / "checkpoints" / f"model_monitor_{step}_steps.json")
    logs = [(start, path) for start, path in monitor_logs(run_dir) if path != skip]
    held = 0
    for index, (start, path) in enumerate(logs):
        if start >= step:
            path.unlink()
            continue
        lines = path.read_bytes().decode(errors="replace").splitlines(keepends=True)
        if len(lines) < 2 or not lines[0].startswith("#"):
            warnings.warn(
                f"{path}: not a monitor CSV of SB3 (no header): left as it is", stacklevel=2
            )
            continue
        kept, end = _games_until(lines, start, step)
        if len(kept) < len(lines):
            _replace_text(path, "".join(kept))
        is_last = all(later >= step for later, _ in logs[index + 1 :])
        cut_steps = step - end
        if is_last and game is not None and cut_steps > 0 and game["game_steps"] == cut_steps:
            columns = next(csv.reader([lines[1]]))
            row = {"r": game["game_reward"], "l": cut_steps, "t": game["t"]}
            writer = ResultsWriter(
                str(path), extra_keys=tuple(columns[3:]), override_existing=False
            )
            writer.write_row(row)
            writer.close()
            end = step
        held += end - start
    return held


def _games_until(lines: list[str], start: int, step: int) -> tuple[list[str], int]:
    """The header lines and the rows of the games that ended by ``step``, and the step the
    last of them ended at. A malformed row (two writers, a cut line) ends the log."""
    columns = next(csv.reader([lines[1]]))
    length_at = columns.index("l") if "l" in columns else -1
    kept, end = lines[:2], start
    for line in lines[2:]:
        fields = next(csv.reader([line]), [])
        if length_at < 0 or len(fields) != len(columns) or not line.endswith("\n"):
            break
        try:
            length = int(float(fields[length_at]))
        except ValueError:
            break
        if end + length > step:
            break
        kept.append(line)
        end += length
    return kept, end


def _read_game(path: Path) -> dict[str, Any] | None:
    try:
        game = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return game if isinstance(game, dict) and isinstance(game.get("game_steps"), int) else None


def _replace_text(path: Path, text: str) -> None:
    """Write ``path`` whole or not at all (a temporary file beside it, then os.replace)."""
    partial = path.with_name(f".{path.name}.partial")
    try:
        with open(partial, "w", newline="") as file:
            file.write(text)
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)
