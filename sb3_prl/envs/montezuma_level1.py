"""Montezuma's Revenge, level 1: the room graph, places, items and their atoms.

The symbolic layer is pddl_domains/montezuma-level1. Every number here was read off the
emulator and is in benchmarks/results/montezuma_level1/ (``map.json``: ``rooms`` for the
floors, ladders and exits, ``transitions`` for the room graph, ``events`` for the items,
doors and points, ``ram`` and ``checks`` for the bytes; README.md summarises them). RAM
coordinates as in room 1's module: x = ram[42] grows rightwards, y = ram[43] upwards.

A place is named after its room (``r4-m``): ``l`` and ``r`` are the floor's left and
right ends (the exits at x <= 5 and x >= 149 on y 235), ``m`` the floor at the foot of
the ladder (x 77), ``u`` the top of a ladder coming down from the room above (arrival at
(77, 254)), ``d`` its foot going down (77, 134); the rest are named after what is there.
18 of the 22 rooms are one floor and these places cover them. Rooms 1, 5, 8 and 14 have
several floors, ropes and ladders: here they get a few coarse places (room 1's own domain,
pddl_domains/montezuma, has 15).

W (:class:`MontezumaLevel1Atoms`) reads the room from ram[3] and the place from the
room's rectangles, sticky as room 1's; the inventory from ram[65]; every room's objects
(items, monsters, doors) from ram[67 + room // 2], which holds them after the player has
left the room (ram[66] is only the current room's copy); alive or dead as room 1 does. On
the frame ram[3] changes, x, y and ram[66] still hold the old room's values: that frame
is read as the old room's.
"""

from __future__ import annotations

import inspect
from collections import deque
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from sb3_prl.detectors import RamDetector, Region
from sb3_prl.detectors.regions import Rect
from sb3_prl.envs.montezuma import (
    ALE_KWARGS,
    ALIVE_STATUSES,
    FATAL_FALL,
    RAM_BYTES,
    SCREEN_RAM_BOUNDS,
    MontezumaAtoms,
    _refuse_bare_ale_keywords,
    make_montezuma_base_env,
)

DOMAIN = "montezuma-level1"
START_ROOM, START_PLACE = 1, "r1-start"

LINKS: tuple[tuple[int, int, str], ...] = (
    (0, 1, "right"), (0, 4, "down"), (1, 2, "right"), (2, 6, "down"), (3, 4, "right"),
    (3, 9, "down"), (4, 5, "right"), (4, 10, "down"), (5, 6, "right"), (5, 11, "down"),
    (6, 7, "right"), (7, 13, "down"), (8, 9, "right"), (10, 11, "right"), (11, 12, "right"),
    (11, 19, "down"), (12, 13, "right"), (13, 14, "right"), (13, 21, "down"),
    (14, 22, "down"), (17, 18, "right"), (18, 19, "right"), (19, 20, "right"),
    (21, 22, "right"), (22, 23, "right"),
)  # fmt: skip
"""The 25 links of the room graph (map.json ``transitions``: Go-Explore's pyramid, every
one of the 59,599 room changes seen; each link used both ways). (a, b, "right"): a's
right exit is b's left; (a, b, "down"): a's ladder foot leads to the top of b's."""

_LEFT, _RIGHT, _MIDDLE = (0, 234, 9, 237), (143, 234, 159, 237), (65, 234, 89, 237)
_UP, _DOWN = (70, 250, 84, 255), (70, 130, 84, 139)

