"""A misspelt name on the command line: one line that names it and what was meant.

Each refusal names only the key at fault, with the closest valid names, and leaves no
run folder behind. ``sb3-prl train --conf`` reads a YAML of rl-zoo's format.
"""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from sb3_prl.run.cli import main


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    return _one_line(capsys.readouterr().err)


def _one_line(err: str) -> str:
    err = err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_a_misspelt_hyperparameter_is_named_with_the_closest_valid_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["train", "--runs-dir", str(tmp_path), "--steps", "200", "--no-progress"]
    assert main([*args, "--hyperparams", '{"learning_rat": 0.001}']) == 2
    err = _one_line_error(capsys)
    assert "takes no 'learning_rat' (did you mean 'learning_rate'" in err
    assert "batch_size" not in err  # the valid keys given are not listed
    assert list(tmp_path.iterdir()) == []


def test_a_misspelt_env_kwarg_is_named_alone(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["train", "--runs-dir", str(tmp_path), "--steps", "200", "--no-progress"]
    assert main([*args, "--env-kwargs", '{"max_subgoal_step": 5, "size": 7}']) == 2
    err = _one_line_error(capsys)
    assert "'max_subgoal_step'" in err and "'max_subgoal_steps'" in err
    assert "'size'" not in err.split("did you mean")[0]
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("entry", "said"),
    [
        # a misspelt key: named, with the one meant
        ({"learning_rat": 0.001}, ["dqn takes no 'learning_rat'", "'learning_rate'"]),
        # a schedule rl-zoo would fail to unpack, with a traceback, inside its own run
        (
            {"learning_rate": "lin_2e-4_1e-4_0.3"},
            ["learning_rate='lin_2e-4_1e-4_0.3'", "rl-zoo reads a number or lin_X only"],
        ),
    ],
)
def test_a_zoo_yaml_rl_zoo_cannot_use_names_the_file_and_the_key_before_it_runs(
    entry: dict[str, object],
    said: list[str],
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.chdir(tmp_path)
    conf = tmp_path / "my.yml"
    conf.write_text(yaml.safe_dump({"sb3_prl/KeyDoor-v0": {"n_timesteps": 200, **entry}}))
    args = ["zoo", "train", "--algo", "dqn", "--env", "sb3_prl/KeyDoor-v0", "-conf", str(conf)]
    assert main(args) == 2
    err = _one_line_error(capsys)
    assert f"{conf}: sb3_prl/KeyDoor-v0: {said[0]}" in err and said[1] in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["my.yml"]  # no logs/ folder


def test_train_reads_a_yaml_of_rl_zoos_format(tmp_path: Path) -> None:
    conf = tmp_path / "mine.yml"
    conf.write_text(
        "sb3_prl/KeyDoor-PRL-v0:\n"
        "  policy: MultiInputPolicy\n"
        "  n_timesteps: 300\n"
        "  learning_starts: 100\n"
        "  gamma: 0.8\n"
    )
    runs = tmp_path / "runs"
    args = ["train", "--runs-dir", str(runs), "--name", "mine", "--eval-games", "1"]
    assert main([*args, "--conf", str(conf), "--no-progress", "--checkpoint-freq", "0"]) == 0
    saved = yaml.safe_load((runs / "mine" / "config.yml").read_text())
    assert saved["total_timesteps"] == 300
    assert saved["hyperparams"] == {"learning_starts": 100, "gamma": 0.8}
    assert saved["env_kwargs"] == {"check_finite": True}  # on in sb3-prl train


def test_a_conf_without_an_entry_for_the_env_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    conf = tmp_path / "other.yml"
    conf.write_text("sb3_prl/Taxi-PRL-v0:\n  gamma: 0.9\n")
    assert main(["train", "--runs-dir", str(tmp_path / "runs"), "--conf", str(conf)]) == 2
    assert f"{conf}: no entry for sb3_prl/KeyDoor-PRL-v0" in _one_line_error(capsys)
    assert not (tmp_path / "runs").exists()


def test_an_unknown_env_id_is_refused_before_any_note(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["train", "--env", "NoSuchGrid-v0", "--runs-dir", str(tmp_path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""  # no "dqn.yml has no entry" in front of the error
    assert "Environment `NoSuchGrid` doesn't exist" in _one_line(captured.err)
    assert list(tmp_path.iterdir()) == []


def test_an_env_id_without_its_namespace_is_given_the_registered_one(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["train", "--env", "KeyDoor-PRL-v0", "--runs-dir", str(tmp_path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    err = _one_line(captured.err)
    assert "KeyDoor-PRL-v0 is not registered: did you mean sb3_prl/KeyDoor-PRL-v0?" in err
    assert "--gym-packages" not in err  # it is registered: no module is missing
    assert list(tmp_path.iterdir()) == []


def test_evaluate_of_a_bare_zip_is_given_the_registered_id_too(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model = tmp_path / "model.zip"
    model.write_bytes(b"not read: the id is checked first")
    assert main(["evaluate", str(model), "--env", "KeyDoor-PRL-v0", "--games", "1"]) == 2
    err = _one_line(capsys.readouterr().err)
    assert "KeyDoor-PRL-v0 is not registered: did you mean sb3_prl/KeyDoor-PRL-v0?" in err


def test_an_env_kwarg_of_the_wrong_type_is_named_with_the_env_it_broke(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["train", "--runs-dir", str(tmp_path), "--steps", "200", "--no-progress"]
    assert main([*args, "--env-kwargs", '{"size": "seven"}']) == 2
    err = _one_line_error(capsys)
    assert err.startswith(
        "sb3-prl train: error: --env-kwargs {'size': 'seven'}: sb3_prl/KeyDoor-PRL-v0 "
        "could not be built: '<=' not supported between instances of 'int' and 'str'"
    ), err
    assert "monitor_file" not in err and "was raised from" not in err  # not ours to show
    assert list(tmp_path.iterdir()) == []
