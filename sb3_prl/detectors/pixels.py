"""Atoms from an RGB frame, configured by a table of coloured objects: no game code here.

Atari sprites are drawn from a fixed palette, so a colour mask (``cv2.inRange``) inside
a small search window finds an object reliably, and the bounding box of the mask gives
its position. Positions are converted to the game's RAM coordinates (an affine map per
object, calibrated by the game module), so the regions of a RAM table apply unchanged
and both detectors can be checked against each other frame by frame.

Pixels are the detector to use when no RAM is available (another emulator, a real
screen) or to show that the symbolic layer does not depend on privileged state.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from sb3_prl.detectors.regions import PlaceTracker, Position, Rect, Region

RGB = tuple[int, int, int]
ATARI_FRAME = (210, 160, 3)


@dataclass(frozen=True)
class PixelToRam:
    """Affine map from a pixel (col, row) to RAM coordinates.

    ``x = x_scale * col + x_offset`` and ``y = y_scale * row + y_offset``; Atari games
    usually count y upwards, hence a ``y_scale`` of -1.
    """

    x_scale: float = 1.0
    x_offset: float = 0.0
    y_scale: float = 1.0
    y_offset: float = 0.0

    def __call__(self, col: float, row: float) -> Position:
        return self.x_scale * col + self.x_offset, self.y_scale * row + self.y_offset

    def bounds(self, frame_shape: tuple[int, ...]) -> Rect:
        """The screen's extent in RAM coordinates: where a region can possibly be."""
        xa, ya = self(0, 0)
        xb, yb = self(frame_shape[1] - 1, frame_shape[0] - 1)
        return (min(xa, xb), min(ya, yb), max(xa, xb), max(ya, yb))  # type: ignore[return-value]


@dataclass(frozen=True)
class ColourObject:
    """An object found as the pixels with a colour in ``lower..upper`` (RGB, inclusive).

    :param window: (col0, row0, col1, row1) in pixels, inclusive: where to look. Small
        windows are both faster and immune to the same colour elsewhere (the HUD).
    :param min_pixels: fewer matching pixels than this means "not seen".
    :param max_pixels: more matching pixels than this means "not seen": with ``within``
        the same colour as the object it looks in, a sparse version of a sprite (a death
        animation that dissolves it) is told from the whole one by its pixel count.
    :param to_ram: calibration from the pixel bounding-box centre to RAM coordinates.
    :param within: instead of a fixed window, look only around an object listed earlier
        (its bounding box grown by ``margin`` pixels): a detail of a sprite, such as a
        death animation, costs a few pixels instead of a second full-screen mask.
    """

    lower: RGB
    upper: RGB | None = None
    window: Rect | None = None
    min_pixels: int = 1
    max_pixels: int | None = None
    to_ram: PixelToRam = field(default_factory=PixelToRam)
    within: str | None = None
    margin: int = 2


@dataclass(frozen=True)
class Landing:
    """Where a fall through a floor's rectangle between two frames lands on it.

    :param max_drop: the most (RAM units) the object may fall between the two positions
        found and still have landed: a faster fall went on through.
    :param spans: the x ranges (inclusive, RAM units) where the floor is solid. Where
        the path crosses the floor outside every span (past its ends, into a ladder's
        hole) it fell on through, and no place is reached.
    """

    max_drop: float
    spans: tuple[tuple[float, float], ...]

    def __post_init__(self) -> None:
        spans_ok = bool(self.spans) and all(
            isinstance(span, tuple) and len(span) == 2 and span[0] <= span[1] for span in self.spans
        )
        if not (self.max_drop > 0 and math.isfinite(self.max_drop)) or not spans_ok:
            raise ValueError(
                f"a Landing needs a finite max_drop > 0 and spans of (x0, x1) with "
                f"x0 <= x1, got max_drop={self.max_drop!r}, spans={self.spans!r}"
            )

    def lands(self, x: float, drop: float) -> bool:
        return drop <= self.max_drop and any(a <= x <= b for a, b in self.spans)


