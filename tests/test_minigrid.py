"""MiniGrid under PRL: atoms, plans, every subgoal reachable, the layout as input, the study.

The strongest check here is the scripted player: for every subgoal the planner sets, a
breadth-first search over MiniGrid's own actions finds a way to reach it *without the
symbolic state changing on the way*, which is what the wrapper demands of a controller
(any other change ends the controller episode as a deviation). That it succeeds on many
layouts shows that the atoms and the domain agree, and that every subgoal is a skill
some controller can learn.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from collections import deque
from pathlib import Path
from types import ModuleType
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from benchmark_scripts import load_script
from gymnasium.utils.env_checker import check_env as gym_check_env
from minigrid.core.constants import OBJECT_TO_IDX
from minigrid.core.world_object import Key
from minigrid.minigrid_env import MiniGridEnv
from minigrid.wrappers import ImgObsWrapper
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import sb3_prl.envs  # noqa: F401  (registers the sb3_prl/ ids)
from sb3_prl.core.wrapper import PlannerGuidedWrapper
from sb3_prl.envs.minigrid_base import (
    COMPASS_OBJECTS,
    FORWARD,
    LEFT,
    PICKUP,
    RIGHT,
    TOGGLE,
    EgocentricFeatures,
    LayoutSeeds,
    make_base_env,
)
from sb3_prl.envs.minigrid_doorkey import DoorKeyAtoms, make_doorkey_prl_env
from sb3_prl.envs.minigrid_keycorridor import (
    keycorridor_problem_text,
    keycorridor_universe_text,
    make_keycorridor_prl_env,
)
from sb3_prl.envs.minigrid_unlockpickup import make_unlockpickup_prl_env
from sb3_prl.learn.hdqn import HDQN
from sb3_prl.planning import GroundedTask, make_planner
from sb3_prl.planning.domains import domain_files
from sb3_prl.run.cli import main
from sb3_prl.studies import generalize as study
from sb3_prl.studies.generalize_methods import train_method
from sb3_prl.studies.generalize_records import format_table, write_results
from sb3_prl.studies.generalize_setup import ENV_MAKERS, GeneralizeConfig, parse_seed_range

ROOT = Path(__file__).resolve().parents[1]
PRL_IDS = [
    ("sb3_prl/MiniGrid-DoorKey-PRL-v0", {"size": 5}),
    ("sb3_prl/MiniGrid-UnlockPickup-PRL-v0", {}),
    ("sb3_prl/MiniGrid-KeyCorridor-PRL-v0", {"env_id": "MiniGrid-KeyCorridorS3R3-v0"}),
]


# ---------------------------------------------------------------- scripted player
def snapshot(base: MiniGridEnv) -> tuple[Any, ...]:
    """What a MiniGrid step can change: the agent, the cells, the objects' state."""
    objects = [obj for obj in base.grid.grid if obj is not None]
    if base.carrying is not None:
        objects.append(base.carrying)
    return (
        tuple(int(v) for v in base.agent_pos),
        base.agent_dir,
        base.step_count,
        base.carrying,
        list(base.grid.grid),
        [
            (o, o.cur_pos, getattr(o, "is_open", None), getattr(o, "is_locked", None))
            for o in objects
        ],
    )


def restore(base: MiniGridEnv, saved: tuple[Any, ...]) -> None:
    pos, direction, steps, carrying, cells, objects = saved
    base.agent_pos, base.agent_dir, base.step_count, base.carrying = pos, direction, steps, carrying
    base.grid.grid[:] = cells
    for obj, cur_pos, is_open, is_locked in objects:
        obj.cur_pos = cur_pos
        if is_open is not None:
            obj.is_open, obj.is_locked = is_open, is_locked


def state_key(saved: tuple[Any, ...]) -> tuple[Any, ...]:
    pos, direction, _, carrying, cells, objects = saved
    held = None if carrying is None else carrying.type
    return pos, direction, held, tuple(map(id, cells)), tuple((o[2], o[3]) for o in objects)


