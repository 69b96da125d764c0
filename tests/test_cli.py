"""The sb3-prl command, as a user types it."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from sb3_prl import domain_files
from sb3_prl.run.cli import main

CONFIGS = Path(__file__).resolve().parent.parent / "zoo_configs"
EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def test_plan_prints_a_numbered_plan(capsys) -> None:  # type: ignore[no-untyped-def]
    domain, problem = domain_files("keydoor")
    assert main(["plan", str(domain), str(problem)]) == 0
    out = capsys.readouterr().out
    assert "  1. (move c1-5 c1-4)" in out and "(open c2-3 c3-3)" in out and "cost 9" in out


def test_plan_on_a_broken_file_exits_2_naming_it(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    domain, _ = domain_files("keydoor")
    broken = tmp_path / "broken.pddl"
    broken.write_text("(define (problem p) (:domain keydoor) (:objects a - cell)")
    assert main(["plan", str(domain), str(broken)]) == 2
    assert "broken.pddl:1: missing closing parenthesis" in capsys.readouterr().err


def test_train_saves_model_config_monitor_and_curve(tmp_path: Path) -> None:
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "sb3_prl.run.cli",
            "train",
            "--steps",
            "800",
            "--eval-games",
            "3",
            "--runs-dir",
            str(tmp_path),
            "--name",
            "smoke",
            "--checkpoint-freq",
            "400",
            "--no-progress",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "success rate" in result.stdout
    run = tmp_path / "smoke"
    for name in (
        "model.zip",
        "config.yml",
        "train-from-0.monitor.csv",
        "learning_curve.png",
        "results.json",
    ):
        assert (run / name).is_file(), name
    assert yaml.safe_load((run / "config.yml").read_text())["total_timesteps"] == 800
    assert json.loads((run / "results.json").read_text())["evaluation"]["n_games"] == 3
    assert (run / "checkpoints" / "model_800_steps.zip").is_file()
    assert (run / "checkpoints" / "model_replay_buffer_800_steps.pkl").is_file()


def test_train_rejects_bad_json_kwargs() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "sb3_prl.run.cli", "train", "--env-kwargs", "{size: 9}"],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2 and "not valid JSON" in result.stderr


# --------------------------------------------------------------------------- helpers
SB3_PRL = str(Path(sys.executable).parent / "sb3-prl")  # the console script, as users run it


def sb3_prl(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([SB3_PRL, *args], cwd=cwd, capture_output=True, text=True, timeout=240)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from sb3_prl.run.config import TrainConfig
    from sb3_prl.run.training import train

    runs = tmp_path_factory.mktemp("runs")
    config = TrainConfig(
        total_timesteps=600, n_eval_games=2, runs_dir=str(runs), name="kd", checkpoint_freq=300
    )
    return train(config, progress_bar=False).run_dir


def zoo_folder(root: Path, model_zip: Path) -> Path:
    """An rl-zoo run folder as rl-zoo writes it: OrderedDict-tagged YAML, <env>.zip."""
    from collections import OrderedDict

    run = root / "logs" / "dqn" / "sb3_prl-KeyDoor-v0_1"
    (run / "sb3_prl-KeyDoor-v0").mkdir(parents=True)
    shutil.copy(model_zip, run / "sb3_prl-KeyDoor-v0.zip")
    entry = yaml.safe_load((CONFIGS / "dqn.yml").read_text())["sb3_prl/KeyDoor-v0"]
    config = OrderedDict(sorted(entry.items()))
    args = OrderedDict(algo="dqn", env="sb3_prl/KeyDoor-v0", env_kwargs=None, seed=3)
    args.update(gym_packages=["sb3_prl"], n_timesteps=600)
    # yaml.dump (not safe_dump) writes rl-zoo's !!python/object/apply:collections.OrderedDict
    (run / "sb3_prl-KeyDoor-v0" / "config.yml").write_text(yaml.dump(config))
    (run / "sb3_prl-KeyDoor-v0" / "args.yml").write_text(yaml.dump(args))
    assert "OrderedDict" in (run / "sb3_prl-KeyDoor-v0" / "args.yml").read_text()
    return run


# --------------------------------------------------------------- evaluate: folders
def test_evaluate_reads_train_runs_checkpoints_zoo_runs_and_bare_zips(
    run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bare = tmp_path / "downloaded.zip"
    shutil.copy(run_dir / "model.zip", bare)
    zoo = zoo_folder(tmp_path, run_dir / "model.zip")
    cases = {
        "train run": [str(run_dir)],
        "checkpoint": [str(run_dir / "checkpoints" / "model_300_steps.zip")],
        "rl-zoo run": [str(zoo)],
        "model zip": [str(bare), "--env", "sb3_prl/KeyDoor-PRL-v0", "--env-kwargs", "{}"],
    }
    for kind, args in cases.items():
        assert main(["evaluate", *args, "--games", "2"]) == 0, kind
        out = capsys.readouterr().out
        assert ", 2 games:" in out and "success rate" in out, (kind, out)
    assert main(["evaluate", str(zoo), "--games", "1"]) == 0
    assert "(rl-zoo run) on sb3_prl/KeyDoor-v0, 1 games:" in capsys.readouterr().out


def test_evaluate_a_bare_zip_without_env_says_to_pass_env(run_dir: Path, tmp_path: Path) -> None:
    bare = tmp_path / "downloaded.zip"
    shutil.copy(run_dir / "model.zip", bare)
    result = sb3_prl("evaluate", str(bare))
    assert result.returncode == 2
    assert "downloaded.zip is a bare model zip: pass --env ID" in result.stderr
    assert "Traceback" not in result.stderr


def test_zoo_yaml_is_read_safely(tmp_path: Path, run_dir: Path) -> None:
    from sb3_prl.run.zoo_files import read_yaml

    zoo = zoo_folder(tmp_path, run_dir / "model.zip")
    args = read_yaml(zoo / "sb3_prl-KeyDoor-v0" / "args.yml")
    assert args["env"] == "sb3_prl/KeyDoor-v0" and isinstance(args, dict)
    evil = tmp_path / "evil.yml"
    evil.write_text(f"!!python/object/apply:os.system ['touch {tmp_path / 'pwned'}']\n")
    with pytest.raises(ValueError, match=r"evil.yml: not YAML that can be read safely"):
        read_yaml(evil)
    assert not (tmp_path / "pwned").exists()


def test_a_truncated_zip_is_one_line_naming_the_file(run_dir: Path, tmp_path: Path) -> None:
    data = (run_dir / "model.zip").read_bytes()
    for cut in (0.1, 0.5):  # one keeps an inner zip (SB3: "No data found"), one does not
        broken = tmp_path / f"cut{int(cut * 10)}.zip"
        broken.write_bytes(data[: int(len(data) * cut)])
        result = sb3_prl("evaluate", str(broken), "--env", "sb3_prl/KeyDoor-PRL-v0")
        assert result.returncode == 2, result.stderr
        lines = result.stderr.strip().splitlines()
        assert len(lines) == 1 and f"{broken}: not a readable dqn model zip" in lines[0], lines


# ----------------------------------------------------------------------- evaluate: video
def test_video_records_only_the_first_games_in_a_browser_codec(
    run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    counts = {}
    for n in (1, 2):
        video = tmp_path / f"games{n}.mp4"
        args = ["evaluate", str(run_dir), "--games", "3", "--video", str(video)]
        assert main([*args, "--video-games", str(n)]) == 0
        out = capsys.readouterr().out
        assert f"the first {n} game" in out
        codec = out.split(f"video: {video} (")[1].split(",")[0]
        assert codec in ("H.264", "VP9"), out  # what browsers and the Hub play
        capture = cv2.VideoCapture(str(video))
        counts[n] = capture.get(cv2.CAP_PROP_FRAME_COUNT)
        fourcc = int(capture.get(cv2.CAP_PROP_FOURCC)).to_bytes(4, "little").decode()
        assert fourcc.lower() in ("avc1", "h264", "vp90", "vp09"), fourcc
    # the untrained agent plays 100-step games: a game's frames are its reset's and one
    # after each step, 101, and two games 202
    assert counts == {1: 101, 2: 202}


def test_a_stopped_video_recording_leaves_no_file(run_dir: Path, tmp_path: Path) -> None:
    videos = tmp_path / "videos"
    args = ["evaluate", str(run_dir), "--games", "1000", "--video-games", "1000"]
    with subprocess.Popen([SB3_PRL, *args, "--video", str(videos / "game.mp4")]) as command:
        deadline = time.monotonic() + 120
        while not any(p.stat().st_size for p in videos.glob("*")):  # frames are written
            assert command.poll() is None and time.monotonic() < deadline
            time.sleep(0.1)
        command.terminate()  # SIGTERM, as kill and job schedulers send it
        assert command.wait(timeout=60) == 128 + signal.SIGTERM
    assert list(videos.iterdir()) == []  # neither the video nor its partial file


def test_a_video_is_written_as_it_is_played_and_never_half(tmp_path: Path) -> None:
    from sb3_prl.run.video import VideoRecorder

    frame = np.zeros((32, 48, 3), np.uint8)
    recorder = VideoRecorder(tmp_path / "game.mp4", fps=10)
    for _ in range(5):
        recorder.append(frame)
    partial = [p for p in tmp_path.iterdir() if p.name != "game.mp4"]
    assert len(partial) == 1 and partial[0].stat().st_size > 0  # written, not kept in memory
    assert not (tmp_path / "game.mp4").exists()
    assert recorder.close() in ("H.264", "VP9")
    assert [p.name for p in tmp_path.iterdir()] == ["game.mp4"]
    assert cv2.VideoCapture(str(tmp_path / "game.mp4")).get(cv2.CAP_PROP_FRAME_COUNT) == 5

    other = VideoRecorder(tmp_path / "other.mp4")
    other.append(frame)
    with pytest.raises(ValueError, match=r"frame of shape \(10, 10, 3\) in a 32x48 video"):
        other.append(np.zeros((10, 10, 3), np.uint8))
    assert [p.name for p in tmp_path.iterdir()] == ["game.mp4"]  # nothing half-written
    with pytest.raises(ValueError, match="no frames to write"):
        VideoRecorder(tmp_path / "none.mp4").close()


# ---------------------------------------------------------------------------- train
def test_train_refuses_to_overwrite_a_run_unless_forced(tmp_path: Path) -> None:
    args = ["train", "--steps", "200", "--eval-games", "1", "--checkpoint-freq", "0"]
    args += ["--no-progress", "--runs-dir", str(tmp_path), "--name", "twice"]
    assert main(args) == 0
    results = (tmp_path / "twice" / "results.json").read_text()
    again = sb3_prl(*args)
    assert again.returncode == 2 and "already holds a run: pass --force" in again.stderr
    assert (tmp_path / "twice" / "results.json").read_text() == results
    assert main([*args, "--force", "--seed", "1"]) == 0
    assert yaml.safe_load((tmp_path / "twice" / "config.yml").read_text())["seed"] == 1
    assert [p.name for p in tmp_path.iterdir()] == ["twice"]


def test_a_train_that_fails_before_learning_leaves_nothing_behind(tmp_path: Path) -> None:
    args = ["train", "--steps", "200", "--eval-games", "1", "--no-progress"]
    args += ["--runs-dir", str(tmp_path), "--name", "bad"]
    assert main([*args, "--hyperparams", '{"no_such_argument": 1}']) == 2
    assert not (tmp_path / "bad").exists()
    # Forced over a good run, a failing one puts the good one back.
    assert main([*args, "--checkpoint-freq", "0"]) == 0
    before = sorted(p.name for p in (tmp_path / "bad").iterdir())
    assert main([*args, "--force", "--hyperparams", '{"no_such_argument": 1}']) == 2
    assert sorted(p.name for p in (tmp_path / "bad").iterdir()) == before
    assert [p.name for p in tmp_path.iterdir()] == ["bad"]


USER_ENV = '''
"""A user's own env: a plain id, a plain factory (no monitor_file=), no Monitor."""
import gymnasium as gym
from sb3_prl import PlannerGuidedWrapper
from sb3_prl.envs.keydoor import KeyDoorEnv