PLACES: dict[str, Rect] = {
    # Room 0: a laser room; the jewel is taken by a jump at x 20..30 (y 244).
    "r0-jewel": (14, 234, 36, 237), "r0-m": _MIDDLE, "r0-r": _RIGHT, "r0-d": _DOWN,
    # Room 1, coarse (room 1's domain has the inside): the start platform, the key's
    # platform (y 192, reached by the ladders, rope and lower floor), the two top ledges
    # up to the doors (x 24 and 130) and the floor beyond them.
    "r1-start": (60, 234, 94, 237), "r1-key": (4, 191, 40, 194),
    "r1-left-ledge": (20, 234, 51, 237), "r1-right-ledge": (99, 234, 134, 237),
    "r1-l": (0, 234, 12, 237), "r1-r": (142, 234, 159, 237),
    "r2-l": _LEFT, "r2-m": _MIDDLE, "r2-d": _DOWN,  # a skull on the floor
    "r3-r": _RIGHT, "r3-m": _MIDDLE, "r3-d": _DOWN,  # a skull
    "r4-u": _UP, "r4-l": _LEFT, "r4-m": _MIDDLE, "r4-r": _RIGHT, "r4-d": _DOWN,  # spider
    # Room 5, coarse: the top floor's ends, the ladder from room 11 up to the platform
    # between the doors (y 157, doors at x 60 and 94), the platform either side beyond
    # them, the torch's floor (top, x 55..99; torch at 72..82, y 244..252) and the
    # skull's platform (y 198).
    "r5-l": _LEFT, "r5-r": _RIGHT, "r5-d": _DOWN, "r5-doors": (62, 156, 92, 159),
    "r5-west": (5, 156, 56, 159), "r5-east": (98, 156, 149, 159),
    "r5-torch": (55, 234, 99, 237), "r5-skull": (44, 197, 110, 200),
    # Room 6: the sword lies at the left end (x 7..12, y 241..244).
    "r6-u": _UP, "r6-m": _MIDDLE, "r6-l": (0, 234, 16, 237), "r6-r": _RIGHT,
    # Room 7: lasers; the key at x 124..133, y 241..252, a jump from the floor below.
    "r7-l": _LEFT, "r7-m": _MIDDLE, "r7-key": (116, 234, 140, 237), "r7-d": _DOWN,
    # Room 8, coarse: entered on the right; the key from the rope (x 77) over the small
    # floor at x 72..81.
    "r8-r": _RIGHT, "r8-key": (70, 234, 84, 237),
    "r9-u": _UP, "r9-m": _MIDDLE, "r9-l": _LEFT,  # snakes
    # Room 10: a pit in the floor (x 27..127); the jewel at the left end (x 10, y 248).
    "r10-u": _UP, "r10-m": _MIDDLE, "r10-r": _RIGHT, "r10-jewel": (0, 234, 20, 237),
    "r11-u": _UP, "r11-l": _LEFT, "r11-m": _MIDDLE, "r11-r": _RIGHT, "r11-d": _DOWN,
    "r12-l": _LEFT, "r12-r": _RIGHT,  # lasers
    "r13-u": _UP, "r13-l": _LEFT, "r13-m": _MIDDLE, "r13-r": _RIGHT, "r13-d": _DOWN,
    # Room 14, coarse: entered on the left; the lower floor (y 160), the key taken from
    # the ropes above it (x 70..83, y 188..208), the ladder down from it (x 77).
    "r14-l": _LEFT, "r14-key": (17, 159, 137, 162), "r14-d": _DOWN,
    # Room 17: the right door at x 140, the left one at about x 24 (never opened).
    "r17-r": (146, 234, 159, 237), "r17-m": (30, 234, 134, 237), "r17-l": (0, 234, 18, 237),
    "r18-l": _LEFT, "r18-m": _MIDDLE, "r18-r": _RIGHT,  # a pit, a monster
    # Room 19: the amulet at x 12..21, y 241..251.
    "r19-u": _UP, "r19-l": _LEFT, "r19-amulet": (11, 234, 26, 237), "r19-m": _MIDDLE,
    "r19-r": _RIGHT,
    "r20-l": _LEFT, "r20-jewel": (60, 234, 90, 237),  # over the pit: jewel at x 69..82
    "r21-u": _UP, "r21-m": _MIDDLE, "r21-r": _RIGHT,  # a spider
    "r22-u": _UP, "r22-l": _LEFT, "r22-m": _MIDDLE, "r22-r": _RIGHT,  # a snake, a pit
    "r23-l": _LEFT, "r23-jewels": (88, 234, 136, 237),  # jewels at x 93..130
}  # fmt: skip
"""Place -> (x0, y0, x1, y1) in RAM coordinates, inclusive, valid in the room of its
prefix. Floors from map.json ``rooms.*.positions``, items from ``events``."""

