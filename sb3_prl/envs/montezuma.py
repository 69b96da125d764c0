"""Montezuma's Revenge, first room: the ALE env, the place map and its atoms.

The symbolic layer is pddl_domains/montezuma: places are rectangles in the game's RAM
coordinates (x = ram[42] grows rightwards, y = ram[43] grows upwards; the start
platform is y 235, the lower floor y 148). Everything here is a table for the generic
detectors in :mod:`sb3_prl.detectors`; the numbers were read off ale-py 0.12 by
replaying tests/data/montezuma_path.json (a 400-point path) and a few hand-played moves.

The player's place is sticky (it changes only when another place is reached) and is
held while the player dies: a fall that ends on the lower floor must not count as
reaching it. During the death animation the atom ``(dead)`` replaces ``(alive)``, so the
wrapper sees a life loss as a deviation, and the planner's ``respawn`` action takes the
player back to the start platform with whatever it held, as the game does. The first
living frame after a death is set to :data:`RESPAWN_PLACE` outright: the game puts the
player there, but with DOWN held it is already on the ladder below the platform (RAM
(77, 225)) when first seen, outside every rectangle, where a sticky place would keep the
place of the death for the whole climb down. A fall long enough to kill reaches no place
either (but the rope, caught in mid-air): its last frame in the air can be in the
rectangle of the floor it is about to die on.

The pixel detector sees the same through the screen, which is drawn an emulator frame
before the RAM is read: positions are led by a quarter of the last step's motion, a death
is the death sprite or a hat lost from the HUD, and what the first frame of a death could
not show is put right on the next (see :meth:`MontezumaAtoms._pixel_atoms`). The first
emulator frame of the next step shows exactly what the RAM read, so with it (the env of
:func:`make_montezuma_env` keeps it, :mod:`sb3_prl.envs.ale_frames`) the sticky place is
put right a step late, and a place the last frame showed and the RAM never read does not
stick (see :meth:`MontezumaAtoms._settle`).
"""

from __future__ import annotations

import copy
import math
import operator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import DtypeObservation

from sb3_prl.detectors import (
    ColourObject,
    Flag,
    Landing,
    PixelDetector,
    PixelToRam,
    RamDetector,
    Region,
)
from sb3_prl.detectors.regions import Position, Rect
from sb3_prl.envs.ale_frames import FirstFrames, FrameSkip, first_frames_of

ENV_ID = "ALE/MontezumaRevenge-v5"

RAM_BYTES: dict[str, int] = {
    "room": 3,
    "player_status": 30,  # the player's sprite: standing, running, ladder, rope, air, death
    "player_x": 42,
    "player_y": 43,
    "skull_x": 47,
    "dying": 55,  # counts down from 12 during the death animation
    "lives": 58,
    "inventory": 65,  # bit 0x02: the key
    "objects": 66,  # objects still in room 1: 0x01 key, 0x04 right door, 0x08 left door
    "falling": 88,  # frames of falling so far: 0 on the ground, a ladder, the rope, a jump's arc
}
"""Bytes of the 128-byte RAM that room 1 needs (checked by replaying a 400-point path)."""

ALIVE_STATUSES = frozenset({0x00, 0x2A, 0x3E, 0x52, 0x7B, 0x90, 0xA5})
"""ram[30] while alive: stand, run, ladder (2 frames), rope (2 frames), in the air.
Seen dying: 0xBA/0xC9 (fall), 0xC8/0xDD (skull); any other value holds the place too."""

FATAL_FALL = 8
"""ram[88] from which a landing kills: counted over random play, every landing on a floor
after 8 or more frames of falling was a death and none after 7 or fewer was (a rope
caught after 28 frames is not a landing). Such a fall passes through a floor's rectangle
(y 195, the frame before it lands at 192) and must not count as reaching it."""

FALL_DROP = (6.0, 8.5)
FATAL_FALL_STEPS = 3
"""The screen's :data:`FATAL_FALL`: the player lower by FALL_DROP (RAM units) on this many
steps in a row. A fall drops 8 a step (2 a frame); a ladder 4; a jump's arc 9 or 10 on its
way down, which the RAM's counter does not count either. Three such steps are about the
8 frames of falling from which a landing kills (two fired on jumps off the rope that
land safely on the right platform)."""

