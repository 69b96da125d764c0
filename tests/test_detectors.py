"""The table-driven detectors on synthetic RAM arrays and frames: no game needed."""

from __future__ import annotations

import doctest
from collections.abc import Mapping
from typing import Any

import numpy as np
import pytest

from sb3_prl.detectors import (
    ColourObject,
    Flag,
    Landing,
    PixelDetector,
    PixelToRam,
    PlaceTracker,
    RamDetector,
    Region,
)
from sb3_prl.detectors import pixels as pixels_module
from sb3_prl.detectors import ram as ram_module

RED = (200, 72, 72)
BLUE = (24, 59, 157)

# A two-room toy layout: x and y in bytes 0 and 1, the room in byte 2, a status in byte 3.
BYTES = {"x": 0, "y": 1, "room": 2, "status": 3, "inventory": 4}
ROOMS = [
    Region("(at left)", (0, 0, 49, 99), require={"room": {1}}),
    Region("(at right)", (60, 0, 120, 99), require={"room": {1}}),
]


def make_ram(x: int = 0, y: int = 0, room: int = 1, status: int = 0, inventory: int = 0):
    ram = np.zeros(128, dtype=np.uint8)
    ram[:5] = [x, y, room, status, inventory]
    return ram


def toy_ram_detector(**kwargs) -> RamDetector:
    return RamDetector(
        BYTES,
        objects={"player": ("x", "y")},
        regions=ROOMS,
        flags={"(has-key)": Flag(4, 0x02, True), "(empty-handed)": (4, 0x02, False)},
        **kwargs,
    )


# ------------------------------------------------------------------ RAM: bad tables
@pytest.mark.parametrize("index", [-1, 128, 300])
def test_byte_outside_the_ram_is_refused_by_name(index: int) -> None:
    with pytest.raises(ValueError, match=rf"byte 'player_x'.*{index}.*0\.\.127"):
        RamDetector({"player_x": index})


def test_flag_outside_the_ram_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"flag '\(has-key\)'.*200"):
        RamDetector({}, flags={"(has-key)": (200, 0x02, True)})


def test_flag_mask_must_be_a_byte() -> None:
    with pytest.raises(ValueError, match=r"flag '\(lit\)'.*mask 256"):
        RamDetector({}, flags={"(lit)": (5, 256, True)})


def test_rectangle_off_the_screen_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"region '\(at roof\)'.*\(0, 0, 10, 300\).*y outside"):
        RamDetector(
            BYTES, objects={"player": ("x", "y")}, regions=[Region("(at roof)", (0, 0, 10, 300))]
        )


def test_rectangle_outside_the_game_bounds_is_refused() -> None:
    """A game passes its screen's range, so a typo in a coordinate fails at once."""
    region = Region("(at ledge)", (170, 10, 180, 20))
    with pytest.raises(ValueError, match=r"region '\(at ledge\)'.*x outside the range 0\.\.159"):
        RamDetector(
            BYTES, objects={"player": ("x", "y")}, regions=[region], bounds=(0, 0, 159, 255)
        )


def test_rectangle_corners_must_be_ordered() -> None:
    with pytest.raises(ValueError, match=r"x0 <= x1"):
        RamDetector(
            BYTES, objects={"player": ("x", "y")}, regions=[Region("(at a)", (50, 0, 10, 5))]
        )


def test_region_conditions_must_name_known_bytes() -> None:
    region = Region("(at a)", (0, 0, 5, 5), require={"level": {1}})
    with pytest.raises(ValueError, match=r"region '\(at a\)'.*'level'"):
        RamDetector(BYTES, objects={"player": ("x", "y")}, regions=[region])


def test_objects_and_regions_must_fit_together() -> None:
    with pytest.raises(ValueError, match=r"object 'player'"):
        RamDetector(BYTES, objects={"player": ("x", "height")})
    with pytest.raises(ValueError, match=r"objects \['skull'\]"):
        RamDetector(BYTES, regions=[Region("(near skull)", (0, 0, 5, 5), obj="skull")])


