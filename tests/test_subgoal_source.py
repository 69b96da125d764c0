"""The planner as the meta-controller, with no gym in it: :class:`SubgoalSource`.

Everything PRL decides symbolically (the plan, U, the attempt and its outcome) runs on
sets of facts alone, so it can be read, tested and reused without an env.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from sb3_prl.planning import PyperplanPlanner, UnsolvableError
from sb3_prl.planning.domains import domain_files
from sb3_prl.planning.subgoals import Subgoal, SubgoalSource

ROOT = Path(__file__).resolve().parents[1]
START = ["(at c1-5)", "(key-at c1-1)"]


def keydoor(**kwargs) -> SubgoalSource:  # type: ignore[no-untyped-def]
    return SubgoalSource(*domain_files("keydoor"), PyperplanPlanner(), **kwargs)


def test_following_the_plan_symbolically_reaches_the_goal() -> None:
    source = keydoor()
    source.start_game(source.task.state(START))
    subgoal = source.next_subgoal()
    plan, outcomes = list(source.plan_names), []
    while subgoal.action is not None:  # do what the plan says: apply its action
        progress = source.observe(subgoal.action.apply(source.state))
        outcomes.append(progress.outcome(game_over=False))
        subgoal = source.next_subgoal()
    assert progress.goal_holds and source.subgoal.name == "(goal)"
    assert {o.value for o in outcomes if o is not None} == {"achieved"}
    assert source.subgoals_reached == len(outcomes) == len(plan) and plan[-1].startswith("(open")
    assert source.tracker.replans == 1  # one plan, advanced without a search


def test_another_valid_step_is_a_deviation_with_its_own_subgoal_in_hindsight() -> None:
    source = keydoor()
    source.start_game(source.task.state(START))
    assert source.next_subgoal().name == "(move c1-5 c1-4)"
    progress = source.observe(source.task.state(["(at c2-5)", "(key-at c1-1)"]))
    assert progress.deviated and not progress.achieved
    assert [s.name for s in source.hindsight_subgoals()] == ["(move c1-5 c2-5)"]
    info = source.attempt_info(progress, game_over=False)
    assert (info["subgoal_outcome"], info["subgoal_steps"]) == ("deviated", 1)


def test_an_attempt_times_out_after_its_step_limit() -> None:
    source = keydoor(max_subgoal_steps=2)
    source.start_game(source.task.state(START))
    source.next_subgoal()
    assert [source.observe(source.state).timeout for _ in range(2)] == [False, True]


def test_a_meta_controller_sets_the_subgoal_only_before_the_first_step() -> None:
    source = keydoor()
    source.start_game(source.task.state(START))
    source.next_subgoal()
    assert source.set_subgoal("MOVE c1-5 c2-5").name == "(move c1-5 c2-5)"
    with pytest.raises(ValueError, match="no ground action"):
        source.set_subgoal("(fly c1-1 c9-9)")
    with pytest.raises(ValueError, match="names facts the task lacks"):
        source.set_subgoal(Subgoal(frozenset({"(at c9-9)"})))
    source.observe(source.state)
    with pytest.raises(RuntimeError, match="right after reset"):
        source.set_subgoal("(move c1-5 c1-4)")


def test_without_a_plan_the_goal_is_the_subgoal_or_it_raises() -> None:
    lost = ["(at c1-5)"]  # no key anywhere
    source = keydoor()
    source.start_game(source.task.state(lost))
    with pytest.warns(RuntimeWarning, match="no plan reaches the goal"):
        assert source.next_subgoal().name == "(goal)"
    strict = keydoor(on_unsolvable="raise")
    strict.start_game(strict.task.state(lost))
    with pytest.raises(UnsolvableError):
        strict.next_subgoal()


def test_the_source_runs_where_gymnasium_and_numpy_are_not_installed() -> None:
    code = (
        "import sys\n"
        "sys.modules['gymnasium'] = sys.modules['numpy'] = None  # as if not installed\n"
        "from sb3_prl.planning.domains import domain_files\n"
        "from sb3_prl.planning.planners import make_planner\n"
        "from sb3_prl.planning.subgoals import SubgoalSource\n"
        "source = SubgoalSource(*domain_files('keydoor'), make_planner('pyperplan'))\n"
        "source.start_game(source.task.state(['(at c1-5)', '(key-at c1-1)']))\n"
        "print(source.next_subgoal().name)\n"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=False
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "(move c1-5 c1-4)"


def test_a_vec_env_copies_no_plan_names_each_step() -> None:
    """DummyVecEnv deep-copies every info: the plan's names are shared, not copied."""
    import copy

    from stable_baselines3.common.vec_env import DummyVecEnv

    from sb3_prl.envs.keydoor import make_keydoor_prl_env

    venv = DummyVecEnv([make_keydoor_prl_env])
    venv.reset()
    _, _, _, infos = venv.step([0])
    plan = infos[0]["plan"]
    assert plan == list(plan) and len(plan) > 1  # still a list of the names
    assert copy.deepcopy(infos)[0]["plan"] is plan
