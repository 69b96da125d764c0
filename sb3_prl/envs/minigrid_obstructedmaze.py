"""MiniGrid ObstructedMaze under PRL: boxes to open, balls to move, doors to unlock.

The blue ball lies behind a locked door. Its key may be hidden in a box (``h``: toggling
the box puts the key in its place), a green ball may stand on the cell in front of the
door (``b``: the only cell the door can be faced from; pick the ball up and put it down
elsewhere first), and every locked door has its own key, of its colour. Two layouts:

- ``1Dl``, ``1Dlh``, ``1Dlhb``: two rooms side by side; the agent, the key (in its box)
  and the blocking ball in the left one, the ball behind the locked door in the right one.
- ``2Dl``, ``2Dlh``, ``2Dlhb`` and ``1Q`` (v0 and v1): one quarter of a 3x3 maze. The
  right middle room (``side``) has a closed door to the centre (``middle``: 1Q starts
  there, the others in ``side``) and a locked door up to the ball's corner and down to
  another one, both keys (boxes, blocking balls) in ``side``.

Rooms are named by that role, so both layouts are one vocabulary: ``middle``, ``side``,
``corner`` (the ball's) and ``other-corner``; doors by where they lead from ``side``:
``door-middle``, ``door-corner``, ``door-other``; a key, its box and the ball blocking
its door by the door: ``key-corner``, ``box-corner``, ``blocker-corner``. Which of them
a layout has, where the ball is, which box hides which key are its static facts, written
by :func:`obstructedmaze_problem_text` after each reset (the wrapper's ``problem_fn``);
the goal encoding is the universe's (:func:`obstructedmaze_universe_text`), which has
them all. 2Q and Full (two and four quarters) are not covered.

Facts (see ``pddl_domains/minigrid-obstructedmaze/domain.pddl``): ``(in ROOM)`` or
``(in-doorway DOOR)``; a door ``(locked|closed|open DOOR)``, and ``(unlocked DOOR)``
once a keyed door is not locked; ``(clear DOOR ROOM)`` while nothing lies on the door's
side in that room (the one cell it is faced from); ``(key-before KEY DOOR ROOM)``
(likewise ``box-``, ``blocker-``) for a thing on such a side, else ``(key-in KEY
ROOM)`` while its door is locked and ``(box-in BOX ROOM)``; ``(hands-free)``,
``(carrying-key KEY)``, ``(carrying-box BOX)``, ``(carrying-blocker)`` or
``(carrying-ball)`` (the goal); and ``(facing SIGHT)``, exactly one: a door it can use,
with free hands a box, the ball, a key still needed or in the way, a blocker in the way,
else ``nothing``. Facing something takes a step of its own from facing ``nothing``
(``turn-away``), so the controller is never asked to pass a state the plan does not name.

>>> env = make_obstructedmaze_prl_env("MiniGrid-ObstructedMaze-1Dlhb-v0")
>>> obs, info = env.reset(seed=1)
>>> len(env.encoding.facts), len(info["plan"])
(93, 13)
>>> info["plan"][1], info["plan"][4]
('(pick-up-blocker blocker-corner door-corner side)', '(open-box box-corner key-corner side)')
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, cast

import gymnasium as gym
from minigrid.core.world_object import Ball, Box, Door, Key, WorldObj
from minigrid.envs.obstructedmaze import ObstructedMazeEnv
from minigrid.minigrid_env import MiniGridEnv

from sb3_prl.envs.minigrid_base import LayoutCache, door_state, front_object, make_prl_env
from sb3_prl.planning import GroundAction, State
from sb3_prl.planning.pddl_text import problem_text
from sb3_prl.planning.subgoals import Subgoal, default_subgoal

ROOMS = ("middle", "side", "corner", "other-corner")
DOORS = {
    "door-middle": ("middle", "side"),
    "door-corner": ("side", "corner"),
    "door-other": ("side", "other-corner"),
}
KEYED_DOORS = ("door-corner", "door-other")
THING_KINDS = ("key", "box", "blocker")
BALL_ROOM = "corner"  # the ball's room in every covered layout
# The rooms by their (column, row) in MiniGrid's room grid, for each covered grid shape.
ROOM_GRIDS: dict[tuple[int, int], dict[tuple[int, int], str]] = {
    (1, 2): {(0, 0): "side", (1, 0): "corner"},  # 1Dl, 1Dlh, 1Dlhb
    (3, 3): {(1, 1): "middle", (2, 1): "side", (2, 0): "corner", (2, 2): "other-corner"},
}


def thing_name(kind: str, door: str) -> str:
    """``("key", "door-corner")`` -> ``"key-corner"``: keys, boxes, blockers by their door."""
    return f"{kind}-{door.removeprefix('door-')}"


def check_covered(base: MiniGridEnv) -> None:
    """Refuse the ObstructedMaze grids the universe does not cover (2Q, Full), or other envs.

    :raises ValueError: for those, naming the ones covered.
    """
    shape = (getattr(base, "num_rows", 0), getattr(base, "num_cols", 0))
    if not isinstance(base, ObstructedMazeEnv) or shape not in ROOM_GRIDS:
        raise ValueError(f"{type(base).__name__} is no ObstructedMaze grid of one or two rooms")
    if shape == (3, 3) and getattr(base, "num_quarters", 1) != 1:
        raise ValueError(
            "ObstructedMaze 2Q and Full are not covered: the goal encoding holds one quarter "
            "(1Dl, 1Dlh, 1Dlhb, 2Dl, 2Dlh, 2Dlhb, 1Q)"
        )


@dataclass(frozen=True)
class Thing:
    """A key, box or blocking ball of the layout: its kind, PDDL name and MiniGrid object."""

    kind: str  # "key", "box" or "blocker": the predicates' prefix
    name: str
    obj: WorldObj
    door: str  # the door it opens, whose key it hides, or which it was put in front of


@dataclass(frozen=True)
class ObstructedMazeLayout:
    """One layout's rooms, doors, door sides and things, found once per layout."""

    cell_size: int  # room_size - 1: the stride of the room grid
    rooms: dict[tuple[int, int], str]
    door_at: dict[tuple[int, int], tuple[str, Door]]
    sides: dict[tuple[int, int], tuple[tuple[str, str], ...]]  # cell -> (door, room) sides
    things: tuple[Thing, ...]
    lost_keys: tuple[str, ...]  # keyed doors whose key is nowhere (v0 can overwrite a box)
    ball: WorldObj

    @classmethod
    def find(cls, env: MiniGridEnv) -> ObstructedMazeLayout:
        """Read the rooms, doors, keys, boxes and balls off a freshly built grid."""
        check_covered(env)
        base = cast(ObstructedMazeEnv, env)
        stride = base.room_size - 1
        rooms = ROOM_GRIDS[(base.num_rows, base.num_cols)]
        door_at: dict[tuple[int, int], tuple[str, Door]] = {}
        sides: dict[tuple[int, int], list[tuple[str, str]]] = {}
        objects: list[tuple[tuple[int, int], WorldObj]] = []
        for index, obj in enumerate(base.grid.grid):
            if obj is not None and obj.type in ("door", "key", "box", "ball"):
                objects.append(((index % base.width, index // base.width), obj))
        for (x, y), obj in objects:
            if not isinstance(obj, Door):
                continue
            cells = [(x - 1, y), (x + 1, y)] if x % stride == 0 else [(x, y - 1), (x, y + 1)]
            a, b = (rooms[(cx // stride, cy // stride)] for cx, cy in cells)
            name = next(d for d, joined in DOORS.items() if set(joined) == {a, b})
            door_at[(x, y)] = (name, obj)
            for cell, room in zip(cells, (a, b), strict=True):
                sides.setdefault(cell, []).append((name, room))
        keyed = {door.color: name for name, door in door_at.values() if door.is_locked}
        things, found = [], set()
        for cell, obj in objects:
            hidden = obj.contains if isinstance(obj, Box) else None
            key = obj if isinstance(obj, Key) else hidden
            if key is not None and key.color in keyed:
                door = keyed[key.color]
                found.add(door)
                things.append(Thing("key", thing_name("key", door), key, door))
                if isinstance(obj, Box):
                    things.append(Thing("box", thing_name("box", door), obj, door))
            elif isinstance(obj, Ball) and obj is not base.obj:
                door = next(d for d, _ in sides[cell] if d in KEYED_DOORS)
                things.append(Thing("blocker", thing_name("blocker", door), obj, door))
        lost = tuple(sorted(set(keyed.values()) - found))
        frozen_sides = {cell: tuple(pairs) for cell, pairs in sides.items()}
        return cls(stride, rooms, door_at, frozen_sides, tuple(things), lost, base.obj)

    def room_at(self, x: int, y: int) -> str:
        """The PDDL name of the room that holds cell ``(x, y)``."""
        return self.rooms[(x // self.cell_size, y // self.cell_size)]

    @property
    def doors(self) -> list[str]:
        """The layout's doors, in the universe's order."""
        present = {name for name, _ in self.door_at.values()}
        return [door for door in DOORS if door in present]

    @property
    def keyed_doors(self) -> list[str]:
        """The doors that are (or were) locked: each has its key, found or lost."""
        return [door for door in self.doors if door in KEYED_DOORS]

    def names(self, kind: str) -> list[str]:
        """The PDDL names of the layout's things of ``kind``; keys: one per keyed door."""
        if kind == "key":
            return [thing_name("key", door) for door in self.keyed_doors]
        return [thing.name for thing in self.things if thing.kind == kind]


def _problem_text(
    name: str, objects: dict[str, list[str]], statics: list[str], init: list[str]
) -> str:
    domain = "minigrid-obstructedmaze"
    return problem_text(name, domain, objects, [*init, *statics], "(carrying-ball)")


def _statics(
    doors: list[str], boxes: list[str], ball_room: str, ball_sides: tuple[tuple[str, str], ...]
) -> list[str]:
    statics = [f"(door-of {door} {room})" for door in doors for room in DOORS[door]]
    statics += [
        f"(opens {thing_name('key', door)} {door})" for door in doors if door in KEYED_DOORS
    ]
    statics += [f"(hides {box} key-{box.removeprefix('box-')})" for box in boxes]
    statics += [f"(ball-before {door} {room})" for door, room in ball_sides]
    return [*statics, f"(ball-in {ball_room})"]


def obstructedmaze_problem_text(env: gym.Env) -> str:
    """The problem of the layout the base env holds now: the wrapper's ``problem_fn``.

    Static facts: ``door-of`` for each door and both its rooms, ``opens`` for each keyed
    door's key, ``hides`` for each box, ``ball-in`` and ``ball-before`` (a door side the
    ball stands on, as it may behind the ball's door). The ``:init`` facts are W of the
    state now (the layout's start, at a reset), which atoms() replaces at every step;
    with them the text is a complete problem for ``sb3-prl plan``.
    """
    base = cast(MiniGridEnv, env.unwrapped)
    layout = ObstructedMazeLayout.find(base)
    rooms = [room for room in ROOMS if room in layout.rooms.values()]
    objects = {
        "room": rooms,
        "door": layout.doors,
        **{kind: layout.names(kind) for kind in THING_KINDS},
    }
    ball = _cell_of(base, layout.ball)
    statics = _statics(
        layout.doors, layout.names("box"), layout.room_at(*ball), layout.sides.get(ball, ())
    )
    init = ObstructedMazeAtoms.facts(layout, base)
    return _problem_text("minigrid-obstructedmaze-layout", objects, statics, init)


def obstructedmaze_universe_text() -> str:
    """The problem whose grounded facts are the goal encoding of every covered layout.

    Every room, door, key, box and blocker of a quarter (the two-room layouts name a part
    of it), the ball right behind its door: every fact and action a layout can have is
    one here. The ``:init`` is the start of a 1Q layout, for ``sb3-prl plan``. The shipped
    ``pddl_domains/minigrid-obstructedmaze/problem.pddl`` is this text (a test checks
    it); regenerate it with ``python -c "from sb3_prl.envs.minigrid_obstructedmaze
    import *; print(obstructedmaze_universe_text(), end='')"``.
    """
    doors = list(DOORS)
    objects = {
        "room": list(ROOMS),
        "door": doors,
        **{kind: [thing_name(kind, door) for door in KEYED_DOORS] for kind in THING_KINDS},
    }
    ball_sides = (("door-corner", BALL_ROOM),)  # right behind its door, as it may be
    statics = _statics(doors, objects["box"], BALL_ROOM, ball_sides)
    init = ["(in middle)", "(facing nothing)", "(hands-free)", "(closed door-middle)"]
    init += [f"(locked {door})" for door in KEYED_DOORS]
    init += [f"(box-in {thing_name('box', door)} side)" for door in KEYED_DOORS]
    init += [f"(blocker-before {thing_name('blocker', door)} {door} side)" for door in KEYED_DOORS]
    blocked = {(door, "side") for door in KEYED_DOORS} | set(ball_sides)
    init += [
        f"(clear {door} {room})"
        for door in doors
        for room in DOORS[door]
        if (door, room) not in blocked
    ]
    return _problem_text("minigrid-obstructedmaze-universe", objects, statics, init)


def obstructedmaze_subgoal(action: GroundAction, state: State) -> Subgoal:
    """U for ObstructedMaze: the default one, facing nothing never required, and a drop
    must keep every clear door side clear.

    A step may end facing something of use (entering a doorway with a blocking ball or
    the goal ball behind it): the step has done its job, and the plan is made again from
    what the agent faces. Putting a thing down right where it was picked up, or before
    another door, would reach "hands free" too, and undo the work: so a drop's subgoal
    also asks that no side the state has clear is blocked.
    """
    subgoal = default_subgoal(action, state)
    positive = subgoal.positive - {"(facing nothing)"}
    if action.name.startswith("(drop-"):
        positive |= {fact for fact in state if fact.startswith("(clear ")}
    return Subgoal(positive, subgoal.negative, action)


def _cell_of(base: MiniGridEnv, obj: WorldObj) -> tuple[int, int]:
    """Where ``obj`` lies on the grid (MiniGrid sets no ``cur_pos`` for a blocking ball or
    a key out of a box): a search, for the goal ball at a new layout only."""
    index = next(i for i, cell in enumerate(base.grid.grid) if cell is obj)
    return index % base.width, index // base.width


class ObstructedMazeAtoms:
    """W for ObstructedMaze: the facts of the module docstring, read from ``env.unwrapped``."""

    def __init__(self) -> None:
        self.layouts = LayoutCache(ObstructedMazeLayout.find)

    def __call__(self, env: gym.Env, obs: Any, info: dict[str, Any]) -> list[str]:
        base = cast(MiniGridEnv, env.unwrapped)
        return self.facts(self.layouts.get(base), base)

    @staticmethod
    def facts(layout: ObstructedMazeLayout, base: MiniGridEnv) -> list[str]:
        """W of ``base``'s state on ``layout``."""
        x, y = int(base.agent_pos[0]), int(base.agent_pos[1])
        doorway = layout.door_at.get((x, y))
        facts = [f"(in-doorway {doorway[0]})" if doorway else f"(in {layout.room_at(x, y)})"]
        locked: set[str] = set()
        for name, door in layout.door_at.values():
            facts.append(f"({door_state(door)} {name})")
            if door.is_locked:
                locked.add(name)
            elif name in KEYED_DOORS:
                facts.append(f"(unlocked {name})")
        # One pass over the grid: a box's key and a blocking ball have no cur_pos. By id()
        # made anew each time: a copied or unpickled env's objects have other ids.
        tracked = {id(thing.obj): thing for thing in layout.things}
        blocked: set[tuple[str, str]] = set()
        of_use: set[int] = set()
        for index, obj in enumerate(base.grid.grid):
            thing = tracked.get(id(obj)) if obj is not None else None
            if thing is None and obj is not layout.ball:
                continue
            cell = (index % base.width, index // base.width)
            sides = layout.sides.get(cell, ())
            blocked.update(sides)
            if thing is None:
                continue  # the goal ball never moves, but it is in the way too
            if sides:
                of_use.add(id(obj))
                facts += [f"({thing.kind}-before {thing.name} {d} {r})" for d, r in sides]
            elif thing.kind == "box" or (thing.kind == "key" and thing.door in locked):
                of_use.add(id(obj))
                facts.append(f"({thing.kind}-in {thing.name} {layout.room_at(*cell)})")
        facts += [
            f"(clear {door} {room})"
            for pairs in layout.sides.values()
            for door, room in pairs
            if (door, room) not in blocked
        ]
        holding = base.carrying
        thing = tracked.get(id(holding)) if holding is not None else None
        if holding is None:
            facts.append("(hands-free)")
        elif holding is layout.ball:
            facts.append("(carrying-ball)")
        elif thing is not None and thing.kind in ("key", "box"):
            facts.append(f"(carrying-{thing.kind} {thing.name})")
        else:
            facts.append("(carrying-blocker)")
        facts.append(f"(facing {ObstructedMazeAtoms._faced(layout, base, tracked, of_use)})")
        return facts

    @staticmethod
    def _faced(
        layout: ObstructedMazeLayout,
        base: MiniGridEnv,
        tracked: dict[int, Thing],
        of_use: set[int],
    ) -> str:
        """The one thing the agent faces, for the plan: of use, or ``nothing``."""
        ahead = front_object(base)
        holding = base.carrying
        if isinstance(ahead, Door):
            x, y = base.front_pos
            name = layout.door_at[(int(x), int(y))][0]
            if ahead.is_locked:
                key = tracked.get(id(holding)) if holding is not None else None
                its_key = key is not None and key.kind == "key" and key.door == name
                return name if its_key else "nothing"
            return name
        if ahead is None or holding is not None:
            return "nothing"
        if ahead is layout.ball:
            return "ball"
        return tracked[id(ahead)].name if id(ahead) in of_use else "nothing"


def make_obstructedmaze_prl_env(
    env_id: str = "MiniGrid-ObstructedMaze-1Dlhb-v0", **kwargs: Any
) -> gym.Env:
    """``PlannerGuidedWrapper(Monitor(view(ObstructedMaze)))`` with the layout as input.

    The wrapper grounds the shipped ``problem.pddl``, the universe
    (:func:`obstructedmaze_universe_text`), once for the goal encoding, and each new
    layout's problem once (``problem_fn=obstructedmaze_problem_text``). The planner is
    the wrapper's default, pyperplan's breadth-first search, whose plans are the
    shortest: a search from a new 1Q state took about 40 ms on a busy 2-core machine
    (greedy search with h_FF, ``planner_kwargs={"search": "gbf"}``: 25 ms, for plans of
    the same length on the 20 layouts measured), 1 ms on 1Dlhb.

    :param env_id: a MiniGrid ObstructedMaze id of one quarter or less:
        ``MiniGrid-ObstructedMaze-{1Dl,1Dlh,1Dlhb,2Dl,2Dlh}-v0``,
        ``-{2Dlhb,1Q}-v1`` (their v0 can lose the ball door's key: no plan then).
    :param kwargs: ``seeds``, ``max_steps``, ``memory``, ``render_mode``, ``monitor_file``
        (see :func:`~sb3_prl.envs.minigrid_base.make_prl_env`) and PlannerGuidedWrapper's.
    :raises ValueError: for 2Q and Full, which the goal encoding does not cover.
    """
    from sb3_prl.planning.domains import domain_files

    domain, universe = domain_files("minigrid-obstructedmaze")
    kwargs.setdefault("subgoal_fn", obstructedmaze_subgoal)
    kwargs.setdefault("problem_fn", obstructedmaze_problem_text)
    env = make_prl_env(env_id, domain, universe, ObstructedMazeAtoms(), **kwargs)
    check_covered(cast(MiniGridEnv, env.unwrapped))
    return env
