"""Checkpoints that cost little and lose nothing.

- By default a run checkpoints by wall time, and never spends more than 5% of it writing
  (a preallocated replay buffer is written whole at every checkpoint).
- Ctrl-C or SIGTERM writes a checkpoint, then stops in one line: the run resumes with
  every step and every transition.
- A full disk at the final model.zip is one line too, naming what is left to resume from.
"""

from __future__ import annotations

import errno
import signal
from pathlib import Path
from typing import Any

import gymnasium as gym
import pytest
from stable_baselines3 import DQN
from stable_baselines3.common.monitor import load_results

from sb3_prl.common.errors import CheckpointWriteError
from sb3_prl.run.cli import main
from sb3_prl.run.config import TrainConfig, load_config
from sb3_prl.run.run_folder import RunCheckpoints, checkpoints, logging_monitors
from sb3_prl.run.training import train

SMALL = {"learning_starts": 50, "buffer_size": 2_000}


class FakeClock:
    """0.1 s per agent step, plus what the checkpoint writes are said to take."""

    def __init__(self, write_s: float) -> None:
        self.write_s = write_s
        self.extra = 0.0
        self.model: Any = None

    def __call__(self) -> float:
        return 0.1 * self.model.num_timesteps + self.extra


@pytest.mark.parametrize(
    ("write_s", "expected_steps"),
    [
        # Cheap writes: one every 30 s (300 steps).
        (0.5, [300, 600, 900, 1200, 1500, 1800]),
        # 5 s a write: 100 s between two (1,000 steps), so writing stays under 5%.
        (5.0, [300, 1300]),
    ],
    ids=["every 30 s", "at most 5% of the time"],
)
def test_timed_checkpoints_come_every_interval_and_cost_at_most_5_percent(
    tmp_path: Path, write_s: float, expected_steps: list[int]
) -> None:
    env = gym.make("sb3_prl/KeyDoor-PRL-v0")
    model = DQN("MultiInputPolicy", env, train_freq=1, seed=0, **SMALL)
    clock = FakeClock(write_s)
    saver = RunCheckpoints(0, tmp_path, keep=10, every_s=30.0, clock=clock)
    clock.model = model
    write = saver.save_checkpoint

    def slow_write(step: int) -> None:
        write(step)
        clock.extra += write_s

    saver.save_checkpoint = slow_write  # type: ignore[method-assign]
    model.learn(2_000, callback=saver)
    assert sorted(step for step, *_ in checkpoints(tmp_path)) == expected_steps
    assert sum(saver.write_s) <= 0.05 * clock()


def signal_once(signum: int, at_step: int) -> None:
    """Send ``signum`` to this process at the ``at_step``-th step of any env made by
    :func:`signalling_keydoor` from now on, once."""
    SignalAt.pending = (signum, at_step)


class SignalAt(gym.Wrapper):
    """A user's Ctrl-C (or a scheduler's SIGTERM) in the middle of a rollout."""

    pending: tuple[int, int] | None = None

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.steps = 0

    def step(self, action: Any) -> Any:
        self.steps += 1
        if SignalAt.pending is not None and self.steps == SignalAt.pending[1]:
            signum, _ = SignalAt.pending
            SignalAt.pending = None
            signal.raise_signal(signum)
        return super().step(action)


def signalling_keydoor(monitor_file: str | None = None, **kwargs: Any) -> gym.Env:
    return SignalAt(gym.make("sb3_prl/KeyDoor-PRL-v0", monitor_file=monitor_file, **kwargs))


gym.register("SignalAtStep-v0", entry_point=signalling_keydoor)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_a_signal_writes_a_checkpoint_then_the_run_resumes_with_nothing_lost(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], signum: int
) -> None:
    signal_once(signum, at_step=250)
    argv = ["train", "--env", "SignalAtStep-v0", "--steps", "600", "--runs-dir", str(tmp_path)]
    argv += ["--name", "run", "--hyperparams", '{"learning_starts": 50, "buffer_size": 2000}']
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    assert main([*argv, "--eval-games", "1", "--no-progress"]) == 128 + signum
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
    run = tmp_path / "run"
    ((step, *_),) = checkpoints(run)
    assert 250 <= step <= 254  # at the rollout boundary after the signal (train_freq 4)
    name = signal.Signals(signum).name
    assert capsys.readouterr().err.splitlines() == [
        f"sb3-prl train: stopped by {name} at step {step}; the checkpoint of step {step} "
        f"is whole: continue with sb3-prl train --resume {run}"
    ]
    assert not (run / "model.zip").exists()

    config = load_config(run)
    config.runs_dir, config.name = str(tmp_path), "run"
    resumed = train(config, progress_bar=False, resume=True)
    model = resumed.model
    assert isinstance(model, DQN) and model.replay_buffer is not None
    assert model.num_timesteps == 600
    assert model.replay_buffer.size() == 600  # one transition per step: none lost
    env = model.get_env()
    assert env is not None
    (monitor,) = logging_monitors(env.envs[0])  # type: ignore[attr-defined]
    in_progress = 0 if monitor.needs_reset else len(monitor.rewards)
    assert load_results(str(run))["l"].sum() + in_progress == 600


def test_a_stop_without_checkpoints_is_python_s_own(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # --checkpoint-freq 0: no checkpoints, so a signal is not caught by the run. Python's
    # own handler is put in place first: a test runner's worker may hold another one.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    monkeypatch.setattr(SignalAt, "pending", None)
    signal_once(signal.SIGINT, at_step=100)
    config = TrainConfig(
        env_id="SignalAtStep-v0",
        total_timesteps=300,
        checkpoint_freq=0,
        hyperparams=dict(SMALL),
        runs_dir=str(tmp_path),
        name="run",
    )
    try:
        with pytest.raises(KeyboardInterrupt):
            train(config, progress_bar=False)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert not (tmp_path / "run" / "checkpoints").exists()


def test_a_full_disk_at_the_final_model_is_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    save = DQN.save

    def full_disk(self: DQN, path: Any, *args: Any, **kwargs: Any) -> None:
        if "checkpoints" in str(path):
            return save(self, path, *args, **kwargs)
        Path(path).write_bytes(bytes(4096))
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(DQN, "save", full_disk)
    argv = ["train", "--runs-dir", str(tmp_path), "--name", "run", "--steps", "300"]
    assert main([*argv, "--checkpoint-freq", "300", "--eval-games", "1", "--no-progress"]) == 2
    run = tmp_path / "run"
    assert capsys.readouterr().err.splitlines() == [
        f"sb3-prl train: error: {run}/model.zip: the disk is full (No space left on device, "
        "ENOSPC): the model of step 300 was not written; the checkpoint of step 300 is "
        f"whole: free space, then sb3-prl train --resume {run}"
    ]
    assert sorted(path.name for path in run.iterdir()) == [  # nothing half-written
        "checkpoints",
        "config.yml",
        "train-from-0.monitor.csv",
    ]


def test_a_full_disk_at_the_final_model_of_a_run_without_checkpoints(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def full_disk(self: DQN, path: Any, *args: Any, **kwargs: Any) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(DQN, "save", full_disk)
    config = TrainConfig(
        total_timesteps=100, checkpoint_freq=0, hyperparams=dict(SMALL), runs_dir=str(tmp_path)
    )
    with pytest.raises(CheckpointWriteError, match="no earlier checkpoint to resume from"):
        train(config, progress_bar=False)
