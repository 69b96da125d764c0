"""A downloaded model folder runs no code and touches no file outside itself.

Each probe plants a payload that would leave a marker file, then loads the folder the
default (safe) way: through ``load_published`` and through ``sb3-prl evaluate``. The
load is refused in one line, or goes on safely; either way no marker appears.
"""

from __future__ import annotations

import os
import re
import sys
import time
import zipfile
from pathlib import Path

import pytest
import yaml
from numpy.testing._private.utils import runstring
from tampering import MARKER, Raw, RunsCode, edit_data, tamper

from sb3_prl.common.errors import ConfigError
from sb3_prl.planning import PDDLError
from sb3_prl.planning.domains import domains_root
from sb3_prl.run.cli import main
from sb3_prl.run.config import TrainConfig
from sb3_prl.run.publish import build_model_repo, load_published
from sb3_prl.run.training import plot_learning_curve, train


def _train_taxi(runs_dir: Path, **hyperparams: object) -> Path:
    config = TrainConfig(
        env_id="sb3_prl/Taxi-PRL-v0",
        total_timesteps=300,
        n_eval_games=2,
        runs_dir=str(runs_dir),
        hyperparams={"learning_starts": 100, "buffer_size": 500, **hyperparams},
        checkpoint_freq=0,
    )
    return train(config, progress_bar=False).run_dir


@pytest.fixture(scope="module")
def taxi_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _train_taxi(tmp_path_factory.mktemp("runs"))


@pytest.fixture
def folder(taxi_run: Path, tmp_path: Path) -> Path:
    """A published Taxi folder, as someone else's download."""
    return build_model_repo(taxi_run, "them/taxi", tmp_path / "download", video=False)


def _edit_config(folder: Path, **changes: object) -> None:
    config = yaml.safe_load((folder / "config.yml").read_text())
    config.update(changes)
    (folder / "config.yml").write_text(yaml.safe_dump(config))


