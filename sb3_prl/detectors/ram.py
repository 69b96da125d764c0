"""Atoms from an Atari RAM snapshot, configured by a table: no game code in here.

The RAM holds the game's own variables, so reading it is exact and nearly free (a few
microseconds per step), which is why it is the default detector for Atari domains.
A game module supplies three tables: named bytes, regions (see ``regions.py``) over
objects whose (x, y) are two named bytes, and bit flags.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from sb3_prl.detectors.regions import PlaceTracker, Position, Rect, Region

RAM_SIZE = 128
BYTE_RANGE: Rect = (0, 0, 255, 255)
"""A position made of two bytes can be anything in 0..255 on both axes."""


@dataclass(frozen=True)
class Flag:
    """An atom that holds when ``ram[byte] & mask`` is non-zero (``set=True``) or zero."""

    byte: int
    mask: int
    set: bool = True


class RamDetector:
    """Map a 128-byte RAM array to named values and atoms.

    :param bytes: value name -> RAM index, e.g. ``{"player_x": 42}``.
    :param objects: object name -> (name of its x byte, name of its y byte).
    :param regions: place regions over those objects, in RAM coordinates.
    :param flags: atom -> :class:`Flag` or a ``(byte, mask, set)`` tuple.
    :param bounds: the range rectangles must lie in; a game passes its screen's range
        so that a typo in a coordinate fails at construction, not silently never matches.
    :param sticky: places stay the last known while the object is in no region.

    >>> detector = RamDetector(
    ...     {"x": 0, "y": 1, "room": 2},
    ...     objects={"player": ("x", "y")},
    ...     regions=[Region("(at door)", (10, 10, 20, 20), require={"room": {1}})],
    ...     flags={"(has-key)": (3, 0x02, True)},
    ... )
    >>> ram = np.zeros(128, np.uint8)
    >>> ram[:4] = [15, 12, 1, 0x02]
    >>> detector.atoms(ram)
    ['(at door)', '(has-key)']
    """

    def __init__(
        self,
        bytes: Mapping[str, int],
        *,
        objects: Mapping[str, tuple[str, str]] | None = None,
        regions: Iterable[Region] = (),
        flags: Mapping[str, Flag | tuple[int, int, bool]] | None = None,
        bounds: Rect = BYTE_RANGE,
        sticky: bool = True,
    ) -> None:
        for name, index in bytes.items():
            _check_index(f"byte {name!r}", index)
        self._bytes = tuple(bytes.items())
        self._objects: tuple[tuple[str, str, str], ...] = ()
        for obj, axes in (objects or {}).items():
            missing = [axis for axis in axes if axis not in bytes]
            if len(axes) != 2 or missing:
                raise ValueError(
                    f"object {obj!r}: needs (x byte name, y byte name) from bytes, got {axes!r}"
                )
            self._objects += ((obj, axes[0], axes[1]),)
        self._flags: list[tuple[str, int, int, bool]] = []
        for atom, flag in (flags or {}).items():
            flag = flag if isinstance(flag, Flag) else Flag(*flag)
            _check_index(f"flag {atom!r}", flag.byte)
            if not 0 < flag.mask <= 0xFF:
                raise ValueError(f"flag {atom!r}: mask {flag.mask!r} must be in 1..255")
            self._flags.append((atom, int(flag.byte), flag.mask, bool(flag.set)))
        self.places = PlaceTracker(regions, bounds, known_values=bytes, sticky=sticky)
        unknown = set(self.places.objects) - {obj for obj, _, _ in self._objects}
        if unknown:
            raise ValueError(f"regions use objects {sorted(unknown)} that are not in objects")

    def values(self, ram: np.ndarray) -> dict[str, int]:
        """The named bytes as Python ints."""
        _check_ram(ram)
        ram_list = ram.tolist()
        return {name: ram_list[index] for name, index in self._bytes}

    def positions(self, values: Mapping[str, int]) -> dict[str, Position]:
        """Object name -> (x, y) in RAM coordinates."""
        return {obj: (values[x], values[y]) for obj, x, y in self._objects}

    def atoms(self, ram: np.ndarray) -> list[str]:
        """Place atoms (sticky) followed by the flag atoms that hold."""
        _check_ram(ram)
        ram_list = ram.tolist()  # one conversion: indexing a list beats numpy scalars ~10x
        values = {name: ram_list[index] for name, index in self._bytes}
        positions = {obj: (values[x], values[y]) for obj, x, y in self._objects}
        atoms = self.places.update(positions, values)
        for atom, index, mask, expected in self._flags:
            if bool(ram_list[index] & mask) is expected:
                atoms.append(atom)
        return atoms

    def reset(self) -> None:
        """Forget the sticky places, e.g. when a new episode starts."""
        self.places.reset()

    def get_state(self) -> dict[str, str]:
        """The sticky places (see :meth:`PlaceTracker.get_state`)."""
        return self.places.get_state()

    def set_state(self, state: dict[str, str]) -> None:
        self.places.set_state(state)


def _check_index(entry: str, index: object) -> None:
    if not isinstance(index, (int, np.integer)) or not 0 <= index < RAM_SIZE:
        raise ValueError(f"{entry}: RAM index {index!r} is outside 0..{RAM_SIZE - 1}")


def _check_ram(ram: np.ndarray) -> None:
    if getattr(ram, "shape", None) != (RAM_SIZE,) or ram.dtype != np.uint8:
        raise ValueError(
            f"expected a RAM array of shape ({RAM_SIZE},) and dtype uint8, got shape "
            f"{getattr(ram, 'shape', None)} and dtype {getattr(ram, 'dtype', type(ram).__name__)}"
        )