def subgoal_actions(env: PlannerGuidedWrapper, facing_may_change: bool = False) -> list[int]:
    """A shortest action sequence that reaches the current subgoal, by BFS on copies.

    Strict (default): the symbolic state may not change before the subgoal is reached.
    ``facing_may_change``: a change of ``(facing ...)`` facts alone is allowed on the
    way; the actions returned stop at the first change (a deviation the wrapper replans
    from), for layouts where turning away from one door is the only way to another.
    """
    base: MiniGridEnv = env.unwrapped  # type: ignore[assignment]
    start, subgoal = env.source.state, env.subgoal
    root = snapshot(base)
    queue: deque[tuple[tuple[Any, ...], list[int], list[int] | None]] = deque([(root, [], None)])
    seen = {state_key(root)}
    try:
        while queue:
            saved, path, first_change = queue.popleft()
            for action in (LEFT, RIGHT, FORWARD, PICKUP, 4, TOGGLE):
                restore(base, saved)
                base.step(action)
                state = env.task.state(env.atoms_fn(base, None, {}))
                if subgoal.reached(state):
                    return [*path, action] if first_change is None else first_change
                facing_only = all(fact.startswith("(facing") for fact in state ^ start)
                if state == start or (facing_may_change and facing_only):
                    after = snapshot(base)
                    if state_key(after) not in seen:
                        seen.add(state_key(after))
                        changed = first_change
                        if changed is None and state != start:
                            changed = [*path, action]
                        queue.append((after, [*path, action], changed))
        raise AssertionError(f"no way to {subgoal.name} from {sorted(start)}")
    finally:
        restore(base, root)


def play_scripted(env: PlannerGuidedWrapper, seed: int, facing_may_change: bool = False) -> int:
    """Win one game with the scripted player; returns the deviations it went through."""
    env.reset(seed=seed)
    deviations = 0
    for _ in range(100):
        try:
            actions = subgoal_actions(env)
        except AssertionError:
            if not facing_may_change:
                raise
            actions = subgoal_actions(env, facing_may_change=True)
        for action in actions:
            _, reward, _, _, info = env.step(action)
        deviations += bool(info["deviation"])
        assert info["subgoal_achieved"] or info["deviation"]
        if "game_episode" in info:
            assert info["is_success"], info["game_episode"]
            return deviations
        env.reset()
    raise AssertionError("the game did not end")


@pytest.mark.parametrize(("size", "seeds"), [(5, range(6)), (6, range(6)), (8, range(4))])
def test_every_doorkey_subgoal_is_reached_directly(size: int, seeds: range) -> None:
    env = make_doorkey_prl_env(size)
    for seed in seeds:
        assert play_scripted(env, seed) == 0


def test_every_unlockpickup_subgoal_is_reached_directly() -> None:
    env = make_unlockpickup_prl_env()
    for seed in range(6):
        assert play_scripted(env, seed) == 0


@pytest.mark.parametrize(
    "env_id", [f"MiniGrid-KeyCorridor{v}-v0" for v in ("S3R1", "S3R2", "S3R3", "S4R3")]
)
def test_keycorridor_is_won_with_at_most_a_turn_away_from_a_door(env_id: str) -> None:
    env = make_keycorridor_prl_env(env_id)
    deviations = [play_scripted(env, seed, facing_may_change=True) for seed in range(4)]
    assert max(deviations) <= 1


# ---------------------------------------------------------------- atoms
def doorkey_at(seed: int = 0, size: int = 5) -> PlannerGuidedWrapper:
    env = make_doorkey_prl_env(size)
    env.reset(seed=seed)
    return env


def face(base: MiniGridEnv, cell: tuple[int, int]) -> None:
    """Put the agent next to ``cell`` (on its left, or else its right side), facing it."""
    x, y = cell
    for dx, direction in ((-1, 0), (1, 2)):
        if base.grid.get(x + dx, y) is None:
            base.agent_pos, base.agent_dir = (x + dx, y), direction
            return
    raise AssertionError(f"no free cell beside {cell}")


def find(base: MiniGridEnv, kind: str) -> tuple[int, int]:
    for index, obj in enumerate(base.grid.grid):
        if obj is not None and obj.type == kind:
            return index % base.width, index // base.width
    raise AssertionError(f"no {kind}")