@pytest.mark.parametrize(
    "ram", [np.zeros(64, np.uint8), np.zeros(128, np.int16), np.zeros((2, 128), np.uint8)]
)
def test_wrong_ram_array_is_refused(ram: np.ndarray) -> None:
    with pytest.raises(ValueError, match=r"shape \(128,\) and dtype uint8"):
        toy_ram_detector().atoms(ram)


# ------------------------------------------------------------------ RAM: behaviour
def test_ram_values_and_positions() -> None:
    detector = toy_ram_detector()
    values = detector.values(make_ram(x=12, y=34, room=1))
    assert values == {"x": 12, "y": 34, "room": 1, "status": 0, "inventory": 0}
    assert detector.positions(values) == {"player": (12, 34)}


def test_flags_test_one_bit_set_or_clear() -> None:
    detector = toy_ram_detector()
    assert detector.atoms(make_ram(x=10, inventory=0x02)) == ["(at left)", "(has-key)"]
    assert detector.atoms(make_ram(x=10, inventory=0x05)) == ["(at left)", "(empty-handed)"]


def test_place_is_sticky_between_rectangles() -> None:
    """Between "left" and "right" (x 50..59) the player is still where it last was."""
    detector = RamDetector(BYTES, objects={"player": ("x", "y")}, regions=ROOMS)
    walk = [10, 49, 55, 59, 60, 55, 20]
    assert [detector.atoms(make_ram(x=x)) for x in walk] == [
        ["(at left)"],
        ["(at left)"],
        ["(at left)"],  # in the gap: still left
        ["(at left)"],
        ["(at right)"],  # arrived
        ["(at right)"],  # back in the gap: still right
        ["(at left)"],
    ]
    detector.reset()
    assert detector.atoms(make_ram(x=55)) == []  # nothing known after a reset


def test_region_conditions_hold_the_place() -> None:
    """In another room the rectangles do not apply, so the place is held."""
    detector = RamDetector(BYTES, objects={"player": ("x", "y")}, regions=ROOMS)
    assert detector.atoms(make_ram(x=10, room=1)) == ["(at left)"]
    assert detector.atoms(make_ram(x=80, room=2)) == ["(at left)"]
    assert detector.atoms(make_ram(x=80, room=1)) == ["(at right)"]


def test_non_sticky_places_vanish_between_rectangles() -> None:
    detector = RamDetector(BYTES, objects={"player": ("x", "y")}, regions=ROOMS, sticky=False)
    assert detector.atoms(make_ram(x=10)) == ["(at left)"]
    assert detector.atoms(make_ram(x=55)) == []


def test_first_region_wins_where_two_overlap() -> None:
    tracker = PlaceTracker(
        [Region("(at door)", (0, 0, 5, 5)), Region("(at hall)", (0, 0, 50, 50))],
        bounds=(0, 0, 255, 255),
    )
    assert tracker.update({"player": (3, 3)}, {}) == ["(at door)"]
    assert tracker.update({"player": (30, 3)}, {}) == ["(at hall)"]
    assert tracker.atoms == ["(at door)", "(at hall)"]


# ------------------------------------------------------------------ pixels
def square(frame: np.ndarray, col: int, row: int, colour: tuple[int, int, int], size: int = 4):
    frame[row : row + size, col : col + size] = colour
    return frame


def blank() -> np.ndarray:
    return np.zeros((210, 160, 3), dtype=np.uint8)


# y grows upwards in the toy RAM frame: y = 200 - row.
TO_RAM = PixelToRam(x_scale=1.0, x_offset=0.0, y_scale=-1.0, y_offset=200.0)


def toy_pixel_detector(**kwargs) -> PixelDetector:
    return PixelDetector(
        {
            "player": ColourObject(RED, to_ram=TO_RAM),
            "gem": ColourObject(BLUE, window=(100, 0, 159, 40), min_pixels=4),
        },
        regions=[
            Region("(at low)", (0, 0, 159, 99)),
            Region("(at high)", (0, 120, 159, 200)),
        ],
        presence={"(gem-here)": ("gem", True), "(gem-taken)": ("gem", False)},
        **kwargs,
    )