ADJACENT: tuple[tuple[str, str], ...] = (
    ("r0-jewel", "r0-m"), ("r0-m", "r0-r"), ("r0-m", "r0-d"),
    ("r1-start", "r1-key"), ("r1-start", "r1-left-ledge"), ("r1-start", "r1-right-ledge"),
    ("r2-l", "r2-m"), ("r2-m", "r2-d"), ("r3-r", "r3-m"), ("r3-m", "r3-d"),
    ("r4-u", "r4-m"), ("r4-l", "r4-m"), ("r4-m", "r4-r"), ("r4-m", "r4-d"),
    ("r5-d", "r5-doors"), ("r5-east", "r5-torch"), ("r5-west", "r5-torch"),
    ("r5-torch", "r5-skull"),
    ("r6-u", "r6-m"), ("r6-l", "r6-m"), ("r6-m", "r6-r"),
    ("r7-l", "r7-m"), ("r7-m", "r7-key"), ("r7-m", "r7-d"), ("r8-r", "r8-key"),
    ("r9-u", "r9-m"), ("r9-l", "r9-m"), ("r10-u", "r10-m"), ("r10-m", "r10-r"),
    ("r10-jewel", "r10-m"),
    ("r11-u", "r11-m"), ("r11-l", "r11-m"), ("r11-m", "r11-r"), ("r11-m", "r11-d"),
    ("r12-l", "r12-r"),
    ("r13-u", "r13-m"), ("r13-l", "r13-m"), ("r13-m", "r13-r"), ("r13-m", "r13-d"),
    ("r14-l", "r14-key"), ("r14-key", "r14-d"),
    ("r18-l", "r18-m"), ("r18-m", "r18-r"),
    ("r19-u", "r19-m"), ("r19-l", "r19-amulet"), ("r19-amulet", "r19-m"), ("r19-m", "r19-r"),
    ("r20-l", "r20-jewel"), ("r21-u", "r21-m"), ("r21-m", "r21-r"),
    ("r22-u", "r22-m"), ("r22-l", "r22-m"), ("r22-m", "r22-r"), ("r23-l", "r23-jewels"),
)  # fmt: skip
"""Moves inside a room, both ways. Room 5's top floor is not crossed (a 29-wide gap at
x 99..128) and its upper half is a guess from its ropes: only r5-d, r5-doors, the door at
x 94, r5-east and r5-torch are on a replayed path (paths.json ``best_score``)."""

DOORS: dict[str, tuple[int, int, tuple[str, str]]] = {
    "door-1-left": (1, 0x08, ("r1-left-ledge", "r1-l")),
    "door-1-right": (1, 0x04, ("r1-right-ledge", "r1-r")),
    # 0x04 is the door at x 94: it cleared on the best-score path's step 1183, at (94, 157).
    "door-5-left": (5, 0x08, ("r5-doors", "r5-west")),
    "door-5-right": (5, 0x04, ("r5-doors", "r5-east")),
    "door-17-right": (17, 0x04, ("r17-r", "r17-m")),
    "door-17-left": (17, 0x08, ("r17-m", "r17-l")),  # 0x08 presumably: never opened
}
"""Door -> (room, its bit in the room's objects, the places on either side). Opened from
either side (map.json ``events``: doors in rooms 1, 5 and 17, 300 points each)."""

KEYS = ("key-1", "key-7", "key-8", "key-14")
TOOLS = ("sword", "torch", "amulet")
JEWELS = ("jewel-0", "jewel-10", "jewel-20", "jewel-23a", "jewel-23b")
MONSTERS = (
    *("skull-1", "skull-2", "skull-3", "skull-5"),
    *("spider-4", "spider-13", "spider-21", "monster-18"),
)

THINGS: dict[str, tuple[int, int, str, int]] = {
    "key-1": (1, 0x01, "r1-key", 100),
    "key-7": (7, 0x01, "r7-key", 100),
    "key-8": (8, 0x01, "r8-key", 100),
    "key-14": (14, 0x01, "r14-key", 100),
    "sword": (6, 0x01, "r6-l", 100),
    "torch": (5, 0x01, "r5-torch", 3000),
    "amulet": (19, 0x01, "r19-amulet", 200),
    "jewel-0": (0, 0x01, "r0-jewel", 1000),
    "jewel-10": (10, 0x01, "r10-jewel", 1000),
    "jewel-20": (20, 0x01, "r20-jewel", 1000),
    "jewel-23a": (23, 0x02, "r23-jewels", 1000),
    "jewel-23b": (23, 0x04, "r23-jewels", 1000),
    # Killed with the sword. Room 1's skull patrols the lower floor that the coarse move
    # between r1-start and r1-key crosses.
    "skull-1": (1, 0x02, "r1-key", 2000),
    "skull-2": (2, 0x01, "r2-m", 2000),
    "skull-3": (3, 0x02, "r3-m", 2000),
    "skull-5": (5, 0x02, "r5-skull", 2000),
    "spider-4": (4, 0x01, "r4-m", 3000),
    "spider-13": (13, 0x01, "r13-m", 3000),
    "spider-21": (21, 0x01, "r21-m", 3000),
    "monster-18": (18, 0x02, "r18-m", 2000),
}
"""Item or monster -> (room, its bit in the room's objects, the place it is taken or
killed from, points). map.json ``events`` (points: the BCD score's delta) and the README's
object-bit table (a bit is cleared when the thing is taken or killed)."""