SCREEN_RAM_BOUNDS: Rect = (0, 108, 159, 255)
"""The screen in RAM coordinates (y = 316 - pixel row): where a place can be."""

PLACES: dict[str, Rect] = {
    # Each floor's rectangles span its y from 1 below to 2 above (235, 192, 148): a place
    # is where the player stands. The RAM and the screen, a frame apart, must agree on it,
    # so the middle ladder's rungs next to its floors (197, 233), a fall's first frames
    # (190, 188) and a jump's last (195, 196) are left out. Checked by
    # benchmarks/investigations/montezuma_detector_agreement.py (random play, deaths and respawns).
    # The top floor. Start platform: walkable x 65..89; jump right from x 77 to catch the
    # rope, from x 81 to land on the right ledge (x 100), from x 65..69 onto the left
    # ledge (x 43..47; from x 73 or 77 the jump falls short, into the gap).
    "start-platform": (60, 234, 94, 237),
    # The ledges beyond the gaps, up to their doors: the left one ends at x 50, a jump's
    # arc over either gap never passes y 234..237.
    "left-ledge": (37, 234, 51, 237),
    "right-ledge": (99, 234, 119, 237),
    # The doors block the player at x 24 and x 130 until it holds the key.
    "left-door": (18, 234, 36, 237),
    "right-door": (120, 234, 140, 237),
    # The conveyor level, y 192: the middle ladder (x 77) lands between two conveyors.
    "left-conveyor": (52, 191, 69, 194),
    "middle-ladder-bottom": (70, 191, 84, 194),
    "right-conveyor": (85, 191, 102, 194),
    # Hanging on the rope: x 109, y 171..212. Narrow, so that a jump or fall past the
    # rope (x 104, 114) is not a catch: the rope is the one place reached in mid-fall.
    "rope": (106, 168, 112, 214),
    # The platforms either side at y 192, each with a ladder down (x 133, x 21). The key
    # hangs above the left one: take-key is a jump from it (the key is touched at about
    # (9..19, 195..209)) that lands back on it, so no rectangle covers the air above it
    # and the player stays at left-ladder-top throughout the jump.
    "right-ladder-top": (118, 191, 152, 194),
    "left-ladder-top": (4, 191, 40, 194),
    # The lower floor, y 148. The skull's sprite sweeps x 55..112 (in the player's x):
    # lower-right-floor is where a jump off the right ladder lands (x 111), beside the
    # skull's turning point; lower-left-floor is "left of the skull", out of its reach.
    "right-ladder-bottom": (126, 147, 142, 150),
    "lower-right-floor": (110, 147, 125, 150),
    "lower-left-floor": (29, 147, 47, 150),
    "left-ladder-bottom": (10, 147, 28, 150),
}
"""Place -> (x0, y0, x1, y1) in RAM coordinates, inclusive. Gaps between rectangles are
deliberate: a place is reached on arrival, not while passing its edge in mid-air."""

RESPAWN_PLACE = "(at start-platform)"
"""Where room 1 puts the player back after a lost life (the domain's ``respawn`` too)."""
ROPE_PLACE = "(at rope)"
"""The one place a fall may reach: the rope is caught in mid-air."""

KEY_AND_DOOR_FLAGS: dict[str, Flag] = {
    "(has-key)": Flag(RAM_BYTES["inventory"], 0x02, True),
    "(key-available)": Flag(RAM_BYTES["objects"], 0x01, True),
    "(door-open left-door)": Flag(RAM_BYTES["objects"], 0x08, False),
    "(door-open right-door)": Flag(RAM_BYTES["objects"], 0x04, False),
}

