"""A run folder belongs to one run, and its checkpoints survive a kill or a full disk.

- the lock: a second train of a folder in use is refused, ``--force`` included, naming
  the holder's PID; a killed run's lock is taken over; the lock goes with the run;
- checkpoints: the last ``keep_checkpoints`` are kept; a full disk stops the run in one
  line and leaves the checkpoint before it whole;
- resume: the replay buffer and the monitor CSVs come out as an unbroken run's.
"""

from __future__ import annotations

import errno
import json
import os
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from stable_baselines3 import DQN
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.monitor import load_results

from sb3_prl.common.errors import CheckpointWriteError, ConfigError
from sb3_prl.run.cli import main
from sb3_prl.run.config import TrainConfig, load_config
from sb3_prl.run.lock import RunLockedError, lock_path, run_lock
from sb3_prl.run.run_folder import checkpoints, cut_monitor_logs, logging_monitors, monitor_logs
from sb3_prl.run.training import train

ENV_ID = "sb3_prl/KeyDoor-PRL-v0"
SMALL = {"learning_starts": 50, "buffer_size": 1_000}  # 1,000 transitions: a small pickle


def small_run(tmp_path: Path, steps: int, freq: int, **overrides: Any) -> TrainConfig:
    return TrainConfig(
        total_timesteps=steps,
        checkpoint_freq=freq,
        n_eval_games=1,
        hyperparams=dict(SMALL),
        runs_dir=str(tmp_path),
        name="run",
        **overrides,
    )


def dead_pid() -> int:
    """The PID of a process that has ended (and been reaped)."""
    process = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
        check=True,
    )
    return int(process.stdout)


def monitor_steps(run: Path) -> dict[str, int]:
    """Steps logged per monitor CSV: the sum of its games' lengths."""
    return {
        path.name: sum(int(row.split(",")[1]) for row in path.read_text().splitlines()[2:])
        for _, path in monitor_logs(run)
    }


def buffer_size(model: BaseAlgorithm) -> int:
    """The transitions in the model's replay buffer."""
    assert isinstance(model, DQN) and model.replay_buffer is not None
    return model.replay_buffer.size()


def steps_in_unfinished_game(model: BaseAlgorithm) -> int:
    """Steps of the game the training env was in when learn() stopped (not in any CSV)."""
    env = model.get_env()
    assert env is not None
    (monitor,) = logging_monitors(env.envs[0])  # type: ignore[attr-defined]
    return 0 if monitor.needs_reset else len(monitor.rewards)


