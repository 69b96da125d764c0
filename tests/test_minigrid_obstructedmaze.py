"""MiniGrid ObstructedMaze under PRL: plans, atoms, every subgoal reached directly, the ids.

The scripted player searches MiniGrid's own actions breadth-first on copies of the grid,
as the one of tests/test_minigrid.py does, for a way to each subgoal along which the
symbolic state does not change. It can also back up: a subgoal is often reached in
several ways, and the first may leave the next one out of reach (a ball put down where
it boxes the agent in between a box and a door); it then tries the next way. That it
wins says that *some* controller reaches every subgoal the planner sets directly, from
wherever the previous subgoal left it.
"""

from __future__ import annotations

import doctest
import warnings
from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from minigrid.minigrid_env import MiniGridEnv
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from test_minigrid import face, restore, snapshot, state_key

import sb3_prl.envs  # noqa: F401  (registers the sb3_prl/ ids)
from sb3_prl.core.wrapper import PlannerGuidedWrapper
from sb3_prl.envs import minigrid_obstructedmaze
from sb3_prl.envs.minigrid_base import DROP, FORWARD, LEFT, PICKUP, RIGHT, TOGGLE
from sb3_prl.envs.minigrid_obstructedmaze import (
    ObstructedMazeLayout,
    make_obstructedmaze_prl_env,
    obstructedmaze_problem_text,
    obstructedmaze_universe_text,
)
from sb3_prl.planning import GroundedTask, make_planner
from sb3_prl.planning.domains import domain_files

FAMILY_ID = "sb3_prl/MiniGrid-ObstructedMaze-PRL-v0"
# Every covered layout; 2Dlhb and 1Q in v1, whose boxes no blocking ball overwrites.
VARIANTS = ["1Dl-v0", "1Dlh-v0", "1Dlhb-v0", "2Dl-v0", "2Dlh-v0", "2Dlhb-v1", "1Q-v1"]


def make(variant: str, **kwargs: Any) -> PlannerGuidedWrapper:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # minigrid's "out of date" v0
        return make_obstructedmaze_prl_env(f"MiniGrid-ObstructedMaze-{variant}", **kwargs)


# ---------------------------------------------------------------- scripted player
def ways_to_reach(
    env: PlannerGuidedWrapper, limit: int = 4, facing_may_change: bool = False
) -> list[list[int]]:
    """Up to ``limit`` shortest action sequences that reach the current subgoal, each
    ending in another MiniGrid state, with the symbolic state unchanged on the way.

    ``facing_may_change``: a change of what is faced is allowed on the way; a sequence
    then stops at the first one (a deviation, which the wrapper replans from).
    """
    base: MiniGridEnv = env.unwrapped  # type: ignore[assignment]
    start, subgoal = env.source.state, env.subgoal
    root = snapshot(base)
    queue: deque[tuple[tuple[Any, ...], list[int], list[int] | None]] = deque([(root, [], None)])
    seen, ends, ways = {state_key(root)}, set(), []
    try:
        while queue and len(ways) < limit:
            saved, path, first_change = queue.popleft()
            for action in (LEFT, RIGHT, FORWARD, PICKUP, DROP, TOGGLE):
                restore(base, saved)
                base.step(action)
                state = env.task.state(env.atoms_fn(base, None, {}))
                after = snapshot(base)
                key = state_key(after)
                if subgoal.reached(state):
                    way = [*path, action] if first_change is None else first_change
                    if key not in ends and way not in ways:
                        ends.add(key)
                        ways.append(way)
                    continue
                facing_only = all(fact.startswith("(facing") for fact in state ^ start)
                if (state == start or (facing_may_change and facing_only)) and key not in seen:
                    seen.add(key)
                    changed = first_change
                    if changed is None and state != start:
                        changed = [*path, action]
                    queue.append((after, [*path, action], changed))
        return ways
    finally:
        restore(base, root)


