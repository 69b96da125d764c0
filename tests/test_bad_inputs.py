"""Bad inputs: each is refused with an error that names the culprit, never a traceback
from deep inside, and a bug is never mistaken for bad input."""

from __future__ import annotations

import re
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from pyperplan import grounding

import sb3_prl.run.cli
from sb3_prl.common.errors import ConfigError
from sb3_prl.common.finite import NonFiniteError
from sb3_prl.common.imports import resolve_callable
from sb3_prl.core.wrapper import PlannerGuidedWrapper
from sb3_prl.envs.keydoor import KeyDoorEnv, keydoor_atoms
from sb3_prl.planning import (
    AtomsError,
    FastDownwardPlanner,
    GroundedTask,
    PDDLError,
    Plan,
    PlannerCrashedError,
)
from sb3_prl.planning.domains import domain_files, resolve_pddl
from sb3_prl.run.cli import main
from sb3_prl.run.config import TrainConfig, load_config
from sb3_prl.run.envs import make_env
from sb3_prl.run.models import build_model
from sb3_prl.run.run_folder import checkpoints
from sb3_prl.run.sources import open_model_source
from sb3_prl.run.training import _load_checkpoint

DOMAIN, PROBLEM = domain_files("keydoor")


# ---------------------------------------------------------------- PDDL files
def test_a_missing_domain_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(PDDLError, match=r"nowhere-domain.pddl: domain file not found"):
        PlannerGuidedWrapper(KeyDoorEnv(), tmp_path / "nowhere-domain.pddl", PROBLEM, keydoor_atoms)


def test_an_unknown_bundled_domain_lists_the_bundled_ones() -> None:
    with pytest.raises(FileNotFoundError, match=r"'kydoor' is neither a file nor a bundled") as e:
        PlannerGuidedWrapper(KeyDoorEnv(), "kydoor", "kydoor", keydoor_atoms)
    assert "keydoor" in str(e.value) and "taxi" in str(e.value)
    assert resolve_pddl("keydoor", "keydoor") == (DOMAIN, PROBLEM)
    with pytest.raises(FileNotFoundError, match="no bundled PDDL domain 'kydoor'"):
        domain_files("kydoor")