# Pixel detector. Positions are bounding-box centres; calibrated on every frame of the
# stored path: the player's |error| against ram[42], ram[43] is at most 4 px in x and
# 3 px in y (the sprite's shape changes with its animation, and the screen shows the
# frame drawn just before the RAM was read).
PLAYER_PIXELS = PixelToRam(x_scale=1.0, x_offset=-2.5, y_scale=-1.0, y_offset=316.5)
SKULL_PIXELS = PixelToRam(x_scale=1.0, x_offset=-35.5, y_scale=-1.0, y_offset=316.5)
"""The skull's x in ram[47]'s own frame (its sprite starts at pixel column ram[47] + 32)."""
RISE_THROUGH: dict[str, float] = {
    "(at right-ladder-top)": 16.0,
    "(at left-ladder-top)": 16.0,
}
"""The floors a climb reaches even where the screen never shows the player on them, and
the most it rises in that step: off the side ladders' tops the RAM reads the floor (y
192) for one step before a jump or a step off (the screen: y 185.5, then 198, 12.5
higher); a respawn moves the player 44 or more. Not the start platform: off the middle
ladder the RAM itself goes from y 231 to 241 in one step and never reads the platform
(counted over random play), so the screen must not either."""
FALL_ONTO: dict[str, Landing] = {
    "(at right-ladder-top)": Landing(16.0, ((122.0, 129.5), (137.5, 148.0))),
    "(at left-ladder-top)": Landing(16.0, ((8.0, 17.5), (25.5, 36.0))),
}
"""The same floors for a jump that lands on one and goes straight on down its ladder:
the RAM reads the floor for one step (y 194 at x 128, from the rope), the screen shows
the player 3 units above it, then 11 below (a crossing at x 128.9). Only where the
floor is solid: over random play (seeds 0-4, 20k steps each) every path that crossed a
side ladder's top between two frames did so at x 129.8-136.5 (a fall into the right
ladder's hole: the RAM goes from y 195 to 181 and never reads the floor) or within 4
units of a floor's end, or past it (a fall off it), and none in these spans. The margin
is thin: the crossing, estimated at the floor's middle height from two positions a step
apart, was x 128.9 for the landing and 129.8 for the nearest fall into the hole (136.5
on its other side). Both holes end 3.5 units left and 4.5 right of their ladder (x 133,
x 21), the spans 4 units inside the floors' ends; no landing on the left ladder's top
has been recorded."""
KEY_YELLOW = (232, 204, 99)  # the key, the doors, the rope and the key in the inventory
PLAYER_RED = (200, 72, 72)  # the player's sprite and the hats of the lives in the HUD
PIXEL_OBJECTS: dict[str, ColourObject] = {
    # Below the HUD (whose hats share the player's red).
    "player": ColourObject(PLAYER_RED, window=(0, 40, 159, 195), to_ram=PLAYER_PIXELS),
    # Counted over random play: the living sprite has 52..56 red pixels in every pose,
    # the fall's death sprite 32, the skull's (the player dissolving into dots) 13..15.
    "death-sprite": ColourObject(
        PLAYER_RED, within="player", margin=0, max_pixels=44, to_ram=PLAYER_PIXELS
    ),
    # One hat per life left, 10 red pixels each (to_ram unused: only counted).
    "lives": ColourObject(PLAYER_RED, window=(50, 10, 110, 24)),
    "skull": ColourObject((236, 236, 236), window=(0, 150, 159, 185), to_ram=SKULL_PIXELS),
    "key": ColourObject(KEY_YELLOW, window=(0, 95, 40, 125), to_ram=PLAYER_PIXELS),
    "inventory-key": ColourObject(KEY_YELLOW, window=(50, 25, 110, 45), to_ram=PLAYER_PIXELS),
    "left-door": ColourObject(KEY_YELLOW, window=(16, 50, 28, 92), min_pixels=8),
    "right-door": ColourObject(KEY_YELLOW, window=(132, 50, 144, 92), min_pixels=8),
}
PIXEL_PRESENCE: dict[str, tuple[str, bool]] = {
    "(has-key)": ("inventory-key", True),
    "(key-available)": ("key", True),
    "(door-open left-door)": ("left-door", False),
    "(door-open right-door)": ("right-door", False),
    "(dead)": ("death-sprite", True),
    "(alive)": ("death-sprite", False),
}


def place_regions(require: dict[str, frozenset[int]]) -> list[Region]:
    """The :data:`PLACES` table as ``(at place)`` regions over the player."""
    return [Region(f"(at {place})", rect, "player", require) for place, rect in PLACES.items()]