INVENTORY_BITS: dict[str, int] = {"amulet": 0x01, "sword": 0x20, "torch": 0x80}
KEY_BITS = (0x02, 0x04)
"""ram[65]: the first key held sets 0x02, a second 0x04 (a third's bit was never seen)."""

DEFAULT_GOAL: tuple[str, ...] = (
    "(taken key-1)",
    "(open door-1-right)",
    "(taken key-7)",
    "(open door-5-right)",
    "(taken torch)",
)
"""The torch route, 3,800 points by map.json's events: room 1's key (100) and right door
(300), room 7's key (100), room 5's door at x 94 (300) and the torch (3000). It is the
best-score path's (paths.json, 8,100 points) without its sword, amulet, skull and jewels:
rooms 1, 2, 6, 7, 13, 12, 11 and 5."""

OBJECTS_BYTE = 67
"""ram[67 + room // 2]: every room's objects, the high nibble for an even room."""


def object_bit(room: int, bit: int) -> tuple[int, int]:
    """The byte and mask of a room's object ``bit`` in ram[67 + room // 2]."""
    return OBJECTS_BYTE + room // 2, bit << 4 if room % 2 == 0 else bit


def room_of(place: str) -> int:
    """The room of a place, from its prefix: ``room_of("r19-amulet") == 19``."""
    return int(place.split("-", 1)[0][1:])


def _link_places(a: int, b: int, direction: str) -> tuple[str, str]:
    return (f"r{a}-r", f"r{b}-l") if direction == "right" else (f"r{a}-d", f"r{b}-u")


def exits() -> list[tuple[str, str]]:
    """The 50 directed exits between rooms, as (place left, place arrived at)."""
    pairs = [_link_places(*link) for link in LINKS]
    return pairs + [(b, a) for a, b in pairs]


def _neighbours() -> dict[str, list[str]]:
    graph: dict[str, list[str]] = {place: [] for place in PLACES}
    pairs = list(ADJACENT) + [(b, a) for a, b in ADJACENT]
    pairs += exits() + [pair for _, _, sides in DOORS.values() for pair in (sides, sides[::-1])]
    for a, b in pairs:
        graph[a].append(b)
    return graph


def room_goal(room: int) -> str:
    """``(at p)`` for the first place of ``room`` on the shortest route from the start
    (doors counted as passable): the model has no room fact, and a room is entered where
    its route arrives."""
    graph, seen, queue = _neighbours(), {START_PLACE}, deque([START_PLACE])
    while queue:
        place = queue.popleft()
        if room_of(place) == room:
            return f"(at {place})"
        for other in graph[place]:
            if other not in seen:
                seen.add(other)
                queue.append(other)
    raise ValueError(f"room {room} has no place reached from the start")


def goal_names() -> list[str]:
    """What ``goal=`` takes by name: ``room-N``, an item, a monster or a door."""
    rooms = sorted({room_of(place) for place in PLACES})
    return [f"room-{room}" for room in rooms] + list(THINGS) + list(DOORS)


def goal_facts(goal: str | Sequence[str] | None = None) -> list[str]:
    """The goal's facts: None for :data:`DEFAULT_GOAL`, a name (``"room-19"``,
    ``"torch"``, ``"spider-4"``, ``"door-17-right"``) or a list of facts.

    :raises ValueError: for an unknown name, with the valid ones.
    """
    if goal is None:
        return list(DEFAULT_GOAL)
    if not isinstance(goal, str):
        facts = [str(fact) for fact in goal]
        if not facts:
            raise ValueError("goal: an empty list of facts")
        return facts
    name = goal.strip().lower()
    if name.startswith("room-") and name in goal_names():
        return [room_goal(int(name[5:]))]
    if name in DOORS:
        return [f"(open {name})"]
    if name in THINGS:
        return [f"(killed {name})" if name in MONSTERS else f"(taken {name})"]
    raise ValueError(
        f"unknown goal {goal!r}: give a list of facts or one of {', '.join(goal_names())}"
    )