def make(size=7):
    return PlannerGuidedWrapper(
        KeyDoorEnv(size), domain="keydoor", problem="keydoor",
        atoms="sb3_prl.envs.keydoor:keydoor_atoms",
    )

gym.register("MyGrid-PRL-v0", entry_point=make)
'''


def test_train_on_a_users_plain_registered_env_with_gym_packages(tmp_path: Path) -> None:
    (tmp_path / "mygrid.py").write_text(USER_ENV)
    result = sb3_prl(
        "train",
        "--env",
        "MyGrid-PRL-v0",
        "--gym-packages",
        "mygrid",  # found in the current folder, no PYTHONPATH
        "--steps",
        "300",
        "--hyperparams",
        '{"buffer_size": 1000}',
        "--eval-games",
        "1",
        "--no-progress",
        cwd=tmp_path,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    assert "note:" not in result.stdout  # --hyperparams chose the buffer: nothing to warn of
    run = tmp_path / "runs" / "dqn-MyGrid-PRL-v0-seed0"
    config = yaml.safe_load((run / "config.yml").read_text())
    assert config["gym_packages"] == ["mygrid"] and config["hyperparams"] == {"buffer_size": 1000}
    # A Monitor went on the base env, inside the wrapper: its rows are games, not subgoals.
    rows = (run / "train-from-0.monitor.csv").read_text().splitlines()[2:]
    assert rows and all(int(float(row.split(",")[1])) > 1 for row in rows)
    # A 'module:Env-v0' id makes a run folder name without ':'.
    from sb3_prl.run.config import TrainConfig

    assert TrainConfig(env_id="mygrid:MyGrid-PRL-v0").run_name() == "dqn-mygrid-MyGrid-PRL-v0-seed0"


def test_zoo_configs_are_the_one_source_of_hyperparameters(tmp_path: Path) -> None:
    from sb3_prl.run.config import KEYDOOR_DQN

    entry = yaml.safe_load((CONFIGS / "dqn.yml").read_text())["sb3_prl/KeyDoor-PRL-v0"]
    expected = {k: v for k, v in entry.items() if k not in ("policy", "n_timesteps")}
    expected["policy_kwargs"] = {"net_arch": [64, 64]}
    assert expected == KEYDOOR_DQN
    args = ["train", "--steps", "100", "--eval-games", "1", "--no-progress"]
    assert main([*args, "--checkpoint-freq", "0", "--runs-dir", str(tmp_path), "--name", "z"]) == 0
    saved = yaml.safe_load((tmp_path / "z" / "config.yml").read_text())
    assert saved["hyperparams"]["gamma"] == entry["gamma"] == 0.9
    assert saved["policy"] == entry["policy"]
    # The example takes them from there too, instead of a copy.
    example = (EXAMPLES / "train_keydoor.py").read_text()
    assert 'zoo_hyperparams("sb3_prl/KeyDoor-PRL-v0"' in example and "gamma=" not in example


@pytest.fixture
def env_without_entry() -> Iterator[str]:
    """A user's own id: the key-door env under a name no zoo_configs file has an entry for."""
    import gymnasium as gym

    env_id = "MyOwnGrid-PRL-v0"
    gym.register(env_id, entry_point="sb3_prl.envs.keydoor:make_keydoor_prl_env")
    yield env_id
    del gym.registry[env_id]


@pytest.mark.parametrize(
    "given",
    [[], ["--hyperparams", '{"buffer_size": 1000}'], ["--conf", "mine.yml"]],
    ids=["sb3-defaults", "hyperparams", "conf"],
)
def test_a_run_on_sb3s_defaults_says_once_what_its_replay_buffer_will_take(
    given: list[str],
    env_without_entry: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.chdir(tmp_path)
    Path("mine.yml").write_text(f"{env_without_entry}:\n  buffer_size: 1000\n")
    args = ["train", "--env", env_without_entry, "--steps", "100", "--eval-games", "1"]
    assert main([*args, "--checkpoint-freq", "0", "--no-progress", *given]) == 0
    notes = [line for line in capsys.readouterr().out.splitlines() if line.startswith("note:")]
    if given:  # the user chose the hyperparameters: nothing to warn of
        assert notes == []
        return
    # SB3's 1,000,000 steps of the key-door's observation and next one (92 float32 each)
    (note,) = notes
    assert f"dqn.yml has no entry for {env_without_entry}" in note
    assert "whose replay buffer of 1,000,000 steps takes about 756 MB in memory" in note
    assert "--conf FILE" in note and "--hyperparams" in note


def test_a_conf_entry_replaces_the_shipped_one_whole(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    conf = tmp_path / "mine.yml"  # the base key-door env, with no env_wrapper
    conf.write_text("sb3_prl/KeyDoor-v0:\n  policy: MlpPolicy\n  buffer_size: 1000\n")
    args = ["train", "--env", "sb3_prl/KeyDoor-v0", "--conf", str(conf), "--steps", "100"]
    args += ["--eval-games", "1", "--checkpoint-freq", "0", "--no-progress"]
    assert main([*args, "--runs-dir", str(tmp_path), "--name", "mine"]) == 0
    saved = yaml.safe_load((tmp_path / "mine" / "config.yml").read_text())
    assert saved["env_wrapper"] is None  # not dqn.yml's PlannerGuidedWrapper
    assert "note:" not in capsys.readouterr().out


def test_train_help_states_its_defaults(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("COLUMNS", "200")  # argparse wraps at hyphens too: one line each
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    helps: dict[str, str] = {}
    for line in capsys.readouterr().out.splitlines():
        if line.startswith("  -"):  # an option's first line; the next ones are indented more
            option = line.split()[0].rstrip(",")
            helps[option] = line
        elif line.startswith("    ") and helps:
            helps[option] += " " + line.strip()
    said = {
        "--env": "(default: sb3_prl/KeyDoor-PRL-v0)",
        "--seed": "default 0",
        "--runs-dir": "default: runs",
        "--eval-games": "(default 50)",
        "--checkpoint-freq": "(default: every --checkpoint-minutes)",
    }
    for option, default in said.items():
        assert default in " ".join(helps[option].split()), helps[option]


def test_defaults_the_help_states_and_one_torch_thread(run_dir: Path) -> None:
    import torch

    from sb3_prl.run import cli, config

    assert cli.DEFAULT_EVAL_GAMES == config.DEFAULT_EVAL_GAMES == 50  # one constant
    parser = cli._build_parser()
    assert parser.parse_args(["train"]).eval_games == 50
    assert parser.parse_args(["evaluate", "x"]).games == 50
    assert parser.parse_args(["publish", "x", "--repo-id", "a/b"]).games is None  # the run's
    torch.set_num_threads(2)
    assert main(["evaluate", str(run_dir), "--games", "1"]) == 0
    assert torch.get_num_threads() == 1