# ---------------------------------------------------------------------------- the lock
def test_a_folder_in_use_is_refused_even_with_force(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.yml").write_text("seed: 0\ntotal_timesteps: 4000\n")  # run A's
    with run_lock(run):  # run A trains
        with pytest.raises(
            RunLockedError, match=rf"in use by another training run \(PID {os.getpid()} on"
        ):
            train(small_run(tmp_path, 2_000, 500, seed=2), force=True)
        argv = ["train", "--runs-dir", str(tmp_path), "--name", "run", "--steps", "2000"]
        assert main([*argv, "--seed", "2", "--force", "--no-progress"]) == 2
        (line,) = capsys.readouterr().err.splitlines()
        assert line.startswith(
            f"sb3-prl train: error: {run} is in use by another training run (PID {os.getpid()}"
        )
        assert line.endswith(
            "or train into another --name "
            f"(if that PID is no training run, delete {lock_path(run)})"
        )
    assert (run / "config.yml").read_text() == "seed: 0\ntotal_timesteps: 4000\n"  # A's, untouched
    assert sorted(path.name for path in tmp_path.iterdir()) == ["run"]  # A's lock went with A


def test_a_killed_runs_lock_is_taken_over_with_a_warning(tmp_path: Path) -> None:
    run = tmp_path / "run"
    pid = dead_pid()
    lock_path(run).write_text(json.dumps({"pid": pid, "host": socket.gethostname()}))
    taking_over = rf"taking over the lock of PID {pid}, which is no longer running"
    with pytest.warns(UserWarning, match=taking_over), run_lock(run) as lock:
        assert json.loads(lock.read_text())["pid"] == os.getpid()
    assert not lock.exists()


def test_the_lock_goes_when_a_run_fails(tmp_path: Path) -> None:
    config = small_run(tmp_path, 100, 50)
    config.hyperparams = {"no_such_argument": 1}
    with pytest.raises(ConfigError, match="no_such_argument"):
        train(config, progress_bar=False)
    assert list(tmp_path.iterdir()) == []  # no run folder, no lock


# ------------------------------------------------------------------------ checkpoints
def test_only_the_last_checkpoints_are_kept_and_a_resume_loses_nothing(tmp_path: Path) -> None:
    unbroken = train(small_run(tmp_path, 600, 200), progress_bar=False)
    run = unbroken.run_dir
    assert buffer_size(unbroken.model) == 600
    files = sorted(path.name for path in (run / "checkpoints").iterdir())
    assert files == [  # keep_checkpoints=2: the checkpoint of step 200 is gone
        "model_400_steps.zip",
        "model_600_steps.zip",
        "model_monitor_400_steps.json",
        "model_monitor_600_steps.json",
        "model_replay_buffer_400_steps.pkl",
        "model_replay_buffer_600_steps.pkl",
    ]
    saved = DQN.load(run / "checkpoints" / "model_600_steps.zip")
    saved.load_replay_buffer(run / "checkpoints" / "model_replay_buffer_600_steps.pkl")
    assert buffer_size(saved) == 600  # the step's own transition is in it
    header = json.loads((run / "train-from-0.monitor.csv").read_text().splitlines()[0][1:])
    assert header["env_id"] == ENV_ID

    # Killed after step 600, before its checkpoint: the CSV holds games past step 400.
    for name in ("model_600_steps.zip", "model_replay_buffer_600_steps.pkl"):
        (run / "checkpoints" / name).unlink()
    (run / "model.zip").unlink()
    assert monitor_steps(run)["train-from-0.monitor.csv"] > 400

    resumed = train(load_config(run), progress_bar=False, resume=True)
    assert buffer_size(resumed.model) == 600  # as the unbroken run's
    logged = monitor_steps(run)
    # The game in progress at step 400 is logged cut short there: 400 steps to the step.
    assert logged["train-from-0.monitor.csv"] == 400
    assert sum(logged.values()) == 600 - steps_in_unfinished_game(resumed.model)
    header = json.loads((run / "train-from-400.monitor.csv").read_text().splitlines()[0][1:])
    assert header["env_id"] == ENV_ID
    assert [step for step, *_ in checkpoints(run)] == [600, 400]


def fill_the_disk_at_save(monkeypatch: pytest.MonkeyPatch, failing_save: int) -> None:
    """The ``failing_save``-th replay buffer save writes 4 kB, then finds the disk full."""
    save = DQN.save_replay_buffer
    saves = []

    def save_until_full(self: DQN, path: Any) -> None:
        saves.append(path)
        if len(saves) < failing_save:
            return save(self, path)
        Path(path).write_bytes(bytes(4096))
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(DQN, "save_replay_buffer", save_until_full)


def test_a_full_disk_stops_the_run_in_one_line_and_keeps_the_checkpoint_before(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    fill_the_disk_at_save(monkeypatch, failing_save=2)
    with pytest.raises(CheckpointWriteError) as raised:
        train(small_run(tmp_path, 300, 100), progress_bar=False)
    run = tmp_path / "run"
    assert str(raised.value) == (
        f"{run}/checkpoints/model_replay_buffer_200_steps.pkl: the disk is full "
        "(No space left on device, ENOSPC): the checkpoint of step 200 was not written; the "
        f"checkpoint of step 100 is whole: free space, then sb3-prl train --resume {run}"
    )
    assert raised.value.errno == errno.ENOSPC
    files = sorted(path.name for path in (run / "checkpoints").iterdir())
    assert files == [  # no cut pickle, no partial folder
        "model_100_steps.zip",
        "model_monitor_100_steps.json",
        "model_replay_buffer_100_steps.pkl",
    ]
    model = DQN.load(run / "checkpoints" / "model_100_steps.zip")
    model.load_replay_buffer(run / "checkpoints" / "model_replay_buffer_100_steps.pkl")
    assert (model.num_timesteps, buffer_size(model)) == (100, 100)
    assert not lock_path(run).exists()


def test_the_cli_reports_a_full_disk_in_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    fill_the_disk_at_save(monkeypatch, failing_save=1)
    argv = ["train", "--runs-dir", str(tmp_path), "--name", "run", "--steps", "200"]
    assert main([*argv, "--checkpoint-freq", "100", "--eval-games", "1", "--no-progress"]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("sb3-prl train: error: ")
    assert line.endswith(
        "the disk is full (No space left on device, ENOSPC): the checkpoint of step 100 was "
        "not written; there is no earlier checkpoint to resume from"
    )
    assert list((tmp_path / "run" / "checkpoints").iterdir()) == []


# ----------------------------------------------------------------------- monitor CSVs
def write_monitor_csv(path: Path, rows: list[str]) -> None:
    header = '#{"t_start": 1700000000.0, "env_id": "sb3_prl/KeyDoor-PRL-v0"}\n'
    path.write_bytes((header + "r,l,t,is_success\r\n" + "".join(rows)).encode())


def test_a_resume_cuts_the_monitor_csvs_back_to_its_checkpoint(tmp_path: Path) -> None:
    # Games ended at steps 30, 80 and 120; the run resumed from 120 once (its own CSV),
    # then died; now it resumes from the checkpoint of step 100, 20 steps into a game.
    write_monitor_csv(
        tmp_path / "train-from-0.monitor.csv",
        ["1.0,30,1.5,True\r\n", "0.0,50,4.0,False\r\n", "1.0,40,6.0,True\r\n", "1.0,4"],
    )
    write_monitor_csv(tmp_path / "train-from-120.monitor.csv", ["0.0,100,9.0,False\r\n"])
    (tmp_path / "checkpoints").mkdir()
    game = {"step": 100, "game_steps": 20, "game_reward": 0.5, "t": 5.0}
    (tmp_path / "checkpoints" / "model_monitor_100_steps.json").write_text(json.dumps(game))

    assert cut_monitor_logs(tmp_path, 100) == 100
    assert (tmp_path / "train-from-0.monitor.csv").read_bytes().decode().splitlines()[2:] == [
        "1.0,30,1.5,True",
        "0.0,50,4.0,False",
        "0.5,20,5.0,",  # the game in progress at the checkpoint, cut short there
    ]
    assert not (tmp_path / "train-from-120.monitor.csv").exists()
    before = (tmp_path / "train-from-0.monitor.csv").read_bytes()
    assert cut_monitor_logs(tmp_path, 100) == 100  # a second resume from it: the same
    assert (tmp_path / "train-from-0.monitor.csv").read_bytes() == before
    assert load_results(str(tmp_path))["l"].tolist() == [30, 50, 20]  # SB3 reads it