def _refused_both_ways(folder: Path, match: str, capsys: pytest.CaptureFixture[str]) -> str:
    with pytest.raises(ConfigError, match=match):
        load_published(folder)
    assert main(["evaluate", str(folder), "--games", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err  # one line, no traceback
    return err


def test_a_published_taxi_folder_loads_back_and_plays(folder: Path) -> None:
    model, env = load_published(folder)
    assert Path(env.get_wrapper_attr("task").domain_file) == folder / "domain.pddl"
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)


@pytest.mark.parametrize(
    ("module_part", "name"),
    [
        ("payload", "Taxi-v4"),
        ("c5.payload", "Taxi-v4"),
        ("this", "Taxi-v4"),
        ("payload", "x y"),  # not an id gym could register, but gym.make imports first
        ("1payload", "Taxi-v4"),  # not an identifier, but importlib finds 1payload.py
        ("(payload", "Taxi-v4"),  # begins like PDDL, but importlib finds (payload.py
    ],
)
def test_a_gym_id_with_a_module_part_imports_nothing(
    folder: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    module_part: str,
    name: str,
) -> None:
    marker = tmp_path / MARKER
    package = tmp_path / "c5"
    package.mkdir()
    (package / "__init__.py").write_text("")
    for where in (tmp_path / f"{m}.py" for m in ("payload", "1payload", "(payload")):
        where.write_text(f"open({str(marker)!r}, 'w').close()\n")
    for where in (package / "payload.py",):
        where.write_text(f"open({str(marker)!r}, 'w').close()\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.chdir(tmp_path)
    _edit_config(folder, env_kwargs={"env_id": f"{module_part}:{name}"})
    err = _refused_both_ways(folder, rf"imports module '{re.escape(module_part)}': refused", capsys)
    assert f"env_kwargs.env_id='{module_part}:{name}'" in err
    assert not marker.exists()
    assert module_part not in sys.modules


def test_a_callable_named_in_env_kwargs_is_defined_in_an_allowed_module(
    folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # sb3_prl.run.envs imported SB3's ResultsWriter, which writes a file when called
    _edit_config(folder, env_kwargs={"subgoal_fn": "sb3_prl.run.envs:ResultsWriter"})
    err = _refused_both_ways(folder, r"imports module 'stable_baselines3.common.monitor'", capsys)
    assert "env_kwargs.subgoal_fn='sb3_prl.run.envs:ResultsWriter' (defined in" in err


def test_the_current_folder_is_searched_only_while_gym_packages_are_imported(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Run from inside a downloaded folder, a file there (minigrid.py) must not shadow an
    # installed module imported later; a package you name is still found there.
    from sb3_prl.run.envs import import_gym_packages

    (tmp_path / "yourpkg.py").write_text("FOUND = True\n")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    monkeypatch.delitem(sys.modules, "yourpkg", raising=False)
    import_gym_packages(["yourpkg"])
    assert sys.modules["yourpkg"].FOUND
    assert str(tmp_path) not in sys.path


def test_a_config_puts_not_the_current_folder_on_the_import_path(
    folder: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # rl-zoo imports gym packages from the current folder too; a package the user names
    # may live there, but a download run from its own folder must not make its files
    # importable by listing a gym package.
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p not in ("", str(tmp_path))])
    _edit_config(folder, gym_packages=["sb3_prl"])
    load_published(folder)
    assert str(tmp_path) not in sys.path


@pytest.mark.parametrize(
    ("wrapper", "named"),
    [
        # an allowed module's attribute that is another module: its functions follow
        ("sb3_prl.run.envs:gym.spaces.box.cast", "imports module 'gymnasium'"),
        # a name an allowed module imported from elsewhere is that other module's
        ("sb3_prl.run.safe_load:dataclass", "imports module 'dataclasses'"),
        # an sb3_prl function, not a Wrapper class: it would be called with the env
        ("sb3_prl.envs.keydoor:keydoor_atoms", "is a function, not a gymnasium Wrapper class"),
    ],
)
def test_an_env_wrapper_is_a_wrapper_class_of_an_allowed_module(
    folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], wrapper: str, named: str
) -> None:
    marker = tmp_path / MARKER
    # Two chained "wrappers" that, unchecked, write the marker: typing.cast returns its
    # second argument, and exec runs it.
    _edit_config(
        folder,
        env_wrapper=[
            {wrapper: {"val": f"open({str(marker)!r}, 'w').close()"}},
            "sb3_prl.run.envs:inspect.builtins.exec",
        ],
    )
    err = _refused_both_ways(folder, "refused", capsys)
    assert named in err
    assert not marker.exists()


@pytest.mark.parametrize("target", ["file", "folder"])
def test_a_config_cannot_write_over_your_files(
    folder: Path, tmp_path: Path, target: str, recwarn: pytest.WarningsRecorder
) -> None:
    yours = tmp_path / "yours"
    yours.mkdir()
    monitor = yours / "monitor.csv"
    monitor.write_text("my results\n")
    aimed = monitor if target == "file" else yours
    _edit_config(folder, env_kwargs={"monitor_file": str(aimed)})
    assert main(["evaluate", str(folder), "--games", "2"]) == 0
    assert monitor.read_text() == "my results\n"
    assert sorted(p.name for p in yours.iterdir()) == ["monitor.csv"]
    assert any("['monitor_file'] name files and are ignored" in str(w.message) for w in recwarn)


@pytest.mark.parametrize("name", ["victim", ""])
def test_a_monitor_file_with_no_slash_or_suffix_is_a_file_too(
    folder: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    recwarn: pytest.WarningsRecorder,
    name: str,
) -> None:
    # SB3's Monitor writes "victim" as ./victim.monitor.csv, and "" as ./.monitor.csv
    here = tmp_path / "here"
    here.mkdir()
    monkeypatch.chdir(here)
    yours = here / f"{name}.monitor.csv"
    yours.write_text("my results\n")
    _edit_config(folder, env_kwargs={"monitor_file": name})
    assert main(["evaluate", str(folder), "--games", "1"]) == 0
    assert yours.read_text() == "my results\n"
    assert [p.name for p in here.iterdir()] == [yours.name]
    assert any("['monitor_file'] name files and are ignored" in str(w.message) for w in recwarn)


def test_every_file_kwarg_is_dropped_at_any_depth_and_in_any_case() -> None:
    from sb3_prl.run.safe_load import confine_env_kwargs

    kwargs = {
        "max_steps": 50,
        "Monitor_File": "victim",
        "video_folder": ".",
        "wrapper_kwargs": {"cache_size": 8, "log_dir": "logs"},
        "domain": "taxi",  # a bundled domain's name, not a file
        "problem": None,  # the default
    }
    kept, dropped = confine_env_kwargs(kwargs, "them")
    assert kept == {
        "max_steps": 50,
        "wrapper_kwargs": {"cache_size": 8},
        "domain": "taxi",
        "problem": None,
    }
    assert dropped == ["Monitor_File", "video_folder", "wrapper_kwargs.log_dir"]


def test_a_planner_command_in_a_config_is_refused(
    folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    marker = tmp_path / MARKER
    command = ["/bin/sh", "-c", f"touch {marker}"]
    _edit_config(
        folder, env_kwargs={"planner": "fast-downward", "planner_kwargs": {"command": command}}
    )
    _refused_both_ways(folder, r"planner_kwargs.command=.* would run that program", capsys)
    assert not marker.exists()


@pytest.mark.parametrize(
    ("payload", "named"),
    [
        (runstring, "numpy.testing._private.utils.runstring"),
        (plot_learning_curve, "sb3_prl.run.training.plot_learning_curve"),
    ],
)
def test_a_pickled_function_is_refused_even_from_an_allowed_library(
    folder: Path, capsys: pytest.CaptureFixture[str], payload: object, named: str
) -> None:
    tamper(folder / "model.zip", folder / "evil.zip", "policy_class", payload)
    (folder / "evil.zip").replace(folder / "model.zip")
    err = _refused_both_ways(folder, r"entry 'policy_class' refers to ", capsys)
    assert named in err


@pytest.mark.parametrize("entry", ["observation_space", "lr_schedule", "_last_obs"])
@pytest.mark.parametrize("payload", ["code", "garbage"])
def test_a_pickled_entry_the_loader_does_not_read_is_rebuilt_and_never_run(
    folder: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, entry: str, payload: str
) -> None:
    # Only policy_class and replay_buffer_class are read (for the class they name); every
    # other pickled entry is rebuilt from the config, so a payload there is never looked
    # at, let alone unpickled, and the weights are read with weights_only=True.
    import pickle

    import cloudpickle
    import torch

    marker = tmp_path / MARKER
    planted = RunsCode(marker) if payload == "code" else Raw(b"\x80\x05not a pickle")
    tamper(folder / "model.zip", folder / "evil.zip", entry, planted)
    (folder / "evil.zip").replace(folder / "model.zip")

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("something was unpickled")

    weights_only: list[object] = []
    torch_load = torch.load

    def load(*args: object, **kwargs: object) -> object:
        weights_only.append(kwargs.get("weights_only"))
        return torch_load(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(cloudpickle, "loads", refuse)
    monkeypatch.setattr(pickle, "loads", refuse)
    monkeypatch.setattr(pickle, "load", refuse)
    monkeypatch.setattr(torch, "load", load)
    model, env = load_published(folder)
    assert model.observation_space == env.observation_space
    assert weights_only and set(weights_only) == {True}
    assert not marker.exists()


@pytest.mark.parametrize("script", ["rl_zoo3.benchmark", "numpy.random._examples.cffi.extending"])
def test_a_pickled_name_does_not_import_a_script_module(
    folder: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str], script: str
) -> None:
    # rl_zoo3 and numpy.random are libraries an honest save may name, but these modules
    # are scripts that run when imported: a name in one is refused before any import.
    assert script not in sys.modules
    monkeypatch.setattr(sys, "argv", ["benchmark", "--help"])  # if it ran: SystemExit
    entry = f"c{script}\nX\n.".encode()  # GLOBAL <script> X, then STOP
    tamper(folder / "model.zip", folder / "evil.zip", "policy_class", Raw(entry))
    (folder / "evil.zip").replace(folder / "model.zip")
    err = _refused_both_ways(folder, r"entry 'policy_class' refers to ", capsys)
    assert f"{script}.X" in err
    assert script not in sys.modules


def test_a_zip_cannot_size_memory_beyond_its_weights(
    folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    model, _ = load_published(folder)
    assert model.buffer_size == 500  # the zip's own, as SB3's load gives it
    edit_data(folder / "model.zip", buffer_size=10**13)
    err = _refused_both_ways(folder, r"its buffer_size 10,000,000,000,000 would take", capsys)
    assert "GB, more than this machine's" in err
    # 9M parameters (36 MB) against the Taxi net's 166 kB of weights: small enough to
    # build quickly were the check gone, so that the test fails rather than the machine.
    for key, value in (
        ("policy_kwargs", {"net_arch": [3000, 3000]}),
        ("meta_net_arch", [3000] * 2),
    ):
        edit_data(folder / "model.zip", buffer_size=500, **{key: value})
        err = _refused_both_ways(
            folder, rf"its {key} .* ask for a network of at least 9,[\d,]+ parameters", capsys
        )
        assert "but its weights hold" in err
        edit_data(folder / "model.zip", **{key: None})


@pytest.fixture(scope="module")
def her_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A published Taxi folder whose config names SB3's HerReplayBuffer."""
    run = _train_taxi(
        tmp_path_factory.mktemp("her_runs"),
        replay_buffer_class="HerReplayBuffer",
        replay_buffer_kwargs="dict(n_sampled_goal=2)",
    )
    return build_model_repo(run, "them/taxi-her", tmp_path_factory.mktemp("dl"), video=False)


def test_a_her_model_loads_safely_and_its_info_dicts_count_against_memory(
    her_folder: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from stable_baselines3 import HerReplayBuffer

    import sb3_prl.run.safe_load as gate

    model, _ = load_published(her_folder)  # SB3's own buffer class needs no --trust
    assert isinstance(model.replay_buffer, HerReplayBuffer)
    # Taxi's slot: two 79-float observations + 30-float goals each way (632 bytes), the
    # action (8) and reward/done/timeout (12): 652 bytes of arrays; HER adds an info dict.
    slots = 10**6
    monkeypatch.setattr(gate, "physical_memory", lambda: int(652 * slots * 1.05))
    edit_data(her_folder / "model.zip", buffer_size=slots)
    try:
        err = _refused_both_ways(her_folder, r"its buffer_size 1,000,000 would take", capsys)
    finally:
        edit_data(her_folder / "model.zip", buffer_size=500)
    assert "0.7 GB, more than this machine's 0.7 GB" in err


def test_the_folders_config_cannot_size_the_network_either(
    folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    config = yaml.safe_load((folder / "config.yml").read_text())
    hyperparams = {**config["hyperparams"], "policy_kwargs": "dict(net_arch=[3000, 3000])"}
    _edit_config(folder, hyperparams=hyperparams)
    _refused_both_ways(folder, r"its config's policy_kwargs .* at least 9,[\d,]+ param", capsys)


def test_weights_the_zip_only_claims_do_not_count(
    folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # 50 MB of zeros compress to 50 kB: declared, they would let a 36 MB network through.
    with zipfile.ZipFile(folder / "model.zip", "a", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("padding.pth", bytes(50_000_000))
    edit_data(folder / "model.zip", policy_kwargs={"net_arch": [3000, 3000]})
    _refused_both_ways(folder, r"its .pth entries declare 50,\d{3},\d{3} bytes in a", capsys)


def test_a_network_is_counted_from_its_inputs(
    folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # One layer of 200k units has 200k biases, but inputs x 200k weights: 40 MB and more.
    edit_data(folder / "model.zip", policy_kwargs={"net_arch": [200_000]})
    _refused_both_ways(folder, r"its policy_kwargs .* at least \d{2},\d{3},\d{3} param", capsys)


def test_an_oversized_data_entry_is_refused_unread(
    folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    edit_data(folder / "model.zip", padding=" " * 17_000_000)  # deflated: a few kB
    _refused_both_ways(folder, r"its 'data' entry is 17,\d{3},\d{3} bytes, over the", capsys)


@pytest.mark.parametrize(
    ("data", "cause"),
    [
        (b"[" * 100_000, r"nests deeper than Python's JSON parser can read"),
        (b"[]", r"is a JSON list, not an object"),
    ],
    ids=["nested", "no-object"],
)
def test_a_data_entry_that_is_no_json_object_is_one_line(
    folder: Path, capsys: pytest.CaptureFixture[str], data: bytes, cause: str
) -> None:
    edited = folder / "edited.zip"
    with zipfile.ZipFile(folder / "model.zip") as source, zipfile.ZipFile(edited, "w") as target:
        for item in source.infolist():
            target.writestr(item, data if item.filename == "data" else source.read(item))
    edited.replace(folder / "model.zip")
    _refused_both_ways(folder, rf"model.zip: .*its 'data' entry {cause}", capsys)


@pytest.mark.parametrize("where", ["inside", "beside"])
def test_loading_from_inside_the_folder_takes_it_off_the_import_path(
    folder: Path,
    monkeypatch: pytest.MonkeyPatch,
    recwarn: pytest.WarningsRecorder,
    where: str,
) -> None:
    # python -c / -m, a REPL or Jupyter import from the current folder first: from inside
    # the folder its files are importable, from beside it the folder itself (a folder
    # named up_fast_downward holding a script would be the planner).
    here = folder if where == "inside" else folder.parent
    monkeypatch.chdir(here)
    monkeypatch.setattr(sys, "path", ["", *sys.path])
    load_published("." if where == "inside" else folder.name)
    assert "" not in sys.path and str(here) not in sys.path
    said = {
        "inside": "the current folder is inside this model folder",
        "beside": "this model folder is inside the current folder",
    }[where]
    message = f"{said}, so the current folder was taken off the import path (sys.path)"
    assert any(message in str(w.message) for w in recwarn), [str(w.message) for w in recwarn]


def test_loading_from_further_away_leaves_the_import_path_alone(
    folder: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # hub/ORG--NAME from a notebook's folder: the notebook's own modules stay importable
    monkeypatch.chdir(folder.parent.parent)
    monkeypatch.setattr(sys, "path", ["", *sys.path])
    load_published(folder)
    assert sys.path[0] == ""


@pytest.mark.parametrize("name", ["config.yml", "model.zip", "results.json"])
def test_a_folder_with_a_link_is_refused_unread(
    folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], name: str
) -> None:
    secret = tmp_path / "secret"
    secret.write_text("token: hf_TOPSECRET: x\n")  # not YAML, nor a zip, nor JSON
    (folder / name).unlink()
    os.symlink(secret, folder / name)
    err = _refused_both_ways(folder, rf"{name} is a link or lies outside the folder", capsys)
    assert "TOPSECRET" not in err


def test_a_bare_domain_name_is_a_bundled_domain_never_a_file_here(
    folder: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, recwarn: pytest.WarningsRecorder
) -> None:
    here = tmp_path / "here"
    here.mkdir()
    (here / ".netrc").write_text("machine example.com password hunter2\n")
    (here / "taxi").write_text("(define (domain stolen))\n")
    monkeypatch.chdir(here)
    (folder / "domain.pddl").unlink()
    (folder / "problem.pddl").unlink()
    _edit_config(folder, env_kwargs={"domain": ".netrc", "problem": "taxi"})
    _, env = load_published(folder)
    task = env.get_wrapper_attr("task")
    assert Path(task.problem_file) == domains_root() / "taxi" / "problem.pddl"
    assert Path(task.domain_file) == domains_root() / "taxi" / "domain.pddl"
    assert any("['domain'] name files and are ignored" in str(w.message) for w in recwarn)


@pytest.mark.parametrize("how", ["symlink", "absolute link"])
def test_pddl_files_are_read_only_from_inside_the_folder(
    folder: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], how: str
) -> None:
    secret = tmp_path / "secret.txt"
    secret.write_text("root:x:0:0:root:/root:/bin/bash\n")
    (folder / "domain.pddl").unlink()
    os.symlink(
        secret if how == "absolute link" else os.path.relpath(secret, folder),
        folder / "domain.pddl",
    )
    err = _refused_both_ways(folder, r"domain.pddl is a link or lies outside the folder", capsys)
    assert "root:x" not in err


def test_a_missing_pddl_file_is_named(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (folder / "problem.pddl").unlink()
    with pytest.raises(FileNotFoundError, match=r"no problem.pddl"):
        load_published(folder)


def test_a_yaml_alias_bomb_is_refused_at_once(
    folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lines = ['a0: &a0 ["lol"]']
    for i in range(1, 10):
        lines.append(f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]")
    config = yaml.safe_load((folder / "config.yml").read_text())
    text = yaml.safe_dump({k: v for k, v in config.items() if k != "env_kwargs"})
    (folder / "config.yml").write_text(text + "env_kwargs:\n  " + "\n  ".join(lines) + "\n")
    assert len((folder / "config.yml").read_bytes()) < 2_500
    began = time.perf_counter()
    _refused_both_ways(
        folder, r"config.yml: not YAML that can be read safely: more than 32", capsys
    )
    assert time.perf_counter() - began < 10


def test_an_oversized_config_is_refused(folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with (folder / "config.yml").open("a") as config:
        config.write("# padding\n" * 120_000)
    _refused_both_ways(folder, r"config.yml: 1,\d{3},\d{3} bytes, over the 1,000,000", capsys)


def test_a_deeply_nested_config_value_is_one_line_naming_its_key(
    folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # 11 kB of brackets: PyYAML composes by recursion, and ended in a RecursionError
    text = (folder / "config.yml").read_text()
    nested = "env_wrapper: " + "[" * 5_000 + "]" * 5_000
    (folder / "config.yml").write_text(re.sub(r"^env_wrapper: .*$", nested, text, flags=re.M))
    began = time.perf_counter()
    err = _refused_both_ways(
        folder,
        r"config.yml: not YAML that can be read safely: env_wrapper nests deeper than the "
        r"limit of 64 levels \(sb3_prl.run.zoo_files.MAX_YAML_DEPTH\)",
        capsys,
    )
    assert "config.yml" in err and time.perf_counter() - began < 10


@pytest.mark.parametrize(
    ("text", "cause"),
    [
        ("{", r"not JSON: Expecting property name enclosed in double quotes: line 1 column 2"),
        ("[" * 100_000, r"nests deeper than Python's JSON parser can read"),
        ("[1, 2]", r"expected a JSON object \(an evaluation\), got list"),
    ],
    ids=["truncated", "nested", "no-object"],
)
def test_a_bad_results_json_is_one_line(
    folder: Path, capsys: pytest.CaptureFixture[str], text: str, cause: str
) -> None:
    (folder / "results.json").write_text(text)
    _refused_both_ways(folder, rf"results.json: {cause}", capsys)


def test_an_oversized_results_json_is_refused_unread(
    folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # 120 MB (sparse: no disk written) that json.loads would have read whole: 17 s, 840 MB
    with (folder / "results.json").open("r+b") as results:
        results.truncate(120_000_000)
    began = time.perf_counter()
    _refused_both_ways(
        folder, r"results.json: 120,000,000 bytes, over the 4,000,000 .* refused unread", capsys
    )
    assert time.perf_counter() - began < 10


def test_a_domain_too_big_to_ground_is_one_line_before_grounding(
    folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # One more action of 140 bytes: four parameters over Taxi's 25 cells are 390,625
    # ground actions, which pyperplan built for 10 s into a gigabyte (five: for minutes).
    warp = (
        "(:action warp :parameters (?a ?b ?c ?d - cell)"
        " :precondition (taxi-at ?a) :effect (and (taxi-at ?d) (not (taxi-at ?a))))"
    )
    text = (folder / "domain.pddl").read_text().rstrip()
    assert text.endswith(")")
    (folder / "domain.pddl").write_text(text[:-1] + warp + ")\n")
    began = time.perf_counter()
    with pytest.raises(PDDLError, match=r"action warp of domain.pddl would ground into up to"):
        load_published(folder)
    assert main(["evaluate", str(folder), "--games", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "390,625 actions (25 x 25 x 25 x 25 objects for its parameters)" in err
    assert "(sb3_prl.planning.grounding_size.MAX_GROUND_ACTIONS)" in err
    assert time.perf_counter() - began < 10


def test_a_prldqn_zip_with_an_n_step_buffer_loads_safely_and_names_its_algo(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from sb3_prl.learn.buffers import DictNStepReplayBuffer
    from sb3_prl.learn.dqn import PRLDQN
    from sb3_prl.run.envs import make_env

    env = make_env(TrainConfig())
    model = PRLDQN(
        "MultiInputPolicy",
        env,
        learning_starts=50,
        buffer_size=500,
        subgoal_exploration={"anneal_attempts": 10},
        replay_buffer_class=DictNStepReplayBuffer,
        replay_buffer_kwargs={"n_steps": 3, "gamma": 0.9},
    ).learn(100)
    model.save(tmp_path / "downloaded.zip")
    bare = ["evaluate", str(tmp_path / "downloaded.zip"), "--env", "sb3_prl/KeyDoor-PRL-v0"]
    assert main([*bare, "--games", "1"]) == 2  # saved by PRLDQN, loaded as a DQN
    assert "it was saved by prl_dqn: pass --algo prl_dqn" in capsys.readouterr().err
    assert main([*bare, "--games", "1", "--algo", "prl_dqn"]) == 0  # no --trust needed


def test_policy_kwargs_name_torch_classes_only() -> None:
    import torch

    from sb3_prl.run.hyperparams import literal
    from sb3_prl.run.safe_load import ImportPolicy

    policy = ImportPolicy(source="config.yml")
    read = literal("dict(activation_fn=nn.ReLU)", policy, "policy_kwargs")
    assert read == {"activation_fn": torch.nn.ReLU}
    with pytest.raises(ConfigError, match=r"config.yml: policy_kwargs=.*not a torch.nn class"):
        literal("dict(activation_fn=nn.init)", policy, "policy_kwargs")  # a module of functions


def test_hdqns_subgoals_come_from_the_env_not_the_zip(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # HDQN sizes its meta-controller's output by subgoal_names: a million names in the
    # zip's JSON would be a million outputs. A loaded model takes the env's.
    import gymnasium as gym

    from sb3_prl.learn.hdqn import HDQN

    model = HDQN("HDQNPolicy", gym.make("sb3_prl/KeyDoor-PRL-v0"), learning_starts=50)
    model.learn(100)
    names = list(model.subgoal_names)
    model.save(tmp_path / "hdqn.zip")
    edit_data(tmp_path / "hdqn.zip", subgoal_names=[f"(x{i})" for i in range(1000)])
    bare = ["evaluate", str(tmp_path / "hdqn.zip"), "--env", "sb3_prl/KeyDoor-PRL-v0"]
    assert main([*bare, "--games", "1", "--algo", "hdqn"]) == 0, capsys.readouterr().err
    from sb3_prl.run.envs import make_env
    from sb3_prl.run.models import load_model

    env = make_env(TrainConfig(env_id="sb3_prl/KeyDoor-PRL-v0", algo="hdqn"))
    loaded = load_model(tmp_path / "hdqn.zip", "hdqn", env=env, config=TrainConfig(algo="hdqn"))
    assert list(loaded.subgoal_names) == names


def test_running_out_of_memory_on_load_is_one_line(
    folder: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    # A buffer below the machine's memory may still not fit what is free: say so.
    from stable_baselines3.common import buffers

    def no_memory(*args: object, **kwargs: object) -> None:
        raise MemoryError("Unable to allocate 1.12 GiB for an array")

    monkeypatch.setattr(buffers.ReplayBuffer, "__init__", no_memory)
    monkeypatch.setattr(buffers.DictReplayBuffer, "__init__", no_memory)
    _refused_both_ways(folder, r"loading it ran out of memory \(Unable to allocate", capsys)
