"""A training run killed with SIGKILL resumes from its last checkpoint and loses nothing;
while it ran, its folder was its own."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from stable_baselines3 import DQN

from sb3_prl.run.cli import main
from sb3_prl.run.lock import lock_path
from sb3_prl.run.run_folder import checkpoints


@pytest.mark.slow  # about 15-35 s: CI runs it with -m slow
def test_sigkill_then_resume_carries_on_steps_and_replay_buffer(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    command = [
        sys.executable,
        "-m",
        "sb3_prl.run.cli",
        "train",
        "--steps",
        "1500",
        "--checkpoint-freq",
        "300",
        "--hyperparams",
        '{"buffer_size": 5000}',
        "--eval-games",
        "2",
        "--no-progress",
        "--runs-dir",
        str(tmp_path),
        "--name",
        "killed",
    ]
    run = tmp_path / "killed"
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 120
    while not any(step >= 600 for step, *_ in checkpoints(run)):
        assert process.poll() is None, process.stdout.read().decode()  # type: ignore[union-attr]
        assert time.monotonic() < deadline, "no checkpoint within 120 s"
        time.sleep(0.2)
    # A second run into the folder, --force or not, is refused while the first trains.
    assert main([*command[3:], "--force", "--seed", "2", "--steps", "700"]) == 2
    (refusal,) = capsys.readouterr().err.splitlines()
    assert f"{run} is in use by another training run (PID {process.pid} on" in refusal
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    assert not (run / "model.zip").exists()  # it really died mid-run
    assert "seed: 0" in (run / "config.yml").read_text()  # the first run's, untouched
    last_step = checkpoints(run)[0][0]

    resumed = subprocess.run(
        [*command[:4], "--resume", str(run), "--no-progress"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert f"from step {last_step}" in resumed.stdout
    assert f"taking over the lock of PID {process.pid}, which is no longer running" in (
        resumed.stderr
    )
    assert not lock_path(run).exists()
    model = DQN.load(run / "model.zip")
    assert model.num_timesteps == 1500
    model.load_replay_buffer(checkpoints(run)[0][2])
    assert checkpoints(run)[0][0] == 1500
    # One transition per step from step 0, as in an unbroken run (a checkpoint is saved
    # once its step's transition is stored). A fresh restart would hold < 1500 - 600.
    assert model.replay_buffer is not None and model.replay_buffer.size() == 1500
    monitors = sorted(p.name for p in run.glob("*.monitor.csv"))
    assert monitors == ["train-from-0.monitor.csv", f"train-from-{last_step}.monitor.csv"]
    # The first CSV is cut back to the checkpoint (its game in progress cut short there):
    # the games played between it and the kill are not counted twice.
    logged = [
        sum(int(row.split(",")[1]) for row in (run / name).read_text().splitlines()[2:])
        for name in monitors
    ]
    assert logged[0] == last_step
    assert sum(logged) <= 1500