def make_ram_detector() -> RamDetector:
    """Room 1 from RAM: places count only in room 1, while the player is alive and, but
    for the rope (caught in mid-fall), not while falling to its death."""
    alive = {
        "room": frozenset({1}),
        "dying": frozenset({0}),
        "player_status": ALIVE_STATUSES,
    }
    survivable = {**alive, "falling": frozenset(range(FATAL_FALL))}
    regions = [
        Region(
            region.atom,
            region.rect,
            region.obj,
            alive if region.atom == ROPE_PLACE else survivable,
        )
        for region in place_regions(alive)
    ]
    return RamDetector(
        RAM_BYTES,
        objects={"player": ("player_x", "player_y")},
        regions=regions,
        flags=KEY_AND_DOOR_FLAGS,
        bounds=SCREEN_RAM_BOUNDS,
    )


def make_pixel_detector() -> PixelDetector:
    """Room 1 from the RGB screen, in the RAM detector's coordinates."""
    return PixelDetector(
        PIXEL_OBJECTS,
        regions=place_regions({"death-sprite": frozenset({0})}),
        presence=PIXEL_PRESENCE,
        lead=0.25,  # frameskip 4: see PixelDetector
        walk_lead=1.0,  # the player walks 1 unit a frame (4 a step)
        rise_through=RISE_THROUGH,
        fall_onto=FALL_ONTO,
    )


_ROOM, _DYING, _STATUS = RAM_BYTES["room"], RAM_BYTES["dying"], RAM_BYTES["player_status"]


@dataclass
class ScreenMemory:
    """What the pixel path carries from one frame to the next (all of it in snapshots)."""

    lives: int = -1
    """The HUD's red pixels last frame (10 a hat), -1 before the first frame."""
    places_before: dict[str, str] = field(default_factory=dict)
    """The sticky places as they were before the previous frame was read."""
    player_y: float | None = None
    fall_steps: int = 0
    """Steps in a row the player has dropped as in a fall (see :data:`FALL_DROP`)."""
    had_key: bool = False
    """The inventory showed the key last frame."""
    settled: str | None = None
    """The place the player was in when the RAM was last read, as the first frame of
    this step shows it (see :meth:`MontezumaAtoms._settle`); None before one is seen."""
    settled_dying: bool = False
    """A death is under way on those first frames."""
    settled_lives: int = -1
    settled_y: float | None = None
    settled_falls: int = 0
    """Steps in a row the first frames showed the player drop as in a fall."""