def test_doorkey_atoms_on_scripted_states() -> None:
    env = doorkey_at(seed=3, size=6)
    base: MiniGridEnv = env.unwrapped  # type: ignore[assignment]
    atoms = DoorKeyAtoms()
    assert sorted(atoms(env, None, {}))[-1] == "(locked door)"
    face(base, find(base, "key"))
    assert "(facing-key key)" in atoms(env, None, {})
    base.carrying = Key("yellow")
    base.grid.set(*find(base, "key"), None)
    door = find(base, "door")
    base.agent_pos, base.agent_dir = (door[0] - 1, door[1]), 0
    facts = set(atoms(env, None, {}))
    assert facts == {"(in key-room)", "(locked door)", "(carrying key)", "(facing-door door)"}
    base.grid.get(*door).is_locked, base.grid.get(*door).is_open = False, True
    base.agent_pos = door  # the door cell counts as the goal room
    assert set(atoms(env, None, {})) == {"(in goal-room)", "(open door)", "(carrying key)"}
    base.agent_pos = (base.width - 2, base.height - 2)
    assert "(at-goal)" in atoms(env, None, {})


def test_doorkey_door_counts_as_faced_only_with_the_key() -> None:
    env = doorkey_at(seed=3, size=6)
    base: MiniGridEnv = env.unwrapped  # type: ignore[assignment]
    door = find(base, "door")
    base.agent_pos, base.agent_dir = (door[0] - 1, door[1]), 0
    # On the way to the key a glance at the locked door must not change the state.
    assert "(facing-door door)" not in DoorKeyAtoms()(env, None, {})


def test_unlockpickup_atoms_track_the_box() -> None:
    env = make_unlockpickup_prl_env()
    env.reset(seed=1)
    base: MiniGridEnv = env.unwrapped  # type: ignore[assignment]
    box = find(base, "box")
    face(base, box)
    facts = set(env.atoms_fn(env.env, None, {}))
    assert {"(in box-room)", "(facing-box box)", "(hands-free)", "(box-present box)"} <= facts
    base.step(TOGGLE)  # toggling a box destroys it: the goal is out of reach
    assert "(box-present box)" not in env.atoms_fn(env.env, None, {})


# ---------------------------------------------------------------- plans
@pytest.mark.parametrize(
    ("name", "length", "last"),
    [
        ("minigrid-doorkey", 6, "(go-to-goal goal-room)"),
        ("minigrid-unlockpickup", 9, "(pick-up-box box)"),
    ],
)
def test_shipped_problems_plan(name: str, length: int, last: str) -> None:
    task = GroundedTask(*domain_files(name))
    plan = make_planner("pyperplan").solve(task, task.default_state)
    assert plan is not None and len(plan) == length and plan.actions[-1].name == last


def test_keycorridor_layout_plans_fetch_key_unlock_and_ball() -> None:
    env = make_keycorridor_prl_env("MiniGrid-KeyCorridorS3R3-v0")
    _, info = env.reset(seed=0)
    plan = info["plan"]
    assert plan[-1].startswith("(pick-up-ball ")
    names = [step.strip("()").split()[0] for step in plan]
    assert names.index("pick-up-key") < names.index("unlock") < names.index("drop-key")


@pytest.mark.parametrize(
    ("variant", "seed", "first_steps"),
    [
        # S3R1's hall is one cell, walls and doors all round: the key goes down in a doorway
        (
            "S3R1",
            0,
            [
                "(go-to-open-door door-left0 hall nothing)",
                "(enter-doorway door-left0 hall)",
                "(drop-key-in-doorway-by-closed-door door-right0 door-left0)",
            ],
        ),
        # S3R2's hall has floor to spare: the key goes down where the agent stands
        ("S3R2", 1000, ["(drop-key-by-closed-door door-right0 hall)"]),
    ],
)
def test_keycorridor_plans_on_after_the_unlocked_door_is_closed_with_the_key(
    variant: str, seed: int, first_steps: list[str]
) -> None:
    # The agent unlocks the door, then closes it again, the key still in hand: the key is
    # put down where MiniGrid can put it, and the door opened once more (this state once
    # had no plan).
    env = make_keycorridor_prl_env(f"MiniGrid-KeyCorridor{variant}-v0")
    env.reset(seed=seed)
    lock = next(f.split()[1][:-1] for f in env.task.static_facts if f.startswith("(lock-door"))
    others = {f"(open {d.split()[1][:-1]})" for d in env.task.static_facts if "plain-door" in d}
    state = frozenset(
        {"(carrying-key)", f"(closed {lock})", "(facing nothing)", "(in hall)", *others}
    )
    plan = make_planner("pyperplan").solve(env.task, state)
    assert plan is not None
    names = [action.name for action in plan.actions]
    assert names[: len(first_steps)] == first_steps
    assert f"(go-to-relocked-door {lock} hall nothing)" in names
    assert names[-1].startswith("(pick-up-ball ")