class PixelDetector:
    """Map an RGB frame to object positions (RAM coordinates) and atoms.

    :param objects: object name -> :class:`ColourObject`.
    :param regions: place regions over those objects, in RAM coordinates. A region's
        ``require`` may name objects: value 1 while the object is seen, 0 while it is not
        (e.g. no place is reached while a death sprite is on screen).
    :param presence: atom -> (object name, True if the atom holds when the object is seen,
        False if it holds when the object is absent), e.g. an opened door is a door
        that is no longer drawn.
    :param frame_shape: (height, width, 3) of the frames to expect.
    :param sticky: places stay the last known while the object is in no region.
    :param lead: move each position found ahead by this fraction of its change since the
        previous frame (0: off). An emulator draws a frame before it moves its objects, so
        a screen read with the RAM shows them one emulator frame late: at frameskip 4,
        a quarter of each agent step's motion, hence 0.25 there. A position found in a
        region is never led out of every region (first the other axis is kept, then
        both): a landing or a stop ends a motion that the last step cannot show.
    :param max_lead_step: a change larger than this on either axis (RAM units: a
        respawn, an object that reappears elsewhere) is not extrapolated.
    :param walk_lead: where an object moves along x by 2 units or more with y steady
        (within 1), lead x by this (RAM units, in the direction of motion) instead: a
        walk moves at a constant speed per emulator frame, and on the step that starts
        one the screen shows less than a step's motion (the frame before showed the
        object standing), so a quarter of it falls short of the frame the RAM is read
        at. None: off.
    :param rise_through: region atom -> the most (RAM units, y increasing) an object may
        rise between the positions found in two frames, through that whole region and
        into none, and still be seen in it for this frame. A climb off a ladder's top
        snaps the player onto the floor in one emulator frame; if the next step leaves
        the floor again (a jump, a step off), the screen, a frame late, never shows the
        player standing there while the RAM does for one step, and the arrival would be
        lost. Name only the regions where the RAM does see such an arrival, or the two
        detectors part.
    :param fall_onto: region atom -> :class:`Landing`: the same for a fall. A jump that
        lands on a floor and goes straight on down a ladder is on the floor in the RAM
        for one step, and on the screen, a frame late, above it and then below it.
        Counted only where the floor is solid (``Landing.spans``): a fall into a
        ladder's hole or past a floor's end crosses it too, and the RAM never reads it.
        Where one step crosses several regions, the first in the table decides.

    >>> detector = PixelDetector(
    ...     {"player": ColourObject((200, 72, 72))},
    ...     regions=[Region("(at left)", (0, 0, 79, 209))],
    ...     presence={"(visible)": ("player", True)},
    ... )
    >>> frame = np.zeros((210, 160, 3), np.uint8)
    >>> frame[100:104, 10:14] = (200, 72, 72)
    >>> detector.find(frame)["player"]
    (11.5, 101.5)
    >>> detector.atoms(frame)
    ['(at left)', '(visible)']
    """

    def __init__(
        self,
        objects: Mapping[str, ColourObject],
        *,
        regions: Iterable[Region] = (),
        presence: Mapping[str, tuple[str, bool]] | None = None,
        frame_shape: tuple[int, int, int] = ATARI_FRAME,
        sticky: bool = True,
        lead: float = 0.0,
        max_lead_step: float = 12.0,
        walk_lead: float | None = None,
        rise_through: Mapping[str, float] | None = None,
        fall_onto: Mapping[str, Landing] | None = None,
    ) -> None:
        self.frame_shape = tuple(frame_shape)
        self.lead, self.max_lead_step = float(lead), float(max_lead_step)
        self.walk_lead = None if walk_lead is None else float(walk_lead)
        self.rise_through = {atom: float(rise) for atom, rise in (rise_through or {}).items()}
        self.fall_onto = dict(fall_onto or {})
        self._previous: dict[str, Position | None] = {}  # found last frame, before the lead
        self.positions: dict[str, Position | None] = {}
        """The positions of the last :meth:`atoms` call, lead included; where an object rose
        or fell through a region (``rise_through``, ``fall_onto``) the regions saw it at
        the crossing instead."""
        height, width = self.frame_shape[:2]
        self._objects: list[
            tuple[str, slice, slice, int, int, np.ndarray, np.ndarray, ColourObject]
        ] = []
        for name, spec in objects.items():
            lower = _check_colour(name, spec.lower)
            upper = _check_colour(name, spec.upper if spec.upper is not None else spec.lower)
            if (lower > upper).any():
                raise ValueError(f"object {name!r}: lower {spec.lower} exceeds upper {spec.upper}")
            if spec.max_pixels is not None and spec.max_pixels < spec.min_pixels:
                raise ValueError(
                    f"object {name!r}: max_pixels {spec.max_pixels} is below min_pixels "
                    f"{spec.min_pixels}"
                )
            if spec.within is not None and (
                spec.window is not None or spec.within not in {o[0] for o in self._objects}
            ):
                raise ValueError(
                    f"object {name!r}: within={spec.within!r} must name an object listed "
                    "before it, and excludes a window"
                )
            window = spec.window if spec.window is not None else (0, 0, width - 1, height - 1)
            _check_window(name, window, width, height)
            c0, r0, c1, r1 = window
            self._objects.append(
                (name, slice(r0, r1 + 1), slice(c0, c1 + 1), c0, r0, lower, upper, spec)
            )
        self._presence = []
        for atom, (obj, seen) in (presence or {}).items():
            if obj not in objects:
                raise ValueError(f"presence {atom!r}: unknown object {obj!r}")
            self._presence.append((atom, obj, bool(seen)))
        bounds = {name: spec.to_ram.bounds(self.frame_shape) for name, spec in objects.items()}
        self.places = PlaceTracker(regions, bounds, known_values=objects, sticky=sticky)
        for option, table in (("rise_through", self.rise_through), ("fall_onto", self.fall_onto)):
            unknown = sorted(set(table) - set(self.places.atoms))
            if unknown:
                raise ValueError(f"{option} names no region: {unknown}")
        wrong = sorted(
            atom for atom, landing in self.fall_onto.items() if not isinstance(landing, Landing)
        )
        if wrong:
            raise ValueError(f"fall_onto needs a Landing for each region, not for {wrong}")

    def find(self, frame: np.ndarray) -> dict[str, Position | None]:
        """Object name -> (x, y) in RAM coordinates of its bounding-box centre, or None."""
        if frame.shape != self.frame_shape or frame.dtype != np.uint8:
            raise ValueError(
                f"expected an RGB frame of shape {self.frame_shape} and dtype uint8, "
                f"got shape {frame.shape} and dtype {frame.dtype}"
            )
        found: dict[str, Position | None] = {}
        boxes: dict[str, tuple[int, int, int, int]] = {}  # (col, row, width, height) in pixels
        height, width = self.frame_shape[:2]
        for name, rows, cols, c0, r0, lower, upper, spec in self._objects:
            if spec.within is not None:
                box = boxes.get(spec.within)
                if box is None:
                    found[name] = None
                    continue
                m = spec.margin
                c0, r0 = max(box[0] - m, 0), max(box[1] - m, 0)
                cols = slice(c0, min(box[0] + box[2] + m, width))
                rows = slice(r0, min(box[1] + box[3] + m, height))
            mask = cv2.inRange(frame[rows, cols], lower, upper)
            x, y, w, h = cv2.boundingRect(mask)
            if w == 0 or not self._enough(mask, spec):
                found[name] = None
            else:
                boxes[name] = (c0 + x, r0 + y, w, h)
                found[name] = spec.to_ram(c0 + x + (w - 1) / 2, r0 + y + (h - 1) / 2)
        return found

    @staticmethod
    def _enough(mask: np.ndarray, spec: ColourObject) -> bool:
        """Whether a non-empty mask has a pixel count in range (counted only when needed)."""
        if spec.min_pixels <= 1 and spec.max_pixels is None:
            return True
        n = cv2.countNonZero(mask)
        return n >= spec.min_pixels and (spec.max_pixels is None or n <= spec.max_pixels)

    def count(self, frame: np.ndarray, name: str) -> int:
        """How many pixels of object ``name``'s colour its window holds, e.g. to count a
        row of identical icons (lives) whose position alone says nothing."""
        entry = next((o for o in self._objects if o[0] == name), None)
        if entry is None or entry[7].within is not None:
            raise ValueError(f"count: {name!r} is not an object with a fixed window")
        _, rows, cols, _, _, lower, upper, _ = entry
        return cv2.countNonZero(cv2.inRange(frame[rows, cols], lower, upper))

    def atoms(self, frame: np.ndarray) -> list[str]:
        """Place atoms (sticky) followed by the presence atoms that hold."""
        found = self.find(frame)
        positions = self._led(found) if self.lead else found
        crossing = self.rise_through or self.fall_onto
        placed = self._crossed(found, positions) if crossing else positions
        self._previous, self.positions = found, positions
        seen = {name: int(position is not None) for name, position in positions.items()}
        atoms = self.places.update(placed, seen)
        for atom, obj, present in self._presence:
            if (positions[obj] is not None) is present:
                atoms.append(atom)
        return atoms

    def _led(self, found: dict[str, Position | None]) -> dict[str, Position | None]:
        """``found`` moved ahead by ``lead`` times the change since the previous frame."""
        led = dict(found)
        for name, position in found.items():
            before = self._previous.get(name)
            if position is None or before is None:
                continue
            dx, dy = position[0] - before[0], position[1] - before[1]
            if abs(dx) > self.max_lead_step or abs(dy) > self.max_lead_step:
                continue
            lead_x = self.lead * dx
            if self.walk_lead is not None and abs(dy) <= 1 and abs(dx) >= 2:
                lead_x = math.copysign(self.walk_lead, dx)  # a walk: one frame's own step
            ahead = (position[0] + lead_x, position[1] + self.lead * dy)
            if self.places.region_of(name, position) is not None:
                # The lead may move a position into a region, never out of every one: a
                # landing or a stop ends a motion the last step's change knows nothing of.
                for candidate in (ahead, (ahead[0], position[1]), position):
                    if self.places.region_of(name, candidate) is not None:
                        ahead = candidate
                        break
            led[name] = ahead
        return led

    def _crossed(
        self, found: dict[str, Position | None], positions: dict[str, Position | None]
    ) -> dict[str, Position | None]:
        """``positions``, with each object that rose through a region of ``rise_through``,
        or fell onto one of ``fall_onto``, since the last frame (as found, lead aside) put
        where its path crossed it."""
        placed = dict(positions)
        for name, position in positions.items():
            now, before = found.get(name), self._previous.get(name)  # in snapshots too
            if position is None or now is None or before is None:
                continue
            if self.places.region_of(name, position) is not None:
                continue
            rise = now[1] - before[1]
            risen = self.places.risen_through(name, before, now, self.rise_through)
            if risen is not None and rise <= self.rise_through[risen[0]]:
                placed[name] = risen[1]
                continue
            fallen = self.places.fallen_through(name, before, now, self.fall_onto)
            if fallen is not None and self.fall_onto[fallen[0]].lands(fallen[1][0], -rise):
                placed[name] = fallen[1]
        return placed

    def reset(self) -> None:
        """Forget the sticky places and the last positions, e.g. when a new episode starts."""
        self.places.reset()
        self._previous, self.positions = {}, {}

    def get_state(self) -> dict[str, Any]:
        """The sticky places (see :meth:`PlaceTracker.get_state`) and the positions found
        last, which the next frame's lead extrapolates from."""
        return {"places": self.places.get_state(), "previous": dict(self._previous)}

    def set_state(self, state: Mapping[str, Any]) -> None:
        self.places.set_state(state["places"])
        self._previous = dict(state["previous"])


def _check_colour(name: str, colour: RGB) -> np.ndarray:
    if len(colour) != 3 or not all(0 <= int(c) <= 255 for c in colour):
        raise ValueError(f"object {name!r}: colour {colour!r} must be three values in 0..255")
    return np.array(colour, dtype=np.uint8)


def _check_window(name: str, window: Rect, width: int, height: int) -> None:
    c0, r0, c1, r1 = window
    if not (0 <= c0 <= c1 < width and 0 <= r0 <= r1 < height):
        raise ValueError(
            f"object {name!r}: window {window!r} (col0, row0, col1, row1) must lie inside "
            f"the frame, cols 0..{width - 1} and rows 0..{height - 1}"
        )