def test_a_grounding_failure_names_the_problem_and_a_bug_stays_a_bug(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def fails(problem: object, **kwargs: object) -> None:
        raise KeyError("room")  # what pyperplan raises on a type it cannot map

    monkeypatch.setattr(grounding, "ground", fails)
    with pytest.raises(PDDLError, match=r"problem.pddl: grounding failed: 'room'"):
        GroundedTask(DOMAIN, PROBLEM)

    def crashes(problem: object, **kwargs: object) -> None:
        raise RuntimeError("a bug in the grounding")

    monkeypatch.setattr(grounding, "ground", crashes)
    with pytest.raises(RuntimeError, match="a bug in the grounding"):
        GroundedTask(DOMAIN, PROBLEM)


def test_an_inapplicable_plan_names_the_action_and_what_it_misses() -> None:
    task = GroundedTask(DOMAIN, PROBLEM)
    pickup = task.find_action("pickup c1-1")
    assert pickup is not None
    with pytest.raises(ValueError, match=r"\(pickup c1-1\) is not applicable: missing \["):
        Plan.from_actions(frozenset({"(at c2-2)"}), [pickup])


def test_fast_downward_returning_an_unknown_action_is_a_crash_naming_it(tmp_path: Path) -> None:
    fake = tmp_path / "fake_downward.py"
    fake.write_text(
        textwrap.dedent(
            """
            import sys
            plan_file = sys.argv[sys.argv.index("--plan-file") + 1]
            with open(plan_file, "w") as out:
                out.write("(fly c1-1 c9-9)\\n; cost = 1 (unit cost)\\n")
            """
        )
    )
    planner = FastDownwardPlanner(command=[sys.executable, str(fake)])
    task = GroundedTask(DOMAIN, PROBLEM)
    with pytest.raises(PlannerCrashedError, match=r"action \(fly c1-1 c9-9\), unknown to the"):
        planner.solve(task, task.default_state)


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


NO_GOAL = PROBLEM.read_text().replace("\n  (:goal (door-open)))", ")")


@pytest.mark.parametrize(
    ("text", "cause"),
    [
        ("", "empty file"),
        ("; a problem to come\n\n", "empty file (only comments)"),
        (NO_GOAL, "no (:goal ...) section"),
        ("(define (problem p) (:domain keydoor) (:goal (door-open)))", "no (:init ...) section"),
        ("(define (problem p) (:domain keydoor) (:init) (:goal))", "the (:goal) section is empty"),
    ],
    ids=["empty", "comments", "no-goal", "no-init", "empty-goal"],
)
def test_a_problem_missing_a_part_names_the_file_and_the_part(
    tmp_path: Path, text: str, cause: str
) -> None:
    problem = _write(tmp_path / "problem.pddl", text)
    with pytest.raises(PDDLError) as error:
        GroundedTask(DOMAIN, problem)
    assert str(error.value) == f"{problem}: {cause}"


def test_a_huge_problem_is_refused_at_once_without_being_read_whole(tmp_path: Path) -> None:
    # Scaled down from a measured 50 MB of objects that pyperplan ground for minutes.
    objects = " ".join(f"o{i}" for i in range(150_000))
    text = PROBLEM.read_text().replace("(:objects", f"(:objects {objects}")
    problem = _write(tmp_path / "problem.pddl", text)
    began = time.perf_counter()
    with pytest.raises(PDDLError) as error:
        GroundedTask(DOMAIN, problem)
    assert time.perf_counter() - began < 5
    assert str(error.value) == (
        f"{problem}: larger than the limit of 1,000,000 bytes for a PDDL file "
        "(sb3_prl.planning.task.MAX_PDDL_BYTES)"
    )


def test_deeply_nested_parentheses_are_one_line_not_a_recursion_error(tmp_path: Path) -> None:
    problem = _write(tmp_path / "problem.pddl", "(" * 100_000 + ")" * 100_000)
    with pytest.raises(PDDLError) as error:
        GroundedTask(DOMAIN, problem)
    assert str(error.value) == (
        f"{problem}:1: parentheses nest deeper than the limit of 64 levels "
        "(sb3_prl.planning.task.MAX_PDDL_DEPTH)"
    )


def test_a_file_that_is_no_pddl_is_named_but_never_quoted(tmp_path: Path) -> None:
    secret = "root:x:0:0:s3cr3t:/root:/bin/bash"
    passwd = _write(tmp_path / "passwd", f"{secret}\ndaemon:x:1:1::/usr/sbin:/bin/false\n")
    with pytest.raises(PDDLError) as error:
        GroundedTask(passwd, PROBLEM)
    assert str(error.value) == f"{passwd}: not a PDDL file: it does not begin with '('"
    # Past the end of (define ...), or deep inside it, the text is not quoted either.
    after_end = _write(tmp_path / "after.pddl", DOMAIN.read_text() + secret)
    with pytest.raises(PDDLError, match=r"after.pddl:\d+: unexpected token after the end") as e:
        GroundedTask(after_end, PROBLEM)
    assert "s3cr3t" not in str(e.value)
    inside = DOMAIN.read_text().replace("(:types cell)", "(:types ((s3cr3t-0-0)))")
    with pytest.raises(PDDLError) as e:
        GroundedTask(_write(tmp_path / "inside.pddl", inside), PROBLEM)
    assert "s3cr3t" not in str(e.value) and len(str(e.value)) < 300
    binary = tmp_path / "model.zip"
    binary.write_bytes(b"PK\x03\x04\xff\xfe" + bytes(range(256)))
    with pytest.raises(PDDLError, match=r"model.zip: not UTF-8 text \(byte 4\): not a PDDL"):
        GroundedTask(binary, PROBLEM)


# ---------------------------------------------------------------- grounding size
MONTEZUMA_DOMAIN, MONTEZUMA_PROBLEM = domain_files("montezuma")
# 140 bytes: five parameters over Montezuma's 15 places, 759,375 ground actions, which
# pyperplan built in 41 s and 1.5 GB.
WARP = (
    "(:action warp :parameters (?a ?b ?c ?d ?e - place)"
    " :precondition (at ?a) :effect (and (at ?e) (not (at ?a))))"
)


def _with_action(domain: Path, action: str, out: Path) -> Path:
    text = domain.read_text().rstrip()
    return _write(out, f"{text[:-1]}\n  {action})\n")


def test_one_more_action_that_would_ground_for_a_minute_is_refused_before_grounding(
    tmp_path: Path,
) -> None:
    domain = _with_action(MONTEZUMA_DOMAIN, WARP, tmp_path / "domain.pddl")
    began = time.perf_counter()
    with pytest.raises(PDDLError) as error:
        GroundedTask(domain, MONTEZUMA_PROBLEM)
    assert time.perf_counter() - began < 2
    assert str(error.value) == (
        f"{MONTEZUMA_PROBLEM}: action warp of domain.pddl would ground into up to 759,375 "
        "actions (15 x 15 x 15 x 15 x 15 objects for its parameters): 759,842 ground actions "
        "in all, over the limit of 300,000 (sb3_prl.planning.grounding_size.MAX_GROUND_ACTIONS)"
        "; refused before grounding"
    )


def _with_unused_objects(problem: Path, kind: str, out: Path) -> Path:
    # Scaled down from 110,000 unused places (770 kB), which pyperplan tested against
    # move's static (adjacent ?from ?to) for 59 s; move alone would have 12 billion.
    unused = " ".join(f"nowhere-{i}" for i in range(1_000))
    return _write(out, problem.read_text().replace("(:objects", f"(:objects {unused} - {kind}"))


def test_many_unused_objects_are_counted_before_grounding(tmp_path: Path) -> None:
    problem = _with_unused_objects(MONTEZUMA_PROBLEM, "place", tmp_path / "problem.pddl")
    with pytest.raises(PDDLError) as error:
        GroundedTask(MONTEZUMA_DOMAIN, problem)
    assert str(error.value).startswith(
        f"{problem}: action move of domain.pddl would ground into up to 1,030,225 actions "
        "(1,015 x 1,015 objects for its parameters): "
    )


def test_the_wrapper_refuses_it_with_the_planning_layers_pddl_error(tmp_path: Path) -> None:
    problem = _with_unused_objects(PROBLEM, "cell", tmp_path / "problem.pddl")
    with pytest.raises(PDDLError, match=r"action move of domain.pddl would ground into up to "):
        PlannerGuidedWrapper(KeyDoorEnv(), DOMAIN, problem, keydoor_atoms)


@pytest.mark.parametrize(
    ("limit", "value", "message"),
    [
        (
            "MAX_GROUND_ACTIONS",
            900,
            "action move of domain.pddl would ground into up to 441 actions (21 x 21 objects "
            "for its parameters): 903 ground actions in all, over the limit of 900",
        ),
        (
            "MAX_GROUND_ATOMS",
            4_000,
            "action open of domain.pddl would ground into up to 441 actions (21 x 21 objects "
            "for its parameters) of 5 atoms each: 4,053 atoms in all, over the limit of 4,000",
        ),
        (
            "MAX_STATIC_TESTS",
            16_000,
            "action open of domain.pddl would test 63 objects against its static "
            "preconditions, each a regex (worth 100 matches) over the 57 facts of the :init: "
            "16,485 fact matches in all, over the limit of 16,000",
        ),
    ],
    ids=["ground-actions", "atoms", "static-tests"],
)
def test_each_grounding_limit_names_the_largest_action(
    monkeypatch: pytest.MonkeyPatch, limit: str, value: int, message: str
) -> None:
    from sb3_prl.planning import grounding_size

    monkeypatch.setattr(grounding_size, limit, value)
    with pytest.raises(PDDLError) as error:
        GroundedTask(DOMAIN, PROBLEM)
    assert str(error.value) == (
        f"{PROBLEM}: {message} (sb3_prl.planning.grounding_size.{limit}); refused before grounding"
    )


def test_a_grounding_past_its_time_stops_naming_the_action_it_was_on(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from sb3_prl.planning import grounding_size

    ground_action = grounding._ground_action

    def slow(action: Any, *args: Any) -> Any:
        operators = ground_action(action, *args)
        if action.name == "move":
            time.sleep(0.2)  # as if its grid were far larger
        return operators

    monkeypatch.setattr(grounding, "_ground_action", slow)
    monkeypatch.setattr(grounding_size, "MAX_GROUNDING_SECONDS", 0.1)
    with pytest.raises(PDDLError) as error:
        GroundedTask(DOMAIN, PROBLEM)
    assert re.fullmatch(
        rf"{re.escape(str(PROBLEM))}: grounding ran 0\.\d s, past the limit of 0\.1 s "
        r"\(sb3_prl\.planning\.grounding_size\.MAX_GROUNDING_SECONDS\), at action move",
        str(error.value),
    ), error.value
    monkeypatch.setattr(grounding_size, "MAX_GROUNDING_SECONDS", 30.0)
    assert len(GroundedTask(DOMAIN, PROBLEM).actions) == 75  # in time: grounded whole


# ---------------------------------------------------------------- atoms()
def _atoms_returning(value: Any) -> Any:
    return lambda env, obs, info: value


@pytest.mark.parametrize(
    ("returned", "described"),
    [
        (None, "NoneType: None"),  # a forgotten return
        (3, "int: 3"),
        ("(at c1-5)", "str: '(at c1-5)' (one fact? return it in a list)"),
        ([("at", "c1-5")], "a list holding tuple: ('at', 'c1-5')"),
        ("(at c1-5) " * 1000, "str: '(at c1-5) (at c1-...t c1-5) (at c1-5) ' (one fact? "),
    ],
    ids=["None", "number", "one-string", "tuples", "a-long-string-shortened"],
)
def test_atoms_returning_no_fact_strings_names_atoms_and_what_it_returned(
    returned: Any, described: str
) -> None:
    env = PlannerGuidedWrapper(KeyDoorEnv(), DOMAIN, PROBLEM, _atoms_returning(returned))
    with pytest.raises(AtomsError) as error:
        env.reset(seed=0)
    assert str(error.value).startswith(
        "atoms() must return an iterable of fact strings like '(at key room1)', got " + described
    )


# ---------------------------------------------------------------- NaN and infinity
class _Sensors(gym.Wrapper):
    """KeyDoor with a Dict observation whose sensor reads NaN at step 3 (or a reward inf)."""

    def __init__(self, bad: str) -> None:
        super().__init__(KeyDoorEnv())
        self.bad, self.steps = bad, 0
        self.observation_space = gym.spaces.Dict(
            {"grid": self.env.observation_space, "sensor": gym.spaces.Box(-1, 1, (4,))}
        )

    def reset(self, **kwargs: Any) -> tuple[dict[str, Any], dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self.steps = 0
        return {"grid": obs, "sensor": np.zeros(4, dtype=np.float32)}, info

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.steps += 1
        sensor = np.zeros(4, dtype=np.float32)
        if self.steps == 3 and self.bad == "observation":
            sensor[2] = np.nan
        if self.steps == 3 and self.bad == "reward":
            reward = float("inf")
        return {"grid": obs, "sensor": sensor}, reward, terminated, truncated, info


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        ("observation", "the base env returned nan in observation['sensor'][2] at step 3 of"),
        ("reward", "the base env returned inf in reward at step 3 of the game"),
    ],
)
def test_check_finite_names_the_first_nan_by_key_index_and_step(bad: str, message: str) -> None:
    env = PlannerGuidedWrapper(_Sensors(bad), DOMAIN, PROBLEM, keydoor_atoms, check_finite=True)
    env.reset(seed=0)
    env.step(0)
    env.step(0)
    with pytest.raises(NonFiniteError, match=rf"^{message}".replace("[", r"\[")):
        env.step(0)
    # Off by default, as stock SB3 sees the env: the NaN passes, as before.
    env = PlannerGuidedWrapper(_Sensors(bad), DOMAIN, PROBLEM, keydoor_atoms)
    env.reset(seed=0)
    for _ in range(3):
        obs, reward, *_ = env.step(0)
    assert not (np.isfinite(obs["observation"]["sensor"]).all() and np.isfinite(reward))


# ---------------------------------------------------------------- "module:name"
def test_a_bad_module_name_string_is_refused_with_what_is_wrong() -> None:
    with pytest.raises(ValueError, match=r"atoms='no_such_module:atoms' cannot be imported"):
        resolve_callable("no_such_module:atoms", "atoms")
    with pytest.raises(ValueError, match=r"atoms='os.path:no_such_name' cannot be imported"):
        resolve_callable("os.path:no_such_name", "atoms")
    with pytest.raises(TypeError, match=r"must be a callable or a 'module:name' string"):
        resolve_callable("os.path.basename", "atoms")
    with pytest.raises(TypeError, match=r"names str, not a callable"):
        resolve_callable("os:sep", "atoms")
    with pytest.raises(ValueError, match="cannot be imported"):
        PlannerGuidedWrapper(KeyDoorEnv(), DOMAIN, PROBLEM, "no_such_module:atoms")  # type: ignore[arg-type]


# ---------------------------------------------------------------- run folders
def test_a_missing_config_or_model_is_named(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"config.yml not found: is .* a run folder"):
        load_config(tmp_path)
    with pytest.raises(FileNotFoundError, match=r"not a model folder: expected config\.yml"):
        open_model_source(tmp_path)
    with pytest.raises(FileNotFoundError, match="nothing-here not found"):
        open_model_source(tmp_path / "nothing-here")
    (tmp_path / "config.yml").write_text("env_id: sb3_prl/KeyDoor-PRL-v0\n")
    with pytest.raises(FileNotFoundError, match=r"model.zip not found: the run did not finish"):
        open_model_source(tmp_path)
    (tmp_path / "config.yml").write_text("env: sb3_prl/KeyDoor-PRL-v0\n")
    with pytest.raises(ConfigError, match=r"unknown keys \['env'\]"):
        load_config(tmp_path)
    assert main(["evaluate", str(tmp_path)]) == 2  # one line on stderr, exit 2


def test_resume_skips_a_corrupt_checkpoint_and_takes_the_one_before(tmp_path: Path) -> None:
    config = TrainConfig(hyperparams={"learning_starts": 10, "buffer_size": 500})
    env = make_env(config)
    model = build_model(config, env, seed=0)
    folder = tmp_path / "checkpoints"
    for step in (100, 200):  # as CheckpointCallback names them
        model.learn(100, reset_num_timesteps=False)
        model.save(folder / f"model_{step}_steps.zip")
        model.save_replay_buffer(folder / f"model_replay_buffer_{step}_steps.pkl")
    assert [step for step, *_ in checkpoints(tmp_path)] == [200, 100]
    newest = folder / "model_200_steps.zip"
    newest.write_bytes(newest.read_bytes()[:200])  # killed while writing the zip
    with pytest.warns(UserWarning, match="skipping unreadable checkpoint at step 200"):
        resumed = _load_checkpoint(tmp_path, config, env)
    assert resumed.num_timesteps == 100
    # a cut replay buffer is skipped the same way, and with none left it says so
    buffer = folder / "model_replay_buffer_100_steps.pkl"
    buffer.write_bytes(buffer.read_bytes()[:100])
    with (
        pytest.warns(UserWarning, match="skipping unreadable checkpoint at step 100"),
        pytest.raises(FileNotFoundError, match="no readable checkpoint"),
    ):
        _load_checkpoint(tmp_path, config, env)


# ---------------------------------------------------------------- the command line
def test_the_cli_reports_bad_input_in_one_line_but_lets_a_bug_raise(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["plan", "nowhere-domain.pddl", str(PROBLEM)]) == 2
    assert "nowhere-domain.pddl: domain file not found" in capsys.readouterr().err

    def buggy(args: object) -> int:
        raise ValueError("an internal bug, not the user's input")

    monkeypatch.setattr(sb3_prl.run.cli, "_plan", buggy)
    with pytest.raises(ValueError, match="an internal bug"):
        main(["plan", str(DOMAIN), str(PROBLEM)])


def test_a_learning_rate_is_a_number_or_rl_zoos_linear_schedule() -> None:
    from sb3_prl.run.hyperparams import algo_kwargs, learning_rate

    assert learning_rate("2e-4") == learning_rate(2e-4) == 2e-4
    schedule = algo_kwargs({"learning_rate": "lin_2e-4"})["learning_rate"]
    assert schedule(1.0) == pytest.approx(2e-4) and schedule(0.25) == pytest.approx(5e-5)
    # YAML reads 2e-4 (no dot) as the string "2e-4": a config's string becomes the number.
    assert algo_kwargs({"learning_rate": "2e-4"})["learning_rate"] == 2e-4
    for bad, why in (
        ("lin_fast", "a number"),
        ("lin_", "a number"),
        ("0", "> 0"),
        ("-1e-4", "> 0"),
        ("inf", "finite"),
        ("lin_inf", "finite"),
        ("nan", "finite"),
        (True, "a number"),
    ):
        with pytest.raises(ConfigError, match="learning_rate=") as error:
            learning_rate(bad)
        assert repr(bad) in str(error.value) and why in str(error.value)


def test_a_learning_rate_that_decays_to_a_floor_has_one_spelling() -> None:
    """``learning_rate_decay`` beside a number (which rl-zoo reads too); the older
    ``lin_X_Y_F`` is refused with the spelling to use instead."""
    from sb3_prl.learn.dqn import decayed_learning_rate
    from sb3_prl.run.hyperparams import learning_rate

    # 2e-4 down to 1e-4 over the first 30% of the run (SB3's progress runs from 1 to 0),
    # then 1e-4 to the end.
    schedule = decayed_learning_rate(2e-4, {"final": 1e-4, "fraction": 0.3})
    assert schedule(1.0) == pytest.approx(2e-4)
    assert schedule(0.85) == pytest.approx(1.5e-4)
    assert schedule(0.7) == pytest.approx(1e-4) and schedule(0.0) == pytest.approx(1e-4)
    for bad in ("lin_2e-4_1e-4_0.3", "lin_2e-4_1e-4"):
        with pytest.raises(ConfigError, match="learning_rate=") as error:
            learning_rate(bad)
        assert repr(bad) in str(error.value) and "learning_rate_decay" in str(error.value)
