"""Evaluate, publish and load back: a trained model travels with its PDDL files."""

from __future__ import annotations

import json
import pickle
import shutil
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cloudpickle
import cv2
import gymnasium as gym
import pytest
import yaml
from tampering import MARKER, RunsCode, tamper

from sb3_prl.common.errors import ConfigError
from sb3_prl.core.evaluation import evaluate_games
from sb3_prl.envs.keydoor import make_keydoor_prl_env
from sb3_prl.planning.domains import domain_files
from sb3_prl.run.cli import main
from sb3_prl.run.config import TrainConfig
from sb3_prl.run.models import load_model
from sb3_prl.run.publish import build_model_repo, load_published
from sb3_prl.run.safe_load import ModelLoadError, UntrustedModelError
from sb3_prl.run.sources import open_model_source
from sb3_prl.run.training import train


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    runs = tmp_path_factory.mktemp("runs")
    config = TrainConfig(
        total_timesteps=1_000, n_eval_games=3, runs_dir=str(runs), name="kd", checkpoint_freq=0
    )
    return train(config, progress_bar=False).run_dir


def test_publish_builds_the_hub_folder_offline(run_dir: Path, tmp_path: Path) -> None:
    folder = build_model_repo(run_dir, "sb3-prl/keydoor-dqn", tmp_path / "repo", n_games=4)
    names = {p.name for p in folder.iterdir()}
    assert names == {
        "model.zip",
        "config.yml",
        "env_kwargs.yml",
        "domain.pddl",
        "problem.pddl",
        "results.json",
        "README.md",
        "replay.mp4",
    }
    card = (folder / "README.md").read_text()
    metadata = yaml.safe_load(card.split("---")[1])
    assert metadata["library_name"] == "stable-baselines3"
    assert "sb3-prl" in metadata["tags"]
    metrics = {m["type"] for m in metadata["model-index"][0]["results"][0]["metrics"]}
    assert metrics == {"mean_reward", "success_rate"}
    video = cv2.VideoCapture(str(folder / "replay.mp4"))
    assert video.isOpened() and video.get(cv2.CAP_PROP_FRAME_COUNT) > 0
    assert not list(tmp_path.glob(".publish-*"))  # no staging folder left behind
    # A repository is for others to read: no file or folder is private to its maker.
    assert folder.stat().st_mode & 0o777 == 0o755
    assert {p.name: p.stat().st_mode & 0o777 for p in folder.iterdir()} == dict.fromkeys(
        names, 0o644
    )


def test_a_published_folder_loads_with_its_pddl_and_reproduces_its_evaluation(
    run_dir: Path, tmp_path: Path
) -> None:
    folder = build_model_repo(
        run_dir, "sb3-prl/keydoor-dqn", tmp_path / "repo", n_games=5, video=False
    )
    model, env = load_published(folder)
    assert Path(env.get_wrapper_attr("task").domain_file) == folder / "domain.pddl"
    published = json.loads((folder / "results.json").read_text())
    again = evaluate_games(model, env, n_games=5, seed=published["evaluation_seed"], group="schema")
    assert again.rewards == published["rewards"]
    assert again.success_rate == published["success_rate"]


def test_evaluate_command_prints_reward_success_and_subgoals(
    run_dir: Path, tmp_path: Path, capsys
) -> None:  # type: ignore[no-untyped-def]
    video = tmp_path / "eval.mp4"
    assert main(["evaluate", str(run_dir), "--games", "3", "--video", str(video)]) == 0
    out = capsys.readouterr().out
    assert "extrinsic reward" in out and "success rate" in out and "subgoal pickup" in out
    assert video.stat().st_size > 0


def test_evaluate_hides_its_progress_bar_with_no_progress_as_train_does(
    run_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["evaluate", str(run_dir), "--games", "2"]) == 0
    assert "evaluate: 100%" in capsys.readouterr().err  # tqdm's bar, on stderr
    assert main(["evaluate", str(run_dir), "--games", "2", "--no-progress"]) == 0
    shown = capsys.readouterr()
    assert "evaluate:" not in shown.err and "success rate" in shown.out


