"""The planning layer: ground once, plan from any state, advance plans, fail clearly."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from sb3_prl import bundled_domains, domain_files
from sb3_prl.planning import (
    FastDownwardPlanner,
    GroundedTask,
    PDDLError,
    PlannerCrashedError,
    PlannerNotFoundError,
    PlannerTimeoutError,
    PlanStatus,
    PlanTracker,
    PyperplanPlanner,
    UnknownFactError,
    find_fast_downward,
    normalize_fact,
    parse_problem,
)
from sb3_prl.planning import task as task_module

TOY_DOMAIN = """\
(define (domain line)
  (:requirements :strips :typing)
  (:types cell)
  (:predicates (at ?c - cell) (adjacent ?a ?b - cell) (lit ?c - cell))
  (:action move
    :parameters (?from ?to - cell)
    :precondition (and (at ?from) (adjacent ?from ?to))
    :effect (and (at ?to) (not (at ?from))))
  (:action light
    :parameters (?c - cell)
    :precondition (and (at ?c))
    :effect (and (lit ?c))))
"""
TOY_PROBLEM = """\
(define (problem line-4)
  (:domain line)
  (:objects a b c d - cell)
  (:init (at a)
         (adjacent a b) (adjacent b a) (adjacent b c) (adjacent c b) (adjacent c d) (adjacent d c))
  (:goal (and (lit d))))