class MontezumaAtoms:
    """``atoms(env, obs, info)`` for room 1, whatever the observation is.

    It reads the emulator directly (``ale.getRAM()`` or ``ale.getScreenRGB()`` into a
    reused buffer), so it works under any observation wrapper and costs a few
    microseconds a step with the RAM detector (~85 with pixels, the screen's copy
    included). The sticky places are forgotten when the emulator starts a new episode.

    The sticky places are state, so give every env its own instance (as
    :func:`montezuma_atoms` and :func:`make_montezuma_env` do).

    :param detector: ``"ram"`` (exact, fast) or ``"pixels"`` (OpenCV on the screen).
    """

    def __init__(self, detector: Literal["ram", "pixels"] = "ram") -> None:
        if detector == "ram":
            self.detector: RamDetector | PixelDetector = make_ram_detector()
            self._buffer = np.zeros(128, dtype=np.uint8)
        elif detector == "pixels":
            self.detector = make_pixel_detector()
            self._buffer = np.zeros((210, 160, 3), dtype=np.uint8)
        else:
            raise ValueError(f"detector must be 'ram' or 'pixels', got {detector!r}")
        self.kind = detector
        self._env: gym.Env | None = None
        self._ale: Any = None
        self._frame = -1
        self._dying = False  # seen dead last call: the next living frame is a respawn
        self._screen = ScreenMemory()
        self._first_frames: FirstFrames | None = None  # each step's first frame, if kept

    def __call__(self, env: gym.Env, obs: Any = None, info: Any = None) -> list[str]:
        if env is not self._env:  # env.unwrapped walks the wrapper chain: do it once
            self._env, self._ale = env, env.unwrapped.ale  # type: ignore[attr-defined]
            self._first_frames = first_frames_of(env) if self.kind == "pixels" else None
            self._frame = -1
        ale = self._ale
        frame = ale.getEpisodeFrameNumber()
        last_seen = self._frame
        if frame < self._frame or self._frame < 0:
            self.detector.reset()
            self._dying = False
            self._screen = ScreenMemory()
            last_seen = frame  # a new episode: no first frame of it is settled yet
        self._frame = frame
        buffer = self._buffer
        if self.kind == "ram":
            ale.getRAM(buffer)
            # No single bit tells death apart (the last animation frame has dying == 0),
            # hence code rather than a Flag: the dying counter or a non-living sprite.
            dead = buffer[_DYING] != 0 or int(buffer[_STATUS]) not in ALIVE_STATUSES
            if dead:
                self._dying = True
            elif self._dying:
                self._respawned(int(buffer[_ROOM]))
            atoms = self.detector.atoms(buffer)
            atoms.append("(dead)" if dead else "(alive)")
            return _with_any_door(atoms)
        ale.getScreenRGB(buffer)
        first = None if self._first_frames is None else self._first_frames.take(last_seen)
        return _with_any_door(self._pixel_atoms(buffer, first))

    def _pixel_atoms(self, frame: np.ndarray, first: np.ndarray | None = None) -> list[str]:
        """The pixel detector's atoms, with what a single frame cannot show put right.

        A death shows as the death sprite (see :data:`PIXEL_OBJECTS`), but its first frame
        often still shows the living player: the HUD loses a hat on that frame (it is
        drawn from the new RAM), so a lost hat is a death too. When the death began on
        the very last emulator frame both cues come a step late, after a frame that
        showed the fatal landing as reaching a place; so the place a death is first seen
        with is the one held before the previous frame. And a fall long enough to kill
        (:data:`FATAL_FALL_STEPS`) reaches no place but the rope: where it meets a floor
        it lands, dead, as the RAM's counter says. With ``first``, the first frame of
        this step (:class:`~sb3_prl.envs.ale_frames.FirstFrames`), the sticky place is
        also put right one step late, see :meth:`_settle`.
        """
        detector: PixelDetector = self.detector  # type: ignore[assignment]
        places, memory = detector.places, self._screen
        lives = detector.count(frame, "lives")
        lost_life = memory.lives >= 0 and lives < memory.lives
        memory.lives = lives
        before = places.get_state()
        atoms = detector.atoms(frame)
        player = detector.positions.get("player")
        falling = self._fell(player)
        dead = lost_life or "(dead)" in atoms
        landed = False
        if dead and not self._dying:
            places.set_state(memory.places_before)
        elif falling and not dead:
            reached = places.get_state()
            if reached != before and reached.get("player") != ROPE_PLACE:
                places.set_state(before)
                landed = True
        memory.places_before = before
        if dead:
            self._dying = True
        elif self._dying:
            self._dying = False
            if player is None or places.region_of("player", player) is None:
                places.place_of("player", RESPAWN_PLACE)  # as _respawned, seen on the screen
        shown_dead = dead or landed
        if first is not None:
            self._settle(first, player, shown_dead)
        place = places.get_state()
        atoms = [
            *place.values(),
            *(
                "(dead)" if shown_dead and atom == "(alive)" else atom
                for atom in atoms
                if not atom.startswith("(at ")
            ),
        ]
        # The screen that first shows the key in the inventory still shows it in the room
        # (the HUD is drawn from the new RAM, the room from the old). There is one key:
        # held, it is not available, so take-key's effects show together, as from RAM.
        if "(has-key)" in atoms and "(key-available)" in atoms:
            atoms.remove("(key-available)")
        # Likewise the screen that first shows the key gone from the inventory still draws
        # the door it opened. The key leaves the inventory only through a door, so the
        # door the player stands at is open, as the RAM already says.
        had_key, memory.had_key = memory.had_key, "(has-key)" in atoms
        door = _DOOR_OF_PLACE.get(place.get("player", ""))
        if had_key and not memory.had_key and door is not None and door not in atoms:
            atoms.append(door)
        return atoms

    def _settle(self, first: np.ndarray, player: Position | None, shown_dead: bool) -> None:
        """Put the sticky place right with the first frame of this step.

        That frame shows the state that the RAM had when the last step ended, exactly
        (the screen is drawn before the frame's update), so the place it shows is the
        one the RAM read then, a step late. The last frame, a frame before the RAM of
        this step, can show a place the RAM never reads: a take-off seen still standing
        on the next rectangle, a fall past a floor's end, a landing that snaps onto a
        ladder. The player is then in the air, and the sticky place, wrong, would last
        until the next landing (most of the random-play disagreements lay in such runs).
        So while this frame's player is in no region, its place is the settled one.

        The settled place follows the RAM detector's rules on those first frames: no
        place while a death is shown (the death sprite, or a hat lost from the HUD) or
        this step's atoms show one, the respawn place after a death, and no floor at
        the end of a fall long enough to kill. Their positions, estimated from the
        sprite as RAM ones plus 0 or 0.5 in x and minus 0 or 0.5 in y, are rounded
        back to the RAM's whole units.
        """
        detector: PixelDetector = self.detector  # type: ignore[assignment]
        memory = self._screen
        found = detector.find(first)
        at = found.get("player")
        lives = detector.count(first, "lives")
        lost_life = memory.settled_lives >= 0 and lives < memory.settled_lives
        memory.settled_lives = lives
        low, high = FALL_DROP
        drop = memory.settled_y - at[1] if at and memory.settled_y is not None else 0.0
        memory.settled_falls = memory.settled_falls + 1 if low <= drop <= high else 0
        memory.settled_y = at[1] if at else None
        if lost_life or found.get("death-sprite") is not None:
            memory.settled_dying = True
        elif at is not None and not shown_dead:
            if memory.settled_dying:
                memory.settled_dying, memory.settled = False, RESPAWN_PLACE
            region = detector.places.region_of("player", (math.floor(at[0]), math.ceil(at[1])))
            if region is not None and (
                region == ROPE_PLACE or memory.settled_falls < FATAL_FALL_STEPS
            ):
                memory.settled = region
        held = player is None or detector.places.region_of("player", player) is None
        if held and memory.settled is not None and not memory.settled_dying:
            detector.places.place_of("player", memory.settled)

    def _fell(self, player: tuple[float, float] | None) -> bool:
        """Count the steps in a row the player dropped as in a fall: is it fatal yet?"""
        memory = self._screen
        low, high = FALL_DROP
        drop = memory.player_y - player[1] if player and memory.player_y is not None else 0.0
        memory.fall_steps = memory.fall_steps + 1 if low <= drop <= high else 0
        memory.player_y = player[1] if player else None
        return memory.fall_steps >= FATAL_FALL_STEPS

    def _respawned(self, room: int) -> None:
        """The first living frame after a death: the player is back at the respawn place.

        Set before the regions are read, so that a respawn seen on a rectangle agrees,
        and one seen between rectangles (already on the ladder) does not keep the place
        of the death. Only room 1 has the start platform; elsewhere the place is kept.
        """
        self._dying = False
        if room == 1:
            self.detector.places.place_of("player", RESPAWN_PLACE)

    def get_state(self) -> dict[str, Any]:
        """Everything the atoms remember, for a snapshot: the detector's sticky places
        (and its last positions), the frame seen last, whether a death is under way and
        the pixel path's memory.

        An emulator restore rewinds the frame counter, which on its own would look like
        a new episode and wipe the places; restoring this after the emulator keeps them.
        A snapshot taken mid-death must also know it, or the respawn would go unseen.
        """
        return {
            "detector": self.detector.get_state(),
            "frame": self._frame,
            "dying": self._dying,
            "screen": asdict(self._screen),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        self.detector.set_state(state["detector"])
        self._frame = int(state["frame"])
        self._dying = bool(state["dying"])
        self._screen = ScreenMemory(**copy.deepcopy(state["screen"]))
        if self._first_frames is not None:
            # A frame kept before the restore is refused by its number; keep the next one.
            self._first_frames.take(self._frame)


_DOOR_OF_PLACE = {f"(at {door})": f"(door-open {door})" for door in ("left-door", "right-door")}


def _with_any_door(atoms: list[str]) -> list[str]:
    """Add ``(a-door-open)``, the goal, when either door is open."""
    if "(door-open left-door)" in atoms or "(door-open right-door)" in atoms:
        atoms.append("(a-door-open)")
    return atoms


def _keeps_first_frames(detector: str, ale_kwargs: dict[str, Any]) -> bool:
    """By default the pixel detector's env keeps each step's first frame, where it can:
    a random frameskip (ALE's ``(low, high)``) has no fixed first frame, and keeps the
    detector's earlier reading of the last frame alone."""
    if detector != "pixels":
        return False
    try:
        operator.index(ale_kwargs.get("frameskip", 4))
    except TypeError:
        return False
    return True


def montezuma_atoms(detector: Literal["ram", "pixels"] = "ram") -> MontezumaAtoms:
    """The atoms function of room 1 for :class:`~sb3_prl.core.wrapper.PlannerGuidedWrapper`."""
    return MontezumaAtoms(detector)


def _import_ale() -> Any:
    try:
        import ale_py
    except ImportError as error:  # pragma: no cover - depends on the install
        raise ImportError(
            "Montezuma's Revenge needs the Arcade Learning Environment: "
            'pip install ".[atari]" (from a checkout of sb3-prl)'
        ) from error
    gym.register_envs(ale_py)
    return ale_py


def make_montezuma_base_env(
    obs: Literal["ram", "pixels"] = "ram",
    *,
    noop_max: int = 30,
    scale_ram: bool = False,
    terminal_on_life_loss: bool = False,
    first_frames: bool = False,
    **ale_kwargs: Any,
) -> gym.Env:
    """Create the plain ALE game, before any planner guidance.

    :param obs: ``"ram"``: the 128 RAM bytes of ``ALE/MontezumaRevenge-v5`` with its
        defaults (frameskip 4, sticky actions 0.25). ``"pixels"``: the standard Atari
        preprocessing, 84x84 greyscale, max-pooled frame skip, 4 frames stacked.
    :param noop_max: random no-ops at reset (pixels only; gymnasium's default).
    :param scale_ram: divide the RAM bytes by 255 (float32 in [0, 1]) for an MLP.
    :param terminal_on_life_loss: end the episode at every lost life (the Atari
        convention of gymnasium's AtariPreprocessing and SB3's EpisodicLifeEnv). Off by
        default: under PRL a lost life already ends the controller episode (the
        ``(dead)`` atom), and a game keeps its five lives.
    :param first_frames: keep each step's first emulator frame for the pixel detector
        (:mod:`sb3_prl.envs.ale_frames`): the emulator runs one frame at a time, the same
        game as ALE's own frame skip, about 20% fewer env steps/s with the pixel
        detector (benchmarks/speed/bench_montezuma_atoms.py). Needs a fixed frameskip.
    :param ale_kwargs: passed to ``gymnasium.make`` (``repeat_action_probability``,
        ``frameskip``, ``max_num_frames_per_episode``, ...). With pixels, ``frameskip``
        goes to the preprocessing, which needs the emulator itself to skip none; with
        ``first_frames`` on RAM, to :class:`~sb3_prl.envs.ale_frames.FrameSkip`.
    """
    _import_ale()
    if obs == "ram":
        if first_frames:
            skip = ale_kwargs.pop("frameskip", 4)
            try:
                skip = operator.index(skip)
            except TypeError:
                raise ValueError(
                    f"first_frames needs a fixed frameskip (a whole number), got {skip!r}"
                ) from None
            env = gym.make(ENV_ID, obs_type="ram", frameskip=1, **ale_kwargs)
            env = FrameSkip(FirstFrames(env), skip)
        else:
            env = gym.make(ENV_ID, obs_type="ram", **ale_kwargs)
        if scale_ram:  # float32 in [0, 1] for an MLP; the detectors read the emulator
            from gymnasium.wrappers import RescaleObservation

            env = RescaleObservation(
                DtypeObservation(env, np.float32), np.float32(0.0), np.float32(1.0)
            )
        if terminal_on_life_loss:
            from stable_baselines3.common.atari_wrappers import EpisodicLifeEnv

            env = EpisodicLifeEnv(env)
        return env
    if obs == "pixels":
        from gymnasium.wrappers import AtariPreprocessing, FrameStackObservation

        frame_skip = ale_kwargs.pop("frameskip", 4)
        env = gym.make(ENV_ID, obs_type="rgb", frameskip=1, **ale_kwargs)
        if first_frames:  # under the preprocessing's own frame skip
            env = FirstFrames(env)
        env = AtariPreprocessing(
            env,
            noop_max=noop_max,
            frame_skip=frame_skip,
            screen_size=84,
            terminal_on_life_loss=terminal_on_life_loss,
        )
        return FrameStackObservation(env, 4)
    raise ValueError(f"obs must be 'ram' or 'pixels', got {obs!r}")


ALE_KWARGS = frozenset(
    {
        "repeat_action_probability",
        "frameskip",
        "max_num_frames_per_episode",
        "mode",
        "difficulty",
        "full_action_space",
        "noop_max",
        "terminal_on_life_loss",
    }
)
"""Keywords of the game itself (ALE's, and the base env's own) that the PRL factory forwards."""


def make_montezuma_env(
    obs: Literal["ram", "pixels"] = "ram",
    detector: Literal["ram", "pixels"] = "ram",
    *,
    planner: str = "pyperplan",
    render_mode: str | None = None,
    ale_kwargs: dict[str, Any] | None = None,
    scale_ram: bool = False,
    monitor: bool = True,
    monitor_file: str | None = None,
    domain: str | Path | None = None,
    problem: str | Path | None = None,
    first_frames: bool | None = None,
    **options: Any,
) -> gym.Env:
    """Room 1 under PRL: the base env (in SB3's Monitor) in a PlannerGuidedWrapper.

    :param scale_ram: divide the RAM bytes by 255 (float32 in [0, 1]) for an MLP; the
        detector reads the emulator itself, so it is unaffected.
    :param monitor_file: where SB3's Monitor writes the game episodes' CSV.
    :param domain: the PDDL domain (default: the bundled one); likewise ``problem``.
    :param first_frames: keep each step's first frame (see
        :func:`make_montezuma_base_env`); default: with the pixel detector, which uses it
        (unless the frameskip is random).
        Set it with the RAM detector to read the pixel atoms beside it on the same game.
    :param options: ALE's own keywords (:data:`ALE_KWARGS`, as ``gym.make("ALE/...")``
        takes them: ``repeat_action_probability``, ``frameskip``, ...) go to the game,
        like ``ale_kwargs``; the rest to :class:`~sb3_prl.core.wrapper.PlannerGuidedWrapper`.
        An unknown keyword is refused with the list of accepted ones.
    """
    import inspect

    from sb3_prl.core.wrapper import PlannerGuidedWrapper
    from sb3_prl.planning.domains import domain_files

    ale_kwargs = {**(ale_kwargs or {}), **{k: options.pop(k) for k in ALE_KWARGS & options.keys()}}
    accepted = set(inspect.signature(PlannerGuidedWrapper.__init__).parameters) - {
        "self",
        "env",
        "domain",
        "problem",
        "atoms",
        "planner",
    }
    unknown = sorted(options.keys() - accepted)
    if unknown:
        raise TypeError(
            f"make_montezuma_env() got unexpected keyword arguments {unknown}; accepted: "
            f"the game's {sorted(ALE_KWARGS)}, its own (obs, detector, planner, render_mode, "
            "ale_kwargs, scale_ram, monitor, monitor_file, domain, problem, first_frames) "
            f"and the PRL wrapper's {sorted(accepted)}"
        )
    if first_frames is None:
        first_frames = _keeps_first_frames(detector, ale_kwargs)
    env = make_montezuma_base_env(
        obs, render_mode=render_mode, scale_ram=scale_ram, first_frames=first_frames, **ale_kwargs
    )
    if monitor:
        from stable_baselines3.common.monitor import Monitor

        env = Monitor(env, monitor_file)
    bundled_domain, bundled_problem = domain_files("montezuma")
    return PlannerGuidedWrapper(
        env,
        domain or bundled_domain,
        problem or bundled_problem,
        atoms=montezuma_atoms(detector),
        planner=planner,
        **options,
    )