@pytest.mark.parametrize(
    "frame",
    [np.zeros((84, 84, 3), np.uint8), np.zeros((210, 160), np.uint8), np.zeros((210, 160, 3))],
)
def test_wrong_frame_is_refused_with_both_shapes(frame: np.ndarray) -> None:
    with pytest.raises(ValueError, match=r"shape \(210, 160, 3\).*got shape"):
        toy_pixel_detector().find(frame)


def test_search_window_off_the_frame_is_refused_by_name() -> None:
    with pytest.raises(ValueError, match=r"object 'gem'.*\(100, 0, 170, 40\).*cols 0\.\.159"):
        PixelDetector({"gem": ColourObject(BLUE, window=(100, 0, 170, 40))})


def test_pixel_region_off_the_screen_is_refused_by_name() -> None:
    """The screen maps to y 1..200 in the toy RAM frame, so y 250 cannot be seen."""
    with pytest.raises(ValueError, match=r"region '\(at sky\)'.*y outside"):
        PixelDetector(
            {"player": ColourObject(RED, to_ram=TO_RAM)},
            regions=[Region("(at sky)", (0, 150, 10, 250))],
        )


def test_bad_colours_are_refused() -> None:
    with pytest.raises(ValueError, match=r"object 'ghost'.*0\.\.255"):
        PixelDetector({"ghost": ColourObject((300, 0, 0))})
    with pytest.raises(ValueError, match=r"object 'ghost'.*exceeds"):
        PixelDetector({"ghost": ColourObject((10, 10, 10), (5, 20, 20))})


def test_position_is_the_box_centre_in_ram_coordinates() -> None:
    frame = square(blank(), col=20, row=150, colour=RED)  # cols 20..23, rows 150..153
    assert toy_pixel_detector().find(frame)["player"] == (21.5, 200 - 151.5)


def test_pixel_places_are_sticky_like_ram_places() -> None:
    detector = toy_pixel_detector()
    low, gap, high = (square(blank(), 20, row, RED) for row in (150, 90, 40))
    assert detector.atoms(low)[:1] == ["(at low)"]  # y = 48.5
    assert detector.atoms(gap)[:1] == ["(at low)"]  # y = 108.5: between the two
    assert detector.atoms(high)[:1] == ["(at high)"]  # y = 158.5
    assert detector.atoms(blank())[:1] == ["(at high)"]  # not seen: still high


def test_presence_atoms_and_min_pixels() -> None:
    detector = toy_pixel_detector()
    gem = square(blank(), 120, 10, BLUE)
    assert detector.atoms(gem) == ["(gem-here)"]
    assert detector.atoms(blank()) == ["(gem-taken)"]
    speck = blank()
    speck[10, 120] = BLUE  # 1 pixel: under min_pixels, noise rather than the gem
    assert detector.atoms(speck) == ["(gem-taken)"]
    outside = square(blank(), 20, 10, BLUE)  # outside the gem's search window
    assert detector.find(outside)["gem"] is None


def test_within_searches_only_around_another_object() -> None:
    detector = PixelDetector(
        {
            "player": ColourObject(RED),
            "face": ColourObject(BLUE, within="player", margin=1),
        }
    )
    frame = square(blank(), 50, 50, RED, size=6)
    frame[52, 52] = BLUE
    frame[150, 150] = BLUE  # far from the player: ignored
    assert detector.find(frame)["face"] == (52.0, 52.0)
    assert detector.find(square(blank(), 150, 150, BLUE))["face"] is None  # no player


def test_within_must_name_an_earlier_object() -> None:
    with pytest.raises(ValueError, match=r"object 'face'.*within='player'"):
        PixelDetector({"face": ColourObject(BLUE, within="player")})


def test_pixel_regions_may_require_an_object_unseen() -> None:
    """E.g. no place is reached while a death sprite shows."""
    detector = PixelDetector(
        {"player": ColourObject(RED, to_ram=TO_RAM), "skull": ColourObject(BLUE)},
        regions=[
            Region("(at low)", (0, 0, 159, 99), require={"skull": {0}}),
            Region("(at high)", (0, 120, 159, 200), require={"skull": {0}}),
        ],
    )
    assert detector.atoms(square(blank(), 20, 150, RED)) == ["(at low)"]
    haunted = square(square(blank(), 20, 40, RED), 100, 100, BLUE)
    assert detector.atoms(haunted) == ["(at low)"]  # the skull shows: the place is held