def test_keycorridor_universe_is_the_shipped_problem() -> None:
    _, problem = domain_files("minigrid-keycorridor")
    assert problem.read_text(encoding="utf-8") == keycorridor_universe_text()


# ---------------------------------------------------------------- the wrapped ids
@pytest.mark.parametrize(("env_id", "kwargs"), PRL_IDS)
def test_wrapped_ids_pass_the_checkers(env_id: str, kwargs: dict[str, Any]) -> None:
    env = gym.make(env_id, **kwargs)
    gym_check_env(env.unwrapped)
    sb3_check_env(env, warn=True)
    obs, _ = env.reset(seed=0)
    assert obs["observation"].shape == (210,) and set(np.unique(obs["observation"])) <= {0, 1}


def view_with(objects: dict[tuple[int, int], str], view: int = 7) -> np.ndarray:
    """A view image of empty floor with ``objects`` at view cells ``(x, y)``."""
    image = np.zeros((view, view, 3), dtype=np.uint8)
    image[..., 0] = OBJECT_TO_IDX["empty"]
    for (x, y), kind in objects.items():
        image[x, y, 0] = OBJECT_TO_IDX[kind]
    return image


def compass_of(features: np.ndarray, kind: str) -> list[int]:
    row = COMPASS_OBJECTS.index(kind)
    return features[-6 * len(COMPASS_OBJECTS) :].reshape(-1, 6)[row].astype(int).tolist()


def test_egocentric_features_read_the_same_at_every_distance() -> None:
    wrapper = EgocentricFeatures(ImgObsWrapper(gym.make("MiniGrid-DoorKey-5x5-v0")))
    # The agent is at view cell (3, 6), looking towards y = 0.
    adjacent = wrapper.observation(view_with({(3, 5): "key"}))
    far = wrapper.observation(view_with({(3, 0): "key"}))
    left_level = wrapper.observation(view_with({(0, 6): "goal", (3, 2): "goal"}))
    assert compass_of(adjacent, "key") == [1, 0, 1, 0, 0, 1]  # seen, ahead, adjacent
    assert compass_of(far, "key") == [1, 0, 1, 0, 0, 0]  # seen, straight ahead, far
    assert compass_of(far, "door") == [0] * 6
    # The nearer goal counts: three cells to the left, level with the agent.
    assert compass_of(left_level, "goal") == [1, 1, 0, 0, 1, 0]
    # The one-hot window: the key right ahead sets the key bit of window cell (1, 1).
    window = adjacent[: 3 * 3 * 20].reshape(3, 3, 20)
    assert window[1, 1, OBJECT_TO_IDX["key"]] == 1 and window[1, 2, OBJECT_TO_IDX["empty"]] == 1
    assert adjacent.shape == wrapper.observation_space.shape == (210,)