"""


@pytest.fixture
def toy(tmp_path: Path) -> GroundedTask:
    (tmp_path / "domain.pddl").write_text(TOY_DOMAIN)
    (tmp_path / "problem.pddl").write_text(TOY_PROBLEM)
    return GroundedTask(tmp_path / "domain.pddl", tmp_path / "problem.pddl")


def have_fast_downward() -> bool:
    try:
        find_fast_downward()
    except PlannerNotFoundError:
        return False
    return True


needs_fd = pytest.mark.skipif(not have_fast_downward(), reason='needs pip install "sb3-prl[fd]"')


def test_facts_are_the_grounded_fluents_in_a_fixed_sorted_order(toy: GroundedTask) -> None:
    assert toy.facts == tuple(sorted(toy.facts))
    assert "(at a)" in toy.facts and "(lit d)" in toy.facts
    assert not any(fact.startswith("(adjacent") for fact in toy.facts)  # statics compiled away
    assert "(adjacent a b)" in toy.static_facts
    assert toy.goal == frozenset({"(lit d)"})


def test_atoms_are_normalised_and_static_atoms_accepted(toy: GroundedTask) -> None:
    assert normalize_fact("  At   A ") == "(at a)"
    assert toy.state(["at b", "(LIT a)", "(adjacent a b)"]) == {"(at b)", "(lit a)"}


def test_unknown_predicate_names_the_atom_and_the_closest_predicates(toy: GroundedTask) -> None:
    with pytest.raises(UnknownFactError, match=r"'\(att b\)'.*closest predicates: \['at'"):
        toy.state(["(att b)"])


def test_missing_object_names_the_object_and_the_closest_ones(toy: GroundedTask) -> None:
    with pytest.raises(UnknownFactError, match=r"object 'e' is not declared.*problem.pddl"):
        toy.state(["(at e)"])


def test_an_object_with_no_close_match_lists_some_that_exist(toy: GroundedTask) -> None:
    with pytest.raises(UnknownFactError, match=r"object 'zzzz'.*some that exist: a, b, c, d"):
        toy.state(["(at zzzz)"])


def test_a_missing_parenthesis_points_at_the_open_block_and_its_keyword(tmp_path: Path) -> None:
    # Line 7 loses its last ")": the (and ...) precondition swallows the :effect on line 8.
    broken = TOY_DOMAIN.replace("(adjacent ?from ?to))\n", "(adjacent ?from ?to)\n")
    (tmp_path / "bad_domain.pddl").write_text(broken)
    (tmp_path / "problem.pddl").write_text(TOY_PROBLEM)
    with pytest.raises(PDDLError) as error:
        GroundedTask(tmp_path / "bad_domain.pddl", tmp_path / "problem.pddl")
    assert error.value.line == 7
    assert str(error.value).endswith(
        "bad_domain.pddl:7: missing closing parenthesis: the (and block that opens on line 7 "
        "is still open at :effect on line 8"
    )
    # A section left open is named by its keyword where the next section starts.
    broken = TOY_DOMAIN.replace("(lit ?c - cell))\n", "(lit ?c - cell)\n")
    (tmp_path / "bad_domain.pddl").write_text(broken)
    with pytest.raises(
        PDDLError,
        match=r"bad_domain.pddl:4: .*\(:predicates block that opens on line 4 is still open "
        r"at \(:action on line 5",
    ):
        GroundedTask(tmp_path / "bad_domain.pddl", tmp_path / "problem.pddl")


def test_false_static_fact_is_rejected_with_close_known_facts(toy: GroundedTask) -> None:
    with pytest.raises(UnknownFactError, match=r"'\(adjacent a d\)'.*closest known facts"):
        toy.state(["(adjacent a d)"])


@pytest.mark.parametrize(
    ("which", "text", "line", "cause"),
    [
        # The block left open, not the file's first line: here the action around the slip.
        ("domain", TOY_DOMAIN.replace("(at ?to) (not", "(at ?to (not"), 5, "(:action move block"),
        ("domain", TOY_DOMAIN.replace(":action light", ":actoin light"), 9, "actoin"),
        ("problem", TOY_PROBLEM.replace("(:goal", "(:gaol"), 6, "gaol"),
        ("problem", TOY_PROBLEM + ")", 7, "Unexpected token"),
    ],
)
def test_malformed_pddl_names_file_line_and_cause(
    tmp_path: Path, which: str, text: str, line: int, cause: str
) -> None:
    files = {"domain": TOY_DOMAIN, "problem": TOY_PROBLEM, which: text}
    for name, content in files.items():
        (tmp_path / f"{name}.pddl").write_text(content)
    with pytest.raises(PDDLError) as error:
        GroundedTask(tmp_path / "domain.pddl", tmp_path / "problem.pddl")
    assert error.value.path.name == f"{which}.pddl"
    assert error.value.line == line
    assert cause.lower() in str(error.value).lower()
    assert f"{which}.pddl:{line}:" in str(error.value)


def test_missing_file_is_named(tmp_path: Path) -> None:
    (tmp_path / "domain.pddl").write_text(TOY_DOMAIN)
    with pytest.raises(PDDLError, match=r"nowhere.pddl: problem file not found"):
        GroundedTask(tmp_path / "domain.pddl", tmp_path / "nowhere.pddl")


@pytest.mark.parametrize("name", bundled_domains())
def test_the_bundled_domains_sit_far_inside_the_size_and_depth_limits(name: str) -> None:
    # They nest 5 deep and are a few kB: the limits (64 levels, 1 MB) leave room to grow.
    parse_problem(*domain_files(name), max_bytes=10_000, max_depth=5)
    with pytest.raises(PDDLError, match=r"nest deeper than the limit of 4 levels"):
        parse_problem(*domain_files(name), max_depth=4)


def test_the_limits_can_be_raised_or_lowered(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    domain = tmp_path / "domain.pddl"
    domain.write_text(TOY_DOMAIN)
    small = len(TOY_DOMAIN) - 1
    with pytest.raises(PDDLError, match=rf"domain.pddl: larger than the limit of {small:,} bytes"):
        GroundedTask(domain, "problem.pddl", problem_text=TOY_PROBLEM, max_bytes=small)
    monkeypatch.setattr(task_module, "MAX_PDDL_BYTES", small)  # for every task, the wrapper's
    with pytest.raises(PDDLError, match="larger than the limit"):
        GroundedTask(domain, "problem.pddl", problem_text=TOY_PROBLEM)
    # A problem made in memory (a layout's) is held to the same limits as a file.
    deep = TOY_PROBLEM.replace("(lit d)", "(and (and (lit d)))")
    with pytest.raises(PDDLError, match=r"layout.pddl:6: parentheses nest deeper than .* 5 lev"):
        GroundedTask(domain, "layout.pddl", problem_text=deep, max_bytes=10_000, max_depth=5)


def test_a_replan_swaps_the_initial_state_without_regrounding(toy: GroundedTask) -> None:
    planner = PyperplanPlanner()
    from_a = planner.solve(toy, frozenset({"(at a)"}))
    from_c = planner.solve(toy, frozenset({"(at c)"}))
    assert from_a is not None and from_c is not None
    assert from_a.names() == ["(move a b)", "(move b c)", "(move c d)", "(light d)"]
    assert from_c.names() == ["(move c d)", "(light d)"]
    assert from_a.states[-1] >= toy.goal


def test_unsolvable_state_gives_no_plan(tmp_path: Path) -> None:
    (tmp_path / "domain.pddl").write_text(TOY_DOMAIN)
    one_way = TOY_PROBLEM.replace("(adjacent c d) (adjacent d c)", "(adjacent d c)")
    (tmp_path / "problem.pddl").write_text(one_way)
    task = GroundedTask(tmp_path / "domain.pddl", tmp_path / "problem.pddl")
    assert PyperplanPlanner().solve(task, frozenset({"(at a)"})) is None


@pytest.mark.parametrize(
    ("search", "heuristic"), [("bfs", None), ("astar", "hmax"), ("gbf", "hff")]
)
def test_pyperplan_searches_are_selectable(toy: GroundedTask, search: str, heuristic: str) -> None:
    plan = PyperplanPlanner(search, heuristic).solve(toy, frozenset({"(at b)"}))
    assert plan is not None and plan.final_state >= toy.goal


def test_bad_search_or_heuristic_names_the_choices() -> None:
    with pytest.raises(ValueError, match="unknown pyperplan search 'dfs'"):
        PyperplanPlanner("dfs")
    with pytest.raises(ValueError, match="unknown pyperplan heuristic 'hzero'"):
        PyperplanPlanner("astar", "hzero")


class CountingPlanner(PyperplanPlanner):
    def __init__(self) -> None:
        super().__init__()
        self.calls = 0

    def solve(self, task, state):  # type: ignore[no-untyped-def]
        self.calls += 1
        return super().solve(task, state)


def test_tracker_advances_along_predictions_and_searches_only_on_deviation(
    toy: GroundedTask,
) -> None:
    planner = CountingPlanner()
    tracker = PlanTracker(toy, planner)
    assert tracker.update(frozenset({"(at a)"})) is PlanStatus.SEARCHED
    assert tracker.next_action is not None and tracker.next_action.name == "(move a b)"
    assert tracker.update(frozenset({"(at a)"})) is PlanStatus.VALID
    assert tracker.update(frozenset({"(at b)"})) is PlanStatus.ADVANCED
    assert tracker.update(frozenset({"(at d)"})) is PlanStatus.ADVANCED  # a lucky skip ahead
    assert planner.calls == 1
    assert tracker.update(frozenset({"(at b)", "(lit a)"})) is PlanStatus.SEARCHED  # surprise
    tracker.reset()
    assert tracker.update(frozenset({"(at a)"})) is PlanStatus.CACHED
    assert planner.calls == 2
    assert tracker.update(frozenset({"(at c)", "(lit d)"})) is PlanStatus.GOAL
    assert tracker.next_action is None


def test_plan_cache_is_a_bounded_lru(toy: GroundedTask) -> None:
    planner = CountingPlanner()
    tracker = PlanTracker(toy, planner, cache_size=2)
    for cell in "abc":
        tracker.reset()
        tracker.update(frozenset({f"(at {cell})"}))
    assert tracker.cache_len == 2
    tracker.reset()
    tracker.update(frozenset({"(at a)"}))  # evicted: searched again
    assert planner.calls == 4


def test_optimal_actions_are_the_first_steps_of_optimal_plans(toy: GroundedTask) -> None:
    tracker = PlanTracker(toy, PyperplanPlanner())
    names = [a.name for a in tracker.optimal_actions(frozenset({"(at b)"}))]
    assert names == ["(move b c)"]


def test_plans_do_not_depend_on_the_hash_seed() -> None:
    """pyperplan grounds through sets; sorting the operators keeps the plans stable."""
    domain, problem = domain_files("keydoor")
    code = (
        "from sb3_prl.planning import GroundedTask, PyperplanPlanner;"
        f"t = GroundedTask({str(domain)!r}, {str(problem)!r});"
        "print(PyperplanPlanner().solve(t, t.default_state).names())"
    )
    outputs = {
        subprocess.run(
            [sys.executable, "-c", code],
            env={**os.environ, "PYTHONHASHSEED": seed},
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        for seed in ("1", "2", "3")
    }
    assert len(outputs) == 1


@needs_fd
@pytest.mark.parametrize("name", bundled_domains())
def test_pyperplan_and_fast_downward_plans_have_equal_cost(name: str) -> None:
    task = GroundedTask(*domain_files(name))
    ours = PyperplanPlanner().solve(task, task.default_state)
    theirs = FastDownwardPlanner().solve(task, task.default_state)
    assert ours is not None and theirs is not None
    assert ours.cost == theirs.cost
    assert theirs.final_state >= task.goal


@needs_fd
def test_fast_downward_reports_unsolvable_as_no_plan(tmp_path: Path) -> None:
    (tmp_path / "domain.pddl").write_text(TOY_DOMAIN)
    one_way = TOY_PROBLEM.replace("(adjacent c d) (adjacent d c)", "(adjacent d c)")
    (tmp_path / "problem.pddl").write_text(one_way)
    task = GroundedTask(tmp_path / "domain.pddl", tmp_path / "problem.pddl")
    assert FastDownwardPlanner().solve(task, frozenset({"(at a)"})) is None


def test_fast_downward_not_found_says_how_to_install(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.setenv("FAST_DOWNWARD", str(tmp_path / "missing.py"))
    with pytest.raises(PlannerNotFoundError, match=r'pip install "sb3-prl\[fd\]"'):
        find_fast_downward()
    monkeypatch.delenv("FAST_DOWNWARD")
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setattr("importlib.util.find_spec", lambda name: None)
    with pytest.raises(PlannerNotFoundError, match="set FAST_DOWNWARD"):
        FastDownwardPlanner()


def fake_planner(tmp_path: Path, body: str) -> list[str]:
    script = tmp_path / "fake_fd.py"
    script.write_text(textwrap.dedent(body))
    return [sys.executable, str(script)]


def test_planner_timeout_says_so(toy: GroundedTask, tmp_path: Path) -> None:
    command = fake_planner(tmp_path, "import time; time.sleep(30)")
    planner = FastDownwardPlanner(timeout=0.5, command=command)
    with pytest.raises(PlannerTimeoutError, match=r"did not finish within 0.5 s"):
        planner.solve(toy, frozenset({"(at a)"}))


def test_crashed_planner_says_so_with_its_output(toy: GroundedTask, tmp_path: Path) -> None:
    command = fake_planner(tmp_path, "import sys; print('segfault in search'); sys.exit(139)")
    with pytest.raises(PlannerCrashedError, match=r"exited with code 139(.|\n)*segfault"):
        FastDownwardPlanner(command=command).solve(toy, frozenset({"(at a)"}))


@needs_fd
def test_fast_downward_plans_map_back_argument_less_actions(tmp_path: Path) -> None:
    domain = TOY_DOMAIN.replace("(lit ?c - cell))", "(lit ?c - cell) (rested))").replace(
        "  (:action light",
        "  (:action rest\n    :parameters ()\n    :precondition (and)\n"
        "    :effect (and (rested)))\n  (:action light",
    )
    (tmp_path / "domain.pddl").write_text(domain)
    (tmp_path / "problem.pddl").write_text(TOY_PROBLEM.replace("(lit d)", "(lit d) (rested)"))
    task = GroundedTask(tmp_path / "domain.pddl", tmp_path / "problem.pddl")
    plan = FastDownwardPlanner().solve(task, frozenset({"(at c)"}))
    assert plan is not None and any(a.name.startswith("(rest") for a in plan.actions)
