"""Named rectangles that turn object positions into atoms.

Both detectors end the same way: an object (the player) has a position, and the
rectangle it stands in names its place, e.g. ``"(at rope)"``. Keeping that step here
means a RAM table and a pixel table with the same regions give the same atoms.

A place is *sticky*: while the object is between rectangles (mid-jump, half-way up a
ladder) its atom stays the last rectangle it was in. A planner-guided agent needs
exactly that: the symbolic state must change when the player *reaches* a new place,
not flicker to "nowhere" every time it leaves one.
"""

from __future__ import annotations

from collections.abc import Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field

Rect = tuple[int, int, int, int]
"""(x0, y0, x1, y1), both corners included, in the detector's coordinate frame."""

Position = tuple[float, float]


@dataclass(frozen=True)
class Region:
    """The atom that holds while ``obj`` is inside ``rect`` and ``require`` is met.

    :param atom: the fact this region stands for, e.g. ``"(at start-platform)"``.
    :param rect: (x0, y0, x1, y1), inclusive, in the same frame as the object's position.
    :param obj: which object's position is tested.
    :param require: named value -> allowed values; all must hold (e.g. the room byte is 1,
        the player is not in a death animation). Values that a detector cannot see make a
        region unusable there, so pixel tables usually leave this empty.
    """

    atom: str
    rect: Rect
    obj: str = "player"
    require: Mapping[str, Collection[int]] = field(default_factory=dict)


def check_rect(entry: str, rect: Sequence[float], bounds: Rect) -> None:
    """Raise ValueError, naming ``entry``, unless ``rect`` is an ordered box inside ``bounds``."""
    if len(rect) != 4:
        raise ValueError(f"{entry}: a rectangle is (x0, y0, x1, y1), got {tuple(rect)!r}")
    x0, y0, x1, y1 = rect
    bx0, by0, bx1, by1 = bounds
    if x0 > x1 or y0 > y1:
        raise ValueError(f"{entry}: rectangle {tuple(rect)!r} needs x0 <= x1 and y0 <= y1")
    for axis, low, high, b_low, b_high in (("x", x0, x1, bx0, bx1), ("y", y0, y1, by0, by1)):
        if low < b_low or high > b_high:
            raise ValueError(
                f"{entry}: rectangle {tuple(rect)!r} has {axis} outside the range "
                f"{b_low}..{b_high} of this detector"
            )


class PlaceTracker:
    """Per object, the atom of the first region that contains it (sticky, see the module).

    Regions are tried in the given order, so where two overlap the earlier one wins.

    :param regions: the table.
    :param bounds: the coordinate range every rectangle must lie in, or one range per object
        (a pixel detector's objects each map the screen to their own RAM frame).
    :param known_values: names a ``require`` entry may use.
    :param sticky: keep the last atom while the object is in no region.
    """

    def __init__(
        self,
        regions: Iterable[Region],
        bounds: Rect | Mapping[str, Rect],
        known_values: Collection[str] = (),
        sticky: bool = True,
    ) -> None:
        self.sticky = sticky
        self._by_obj: dict[str, list[tuple[float, float, float, float, str, tuple]]] = {}
        for region in regions:
            entry = f"region {region.atom!r}"
            if isinstance(bounds, Mapping):
                if region.obj not in bounds:
                    raise ValueError(f"{entry}: unknown object {region.obj!r}")
                check_rect(entry, region.rect, bounds[region.obj])
            else:
                check_rect(entry, region.rect, bounds)
            unknown = set(region.require) - set(known_values)
            if unknown:
                raise ValueError(
                    f"{entry}: require names unknown values {sorted(unknown)}; "
                    f"known: {sorted(known_values)}"
                )
            require = tuple((name, frozenset(allowed)) for name, allowed in region.require.items())
            self._by_obj.setdefault(region.obj, []).append((*region.rect, region.atom, require))
        self._last: dict[str, str] = {}

    @property
    def objects(self) -> list[str]:
        return list(self._by_obj)

    @property
    def atoms(self) -> list[str]:
        """Every atom a region can produce, in table order."""
        return [entry[4] for entries in self._by_obj.values() for entry in entries]

    def reset(self) -> None:
        """Forget the last places (call it when the episode restarts)."""
        self._last.clear()

    def get_state(self) -> dict[str, str]:
        """The sticky places, for a snapshot: restoring an emulator must restore them too."""
        return dict(self._last)

    def set_state(self, state: Mapping[str, str]) -> None:
        """Put back places saved by :meth:`get_state`."""
        self._last = dict(state)

    def place_of(self, obj: str, atom: str) -> None:
        """Set ``obj``'s sticky place to ``atom``, e.g. where a game puts a respawned player."""
        self._last[obj] = atom

    def region_of(self, obj: str, position: Position) -> str | None:
        """The atom of the first rectangle of ``obj`` that holds ``position``, requirements
        aside: geometry only, nothing remembered."""
        x, y = position
        for x0, y0, x1, y1, atom, _ in self._by_obj.get(obj, ()):
            if x0 <= x <= x1 and y0 <= y <= y1:
                return atom
        return None

    def risen_through(
        self, obj: str, start: Position, end: Position, atoms: Collection[str]
    ) -> tuple[str, Position] | None:
        """The first rectangle of ``obj`` among ``atoms`` that the segment from ``start`` to
        ``end`` rose through whole (y increasing: from below its y0 to above its y1), and
        the segment's point at its middle height; None if none. Geometry only."""
        return self._crossed(obj, start, end, atoms, rising=True)

    def fallen_through(
        self, obj: str, start: Position, end: Position, atoms: Collection[str]
    ) -> tuple[str, Position] | None:
        """As :meth:`risen_through`, for a segment that fell through a rectangle whole (y
        decreasing: from above its y1 to below its y0)."""
        return self._crossed(obj, start, end, atoms, rising=False)

    def _crossed(
        self, obj: str, start: Position, end: Position, atoms: Collection[str], rising: bool
    ) -> tuple[str, Position] | None:
        (xa, ya), (xb, yb) = start, end
        for x0, y0, x1, y1, atom, _ in self._by_obj.get(obj, ()):
            through = ya < y0 and yb > y1 if rising else ya > y1 and yb < y0
            if atom in atoms and through:
                y = (y0 + y1) / 2
                x = xa + (xb - xa) * (y - ya) / (yb - ya)
                if x0 <= x <= x1:
                    return atom, (x, y)
        return None

    def update(
        self, positions: Mapping[str, Position | None], values: Mapping[str, int]
    ) -> list[str]:
        """The region atoms for these positions; None or a missing object means "not seen"."""
        atoms = []
        for obj, entries in self._by_obj.items():
            position = positions.get(obj)
            found = None
            if position is not None:
                x, y = position
                for x0, y0, x1, y1, atom, require in entries:
                    if (
                        x0 <= x <= x1
                        and y0 <= y <= y1
                        and all(values[name] in allowed for name, allowed in require)
                    ):
                        found = atom
                        break
            if found is not None:
                self._last[obj] = found
            elif self.sticky:
                found = self._last.get(obj)
            if found is not None:
                atoms.append(found)
        return atoms