def play_directly(env: PlannerGuidedWrapper, seed: int, facing_may_change: bool = False) -> int:
    """Win one game, backing up to another way to a subgoal where one leads nowhere.

    Strict (default): every subgoal is reached directly. ``facing_may_change``: a way
    may end in a change of what is faced where no direct one exists (a deviation).
    Returns the deviations of the game won.
    """

    def replay(actions: list[int]) -> None:
        env.reset(seed=seed)
        for action in actions:
            info = env.step(action)[-1]
            if info["subgoal_achieved"] or info["deviation"]:
                env.reset()

    def ways(limit: int) -> list[list[int]]:
        found = ways_to_reach(env, limit)
        if not found and facing_may_change:
            found = ways_to_reach(env, limit, facing_may_change=True)
        return found

    def deviations_from(done: list[int], limit: int) -> int | None:
        """The deviations of a won game from here, None if there is no way through."""
        base: MiniGridEnv = env.unwrapped  # type: ignore[assignment]
        held = None if base.carrying is None else base.carrying.encode()
        # By content: a replay builds the grid anew, with new objects.
        here = (base.grid.encode().tobytes(), tuple(base.agent_pos), int(base.agent_dir), held)
        if here in visited:
            return None  # a way round in a circle
        visited.add(here)
        tried: list[list[int]] = []
        for way in ways(limit):
            if tried:
                replay(done)  # back to where this subgoal began
            tried.append(way)
            for action in way:
                *_, info = env.step(action)
            assert info["subgoal_achieved"] or info["deviation"], info["subgoal"]
            if "game_episode" in info:
                assert info["is_success"], info["game_episode"]
                return int(info["deviation"])
            env.reset()
            later = deviations_from([*done, *way], limit)
            if later is not None:
                return later + info["deviation"]
        return None

    for limit in (1, 4):  # the shortest way to each subgoal, else up to four ways
        visited: set[tuple[Any, ...]] = set()
        env.reset(seed=seed)
        deviations = deviations_from([], limit)
        if deviations is not None:
            return deviations
    raise AssertionError(f"no way through seed {seed}")


# Layouts where MiniGrid leaves no direct way to a subgoal: every way on passes facing a
# door, box or ball of use, which changes the symbolic state. In a quarter's seed 12 the
# cell the ball's door is faced from is the middle door's too, and only entered facing
# that; 2Dlhb seed 17 starts the agent between a box and a ball, and 1Q seed 22 enters
# the side room in a corridor that passes a box.
QUARTERS = ("2Dl-v0", "2Dlh-v0", "2Dlhb-v1", "1Q-v1")
HEMMED_IN = {*((variant, 12) for variant in QUARTERS), ("2Dlhb-v1", 17), ("1Q-v1", 22)}


@pytest.mark.parametrize("variant", VARIANTS)
def test_every_subgoal_is_reached_directly(variant: str) -> None:
    env = make(variant)
    for seed in range(2):
        assert play_directly(env, seed) == 0


def test_an_agent_hemmed_in_turns_to_a_thing_once_and_the_plan_goes_on() -> None:
    # 2Dlhb-v1 seed 17 starts the agent facing a wall between a box and a blocking ball:
    # any first turn faces one of them (a deviation); the plan is made again from there.
    env = make("2Dlhb-v1")
    with pytest.raises(AssertionError, match="no way through seed 17"):
        play_directly(env, 17)
    assert play_directly(env, 17, facing_may_change=True) == 1


@pytest.mark.slow  # about a minute: 28 more layouts of each variant
@pytest.mark.parametrize("variant", VARIANTS)
def test_every_subgoal_is_reached_directly_on_many_layouts(variant: str) -> None:
    env = make(variant)
    for seed in range(2, 30):
        hemmed_in = (variant, seed) in HEMMED_IN
        assert play_directly(env, seed, facing_may_change=hemmed_in) == hemmed_in


# ---------------------------------------------------------------- plans
MOVE_BALL = ["go-to-blocker", "pick-up-blocker", "drop-blocker"]
OPEN_BOX = ["go-to-box", "open-box", "pick-up-key"]
# The key once used is carried through the door and put down in the ball's room.
UNLOCK_AND_FETCH = [
    *("go-to-locked-door", "unlock", "enter-doorway", "leave-doorway", "drop-used-key"),
    *("go-to-ball", "pick-up-ball"),
]
THROUGH_MIDDLE = ["go-to-closed-door", "open-door", "enter-doorway", "leave-doorway"]


def names(plan: list[str]) -> list[str]:
    return [step.strip("()").split()[0] for step in plan]


@pytest.mark.parametrize(
    ("variant", "shape"),
    [
        ("1Dl-v0", ["go-to-key", "pick-up-key", *UNLOCK_AND_FETCH]),
        ("1Dlh-v0", [*OPEN_BOX, *UNLOCK_AND_FETCH]),
        ("1Dlhb-v0", [*MOVE_BALL, *OPEN_BOX, *UNLOCK_AND_FETCH]),
        ("2Dlh-v0", [*OPEN_BOX, *UNLOCK_AND_FETCH]),
        ("1Q-v1", [*THROUGH_MIDDLE, *MOVE_BALL, *OPEN_BOX, *UNLOCK_AND_FETCH]),
    ],
)
def test_a_layout_plans_ball_box_key_door_ball(variant: str, shape: list[str]) -> None:
    _, info = make(variant).reset(seed=1)
    assert names(info["plan"]) == shape
    assert info["plan"][-1] == "(pick-up-ball corner)"