def test_max_pixels_tells_a_sparse_sprite_from_the_whole_one() -> None:
    """A death animation that dissolves the sprite into dots: the same colour, fewer pixels."""
    detector = PixelDetector(
        {
            "player": ColourObject(RED),
            "dissolved": ColourObject(RED, within="player", margin=0, max_pixels=8),
        }
    )
    whole = square(blank(), 50, 50, RED, size=4)  # 16 pixels
    dots = blank()
    dots[50:54:3, 50:54:3] = RED  # the same 4x4 box, 4 pixels lit
    assert detector.find(whole)["dissolved"] is None
    assert detector.find(dots)["dissolved"] == detector.find(dots)["player"]
    with pytest.raises(ValueError, match=r"object 'dots'.*max_pixels 2.*min_pixels 4"):
        PixelDetector({"dots": ColourObject(RED, min_pixels=4, max_pixels=2)})


def test_count_reads_a_row_of_icons() -> None:
    """Lives drawn as identical icons: their number is in the pixel count, not a position."""
    detector = PixelDetector(
        {"player": ColourObject(RED), "lives": ColourObject(BLUE, window=(0, 0, 60, 10))}
    )
    hud = blank()
    for life in range(3):
        square(hud, 4 + 10 * life, 2, BLUE, size=2)
    assert detector.count(hud, "lives") == 3 * 4
    assert detector.count(hud, "player") == 0  # no window given: the whole frame
    with pytest.raises(ValueError, match=r"count: 'ghost'"):
        detector.count(hud, "ghost")


def test_within_object_cannot_be_counted() -> None:
    detector = PixelDetector(
        {"player": ColourObject(RED), "face": ColourObject(BLUE, within="player")}
    )
    with pytest.raises(ValueError, match=r"count: 'face' is not an object with a fixed window"):
        detector.count(blank(), "face")


def test_region_of_is_geometry_only() -> None:
    tracker = PlaceTracker(
        [Region("(at low)", (0, 0, 10, 10), require={"alive": {1}})],
        bounds=(0, 0, 255, 255),
        known_values={"alive"},
    )
    assert tracker.region_of("player", (5, 5)) == "(at low)"
    assert tracker.region_of("player", (5, 11)) is None
    assert tracker.region_of("skull", (5, 5)) is None
    assert tracker.get_state() == {}  # nothing remembered


def lead_detector(**kwargs) -> PixelDetector:
    return PixelDetector(
        {"player": ColourObject(RED, to_ram=TO_RAM)},
        regions=[Region("(at left)", (0, 0, 49, 200)), Region("(at right)", (50, 0, 99, 200))],
        lead=0.25,
        **kwargs,
    )


def test_lead_moves_positions_ahead_of_the_screen() -> None:
    """A screen drawn a frame before the RAM is read: at frameskip 4 the object is a
    quarter of its last step's motion further on; a jump (a respawn) is not extrapolated."""
    detector = lead_detector(max_lead_step=12)
    detector.atoms(square(blank(), 38, 100, RED))  # x 39.5
    assert detector.atoms(square(blank(), 47, 100, RED)) == ["(at right)"]  # 48.5 + 9 / 4
    assert detector.positions["player"] == (50.75, 98.5)
    detector.atoms(square(blank(), 10, 100, RED))  # a jump of 37.5: not extrapolated
    assert detector.positions["player"] == (11.5, 98.5)
    detector.reset()
    assert detector.atoms(square(blank(), 47, 100, RED)) == ["(at left)"]  # no history


