"""Montezuma's Revenge, first room, seen through the screen: the pixel detector's atoms.

The same places and rules as the RAM atoms of :mod:`sb3_prl.envs.montezuma`, read from
the RGB screen with the generic :class:`~sb3_prl.detectors.PixelDetector`. The screen
is drawn an emulator frame before the RAM is read: positions are led by a quarter of the
last step's motion, a death is the death sprite or a hat lost from the HUD, and what the
first frame of a death could not show is put right on the next (see
:meth:`MontezumaPixelAtoms._pixel_atoms`). The first emulator frame of the next step
shows exactly what the RAM read, so with it (the env of
:func:`~sb3_prl.envs.montezuma.make_montezuma_env` keeps it,
:mod:`sb3_prl.envs.ale_frames`) the sticky place is put right a step late, and a place
the last frame showed and the RAM never read does not stick (see
:meth:`MontezumaPixelAtoms._settle`).
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from sb3_prl.detectors import ColourObject, Landing, PixelDetector, PixelToRam
from sb3_prl.detectors.regions import Position
from sb3_prl.envs.ale_frames import FirstFrames, first_frames_of
from sb3_prl.envs.montezuma import RESPAWN_PLACE, ROPE_PLACE, MontezumaAtoms, place_regions

FALL_DROP = (6.0, 8.5)
FATAL_FALL_STEPS = 3
"""The screen's :data:`~sb3_prl.envs.montezuma.FATAL_FALL`: the player lower by FALL_DROP
(RAM units) on this many steps in a row. A fall drops 8 a step (2 a frame); a ladder 4; a
jump's arc 9 or 10 on its way down, which the RAM's counter does not count either. Three
such steps are about the 8 frames of falling from which a landing kills (two fired on
jumps off the rope that land safely on the right platform)."""

# Positions are bounding-box centres; calibrated on every frame of the stored path: the
# player's |error| against ram[42], ram[43] is at most 4 px in x and 3 px in y (the
# sprite's shape changes with its animation, and the screen shows the frame drawn just
# before the RAM was read).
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
_DOOR_OF_PLACE = {f"(at {door})": f"(door-open {door})" for door in ("left-door", "right-door")}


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


def count_fall(steps: int, last_y: float | None, at: Position | None) -> tuple[int, float | None]:
    """One frame more of the fall count: the steps in a row the player has dropped as in
    a fall (by :data:`FALL_DROP`), this one included, and the y to compare the next with.

    One count, kept twice: over each step's last frame, and over each step's first
    frame where the env keeps it (see :meth:`MontezumaPixelAtoms._settle`).
    """
    low, high = FALL_DROP
    drop = last_y - at[1] if at and last_y is not None else 0.0
    return (steps + 1 if low <= drop <= high else 0), (at[1] if at else None)


@dataclass
class ScreenMemory:
    """What the pixel path carries from one frame to the next (all of it in snapshots)."""

    lives: int = -1
    """The HUD's red pixels last frame (10 a hat), -1 before the first frame."""
    places_before: dict[str, str] = field(default_factory=dict)
    """The sticky places as they were before the previous frame was read."""
    player_y: float | None = None
    fall_steps: int = 0
    """Steps in a row the player has dropped as in a fall (see :func:`count_fall`)."""
    had_key: bool = False
    """The inventory showed the key last frame."""
    settled: str | None = None
    """The place the player was in when the RAM was last read, as the first frame of
    this step shows it (see :meth:`MontezumaPixelAtoms._settle`); None before one is seen."""
    settled_dying: bool = False
    """A death is under way on those first frames."""
    settled_lives: int = -1
    settled_y: float | None = None
    settled_falls: int = 0
    """Steps in a row the first frames showed the player drop as in a fall."""


class MontezumaPixelAtoms(MontezumaAtoms):
    """Room 1's atoms from the screen (OpenCV), ``ale.getScreenRGB()`` into a reused
    buffer: ~85 microseconds a step, the copy included.

    Beside the sticky places it remembers a :class:`ScreenMemory` (the hats, the fall so
    far, the key, the place the first frames settled), forgotten at a new episode and
    kept in snapshots, and it reads each step's first frame where the env keeps it.
    """

    detector: PixelDetector

    def __init__(self) -> None:
        super().__init__(make_pixel_detector())
        self._buffer = np.zeros((210, 160, 3), dtype=np.uint8)
        self._screen = ScreenMemory()
        self._first_frames: FirstFrames | None = None  # each step's first frame, if kept

    def _attach(self, env: gym.Env) -> None:
        super()._attach(env)
        self._first_frames = first_frames_of(env)

    def _new_episode(self) -> None:
        super()._new_episode()
        self._screen = ScreenMemory()

    def _read(self, ale: Any, last_seen: int) -> list[str]:
        ale.getScreenRGB(self._buffer)
        first = None if self._first_frames is None else self._first_frames.take(last_seen)
        return self._pixel_atoms(self._buffer, first)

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
        detector = self.detector
        places, memory = detector.places, self._screen
        lives = detector.count(frame, "lives")
        lost_life = memory.lives >= 0 and lives < memory.lives
        memory.lives = lives
        before = places.get_state()
        atoms = detector.atoms(frame)
        player = detector.positions.get("player")
        memory.fall_steps, memory.player_y = count_fall(memory.fall_steps, memory.player_y, player)
        falling = memory.fall_steps >= FATAL_FALL_STEPS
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
        # A respawn seen between rectangles (already on the ladder) is the respawn place.
        if self._respawned(dead) and (player is None or places.region_of("player", player) is None):
            places.place_of("player", RESPAWN_PLACE)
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
        detector, memory = self.detector, self._screen
        found = detector.find(first)
        at = found.get("player")
        lives = detector.count(first, "lives")
        lost_life = memory.settled_lives >= 0 and lives < memory.settled_lives
        memory.settled_lives = lives
        memory.settled_falls, memory.settled_y = count_fall(
            memory.settled_falls, memory.settled_y, at
        )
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

    def get_state(self) -> dict[str, Any]:
        """The shared state (see :meth:`MontezumaAtoms.get_state`) and the screen's
        memory: the hats last seen and the fall so far matter mid-death."""
        return {**super().get_state(), "screen": asdict(self._screen)}

    def set_state(self, state: dict[str, Any]) -> None:
        super().set_state(state)
        self._screen = ScreenMemory(**copy.deepcopy(state["screen"]))
        if self._first_frames is not None:
            # A frame kept before the restore is refused by its number; keep the next one.
            self._first_frames.take(self._frame)