def _fluent_facts(ram: np.ndarray | None) -> list[str]:
    """The objects and inventory in ``ram`` (the reset's when None)."""
    facts = [f"(at {START_PLACE})", "(alive)"]
    if ram is None:
        ram = np.zeros(128, np.uint8)
        bits = [(room, bit) for room, bit, *_ in THINGS.values()]
        bits += [(room, bit) for room, bit, _ in DOORS.values()]
        for room, bit in bits:
            byte, mask = object_bit(room, bit)
            ram[byte] |= mask
    keys = sum(bool(ram[65] & bit) for bit in KEY_BITS)
    facts.append(f"(keys keys-{keys})")
    facts += [f"(has {tool})" for tool, bit in INVENTORY_BITS.items() if ram[65] & bit]
    for name, (room, bit, *_) in THINGS.items():
        byte, mask = object_bit(room, bit)
        gone = "killed" if name in MONSTERS else "taken"
        facts.append(f"({gone} {name})" if not ram[byte] & mask else f"(present {name})")
    for name, (room, bit, _) in DOORS.items():
        byte, mask = object_bit(room, bit)
        facts.append(f"(open {name})" if not ram[byte] & mask else f"(closed {name})")
    return facts


def _lines(facts: Iterable[str], width: int = 88) -> list[str]:
    lines, line = [], "   "
    for fact in facts:
        if len(line) + len(fact) + 1 > width:
            lines.append(line)
            line = "   "
        line += " " + fact
    return [*lines, line] if line.strip() else lines


def level1_problem_text(
    goal: str | Sequence[str] | None = None, ram: np.ndarray | None = None
) -> str:
    """The problem: the level's objects and static facts, the fluent facts read from
    ``ram`` (the reset's when None) and the goal (see :func:`goal_facts`).

    The shipped problem.pddl is ``level1_problem_text()``; print it with
    ``python -c "from sb3_prl.envs.montezuma_level1 import level1_problem_text as t;
    print(t(), end='')"``.
    """
    places = sorted(PLACES, key=lambda p: (room_of(p), p))
    scores = sorted({points for *_, points in THINGS.values()} | {300})
    objects = [
        *_lines([*places, "- place"]),
        *_lines([*DOORS, "- door"]),
        *_lines([*KEYS, "- key", *TOOLS[1:], "- tool", *JEWELS, "- jewel"]),
        *_lines([*MONSTERS, "- monster"]),
        *_lines(["keys-0 keys-1 keys-2 - count", *(f"s{points}" for points in scores), "- score"]),
    ]
    statics = ["(one-more keys-0 keys-1)", "(one-more keys-1 keys-2)"]
    statics += [f"(adjacent {a} {b}) (adjacent {b} {a})" for a, b in ADJACENT]
    statics += [f"(exit {a} {b})" for a, b in exits()]
    for door, (_, _, (a, b)) in DOORS.items():
        statics += [f"(door-at {door} {a}) (door-at {door} {b})"]
        statics += [f"(through {door} {a} {b}) (through {door} {b} {a})"]
    statics += [f"(lies-at {name} {place})" for name, (_, _, place, _) in THINGS.items()]
    statics += [f"(worth {name} s{points})" for name, (*_, points) in THINGS.items()]
    statics += [f"(worth {door} s300)" for door in DOORS]
    goal_lines = _lines(goal_facts(goal))
    return "\n".join(
        [
            "; Montezuma's Revenge, level 1: written by sb3_prl.envs.montezuma_level1",
            "; (level1_problem_text), which holds the places' RAM rectangles and cites map.json.",
            "; Fluent :init facts are replaced by the detector's atoms at every step.",
            "; Default goal: the torch route, 3,800 points (keys of rooms 1 and 7, the doors",
            "; they open in rooms 1 and 5, the torch); a plan visits rooms 1 2 6 7 13 12 11 5.",
            "(define (problem montezuma-level1)",
            "  (:domain montezuma-level1)",
            "  (:objects",
            *objects,
            "  )",
            "  (:init",
            *_lines(_fluent_facts(ram)),
            *_lines(statics),
            "  )",
            "  (:goal (and",
            *goal_lines,
            "  )))",
            "",
        ]
    )