def test_a_wider_view_sees_the_goal_a_7x7_view_must_search_for() -> None:
    """DoorKey-8x8, seed 1008 (a greedy loop of benchmarks/investigations/doorkey_loops.py):
    the agent stands in the open doorway (3, 1) facing east, the goal in the corner (6, 6),
    five rows to its right: out of a 7x7 view's reach (three cells either side), inside an
    11x11 one's. The features keep their size, so one network serves both."""

    def goal_seen(view_size: int | None) -> list[int]:
        env = make_doorkey_prl_env(8, view_size=view_size)
        env.reset(seed=1008)
        base = env.unwrapped
        door = base.grid.get(3, 1)
        door.is_locked, door.is_open = False, True
        base.agent_pos, base.agent_dir = np.array((3, 1)), 0
        features = env.observation_space["observation"].shape
        view = env.get_wrapper_attr("observation")(base.gen_obs()["image"])
        assert view.shape == features == (210,)
        return compass_of(view, "goal")

    assert goal_seen(None) == [0] * 6
    assert goal_seen(11) == [1, 0, 0, 1, 0, 0]  # seen, to the right, not level


@pytest.mark.parametrize("size", [5, 6, 8, 16])
def test_doorkey_spaces_are_the_same_on_every_size(size: int) -> None:
    env = make_doorkey_prl_env(size)
    assert env.observation_space == make_doorkey_prl_env(5).observation_space
    obs, _ = env.reset(seed=0)
    assert obs["achieved_goal"].shape == (9,)


def test_layout_seeds_stay_in_the_training_set() -> None:
    env = LayoutSeeds(gym.make("MiniGrid-DoorKey-5x5-v0"), range(3))
    layouts = []
    for game in range(6):
        env.reset(seed=5 if game == 0 else None)  # an explicit seed maps into the set
        layouts.append(env.unwrapped.grid.encode().tobytes())
    assert layouts[0] == layouts[3] and layouts[1] == layouts[4] and len(set(layouts)) == 3


def test_flat_env_reports_success() -> None:
    env = make_base_env("MiniGrid-DoorKey-5x5-v0")
    env.reset(seed=0)
    _, _, terminated, truncated, info = env.step(FORWARD)
    assert info["is_success"] is False and not terminated


# ---------------------------------------------------------------- the layout as input
def test_keycorridor_rebuilds_its_problem_at_every_new_layout() -> None:
    env = make_keycorridor_prl_env("MiniGrid-KeyCorridorS3R3-v0")
    universe = len(env.encoding.facts)
    statics = []
    for seed in range(4):
        obs, _ = env.reset(seed=seed)
        assert obs["desired_goal"].shape == obs["achieved_goal"].shape == (universe,)
        assert set(env.task.facts) <= set(env.encoding.facts)
        statics.append(env.task.static_facts)
    assert env.source.groundings == 4 and len(set(statics)) == 4  # four layouts, four tasks
    env.reset(seed=1)
    env.reset(seed=3)
    assert env.source.groundings == 4  # the same layouts again: not grounded again
    assert env.task.static_facts == statics[3]


@pytest.mark.parametrize("mask_subgoals", [True, False])
def test_hdqn_only_chooses_actions_of_the_layout_it_plays(mask_subgoals: bool) -> None:
    # The meta-controller's subgoals are the universe's actions; a layout has only some
    # (its doors): the others must never be chosen, masked or not, exploring or greedy.
    env = make_keycorridor_prl_env("MiniGrid-KeyCorridorS3R1-v0", reward_mode="intrinsic")
    model = HDQN(
        "MultiInputPolicy",
        env,
        mask_subgoals=mask_subgoals,
        meta_exploration_initial_eps=1.0,  # every choice random: any universe action
        learning_starts=1_000,
        buffer_size=1_000,
        seed=0,
    )
    model.meta_exploration_rate = 1.0
    for seed in range(8):
        obs, _ = env.reset(seed=seed)
        layout = {action.name: action for action in env.task.actions}
        assert len(layout) < len(model.subgoal_names)
        for deterministic in (False, True):
            _, name = model.choose_subgoal(env, obs, deterministic=deterministic)
            assert name in layout
            if mask_subgoals:
                assert layout[name].applicable(env.get_wrapper_attr("source").state)
    model.learn(300)  # and in training, where a new layout comes with every game


