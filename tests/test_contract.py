"""The wrapper <-> algorithm contract (sb3_prl.common.contract), one name normaliser, a
light top-level package and a planning layer without import cycles."""

from __future__ import annotations

import ast
import subprocess
import sys
import typing
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import DQN
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

from sb3_prl.common import contract as keys
from sb3_prl.common.contract import (
    ATTEMPT_OUTCOMES,
    GameEpisode,
    SubgoalChooser,
    SubgoalEnv,
    SubgoalOutcome,
    attempt_outcome,
)
from sb3_prl.envs.keydoor import OPEN, make_keydoor_prl_env
from sb3_prl.learn.hdqn import HDQN
from sb3_prl.run.config import KEYDOOR_DQN

ROOT = Path(__file__).resolve().parents[1]
ENV_ID = "sb3_prl/KeyDoor-PRL-v0"


# ---------------------------------------------------------------- the contract
def test_outcomes_are_plain_strings_in_info_and_one_enum_in_code() -> None:
    env = make_keydoor_prl_env(max_subgoal_steps=4)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    seen, games = set(), []
    for _ in range(600):
        _, _, terminated, truncated, info = env.step(int(rng.integers(6)))
        value = info[keys.SUBGOAL_OUTCOME]
        assert value is None or type(value) is str  # infos dump to JSON/YAML as before
        seen.add(value)
        outcome = attempt_outcome(info)
        assert (outcome is not None) == (value in ("achieved", "deviated", "timeout"))
        if keys.GAME_EPISODE in info:
            games.append(info[keys.GAME_EPISODE])
        if terminated or truncated:
            env.reset()
    assert {"deviated", "timeout"} <= seen <= {None, *(o.value for o in SubgoalOutcome)}
    required = GameEpisode.__required_keys__
    assert games and all(set(game) == required for game in games)
    assert required == {"r", "l", "is_success", "truncated", "plan_length", "replans"}
    assert GameEpisode.__optional_keys__ == {"restores"}  # the curriculum's


def test_an_outcome_is_compared_by_value_and_game_over_is_no_attempt() -> None:
    assert [o.value for o in ATTEMPT_OUTCOMES] == ["achieved", "deviated", "timeout"]
    assert "achieved" in ATTEMPT_OUTCOMES and "game_over" not in ATTEMPT_OUTCOMES
    assert attempt_outcome({keys.SUBGOAL_OUTCOME: "timeout"}) is SubgoalOutcome.TIMEOUT
    assert attempt_outcome({keys.SUBGOAL_OUTCOME: "game_over"}) is None
    assert attempt_outcome({}) is None
    assert str(SubgoalOutcome.DEVIATED) == "deviated"
    with pytest.raises(ValueError, match="oops"):
        attempt_outcome({keys.SUBGOAL_OUTCOME: "oops"})


def test_the_wrapper_is_the_subgoal_env_algorithms_may_drive() -> None:
    members = {
        name
        for name in (*SubgoalEnv.__annotations__, *vars(SubgoalEnv))
        if not name.startswith("_")
    }
    assert set(keys.SUBGOAL_ENV_MEMBERS) == members
    assert {keys.SET_SUBGOAL, keys.CANDIDATE_SUBGOALS} <= members
    assert isinstance(make_keydoor_prl_env(), SubgoalEnv)
    assert not isinstance(gym.make("sb3_prl/KeyDoor-v0").unwrapped, SubgoalEnv)


def test_hdqn_is_a_subgoal_chooser() -> None:
    env = gym.make(ENV_ID)
    model = HDQN("HDQNPolicy", env, **{**KEYDOOR_DQN, "learning_starts": 0})
    assert isinstance(model, SubgoalChooser)
    assert not isinstance(DQN("MultiInputPolicy", env), SubgoalChooser)
    obs, _ = env.reset(seed=0)
    chosen_obs, name = model.choose_subgoal(env, obs)
    assert (
        name in model.subgoal_names
        and chosen_obs["desired_goal"].shape == obs["desired_goal"].shape
    )