class Level1Problem:
    """``problem_fn`` of the wrapper: the problem at each real reset, from the RAM then,
    with a fixed goal. Picklable (a class, not a closure), so a SubprocVecEnv can carry it.

    :param goal: see :func:`goal_facts`.
    """

    def __init__(self, goal: str | Sequence[str] | None = None) -> None:
        goal_facts(goal)  # refuse a bad name at once, not at the first reset
        self.goal = goal if goal is None or isinstance(goal, str) else list(goal)

    def __call__(self, env: gym.Env) -> str:
        ram = env.unwrapped.ale.getRAM()  # type: ignore[attr-defined]
        return level1_problem_text(self.goal, ram)


def make_level1_detector() -> RamDetector:
    """Every room's places as regions, each valid only in its room, while the player is
    alive and not falling to its death."""
    alive = {"dying": frozenset({0}), "player_status": ALIVE_STATUSES}
    alive |= {"falling": frozenset(range(FATAL_FALL))}
    regions = [
        Region(f"(at {place})", rect, "player", {**alive, "room": frozenset({room_of(place)})})
        for place, rect in PLACES.items()
    ]
    return RamDetector(
        RAM_BYTES,
        objects={"player": ("player_x", "player_y")},
        regions=regions,
        bounds=SCREEN_RAM_BOUNDS,
    )


_NEXT_ROOM: dict[tuple[int, int], str] = {}
for _a, _b, _direction in LINKS:
    _NEXT_ROOM[(_a, _b)] = _direction
    _NEXT_ROOM[(_b, _a)] = "left" if _direction == "right" else "up"


def _old_room_frame(old: int, new: int, x: int, y: int) -> bool:
    """Whether this frame is the one ram[3] changed on: x and y are still at the old
    room's exit (map.json ``transitions``: ``xy_on_room_change_frame_still_old``)."""
    direction = _NEXT_ROOM.get((old, new))
    if direction == "right":
        return x >= 140
    if direction == "left":
        return x <= 12
    if direction == "down":
        return y <= 140
    if direction == "up":
        return y >= 245
    return False


class MontezumaLevel1Atoms(MontezumaAtoms):
    """Level 1's atoms from the 128 RAM bytes: the place, the keys held (a count), the
    tools held, every room's items, monsters and doors, and alive or dead.

    The place is sticky and held while dying, as in room 1. The game puts a player who
    lost a life back where it last entered the room (map.json ``deaths``:
    ``respawn_room_x_y_count``), so the place read on the first frame in a room is
    remembered and set on the first living frame after a death: with DOWN held the
    player is already on a ladder, outside every rectangle, when first seen.
    """

    detector: RamDetector

    def __init__(self) -> None:
        super().__init__(make_level1_detector())
        self._buffer = np.zeros(128, dtype=np.uint8)
        self._room = START_ROOM
        self._entry = f"(at {START_PLACE})"  # where the game respawns the player
        things = [(n, *object_bit(r, b), n in MONSTERS) for n, (r, b, *_) in THINGS.items()]
        self._things = things
        self._doors = [(n, *object_bit(r, b)) for n, (r, b, _) in DOORS.items()]

    def _new_episode(self) -> None:
        super()._new_episode()
        self._room, self._entry = START_ROOM, f"(at {START_PLACE})"

    def _read(self, ale: Any, last_seen: int) -> list[str]:
        ram = self._buffer
        ale.getRAM(ram)
        dead = ram[RAM_BYTES["dying"]] != 0 or int(ram[RAM_BYTES["player_status"]]) not in (
            ALIVE_STATUSES
        )
        respawned = self._respawned(dead)
        room = int(ram[RAM_BYTES["room"]])
        x, y = int(ram[RAM_BYTES["player_x"]]), int(ram[RAM_BYTES["player_y"]])
        if room != self._room and _old_room_frame(self._room, room, x, y):
            ram = ram.copy()
            ram[RAM_BYTES["room"]] = self._room  # read as the old room's last frame
            entered = False
        else:
            entered, self._room = room != self._room, room
        if respawned:
            self.detector.places.place_of("player", self._entry)
        atoms = self.detector.atoms(ram)
        if entered and atoms and atoms[0].startswith(f"(at r{room}-"):
            self._entry = atoms[0]
        atoms.append("(dead)" if dead else "(alive)")
        inventory = int(ram[65])
        atoms.append(f"(keys keys-{min(2, sum(bool(inventory & b) for b in KEY_BITS))})")
        atoms += [f"(has {tool})" for tool, bit in INVENTORY_BITS.items() if inventory & bit]
        for name, byte, mask, monster in self._things:
            gone = "killed" if monster else "taken"
            atoms.append(f"(present {name})" if ram[byte] & mask else f"({gone} {name})")
        for name, byte, mask in self._doors:
            atoms.append(f"(closed {name})" if ram[byte] & mask else f"(open {name})")
        return atoms

    def get_state(self) -> dict[str, Any]:
        return {**super().get_state(), "room": self._room, "entry": self._entry}

    def set_state(self, state: dict[str, Any]) -> None:
        super().set_state(state)
        self._room = int(state.get("room", START_ROOM))
        self._entry = str(state.get("entry", f"(at {START_PLACE})"))