def test_same_layout_text_is_grounded_once_and_a_step_reuses_the_task() -> None:
    calls: list[str] = []

    def problem_fn(env: gym.Env) -> str:
        calls.append("called")
        return keycorridor_problem_text(env)

    env = make_keycorridor_prl_env("MiniGrid-KeyCorridorS3R3-v0", problem_fn=problem_fn)
    for _ in range(3):
        env.reset(seed=7)
        task = env.task
        env.step(LEFT)
        env.reset()  # a new controller episode of the same game: no problem_fn call
        assert env.task is task
    assert env.source.groundings == 1 and len(calls) == 3


def test_a_layout_fact_outside_the_goal_encoding_is_refused(tmp_path: Any) -> None:
    domain, _ = domain_files("minigrid-keycorridor")
    one_row = tmp_path / "one-row-universe.pddl"
    one_row.write_text(keycorridor_universe_text(rows=1), encoding="utf-8")
    env = PlannerGuidedWrapper(
        make_base_env("MiniGrid-KeyCorridorS3R3-v0"),
        domain,
        one_row,  # the goal encoding of one-row grids cannot hold a three-row layout
        lambda env, obs, info: ["(in hall)"],
        problem_fn=keycorridor_problem_text,
    )
    with pytest.raises(ValueError, match="goal encoding"):
        env.reset(seed=0)


def test_task_cache_is_bounded() -> None:
    env = make_keycorridor_prl_env("MiniGrid-KeyCorridorS3R3-v0", task_cache_size=2)
    for seed in (0, 1, 2, 0):
        env.reset(seed=seed)
    assert env.source.groundings == 4  # seed 0's task was the least recently used, and dropped


# ---------------------------------------------------------------- the study
def test_seed_ranges_are_inclusive_on_the_command_line() -> None:
    assert parse_seed_range("1000-1099") == (1000, 1100)
    assert parse_seed_range("7") == (7, 8)
    with pytest.raises(ValueError, match="ends before it starts"):
        parse_seed_range("9-3")


class Oracle:
    """Plays the PRL env ``envs[-1]`` perfectly (the scripted BFS player); as a chooser
    (h-DQN's meta-controller) it keeps the planner's subgoal and counts its calls."""

    def __init__(self, envs: list[gym.Env]) -> None:
        self.envs, self.choices = envs, 0

    def predict(self, obs: Any, deterministic: bool = True) -> tuple[int, None]:
        prl = self.envs[-1]
        return subgoal_actions(prl)[0], None  # type: ignore[arg-type]

    def choose_subgoal(self, env: Any, obs: Any, deterministic: bool = True) -> tuple[Any, str]:
        self.choices += 1
        return obs, env.get_wrapper_attr("subgoal").name


class NeverMoves:
    def predict(self, obs: Any, deterministic: bool = True) -> tuple[int, None]:
        return LEFT, None  # turning on the spot wins no game


