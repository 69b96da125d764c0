"""MiniGrid KeyCorridor under PRL: the layout is the input, rebuilt at every reset.

KeyCorridorS{size}R{rows} is a grid of rooms, ``rows`` high and three wide: the middle
column is one hallway, the side rooms hang off it. One room on the right is locked, with
the ball in it; the key lies in a room on the left; closed doors, some between side
rooms, keep everything reachable. Which doors exist, which one is locked, where the ball
is and which rooms have floor to put the key down on (``roomy``: the one-cell hall of
S3R1 has none) change with every layout, so they are *static facts of the problem*, written by
:func:`keycorridor_problem_text` after each reset (the wrapper's ``problem_fn``) and
grounded once per distinct layout (the wrapper caches tasks by problem text).

The goal encoding must not change with the layout: it is fixed by the universe problem
(:func:`keycorridor_universe_text`), which declares every door a KeyCorridor grid of up to
three rows can have, both as a plain and as a lockable door, and a ball in every room. A
layout's facts are a subset of the universe's 70; the others are never true there.

Rooms are ``hall``, ``left0..2`` and ``right0..2`` (by row); doors are named by what they
join: ``door-left1`` (left1 to hall), ``door-right0``, ``door-left0-1`` (left0 to left1).
Facts (see ``pddl_domains/minigrid-keycorridor/domain.pddl``): ``(in ROOM)`` or
``(in-doorway DOOR)`` on a door cell; ``(facing THING)``, exactly one, a door (when it is
of use, as in DoorKey), ``key`` (while the locked door is locked, hands free), ``ball``
(hands free) or ``nothing``; a state per door ``(locked|closed|open DOOR)``;
``(hands-free)``, ``(carrying-key)`` or ``(carrying-ball)``; ``(key-in ROOM)`` while the
locked door is still locked.

>>> env = make_keycorridor_prl_env("MiniGrid-KeyCorridorS3R3-v0")
>>> obs, info = env.reset(seed=0)
>>> len(env.encoding.facts), info["plan"][-1]
(70, '(pick-up-ball right2)')
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, cast

import gymnasium as gym
from minigrid.core.world_object import Door, WorldObj
from minigrid.envs import KeyCorridorEnv
from minigrid.minigrid_env import MiniGridEnv

from sb3_prl.envs.minigrid_base import (
    LayoutCache,
    carried_type,
    door_state,
    front_object,
    make_prl_env,
    on_grid,
)
from sb3_prl.planning import GroundAction, State
from sb3_prl.planning.pddl_text import problem_text
from sb3_prl.planning.subgoals import Subgoal, default_subgoal

MAX_ROWS = 3  # MiniGrid's KeyCorridor ids have 1 to 3 rows; the universe covers 3


def room_name(column: int, row: int) -> str:
    """``(0, 2)`` -> ``"left2"``; the middle column is one hallway, ``"hall"``."""
    return "hall" if column == 1 else f"{('left', None, 'right')[column]}{row}"


def door_name(column: int, row: int, down: bool) -> str:
    """The door on the right (``down=False``) or bottom wall of room ``(column, row)``."""
    if down:
        return f"door-{('left', None, 'right')[column]}{row}-{row + 1}"
    return f"door-{'left' if column == 0 else 'right'}{row}"


def all_doors(rows: int = MAX_ROWS) -> dict[str, tuple[str, str]]:
    """Every door a KeyCorridor grid of ``rows`` rows can have, with the rooms it joins."""
    doors = {}
    for row in range(rows):
        doors[door_name(0, row, False)] = (room_name(0, row), "hall")
        doors[door_name(1, row, False)] = ("hall", room_name(2, row))
        if row + 1 < rows:
            for column in (0, 2):
                doors[door_name(column, row, True)] = (
                    room_name(column, row),
                    room_name(column, row + 1),
                )
    return doors


@dataclass(frozen=True)
class KeyCorridorLayout:
    """One layout's doors (by cell), rooms, ball and key, found once per layout."""

    cell_size: int  # room_size - 1: the stride of the room grid
    door_at: dict[tuple[int, int], tuple[str, Door]]
    doors: dict[str, tuple[str, str]]
    lock_door: str
    lock: Door | None
    ball_room: str
    ball: WorldObj
    key: WorldObj | None
    roomy: tuple[str, ...]  # rooms with two free cells or more: a key can be put down

    @classmethod
    def find(cls, env: MiniGridEnv) -> KeyCorridorLayout:
        """Read the rooms, doors, ball and key off a freshly built KeyCorridor grid."""
        base = cast(KeyCorridorEnv, env)
        room_grid: Any = base.room_grid
        door_at: dict[tuple[int, int], tuple[str, Door]] = {}
        doors: dict[str, tuple[str, str]] = {}
        lock_door, lock = "", None
        for row, rooms in enumerate(room_grid):
            for column, room in enumerate(rooms):
                for wall, down in ((0, False), (1, True)):
                    door = room.doors[wall]
                    if not isinstance(door, Door):
                        continue  # no door (None) or an open wall (True) in the hallway
                    name = door_name(column, row, down)
                    other = (column, row + 1) if down else (column + 1, row)
                    doors[name] = (room_name(column, row), room_name(*other))
                    x, y = room.door_pos[wall]
                    door_at[(int(x), int(y))] = (name, door)
                    if door.is_locked:
                        lock_door, lock = name, door
        ball: WorldObj = base.obj
        key = next((obj for obj in base.grid.grid if obj is not None and obj.type == "key"), None)
        stride = base.room_size - 1
        assert ball.cur_pos is not None  # the ball is on the grid once the layout is built
        ball_x, ball_y = int(ball.cur_pos[0]), int(ball.cur_pos[1])
        ball_room = room_name(ball_x // stride, ball_y // stride)
        roomy = tuple(
            room_name(column, row)
            for row, rooms in enumerate(room_grid)
            for column, room in enumerate(rooms)
            if column != 1 and _free_cells(base, room) >= 2
        )
        hall = [room for rooms in room_grid for room in rooms[1:2]]
        if sum(_free_cells(base, room) for room in hall) >= 2:
            roomy = ("hall", *roomy)
        return cls(stride, door_at, doors, lock_door, lock, ball_room, ball, key, roomy)

    def room_at(self, x: int, y: int) -> str:
        """The PDDL name of the room that holds cell ``(x, y)``."""
        return room_name(x // self.cell_size, y // self.cell_size)


def _free_cells(env: MiniGridEnv, room: Any) -> int:
    """Cells inside ``room`` that are floor or hold the key (picked up before it is put
    down again): where the agent can stand and face another free one if there are two."""
    (left, top), (width, height) = room.top, room.size
    cells = [
        (x, y) for x in range(left + 1, left + width - 1) for y in range(top + 1, top + height - 1)
    ]
    return sum(1 for x, y in cells if (obj := env.grid.get(x, y)) is None or obj.type == "key")


def _problem_text(
    name: str,
    doors: dict[str, tuple[str, str]],
    statics: list[str],
    init: list[str],
    rows: int,
) -> str:
    rooms = ["hall"] + [room_name(c, r) for c in (0, 2) for r in range(rows)]
    objects = {"room": rooms, "door": list(doors)}
    return problem_text(name, "minigrid-keycorridor", objects, [*init, *statics], "(carrying-ball)")


def keycorridor_problem_text(env: gym.Env) -> str:
    """The problem of the layout the base env holds now: the wrapper's ``problem_fn``.

    Static facts: ``door-of`` for each door and both its rooms, ``plain-door`` or
    ``lock-door``, ``ball-in``, ``roomy`` for rooms with two free cells or more. The
    fluent ``:init`` facts (the agent in the hall, the doors' states, the key's room) are
    placeholders that atoms() replaces; with them the text is a complete problem for
    ``sb3-prl plan``.
    """
    base = cast(KeyCorridorEnv, env.unwrapped)
    layout = KeyCorridorLayout.find(base)
    statics = [f"(ball-in {layout.ball_room})"]
    statics += [f"(roomy {room})" for room in layout.roomy]
    for door, rooms in layout.doors.items():
        statics += [f"(door-of {door} {room})" for room in rooms]
        statics.append(f"({'lock' if door == layout.lock_door else 'plain'}-door {door})")
    init = ["(in hall)", "(hands-free)", "(facing nothing)"]
    init += [f"({door_state(obj)} {name})" for name, obj in layout.door_at.values()]
    if layout.key is not None and layout.key.cur_pos is not None:
        init.append(f"(key-in {layout.room_at(*map(int, layout.key.cur_pos))})")
    rows = len(base.room_grid)
    return _problem_text("minigrid-keycorridor-layout", layout.doors, statics, init, rows)


def keycorridor_universe_text(rows: int = MAX_ROWS) -> str:
    """The problem whose grounded facts are the goal encoding of every layout.

    Every door of a ``rows``-row grid exists, is both plain and lockable, and the ball
    may be in any room: every fact a layout can make true is a fact here. The shipped
    ``pddl_domains/minigrid-keycorridor/problem.pddl`` is this text (a test checks it);
    regenerate it with ``python -c "from sb3_prl.envs.minigrid_keycorridor import *;
    print(keycorridor_universe_text(), end='')"``.
    """
    doors = all_doors(rows)
    statics = [f"(door-of {door} {room})" for door, rooms in doors.items() for room in rooms]
    statics += [f"(plain-door {door})" for door in doors]
    statics += [f"(lock-door {door})" for door in doors]
    rooms = ["hall"] + [room_name(c, r) for c in (0, 2) for r in range(rows)]
    statics += [f"(ball-in {room})" for room in rooms]
    statics += [f"(roomy {room})" for room in rooms]
    # Placeholders that make the file solvable as it is, for `sb3-prl plan`.
    init = ["(in hall)", "(facing nothing)", "(hands-free)"]
    init += [f"(closed {door})" for door in doors]
    return _problem_text("minigrid-keycorridor-universe", doors, statics, init, rows)


def keycorridor_subgoal(action: GroundAction, state: State) -> Subgoal:
    """U for KeyCorridor: the default one, except that facing nothing is never required.

    A step into a doorway or a room may end facing the key or the ball (a one-cell room
    of KeyCorridorS3 is filled by it): the step has still done its job, and the plan is
    made again from what the agent faces. The domain's ``(facing nothing)`` effect only
    keeps the planner from counting on a view the agent has left.
    """
    subgoal = default_subgoal(action, state)
    return Subgoal(subgoal.positive - {"(facing nothing)"}, subgoal.negative, action)


class KeyCorridorAtoms:
    """W for KeyCorridor: the facts of the module docstring, read from ``env.unwrapped``."""

    def __init__(self) -> None:
        self.layouts = LayoutCache(KeyCorridorLayout.find)

    def __call__(self, env: gym.Env, obs: Any, info: dict[str, Any]) -> list[str]:
        base = cast(KeyCorridorEnv, env.unwrapped)
        layout = self.layouts.get(base)
        x, y = int(base.agent_pos[0]), int(base.agent_pos[1])
        doorway = layout.door_at.get((x, y))
        facts = [f"(in-doorway {doorway[0]})" if doorway else f"(in {layout.room_at(x, y)})"]
        facts += [f"({door_state(door)} {name})" for name, door in layout.door_at.values()]
        holding = carried_type(base)
        if holding is None:
            facts.append("(hands-free)")
        elif holding in ("key", "ball"):
            facts.append(f"(carrying-{holding})")
        key_needed = layout.lock is not None and layout.lock.is_locked
        if key_needed and on_grid(base, layout.key):
            assert layout.key is not None and layout.key.cur_pos is not None  # on_grid
            key_x, key_y = layout.key.cur_pos
            facts.append(f"(key-in {layout.room_at(int(key_x), int(key_y))})")
        facts.append(f"(facing {self._faced(layout, base, holding, key_needed)})")
        return facts

    @staticmethod
    def _faced(
        layout: KeyCorridorLayout, base: MiniGridEnv, holding: str | None, key_needed: bool
    ) -> str:
        """The one thing the agent faces, for the plan: a useful door, key, ball or nothing."""
        ahead = front_object(base)
        if ahead is None:
            return "nothing"
        if ahead.type == "door":
            x, y = base.front_pos
            name = layout.door_at[(int(x), int(y))][0]
            if isinstance(ahead, Door) and ahead.is_locked:
                return name if holding == "key" else "nothing"
            return name if name != layout.lock_door or holding is None else "nothing"
        if holding is None and ahead.type == "key" and key_needed:
            return "key"
        if holding is None and ahead is layout.ball:
            return "ball"
        return "nothing"


def make_keycorridor_prl_env(env_id: str = "MiniGrid-KeyCorridorS3R3-v0", **kwargs: Any) -> gym.Env:
    """``PlannerGuidedWrapper(Monitor(view(KeyCorridor)))`` with the layout as input.

    The wrapper grounds the shipped ``problem.pddl``, the universe
    (:func:`keycorridor_universe_text`), once for the goal encoding, and each new
    layout's problem once (``problem_fn=keycorridor_problem_text``). The planner is
    pyperplan's greedy best-first search with h_FF unless ``planner`` or
    ``planner_kwargs`` say otherwise: a new layout's first plan takes about 65 ms with it
    and 235 ms with breadth-first search, for plans of the same length on the layouts
    measured (greedy search does not promise the shortest).

    :param env_id: a MiniGrid KeyCorridor id, ``MiniGrid-KeyCorridorS{3..6}R{1..3}-v0``.
    :param kwargs: ``seeds``, ``max_steps``, ``render_mode``, ``monitor_file`` (see
        :func:`~sb3_prl.envs.minigrid_base.make_prl_env`) and PlannerGuidedWrapper's.
    """
    from sb3_prl.planning.domains import domain_files

    domain, universe = domain_files("minigrid-keycorridor")
    kwargs.setdefault("subgoal_fn", keycorridor_subgoal)
    kwargs.setdefault("problem_fn", keycorridor_problem_text)
    if "planner" not in kwargs:  # greedy best-first with h_FF: 4x faster than BFS here
        kwargs.setdefault("planner_kwargs", {"search": "gbf", "heuristic": "hff"})
    return make_prl_env(env_id, domain, universe, KeyCorridorAtoms(), **kwargs)