def test_a_walk_is_led_by_one_frames_step() -> None:
    """A walk that starts from a stop: the screen moved 3 units where the object moved 4
    (the frame before showed it standing), so a quarter of the screen's change is short
    of the edge the RAM has crossed; one frame's step of the walk is not. A jump is led
    by a quarter of its change as before."""
    atoms = {}
    for name, detector in (("walk", lead_detector(walk_lead=1.0)), ("quarter", lead_detector())):
        detector.atoms(square(blank(), 45, 100, RED, size=3))  # x 46 (whole-unit centres)
        atoms[name] = detector.atoms(square(blank(), 48, 100, RED, size=3)), detector.positions
    assert atoms["walk"] == (["(at right)"], {"player": (50.0, 99.0)})
    # 49.75 lies in no rectangle, and a lead never leaves every one: kept at 49
    assert atoms["quarter"] == (["(at left)"], {"player": (49.0, 99.0)})
    jumper = lead_detector(walk_lead=1.0)
    jumper.atoms(square(blank(), 40, 100, RED, size=3))
    jumper.atoms(square(blank(), 44, 96, RED, size=3))  # up 4 as it moves 4: not a walk
    assert jumper.positions["player"] == (46.0, 104.0)


def test_lead_never_carries_a_position_out_of_every_region() -> None:
    """A landing or a stop ends the motion the last step shows: a position found in a
    region stays in one."""
    detector = PixelDetector(
        {"player": ColourObject(RED, to_ram=TO_RAM)},
        regions=[Region("(at floor)", (0, 96, 159, 100))],
        lead=0.25,
    )
    detector.atoms(square(blank(), 20, 90, RED))  # y 108.5, falling...
    assert detector.atoms(square(blank(), 24, 98, RED)) == ["(at floor)"]  # y 100.5 -> 98.5
    assert detector.positions["player"] == (26.5, 98.5)
    detector.atoms(square(blank(), 20, 90, RED))
    assert detector.atoms(square(blank(), 24, 102, RED)) == ["(at floor)"]  # 96.5 -> 93.5: out
    assert detector.positions["player"] == (26.5, 96.5)  # x led, y kept on the floor


def climber(rise_through: Mapping[str, float] | None = None, lead: float = 0.0) -> PixelDetector:
    """A ladder (y 60..80) up to a floor (y 90..93), in the toy RAM frame."""
    return PixelDetector(
        {"player": ColourObject(RED, to_ram=TO_RAM)},
        regions=[Region("(at ladder)", (0, 60, 40, 80)), Region("(at top)", (0, 90, 40, 93))],
        rise_through=rise_through,
        lead=lead,
    )


def test_a_floor_risen_through_between_two_frames_is_reached() -> None:
    """A climb off a ladder snaps the player onto a floor, and a jump at once leaves it:
    the screen, a frame late, shows it below the floor and then above it, never on it."""
    detector = climber({"(at top)": 16})
    assert detector.atoms(square(blank(), 20, 122, RED)) == ["(at ladder)"]  # y 76.5
    assert detector.atoms(square(blank(), 20, 113, RED)) == ["(at ladder)"]  # 85.5: sticky
    assert detector.atoms(square(blank(), 22, 101, RED)) == ["(at top)"]  # 97.5: rose past it
    assert detector.positions["player"] == (23.5, 97.5)  # as found: the crossing is not kept
    assert detector.atoms(square(blank(), 22, 97, RED)) == ["(at top)"]  # sticky in the air
    for unlisted in (climber(), climber({"(at ladder)": 16})):
        for row in (122, 113, 101):
            atoms = unlisted.atoms(square(blank(), 20, row, RED))
        assert atoms == ["(at ladder)"]  # only the regions named are reached so
    # Falling past it is not a landing, nor is a rise larger than the bound (a respawn).
    falling = climber({"(at top)": 16})
    falling.atoms(square(blank(), 20, 101, RED))
    assert falling.atoms(square(blank(), 20, 113, RED)) == []
    far = climber({"(at top)": 10})
    far.atoms(square(blank(), 20, 113, RED))
    assert far.atoms(square(blank(), 20, 101, RED)) == []  # rose 12
    beside = climber({"(at top)": 16})  # a path that passes beside the floor's end
    beside.atoms(square(blank(), 40, 113, RED))
    assert beside.atoms(square(blank(), 52, 101, RED)) == []


def faller(fall_onto: Mapping[str, Landing]) -> PixelDetector:
    """The same floor (y 90..93) over the ladder, with a hole in it or not (Landing)."""
    return PixelDetector(
        {"player": ColourObject(RED, to_ram=TO_RAM)},
        regions=[Region("(at ladder)", (0, 60, 40, 80)), Region("(at top)", (0, 90, 40, 93))],
        fall_onto=fall_onto,
    )