@pytest.mark.parametrize(
    ("variant", "seed", "first_steps"),
    [
        # the other door's key lies before the ball's door: moved out of the way first
        (
            "2Dl-v0",
            24,
            [
                "(go-to-key-before key-other door-corner side)",
                "(pick-up-key-before key-other door-corner side)",
                "(drop-needed-key key-other door-other side)",
            ],
        ),
        # the same with its box there: opened, and its key moved
        (
            "2Dlh-v0",
            24,
            [
                "(go-to-box-before box-other door-corner side)",
                "(open-box-before box-other key-other door-corner side)",
                "(pick-up-key-before key-other door-corner side)",
            ],
        ),
        # a box right behind the middle door: opened from the doorway
        (
            "1Q-v1",
            2,
            [
                *("(go-to-closed-door door-middle middle)", "(open-door door-middle)"),
                "(enter-doorway door-middle middle)",
                "(go-to-box-from-doorway box-corner door-middle side)",
                "(open-box-before box-corner key-corner door-middle side)",
                "(pick-up-key-before key-corner door-middle side)",
                "(leave-doorway door-middle side)",
                "(drop-needed-key key-corner door-corner side)",
            ],
        ),
    ],
)
def test_things_in_the_way_are_moved_first(variant: str, seed: int, first_steps: list[str]) -> None:
    _, info = make(variant).reset(seed=seed)
    assert info["plan"][: len(first_steps)] == first_steps


def test_a_ball_right_behind_its_door_is_picked_up_from_the_doorway() -> None:
    # 1Dl seed 0: the ball stands on the far side of the locked door, so the doorway is as
    # far as the agent gets; it goes there with free hands, the used key put down first.
    _, info = make("1Dl-v0").reset(seed=0)
    assert info["plan"][3:] == [
        "(unlock door-corner key-corner)",
        "(turn-away door-corner)",
        "(drop-used-key key-corner door-corner side)",
        "(go-to-open-door door-corner side)",
        "(enter-doorway door-corner side)",
        "(go-to-ball-from-doorway door-corner corner)",
        "(pick-up-ball corner)",
    ]


def test_a_ball_before_two_doors_is_picked_up_from_the_doorway() -> None:
    # 1Q seed 12: the ball blocking the ball's door stands in the corner of the room,
    # before the middle door too; the agent lifts it from the doorway and carries it in.
    env = make("1Q-v1")
    _, info = env.reset(seed=12)
    facts = env.source.state
    for door in ("door-corner", "door-middle"):
        assert f"(blocker-before blocker-corner {door} side)" in facts
    assert info["plan"][3:7] == [
        "(go-to-blocker-from-doorway blocker-corner door-middle side)",
        "(pick-up-blocker blocker-corner door-middle side)",
        "(leave-doorway door-middle side)",
        "(drop-blocker side)",
    ]


def test_a_v0_layout_that_lost_its_key_has_no_plan() -> None:
    # v0 puts the second blocking ball down over whatever lies there, the first key's
    # box too (minigrid's v1 fixed it): then no plan exists; the same seed in v1 has one.
    env = make("1Q-v0")
    with pytest.warns(RuntimeWarning, match="no plan reaches the goal"):
        _, info = env.reset(seed=7)
    layout = ObstructedMazeLayout.find(env.unwrapped)  # type: ignore[arg-type]
    assert layout.lost_keys == ("door-corner",) and info["plan"] == []
    _, info = make("1Q-v1").reset(seed=7)
    assert len(info["plan"]) == 17


def test_obstructedmaze_universe_is_the_shipped_problem() -> None:
    _, problem = domain_files("minigrid-obstructedmaze")
    assert problem.read_text(encoding="utf-8") == obstructedmaze_universe_text()


def test_every_layout_task_lies_inside_the_universe() -> None:
    # Its facts (the goal encoding) and its actions (what h-DQN's meta-controller picks
    # from) are the universe's, whatever layout: here a ball right behind its door too.
    universe = GroundedTask(*domain_files("minigrid-obstructedmaze"))
    actions = {action.name for action in universe.actions}
    for variant in ("1Dl-v0", "1Dlhb-v0", "2Dlh-v0", "1Q-v1"):
        env = make(variant)
        obs, _ = env.reset(seed=0)
        assert env.encoding.facts == universe.facts and set(env.task.facts) <= set(universe.facts)
        assert {action.name for action in env.task.actions} <= actions
        assert obs["achieved_goal"].shape == (len(universe.facts),)


def test_a_layouts_problem_starts_where_its_game_does() -> None:
    # The text problem_fn writes is a whole problem: `sb3-prl plan` on it plans the game.
    env = make("1Q-v1")
    _, info = env.reset(seed=0)
    domain, _ = domain_files("minigrid-obstructedmaze")
    text = obstructedmaze_problem_text(env)
    task = GroundedTask(domain, "layout.pddl", problem_text=text)
    assert task.default_state == env.source.state
    plan = make_planner("pyperplan").solve(task, task.default_state)
    assert plan is not None and [action.name for action in plan.actions] == info["plan"]