def test_the_study_scores_an_oracle_at_one_and_a_still_agent_at_zero(
    tmp_path: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    envs: list[gym.Env] = []
    for method, make in list(ENV_MAKERS.items()):

        def keep(size: int, config: Any, seeds: Any, make: Any = make) -> gym.Env:
            envs.append(make(size, config, seeds))
            return envs[-1]

        monkeypatch.setitem(ENV_MAKERS, method, keep)
    oracle = Oracle(envs)
    models = {"prl-dqn": oracle, "hdqn": oracle, "dqn": NeverMoves()}
    monkeypatch.setattr(
        study, "train_method", lambda method, config, progress=None: (models[method], 0.0)
    )
    config = GeneralizeConfig(
        test_sizes=(5, 8),
        test_seeds=(1000, 1003),
        epsilon=0.0,
        out=str(tmp_path / "generalization.json"),
        plot=None,
    )
    records = study.run_generalization(config, log=lambda line: None)
    rates = {(r["method"], r["test_set"]): r["success_rate"] for r in records}
    assert rates == {
        (method, f"DoorKey-{size}x{size} seeds 1000-1002"): 1.0 if method != "dqn" else 0.0
        for method in ("prl-dqn", "dqn", "hdqn")
        for size in (5, 8)
    }
    # h-DQN's rows were played with its meta-controller choosing every subgoal
    assert oracle.choices >= 2 * 3 * 3  # two sizes, three games, three subgoals or more
    assert json.loads((tmp_path / "generalization.json").read_text()) == records


def test_generalize_smoke_run_writes_records_table_and_plot(tmp_path: Any, capsys: Any) -> None:
    out, plot = tmp_path / "generalization.json", tmp_path / "generalization.png"
    code = main(
        [
            "generalize",
            "--steps",
            "200",
            "--methods",
            "prl-dqn,dqn,hdqn",
            "--train-seeds",
            "0-3",
            "--test-sizes",
            "5,8",
            "--test-seeds",
            "1000-1001",
            "--out",
            str(out),
            "--plot",
            str(plot),
        ]
    )
    assert code == 0
    records = json.loads(out.read_text())
    assert [r["method"] for r in records] == ["prl-dqn"] * 2 + ["dqn"] * 2 + ["hdqn"] * 2
    for record in records:
        assert record["train_set"] == "DoorKey-5x5+6x6 seeds 0-3"
        assert record["test_set"] in ("DoorKey-5x5 seeds 1000-1001", "DoorKey-8x8 seeds 1000-1001")
        assert record["episodes"] == 2 and record["steps"] == 200
        assert record["success_rate"] in (0.0, 0.5, 1.0)  # a rate of two games
        assert record["command"].startswith("sb3-prl generalize --env doorkey --steps 200")
    assert plot.stat().st_size > 0
    printed = capsys.readouterr().out
    assert "| DoorKey-8x8 seeds 1000-1001 |" in printed
    assert printed.count("  200 steps, ") == 3  # progress: the last of 20 lines, per method
    assert records[0]["train_curve"][-1]["steps"] == 200  # the curve, kept in the record
    assert len(records[0]["train_curve"]) == 20
    assert format_table(records).count("\n") == 3


@pytest.mark.parametrize(
    ("env", "variants", "test_sets"),
    [
        (
            "keycorridor",
            ["--train-sizes", "S3R1", "--test-sizes", "S3R1,S4R3"],
            ["KeyCorridorS3R1 seeds 1000-1000", "KeyCorridorS4R3 seeds 1000-1000"],
        ),
        ("unlockpickup", [], ["UnlockPickup seeds 1000-1000"]),
    ],
)
def test_the_study_runs_on_the_other_families_and_keeps_earlier_records(
    tmp_path: Any, env: str, variants: list[str], test_sets: list[str]
) -> None:
    out = tmp_path / "generalization.json"
    for seed in ("0", "1"):  # a second training seed adds records, the first stay
        args = ["--env", env, "--steps", "100", "--methods", "prl-dqn", *variants]
        args += ["--train-seeds", "0-1", "--test-seeds", "1000", "--seed", seed]
        assert study.main([*args, "--out", str(out), "--no-plot"]) == 0
    records = json.loads(out.read_text())
    assert [(r["seed"], r["test_set"]) for r in records] == [
        (seed, test) for seed in (0, 1) for test in test_sets
    ]
    assert {r["env"] for r in records} == {
        f"MiniGrid-{dict(keycorridor='KeyCorridor', unlockpickup='UnlockPickup')[env]}"
    }


def test_set_overrides_a_hyperparameter_and_keeps_a_record_per_value(tmp_path: Any) -> None:
    config = GeneralizeConfig(steps=50, overrides={"exploration_fraction": 0.7})
    model, _ = train_method("dqn", dataclasses.replace(config, train_seeds=(0, 2)))
    assert model.exploration_fraction == 0.7
    out = tmp_path / "generalization.json"
    base = ["--steps", "50", "--methods", "dqn", "--train-seeds", "0-1", "--test-sizes", "5"]
    base += ["--test-seeds", "1000", "--out", str(out), "--no-plot"]
    for fraction in ("0.5", "0.9"):
        assert study.main([*base, "--set", f"exploration_fraction={fraction}"]) == 0
    records = json.loads(out.read_text())
    assert [r["overrides"] for r in records] == [
        {"exploration_fraction": 0.5},
        {"exploration_fraction": 0.9},
    ]
    assert records[1]["command"].endswith("--set exploration_fraction=0.9")
    assert study.main([*base, "--set", "gamma=0.9"]) == 0
    assert json.loads(out.read_text())[-1]["gamma"] == 0.9  # the record says what was run
    for bad, message in (("exploration_fraction", "KEY=VALUE"), ("gamma=high", "literal")):
        with pytest.raises(ValueError, match=message):
            study.main([*base, "--set", bad])


def test_the_random_row_trains_nothing_and_wins_some_5x5_games_by_chance(tmp_path: Any) -> None:
    out = tmp_path / "generalization.json"
    args = ["--methods", "random", "--test-sizes", "5", "--test-seeds", "1000-1039"]
    assert study.main([*args, "--out", str(out), "--no-plot"]) == 0
    (record,) = json.loads(out.read_text())
    assert record["steps"] == 0 and record["gamma"] is None
    assert 0.0 < record["success_rate"] < 0.5  # the floor under the trained rows


RANDOM_ROW = ["--methods", "random", "--test-sizes", "5", "--test-seeds", "1000", "--no-plot"]


def test_sb3_prl_generalize_runs_the_package_study_and_no_benchmark_file(tmp_path: Any) -> None:
    out = tmp_path / "generalization.json"
    assert main(["generalize", *RANDOM_ROW, "--out", str(out)]) == 0
    loaded = {getattr(module, "__file__", None) for module in list(sys.modules.values())}
    assert str(ROOT / "benchmarks" / "minigrid" / "generalize.py") not in loaded
    (record,) = json.loads(out.read_text())
    assert record["command"].startswith("sb3-prl generalize --env doorkey")


def test_the_benchmark_script_runs_the_same_study(tmp_path: Any) -> None:
    out = tmp_path / "generalization.json"
    script = [sys.executable, "benchmarks/minigrid/generalize.py", *RANDOM_ROW, "--out", str(out)]
    result = subprocess.run(script, capture_output=True, text=True, cwd=ROOT, check=False)
    assert result.returncode == 0, result.stderr
    (record,) = json.loads(out.read_text())
    assert record["command"].startswith("python benchmarks/minigrid/generalize.py --env doorkey")


def test_records_of_methods_this_version_lacks_are_kept(tmp_path: Any) -> None:
    # A file written by another version may hold methods this one does not know.
    out = tmp_path / "generalization.json"
    theirs = {"method": "someone-elses", "env": "MiniGrid-DoorKey", "test_set": "x"}
    out.write_text(json.dumps([theirs]))
    ours = {"method": "dqn", "env": "MiniGrid-DoorKey", "test_set": "x", "gamma": 0.99}
    write_results([ours], GeneralizeConfig(out=str(out), plot=None))
    assert json.loads(out.read_text()) == [theirs, ours]


def doorkey_loops_benchmark() -> ModuleType:
    """benchmarks/investigations/doorkey_loops.py, the loop finder: a script (its own
    analysis, no library code), loaded once by path from the checkout."""
    return load_script("doorkey_loops.py", "doorkey_loops_benchmark")


class TurnsBackAndForth:
    def __init__(self) -> None:
        self.turns = 0

    def predict(self, obs: Any, deterministic: bool = True) -> tuple[int, None]:
        self.turns += 1
        return (LEFT if self.turns % 2 else RIGHT), None


class PlaysPerfectly:
    def __init__(self, env: PlannerGuidedWrapper) -> None:
        self.env = env

    def predict(self, obs: Any, deterministic: bool = True) -> tuple[int, None]:
        return subgoal_actions(self.env)[0], None


def test_the_loop_finder_names_the_cycle_a_greedy_policy_is_stuck_in() -> None:
    loops = doorkey_loops_benchmark()
    env = make_doorkey_prl_env(5)
    spin = loops.play(NeverMoves(), env, seed=1000)
    assert not spin["success"] and spin["loop"]["cycle"] == "spin"
    assert spin["loop"]["length"] == 4  # four left turns: back where it began
    back = loops.play(TurnsBackAndForth(), env, seed=1000)
    assert back["loop"]["cycle"] == "left,right" and back["loop"]["length"] == 2
    won = loops.play(PlaysPerfectly(env), env, seed=1000)
    assert won == {"seed": 1000, "success": True, "loop": None}