def _frames_in(video: Path) -> int:
    """The frames a video file holds, read back one by one (a header's count can lie)."""
    capture = cv2.VideoCapture(str(video))
    count = 0
    while capture.read()[0]:
        count += 1
    capture.release()
    return count


def test_a_video_shows_each_game_from_its_reset_to_after_its_last_step(
    run_dir: Path, tmp_path: Path
) -> None:
    # A frame before every step only would end the video one step early: a won game's
    # last frame, with the door open or the final score, would be missing.
    video = tmp_path / "games.mp4"
    args = ["evaluate", str(run_dir), "--games", "2", "--video", str(video), "--video-games", "2"]
    assert main(args) == 0
    source = open_model_source(run_dir)
    env = source.make_env()
    played = evaluate_games(source.load(env), env, 2, seed=0)
    assert _frames_in(video) == sum(played.lengths) + 2  # per game: its steps + 1


@pytest.mark.parametrize("damage", ["truncate", "garbage"])
def test_a_corrupt_model_zip_is_named(run_dir: Path, tmp_path: Path, damage: str) -> None:
    data = (run_dir / "model.zip").read_bytes()
    broken = tmp_path / "broken.zip"
    broken.write_bytes(data[: len(data) // 2] if damage == "truncate" else b"not a zip" * 100)
    with pytest.raises(ModelLoadError, match=r"broken.zip: not a readable dqn model zip"):
        load_model(broken)


# ------------------------------------------------------------ publish: which results
def test_publish_uses_the_runs_own_evaluation_and_says_so(run_dir: Path, tmp_path: Path) -> None:
    folder = build_model_repo(run_dir, "sb3-prl/keydoor-dqn", tmp_path / "repo", video=False)
    own = json.loads((run_dir / "results.json").read_text())
    published = json.loads((folder / "results.json").read_text())
    assert published["n_games"] == own["evaluation"]["n_games"] == 3
    assert published["rewards"] == own["evaluation"]["rewards"]
    assert published["evaluation_seed"] == own["evaluation_seed"] == 10_000
    assert published["evaluation"].startswith("the run's own, at the end of training: 3 greedy")
    assert "Evaluation: the run's own, at the end of training" in (folder / "README.md").read_text()
    # What the card claims, the published folder reproduces.
    model, env = load_published(folder)
    again = evaluate_games(model, env, 3, seed=published["evaluation_seed"], group="schema")
    assert again.rewards == published["rewards"]


def test_a_published_folder_publishes_again_with_its_own_evaluation(
    run_dir: Path, tmp_path: Path
) -> None:
    first = build_model_repo(run_dir, "sb3-prl/keydoor-dqn", tmp_path / "one", video=False)
    again = build_model_repo(first, "them/keydoor-dqn", tmp_path / "two", video=False)
    before = json.loads((first / "results.json").read_text())
    after = json.loads((again / "results.json").read_text())
    assert after["rewards"] == before["rewards"] and after["n_games"] == 3
    assert after["evaluation"] == before["evaluation"]  # how it was played, unchanged
    assert after["evaluation_seed"] == before["evaluation_seed"] == 10_000


def test_publish_a_bare_zip_with_its_env_evaluates_it_and_says_so(
    run_dir: Path, tmp_path: Path
) -> None:
    bare = tmp_path / "downloaded.zip"
    bare.write_bytes((run_dir / "model.zip").read_bytes())
    out = tmp_path / "repo"
    args = ["publish", str(bare), "--repo-id", "a/b", "--out", str(out), "--no-video"]
    assert main([*args, "--env", "sb3_prl/KeyDoor-PRL-v0", "--games", "2"]) == 0
    results = json.loads((out / "results.json").read_text())
    assert results["n_games"] == 2 and results["evaluation"].startswith("played when publishing")


def test_publish_hides_its_progress_bar_with_no_progress(
    run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["publish", str(run_dir), "--repo-id", "a/b", "--no-video"]
    assert main([*args, "--out", str(tmp_path / "shown")]) == 0
    assert "publish: 100%" in capsys.readouterr().err  # tqdm's bar, on stderr
    assert main([*args, "--out", str(tmp_path / "hidden"), "--no-progress"]) == 0
    shown = capsys.readouterr()
    assert "publish:" not in shown.err and "built the model repository" in shown.out


# --------------------------------------------- publish: a user's env that cannot render
def keydoor_that_cannot_render() -> gym.Env:
    """A user's first factory: the key-door env under PRL, and no keywords at all."""
    return make_keydoor_prl_env()


def keydoor_with_its_own_pddl(**kwargs: Any) -> gym.Env:
    """A user's factory that names its PDDL files itself and hands the rest on."""
    domain, problem = domain_files("keydoor")
    return make_keydoor_prl_env(domain=domain, problem=problem, **kwargs)


USER_FACTORIES = {
    "test_publish/PlainKeyDoor-v0": keydoor_that_cannot_render,
    "test_publish/OwnPddlKeyDoor-v0": keydoor_with_its_own_pddl,
}


@pytest.fixture
def user_envs() -> Iterator[None]:
    for env_id, factory in USER_FACTORIES.items():
        gym.register(env_id, entry_point=factory)
    yield
    for env_id in USER_FACTORIES:
        del gym.registry[env_id]


def _run_on(env_id: str, run_dir: Path, folder: Path) -> Path:
    """The key-door run, as if trained on ``env_id`` (the same env, by another factory)."""
    shutil.copytree(run_dir, folder)
    config = yaml.safe_load((folder / "config.yml").read_text())
    (folder / "config.yml").write_text(yaml.safe_dump({**config, "env_id": env_id}))
    return folder


@pytest.fixture
def plain_run(run_dir: Path, tmp_path: Path, user_envs: None) -> Path:
    """The key-door run, as if trained on an id whose factory takes no render_mode."""
    return _run_on("test_publish/PlainKeyDoor-v0", run_dir, tmp_path / "plain")


def test_publish_of_an_env_that_cannot_render_has_no_video_and_says_why(
    plain_run: Path, tmp_path: Path
) -> None:
    out = tmp_path / "repo"
    reason = r"without a replay video: test_publish/PlainKeyDoor-v0 cannot render .*--no-video"
    with pytest.warns(UserWarning, match=reason):
        assert main(["publish", str(plain_run), "--repo-id", "a/b", "--out", str(out)]) == 0
    assert (out / "model.zip").is_file() and (out / "results.json").is_file()
    assert not (out / "replay.mp4").exists()


@pytest.mark.parametrize("env_id", list(USER_FACTORIES))
def test_a_factory_that_takes_no_pddl_or_sets_its_own_loads_its_published_folder(
    env_id: str, run_dir: Path, tmp_path: Path, user_envs: None
) -> None:
    # load_published hands the folder's PDDL to the factory as domain= and problem=; a
    # factory that takes none, or names its own (once a TypeError: "got multiple values
    # for keyword argument 'domain'"), is made as it is, on the same PDDL.
    run = _run_on(env_id, run_dir, tmp_path / "run")
    folder = build_model_repo(run, "a/b", tmp_path / "repo", video=False)
    model, env = load_published(folder)
    published = json.loads((folder / "results.json").read_text())
    again = evaluate_games(model, env, 3, seed=published["evaluation_seed"], group="schema")
    assert again.rewards == published["rewards"]


def test_a_factory_whose_own_pddl_is_not_the_folders_is_refused_with_the_fix(
    run_dir: Path, tmp_path: Path, user_envs: None
) -> None:
    run = _run_on("test_publish/OwnPddlKeyDoor-v0", run_dir, tmp_path / "run")
    folder = build_model_repo(run, "a/b", tmp_path / "repo", video=False)
    with (folder / "problem.pddl").open("a") as problem:
        problem.write("; edited after training\n")
    expected = (
        r"OwnPddlKeyDoor-v0's factory sets its own domain and problem \(multiple values for "
        r"keyword argument 'domain'\), not the folder's \(problem.pddl: .*let the factory "
        r"take domain= and problem="
    )
    with pytest.raises(ConfigError, match=expected):
        load_published(folder)


# ------------------------------------------------- loading what someone else published
@pytest.fixture
def published(run_dir: Path, tmp_path: Path) -> Path:
    return build_model_repo(run_dir, "sb3-prl/keydoor-dqn", tmp_path / "repo", video=False)


def test_a_zip_entry_that_would_run_code_is_refused_named_and_never_run(
    published: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    marker = tmp_path / MARKER
    pickle.loads(pickle.dumps(RunsCode(marker)))  # the payload works: it makes the file
    assert marker.exists()
    marker.unlink()
    tamper(published / "model.zip", published / "evil.zip", "policy_class", RunsCode(marker))
    (published / "evil.zip").replace(published / "model.zip")
    with pytest.raises(UntrustedModelError, match=r"model.zip: entry 'policy_class' refers to "):
        load_published(published)
    assert main(["evaluate", str(published), "--games", "1"]) == 2
    err = capsys.readouterr().err
    assert "entry 'policy_class' refers to pathlib" in err and "--trust" in err
    assert not marker.exists()


def test_loading_by_default_unpickles_nothing_and_acts_as_sb3s_load(
    published: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    trusted, env = load_published(published, trust=True)

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("something was unpickled")

    monkeypatch.setattr(cloudpickle, "loads", refuse)
    monkeypatch.setattr(pickle, "loads", refuse)
    safe, _ = load_published(published)
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        action, _ = safe.predict(obs, deterministic=True)
        assert action == trusted.predict(obs, deterministic=True)[0]
        obs, *_ = env.step(action)
    assert type(safe.policy) is type(trusted.policy)
    assert safe.observation_space == trusted.observation_space


def test_a_config_may_import_only_from_sb3_prl_or_modules_the_user_names(
    published: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    marker = tmp_path / MARKER
    module = tmp_path / "their_atoms.py"
    module.write_text(f"open({str(marker)!r}, 'w').close()\ndef subgoal(action): return None\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    config = yaml.safe_load((published / "config.yml").read_text())
    config["env_kwargs"] = {"subgoal_fn": "their_atoms:subgoal"}
    (published / "config.yml").write_text(yaml.safe_dump(config))
    with pytest.raises(UntrustedModelError, match=r"env_kwargs.subgoal_fn=.*module 'their_atoms'"):
        load_published(published)
    assert not marker.exists() and "their_atoms" not in sys.modules
    load_published(published, gym_packages=["their_atoms"])  # the user named it
    assert marker.exists()


def test_publish_closes_every_env_it_makes(
    run_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from sb3_prl.run.sources import ModelSource

    made: list[object] = []
    closed: list[object] = []
    original = ModelSource.make_env

    def tracked(self: ModelSource, **extra: object) -> object:
        env = original(self, **extra)
        made.append(env)
        close = env.close

        def close_and_count() -> None:
            closed.append(env)
            close()

        env.close = close_and_count  # type: ignore[method-assign]
        return env

    monkeypatch.setattr(ModelSource, "make_env", tracked)
    build_model_repo(run_dir, "sb3-prl/keydoor-dqn", tmp_path / "repo", n_games=2)
    assert len(made) == 3  # the model's, the evaluation's and the video's
    assert {id(env) for env in closed} == {id(env) for env in made}