def fell(detector: PixelDetector, col: int = 20) -> list[str]:
    """The atoms after a fall at ``col`` from y 97.5 to 85.5, through the floor, a step."""
    detector.atoms(square(blank(), col, 101, RED))
    return detector.atoms(square(blank(), col, 113, RED))


def test_a_fall_through_a_solid_floor_between_two_frames_lands_on_it() -> None:
    """A jump lands on the floor and goes straight on down the ladder: the screen shows
    it above the floor and then below it. Where the floor is solid that is a landing;
    into a hole, past the floor's end or faster than the bound it is a fall on through."""
    assert fell(faller({"(at top)": Landing(16, ((10, 30),))})) == ["(at top)"]  # x 21.5
    assert fell(faller({"(at top)": Landing(16, ((0, 15), (28, 40)))})) == []  # the hole
    assert fell(faller({"(at top)": Landing(10, ((10, 30),))})) == []  # fell 12
    assert fell(faller({"(at top)": Landing(16, ((10, 30),))}), col=36) == []  # x 37.5
    assert fell(faller({})) == []  # only the regions named
    rising = faller({"(at top)": Landing(16, ((10, 30),))})  # a rise is not a fall
    rising.atoms(square(blank(), 20, 113, RED))
    assert rising.atoms(square(blank(), 20, 101, RED)) == []


@pytest.mark.parametrize(
    ("max_drop", "spans"),
    [(0, ((1, 2),)), (float("nan"), ((1, 2),)), (5, ()), (5, ((3, 1),)), (5, (10, 30))],
    ids=str,
)
def test_a_landing_without_a_drop_or_a_solid_span_is_refused(max_drop: float, spans: Any) -> None:
    with pytest.raises(ValueError, match="Landing needs a finite max_drop > 0 and spans"):
        Landing(max_drop, spans)


def test_a_crossing_must_name_a_region_and_a_fall_a_landing() -> None:
    with pytest.raises(ValueError, match=r"fall_onto names no region: \['\(at tpo\)'\]"):
        faller({"(at tpo)": Landing(16, ((10, 30),))})
    with pytest.raises(ValueError, match="rise_through names no region"):
        climber({"(at tpo)": 16})
    with pytest.raises(ValueError, match=r"a Landing for each region, not for \['\(at top\)'\]"):
        faller({"(at top)": 16})  # type: ignore[dict-item]


def test_a_rise_is_measured_between_positions_as_found_and_survives_a_snapshot() -> None:
    """With a lead the position led past the floor is not what rose: the bound applies to
    the screen's own positions, and the last one found travels in the snapshot."""
    detector = climber({"(at top)": 12}, lead=0.25)
    detector.atoms(square(blank(), 20, 122, RED))  # 76.5
    detector.atoms(square(blank(), 20, 113, RED))  # 85.5 (led 87.75)
    state = detector.get_state()
    assert detector.atoms(square(blank(), 20, 101, RED)) == ["(at top)"]  # found: rose 12
    assert detector.positions["player"] == (21.5, 100.5)  # led 97.5 + 12 / 4
    detector.atoms(square(blank(), 20, 122, RED))  # elsewhere, then back to the snapshot
    detector.set_state(state)
    assert detector.atoms(square(blank(), 20, 101, RED)) == ["(at top)"]  # from 85.5 again
    fresh = climber({"(at top)": 12}, lead=0.25)  # no history: nothing to rise from
    assert fresh.atoms(square(blank(), 20, 101, RED)) == []


def test_pixel_state_round_trips_with_the_lead_history() -> None:
    detector = lead_detector()
    detector.atoms(square(blank(), 38, 100, RED))
    state = detector.get_state()
    assert state == {"places": {"player": "(at left)"}, "previous": {"player": (39.5, 98.5)}}
    detector.atoms(square(blank(), 70, 100, RED))
    detector.set_state(state)
    assert detector.get_state() == state
    assert detector.atoms(square(blank(), 47, 100, RED)) == ["(at right)"]  # led from 39.5


@pytest.mark.parametrize("module", [ram_module, pixels_module])
def test_docstring_examples_run(module) -> None:
    assert doctest.testmod(module).failed == 0