def make_montezuma_level1_env(
    goal: str | Sequence[str] | None = None,
    *,
    planner: str = "pyperplan",
    render_mode: str | None = None,
    ale_kwargs: dict[str, Any] | None = None,
    scale_ram: bool = False,
    terminal_on_life_loss: bool = False,
    monitor: bool = True,
    monitor_file: str | None = None,
    domain: str | Path | None = None,
    **options: Any,
) -> gym.Env:
    """Level 1 under PRL: the RAM game (in SB3's Monitor) in a PlannerGuidedWrapper.

    The shipped problem.pddl (the default goal) fixes the goal encoding; at every real
    reset the problem is written again from the RAM with ``goal``
    (:class:`Level1Problem`, the wrapper's ``problem_fn``).

    :param goal: None (:data:`DEFAULT_GOAL`, 3,800 points), a name (``"room-19"``,
        ``"torch"``: :func:`goal_names`) or a list of facts.
    :param ale_kwargs: ALE's settings (:data:`~sb3_prl.envs.montezuma.ALE_KWARGS`), as
        for :func:`~sb3_prl.envs.montezuma.make_montezuma_env`; bare ones are refused.
    :param scale_ram, terminal_on_life_loss, monitor, monitor_file, render_mode, planner:
        as for :func:`~sb3_prl.envs.montezuma.make_montezuma_env`.
    :param domain: the PDDL domain (default: the bundled one).
    :param options: for :class:`~sb3_prl.core.wrapper.PlannerGuidedWrapper`
        (``max_subgoal_steps``, ``reward_mode``, ...). An unknown keyword is refused.
    """
    from sb3_prl.core.wrapper import PlannerGuidedWrapper
    from sb3_prl.planning.domains import domain_files

    _refuse_bare_ale_keywords("make_montezuma_level1_env", options)
    accepted = set(inspect.signature(PlannerGuidedWrapper.__init__).parameters) - {
        "self", "env", "domain", "problem", "atoms", "planner", "problem_fn",
    }  # fmt: skip
    unknown = sorted(options.keys() - accepted)
    if unknown:
        own = [p for p in inspect.signature(make_montezuma_level1_env).parameters if p != "options"]
        raise TypeError(
            f"make_montezuma_level1_env() got unexpected keyword arguments {unknown}; "
            f"accepted: its own ({', '.join(own)}), the PRL wrapper's {sorted(accepted)} "
            f"and, in ale_kwargs, ALE's {sorted(ALE_KWARGS)}"
        )
    problem_fn = Level1Problem(goal)
    env = make_montezuma_base_env(
        "ram",
        ale_kwargs=ale_kwargs or {},
        render_mode=render_mode,
        scale_ram=scale_ram,
        terminal_on_life_loss=terminal_on_life_loss,
    )
    if monitor:
        from stable_baselines3.common.monitor import Monitor

        env = Monitor(env, monitor_file)
    bundled_domain, universe = domain_files(DOMAIN)
    return PlannerGuidedWrapper(
        env,
        domain or bundled_domain,
        universe,
        atoms=MontezumaLevel1Atoms(),
        planner=planner,
        problem_fn=problem_fn,
        **options,
    )