def test_hdqn_refuses_vec_normalize_and_a_plain_env() -> None:
    venv = VecNormalize(DummyVecEnv([lambda: gym.make(ENV_ID)]), norm_obs=False)
    with pytest.raises(ValueError, match="VecNormalize"):
        HDQN("HDQNPolicy", venv)
    with pytest.raises(ValueError, match="achieved_goal"):
        HDQN("HDQNPolicy", gym.make("sb3_prl/KeyDoor-v0"))


# ---------------------------------------------------------------- one name normaliser
def test_one_normaliser_for_atoms_wrapper_subgoals_and_hdqn() -> None:
    env = make_keydoor_prl_env()
    env.reset(seed=0)
    task = env.task
    action = task.find_action("Move C1-5  c1-4")
    assert action is not None and action.name == "(move c1-5 c1-4)"
    assert task.find_action("(MOVE c1-5 c1-4)") is action
    assert task.find_action("(fly c1-5 c1-4)") is None
    # atoms accept any case; so do the wrapper's and HDQN's subgoal names
    assert task.state(["(AT C1-5)"]) == frozenset({"(at c1-5)"})
    obs = env.set_subgoal("Move C1-5 C1-4")
    assert obs["desired_goal"][env.encoding.facts.index("(at c1-4)")] == 1.0
    model = HDQN("HDQNPolicy", gym.make(ENV_ID), subgoals=["Move C1-5 c1-4", "PICKUP c1-1"])
    assert model.subgoal_names == ["(move c1-5 c1-4)", "(pickup c1-1)"]
    goal = env.set_subgoal("PICKUP c1-1")["desired_goal"]
    model.subgoal_exploration.record(goal, achieved=True, name="(pickup c1-1)")
    assert model.subgoal_success_rate("Pickup  C1-1") == 1.0
    with pytest.raises(ValueError, match="no ground action"):
        HDQN("HDQNPolicy", gym.make(ENV_ID), subgoals=["fly c1-5 c1-4"])


# ---------------------------------------------------------------- rooms
def _run(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=False
    )