@pytest.mark.parametrize("variant", ["2Q-v1", "Full-v1"])
def test_more_than_one_quarter_is_refused(variant: str) -> None:
    with pytest.raises(ValueError, match="2Q and Full are not covered"):
        make(variant)


# ---------------------------------------------------------------- atoms
def test_atoms_follow_the_ball_the_box_and_the_door() -> None:
    env = make("1Dlhb-v0")
    env.reset(seed=0)
    base: MiniGridEnv = env.unwrapped  # type: ignore[assignment]
    layout = ObstructedMazeLayout.find(base)
    cells = {thing.name: _cell(base, thing.obj) for thing in layout.things if thing.kind != "key"}
    (door_cell,) = layout.door_at

    def facts() -> set[str]:
        return set(env.atoms_fn(env.env, None, {}))

    assert {"(box-in box-corner side)", "(locked door-corner)"} <= facts()
    assert "(blocker-before blocker-corner door-corner side)" in facts()
    assert "(clear door-corner side)" not in facts()  # the door cannot be faced
    assert "(clear door-corner corner)" not in facts()  # the goal ball stands behind it
    # The ball moved: out of the way once put down off the door's side.
    face(base, cells["blocker-corner"])
    assert "(facing blocker-corner)" in facts()
    base.step(PICKUP)
    assert {"(carrying-blocker)", "(clear door-corner side)", "(facing nothing)"} <= facts()
    picked_up = env.task.state(facts())
    drop = env.source.subgoal_of(env.task.find_action("(drop-blocker side)"), picked_up)
    base.step(DROP)  # right back where it stood: hands free, yet the subgoal not reached
    assert "(blocker-before blocker-corner door-corner side)" in facts()
    assert not drop.reached(env.task.state(facts()))
    base.step(PICKUP)
    base.step(LEFT)
    base.step(DROP)  # beside it, off the door's side
    assert drop.reached(env.task.state(facts()))
    assert not any("blocker" in fact for fact in facts())
    # The box opened: the key takes its place, and is faced.
    face(base, cells["box-corner"])
    assert "(facing box-corner)" in facts()
    base.step(TOGGLE)
    assert {"(key-in key-corner side)", "(facing key-corner)"} <= facts()
    assert not any("box" in fact for fact in facts())
    base.step(PICKUP)
    assert "(carrying-key key-corner)" in facts()
    # The door unlocked: faced with its key in hand, and open, still faced after.
    base.agent_pos, base.agent_dir = (door_cell[0] - 1, door_cell[1]), 0
    assert "(facing door-corner)" in facts()
    base.step(TOGGLE)
    now = facts()
    assert {"(open door-corner)", "(unlocked door-corner)", "(facing door-corner)"} <= now
    assert "(locked door-corner)" not in now and "(carrying-key key-corner)" in now
    base.step(LEFT)
    assert "(facing nothing)" in facts()
    base.step(DROP)  # a used key leaves the state
    assert not any("key" in fact for fact in facts())


def _cell(base: MiniGridEnv, obj: Any) -> tuple[int, int]:
    index = next(i for i, cell in enumerate(base.grid.grid) if cell is obj)
    return index % base.width, index // base.width


@pytest.mark.parametrize("variant", ["1Dlhb-v0", "1Q-v1"])
def test_any_moves_leave_a_state_of_the_task_with_a_plan(variant: str) -> None:
    # A controller may pick up a box, carry a key through a door, put things down before
    # doors: W must still name only facts of the layout's task (else step() raises), and
    # the domain must still have a plan from there (else reset() warns).
    env = make(variant)
    rng = np.random.default_rng(0)
    actions = [LEFT, RIGHT, FORWARD, FORWARD, FORWARD, PICKUP, DROP, TOGGLE]
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        for seed in range(2):
            env.reset(seed=seed)
            for _ in range(300):
                *_, terminated, truncated, info = env.step(int(rng.choice(actions)))
                if terminated or truncated or info["subgoal_achieved"] or info["deviation"]:
                    env.reset()


# ---------------------------------------------------------------- the wrapped id
@pytest.mark.parametrize("variant", ["1Dlhb-v0", "1Q-v1"])
def test_wrapped_id_passes_the_checkers(variant: str) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        env = gym.make(FAMILY_ID, env_id=f"MiniGrid-ObstructedMaze-{variant}")
    gym_check_env(env.unwrapped)
    sb3_check_env(env, warn=True)
    obs, _ = env.reset(seed=0)
    assert obs["observation"].shape == (210,) and set(np.unique(obs["observation"])) <= {0, 1}


def test_the_module_examples_run() -> None:
    result = doctest.testmod(minigrid_obstructedmaze, optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