def test_the_planning_layer_imports_neither_torch_nor_sb3() -> None:
    # gymnasium is loaded: ``import sb3_prl.planning`` runs sb3_prl/__init__.py, which
    # registers the ids (as Minigrid's does); nothing heavier comes with it.
    result = _run(
        "import sys, sb3_prl.planning as p\n"
        "heavy = sorted(m for m in sys.modules if m.split('.')[0] in ('torch',"
        " 'stable_baselines3', 'cv2'))\n"
        "print(heavy, p.GroundedTask.__name__)"
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["[]", "GroundedTask"]


def test_the_planning_layer_plans_where_gymnasium_is_not_installed() -> None:
    result = _run(
        "import sys\n"
        "sys.modules['gymnasium'] = None  # as if it were not installed\n"
        "import sb3_prl.planning as p\n"
        "from sb3_prl.planning.domains import domain_files\n"
        "task = p.GroundedTask(*domain_files('keydoor'))\n"
        "plan = p.PyperplanPlanner().solve(task, task.default_state)\n"
        "loaded = {name.split('.')[0] for name, module in sys.modules.items() if module}\n"
        "print(len(plan) > 0, 'gymnasium' in loaded)"
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["True", "False"]


def test_import_sb3_prl_registers_the_ids_itself_with_no_import_hook() -> None:
    result = _run(
        "import sys\n"
        "finders = list(sys.meta_path)\n"
        "import sb3_prl\n"
        "gym = sys.modules.get('gymnasium')\n"
        "print(sys.meta_path == finders, gym is not None and 'sb3_prl/KeyDoor-v0' in gym.registry)"
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["True", "True"]


@pytest.mark.parametrize(
    "order",
    [
        "import sb3_prl\nimport gymnasium as gym",
        "import gymnasium as gym\nimport sb3_prl",
        # gymnasium first imported half-way through an sb3_prl module: no import cycle
        "import sb3_prl.envs.keydoor\nimport gymnasium as gym",
        "from sb3_prl.core.wrapper import PlannerGuidedWrapper\nimport gymnasium as gym",
    ],
)
def test_import_sb3_prl_registers_the_ids_in_either_order(order: str) -> None:
    result = _run(
        f"{order}\n"
        "ids = sorted(i for i in gym.registry if i.startswith('sb3_prl/'))\n"
        "print(len(ids), gym.make('sb3_prl/KeyDoor-PRL-v0').reset(seed=0)[1]['subgoal'])"
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split(maxsplit=1) == ["10", "(move c1-5 c1-4)\n"]


DOCUMENTED = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
DOCUMENTED += sorted((ROOT / "models").glob("*/README.md"))


def _documented_imports() -> list[str]:
    """Every ``import sb3_prl...``/``from sb3_prl... import ...`` line the docs show."""
    found: dict[str, None] = {}
    for path in DOCUMENTED:
        for line in path.read_text().splitlines():
            code = line.strip().removeprefix(">>> ")
            if code.startswith(("import sb3_prl", "from sb3_prl")) and "(" not in code:
                found[code] = None
    return list(found)


def test_every_import_the_docs_show_works_in_a_fresh_interpreter() -> None:
    imports = _documented_imports()
    assert len(imports) >= 4 and "from sb3_prl.learn import PRLDQN" in " ".join(imports)
    for code in imports:
        result = _run(code)
        assert result.returncode == 0, f"{code}: {result.stderr.strip().splitlines()[-1:]}"


def test_the_public_names_are_listed_once_and_each_resolves() -> None:
    import sb3_prl.learn

    for package in (sb3_prl, sb3_prl.learn):
        assert len(package.__all__) == len(set(package.__all__))
        for name in package.__all__:
            value = getattr(package, name)
            assert name == "__version__" or value.__name__ == name
    for name in ("PRLDQN", "DictNStepReplayBuffer", "SubgoalCurriculum", "HDQN"):
        assert name in sb3_prl.learn.__all__
    assert "PlannerGuidedWrapper" in sb3_prl.__all__ and "evaluate_games" in sb3_prl.__all__


def _imports(path: Path, package: str) -> set[str]:
    """The modules of ``package`` that the module at ``path`` imports at its top level."""
    found = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith(package):
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names if alias.name.startswith(package)}
    return found


def test_the_planning_modules_import_each_other_without_a_cycle() -> None:
    folder = ROOT / "sb3_prl" / "planning"
    graph = {
        f"sb3_prl.planning.{path.stem}": _imports(path, "sb3_prl.planning")
        for path in folder.glob("*.py")
        if path.stem != "__init__"
    }
    done: set[str] = set()

    def visit(module: str, path: tuple[str, ...]) -> None:
        assert module not in path, f"import cycle: {' -> '.join((*path, module))}"
        if module in done:
            return
        for imported in graph.get(module, ()):
            visit(imported, (*path, module))
        done.add(module)

    for module in graph:
        visit(module, ())
    assert "sb3_prl.planning.base" in graph["sb3_prl.planning.fast_downward"]


def test_a_snapshot_names_its_subgoal_type() -> None:
    from sb3_prl.core.snapshots import PRLState
    from sb3_prl.planning.subgoals import SourceState, Subgoal

    assert typing.get_type_hints(PRLState)["source"] is SourceState
    assert typing.get_type_hints(SourceState)["subgoal"] is Subgoal


def test_a_game_over_without_a_decided_attempt_says_game_over() -> None:
    env = make_keydoor_prl_env(max_steps=3, max_subgoal_steps=50)
    env.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for _ in range(3):
            _, _, _, truncated, info = env.step(OPEN)  # no key: nothing happens
    assert truncated and info[keys.SUBGOAL_OUTCOME] == SubgoalOutcome.GAME_OVER.value
    assert attempt_outcome(info) is None
