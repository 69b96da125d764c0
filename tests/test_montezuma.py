"""Montezuma's Revenge room 1: replay the stored 400-point path and watch the atoms.

The path (tests/data/montezuma_path.json, made by benchmarks/montezuma/find_montezuma_path.py)
goes start platform -> rope -> right ladder -> over the skull -> left ladder, jumps at
the key from the left platform, then goes all the way back and out through the right
door, without losing a life.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from itertools import pairwise
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("ale_py")

from sb3_prl.envs.montezuma import (
    ALIVE_STATUSES,
    FATAL_FALL,
    PLACES,
    RAM_BYTES,
    MontezumaAtoms,
    MontezumaRamAtoms,
    make_montezuma_base_env,
    make_montezuma_env,
    make_ram_detector,
    montezuma_atoms,
)
from sb3_prl.envs.montezuma_pixels import MontezumaPixelAtoms, make_pixel_detector
from sb3_prl.planning import GroundedTask, PyperplanPlanner
from sb3_prl.planning.domains import domain_files

PATH = json.loads((Path(__file__).parent / "data" / "montezuma_path.json").read_text())
KEY_STEP, DOOR_STEP = PATH["key_step"], PATH["door_step"]

PIXEL_TOLERANCE = 4
"""Pixel vs RAM player position, in pixels on each axis: the sprite's bounding box changes
with its animation frame, and the screen is drawn a frame before the RAM is read."""

ROUTE_TO_KEY = [
    "start-platform",
    "rope",  # jump right from the start platform, catch the rope while falling
    "right-ladder-top",
    "right-ladder-bottom",
    "lower-right-floor",
    "lower-left-floor",  # over the skull
    "left-ladder-bottom",
    "left-ladder-top",  # the key is taken by a jump from here that lands back here
]


def place(atoms: list[str]) -> str | None:
    return next((atom[4:-1] for atom in atoms if atom.startswith("(at ")), None)


def collapse(places: list[str | None]) -> list[str | None]:
    """The places in the order visited: consecutive repeats dropped."""
    return [p for i, p in enumerate(places) if i == 0 or p != places[i - 1]]


def base_env():
    """The stored path's game, with the first frame of each step kept for the pixel
    detector, as make_montezuma_env keeps it (the RAM detector reads the same game)."""
    return make_montezuma_base_env(
        "ram",
        ale_kwargs={
            "frameskip": PATH["frameskip"],
            "repeat_action_probability": PATH["repeat_action_probability"],
        },
        first_frames=True,
    )


@dataclass
class Replay:
    """Everything observed after reset (index 0) and after each action (index i + 1)."""

    ram: list[np.ndarray] = field(default_factory=list)
    pixel_positions: list[dict] = field(default_factory=list)
    ram_atoms: list[list[str]] = field(default_factory=list)
    pixel_atoms: list[list[str]] = field(default_factory=list)
    rewards: list[float] = field(default_factory=list)


@pytest.fixture(scope="module")
def replay() -> Replay:
    env = base_env()
    env.reset(seed=PATH["seed"])
    ale = env.unwrapped.ale
    ram_atoms, pixel_atoms = montezuma_atoms("ram"), montezuma_atoms("pixels")
    pixels = make_pixel_detector()
    seen = Replay()
    for action in [None, *PATH["actions"]]:
        if action is not None:
            _, reward, terminated, truncated, _ = env.step(action)
            seen.rewards.append(float(reward))
            assert not (terminated or truncated)
        seen.ram.append(ale.getRAM())
        seen.pixel_positions.append(pixels.find(ale.getScreenRGB()))
        seen.ram_atoms.append(ram_atoms(env, None, {}))
        seen.pixel_atoms.append(pixel_atoms(env, None, {}))
    env.close()
    return seen


def test_the_stored_path_is_deterministic_and_scores_400(replay: Replay) -> None:
    assert PATH["repeat_action_probability"] == 0.0
    assert replay.rewards[KEY_STEP] == 100.0
    assert replay.rewards[DOOR_STEP] == 300.0
    assert sum(replay.rewards) == PATH["total_reward"] == 400.0
    lives = [ram[RAM_BYTES["lives"]] for ram in replay.ram]
    assert min(lives) == max(lives)  # no life lost on the way


def test_pixel_player_is_where_the_ram_says_on_every_frame(replay: Replay) -> None:
    for i, (ram, found) in enumerate(zip(replay.ram, replay.pixel_positions, strict=True)):
        x, y = found["player"]
        assert abs(x - ram[RAM_BYTES["player_x"]]) <= PIXEL_TOLERANCE, i
        assert abs(y - ram[RAM_BYTES["player_y"]]) <= PIXEL_TOLERANCE, i


def test_pixel_skull_follows_its_ram_byte(replay: Replay) -> None:
    for ram, found in zip(replay.ram, replay.pixel_positions, strict=True):
        assert abs(found["skull"][0] - ram[RAM_BYTES["skull_x"]]) <= 1


def test_pixel_key_is_seen_until_taken(replay: Replay) -> None:
    assert all(found["key"] is not None for found in replay.pixel_positions[: KEY_STEP + 1])
    assert all(found["key"] is None for found in replay.pixel_positions[KEY_STEP + 2 :])
    assert replay.pixel_positions[0]["key"] == pytest.approx((13.5, 210.5))


def test_key_bit_is_set_from_the_key_step_on(replay: Replay) -> None:
    has_key = [bool(ram[RAM_BYTES["inventory"]] & 0x02) for ram in replay.ram]
    assert not any(has_key[: KEY_STEP + 1])
    assert all(has_key[KEY_STEP + 1 : DOOR_STEP + 1])  # until the door uses the key up
    assert replay.ram[KEY_STEP + 1][RAM_BYTES["objects"]] == 14  # 15: key still in the room
    assert replay.ram[DOOR_STEP + 1][RAM_BYTES["objects"]] == 10  # right door gone too


@pytest.mark.parametrize("detector", ["ram", "pixels"])
def test_both_detectors_walk_the_route_to_the_key(replay: Replay, detector: str) -> None:
    atoms = replay.ram_atoms if detector == "ram" else replay.pixel_atoms
    places = collapse([place(a) for a in atoms[: KEY_STEP + 2]])
    assert places == ROUTE_TO_KEY
    assert "(has-key)" in atoms[KEY_STEP + 2] and "(key-available)" not in atoms[KEY_STEP + 2]


def test_both_detectors_agree_on_the_whole_path_up_to_one_frame(replay: Replay) -> None:
    """Same places in the same order; the screen may show a change one step late."""
    ram_route = collapse([place(a) for a in replay.ram_atoms])
    assert collapse([place(a) for a in replay.pixel_atoms]) == ram_route
    for i in range(1, len(replay.ram_atoms)):
        late = set(replay.pixel_atoms[i]) ^ set(replay.ram_atoms[i])
        assert not late or late <= set(replay.ram_atoms[i - 1]) | set(replay.ram_atoms[i]), i
        # The key is never both held and in the room, even on the screen that shows both.
        assert not {"(has-key)", "(key-available)"} <= set(replay.pixel_atoms[i]), i
    assert set(replay.pixel_atoms[KEY_STEP + 1]) == set(replay.ram_atoms[KEY_STEP + 1])


def test_every_place_change_is_a_move_the_domain_allows(replay: Replay) -> None:
    task = GroundedTask(*domain_files("montezuma"))
    route = collapse([place(a) for a in replay.ram_atoms])
    for here, there in pairwise(route):
        assert f"(move {here} {there})" in task.action_by_name


def test_the_plan_from_the_start_is_the_route_the_path_takes(replay: Replay) -> None:
    task = GroundedTask(*domain_files("montezuma"))
    start = task.state(replay.ram_atoms[0])
    assert start == {"(at start-platform)", "(alive)", "(key-available)"}
    plan = PyperplanPlanner().solve(task, start)
    moves = [a.name.strip("()").split() for a in plan.actions]
    take_key = moves.index(["take-key", "left-ladder-top"])
    to_key = [m[2] for m in moves[:take_key] if m[0] == "move"]
    assert ["start-platform", *to_key] == ROUTE_TO_KEY
    # The goal is an opened door, either one: both are three steps from the start
    # platform (the jump onto its ledge, the walk, the door), and the tie goes to the
    # first by name, the left door.
    assert [a.name for a in plan.actions[-3:]] == [
        "(move start-platform left-ledge)",
        "(move left-ledge left-door)",
        "(open-door left-door)",
    ]
    assert {"(door-open right-door)", "(a-door-open)"} <= set(replay.ram_atoms[DOOR_STEP + 1])


def on_left_platform(ram: np.ndarray) -> bool:
    """Standing (not in the air) inside left-ladder-top's rectangle."""
    x0, y0, x1, y1 = PLACES["left-ladder-top"]
    x, y = ram[RAM_BYTES["player_x"]], ram[RAM_BYTES["player_y"]]
    return ram[RAM_BYTES["player_status"]] == 0 and x0 <= x <= x1 and y0 <= y <= y1


def test_the_key_jump_lands_back_on_the_left_platform(replay: Replay) -> None:
    """The stored path's jump at the key: off the platform and back, never another place."""
    first = next(i for i, a in enumerate(replay.ram_atoms) if place(a) == "left-ladder-top")
    land = next(
        i
        for i in range(KEY_STEP + 1, len(replay.ram))
        if replay.ram[i][RAM_BYTES["player_status"]] == 0  # standing again
    )
    for atoms in (replay.ram_atoms, replay.pixel_atoms):
        assert {place(a) for a in atoms[first : land + 1]} == {"left-ladder-top"}
    assert on_left_platform(replay.ram[land])
    assert set(replay.ram_atoms[land]) == {"(at left-ladder-top)", "(alive)", "(has-key)"}


@pytest.mark.parametrize(
    ("steps_left", "jump"),
    [(1, 1), (2, 1), (0, 12), (3, 12), (2, 11), (4, 11)],  # FIRE, LEFTFIRE, RIGHTFIRE
)
@pytest.mark.parametrize("detector", ["ram", "pixels"])
def test_take_key_is_one_jump_from_the_left_platform(
    detector: str, steps_left: int, jump: int
) -> None:
    """Walk left a little on the left platform, jump: the key is taken, the player lands
    back on the platform, and the only symbolic change is the key's (take-key's subgoal)."""
    env = base_env()
    env.reset(seed=PATH["seed"])
    ale = env.unwrapped.ale
    atoms = montezuma_atoms(detector)
    for action in PATH["actions"][: KEY_STEP - 1]:  # up the left ladder
        env.step(action)
        atoms(env)
    ram = ale.getRAM()
    assert (ram[RAM_BYTES["player_x"]], ram[RAM_BYTES["player_y"]]) == (21, 192)
    before = set(atoms(env))
    assert before == {"(at left-ladder-top)", "(alive)", "(key-available)"}
    seen = []
    for action in [4] * steps_left + [jump] + [0] * 12:
        env.step(action)
        seen.append(set(atoms(env)))
    env.close()
    assert all("(at left-ladder-top)" in a and "(alive)" in a for a in seen)
    assert {frozenset(a) for a in seen} <= {frozenset(before), frozenset(seen[-1])}
    assert seen[-1] == {"(at left-ladder-top)", "(alive)", "(has-key)"}
    assert on_left_platform(ale.getRAM())


@pytest.mark.parametrize(("steps_left", "lands"), [(0, False), (1, False), (2, True), (3, True)])
@pytest.mark.parametrize("detector", ["ram", "pixels"])
def test_the_jump_onto_the_left_ledge_is_its_own_place(
    detector: str, steps_left: int, lands: bool
) -> None:
    """From the start, walk left a little and jump left: from x 69 or 65 the player lands
    on the left ledge, and walking on reaches the door; from x 77 or 73 the jump falls
    short into the gap, a death that reaches neither."""
    env = base_env()
    env.reset(seed=PATH["seed"])
    atoms = montezuma_atoms(detector)
    seen = [place(atoms(env))]
    for action in [4] * steps_left + [12] + [4] * 10:  # LEFT, LEFTFIRE, LEFT...
        env.step(action)
        seen.append(place(atoms(env)))
    env.close()
    route = collapse(seen)
    assert route == (["start-platform", "left-ledge", "left-door"] if lands else ["start-platform"])


@pytest.mark.parametrize("detector", ["ram", "pixels"])
def test_a_lost_life_shows_as_dead_then_respawns_with_the_key(detector: str) -> None:
    """Walk off the left platform after taking the key: a fatal fall to the floor."""
    env = base_env()
    env.reset(seed=PATH["seed"])
    atoms = montezuma_atoms(detector)
    for action in PATH["actions"][: KEY_STEP + 12]:  # standing on the left platform
        env.step(action)
        atoms(env)
    seen = []
    for _ in range(40):
        env.step(3)  # RIGHT, off the edge
        seen.append(atoms(env))
        if place(seen[-1]) == "start-platform":
            break
    dead = [a for a in seen if "(dead)" in a]
    assert dead, "the fall should be fatal"
    assert all(place(a) == "left-ladder-top" for a in dead)  # the landing spot never counts
    respawned = set(seen[-1])
    assert respawned == {"(at start-platform)", "(alive)", "(has-key)"}

    task = GroundedTask(*domain_files("montezuma"))
    during = PyperplanPlanner().solve(task, task.state(dead[0]))
    assert during.actions[0].name == "(respawn left-ladder-top start-platform)"
    after = PyperplanPlanner().solve(task, task.state(respawned))
    assert [a.name for a in after.actions] == [
        "(move start-platform left-ledge)",
        "(move left-ledge left-door)",
        "(open-door left-door)",
    ]


RIGHT, LEFT, DOWN, UPRIGHTFIRE = 3, 4, 5, 14
TO_LEFT_CONVEYOR = [DOWN] * 12  # down the middle ladder; the conveyor carries it left
TO_LOWER_RIGHT_FLOOR = PATH["actions"][:45]  # the stored path, off the right ladder
SKULL_DEATH = frozenset({0xC8, 0xDD})  # ram[30] while the skull's touch dissolves the player
DETECTORS = ["ram", "pixels"]


def ram_dead(ram: np.ndarray) -> bool:
    """The game's own death: the dying counter runs or the sprite is not a living one."""
    return bool(ram[RAM_BYTES["dying"]]) or ram[RAM_BYTES["player_status"]] not in ALIVE_STATUSES


@dataclass
class Death:
    """The atoms and RAM after reset (index 0) and after each action of a fatal sequence."""

    atoms: list[list[str]]
    ram: list[np.ndarray]

    @property
    def dead(self) -> range:
        """The indices of the first death's frames (the game's own, from RAM)."""
        first = next((i for i, ram in enumerate(self.ram) if ram_dead(ram)), len(self.ram))
        end = next((i for i in range(first, len(self.ram)) if not ram_dead(self.ram[i])), None)
        return range(first, len(self.ram) if end is None else end)

    @property
    def respawn(self) -> int:
        """The index of the first living frame after the death."""
        return self.dead.stop


def die(detector: str, actions: list[int], then: int = DOWN, steps: int = 12) -> Death:
    """Play ``actions`` from a fresh game, then ``then`` until ``steps`` past the respawn.

    ``then`` is DOWN by default: held through the death, it shows the respawn first on
    the ladder below the start platform (RAM (77, 225)), in no rectangle, the hard case.
    """
    env = base_env()
    env.reset(seed=PATH["seed"])
    ale = env.unwrapped.ale
    atoms = montezuma_atoms(detector)
    seen = Death([atoms(env)], [ale.getRAM()])
    for action in actions:
        env.step(action)
        seen.atoms.append(atoms(env))
        seen.ram.append(ale.getRAM())
    while seen.respawn == len(seen.ram) or len(seen.ram) < seen.respawn + steps:
        env.step(then)
        seen.atoms.append(atoms(env))
        seen.ram.append(ale.getRAM())
        assert len(seen.ram) < 400, "no death"
    env.close()
    return seen


def assert_dead_then_respawned(seen: Death, where: str) -> None:
    """Dead through the animation at the place of the death ``where``, which the fall or
    the touch never changes; then at the start platform, alive, from the first living
    frame, and there until the climb down reaches the conveyor level."""
    first_dead, respawn = seen.dead[0], seen.respawn
    left = max((i for i in range(first_dead) if place(seen.atoms[i]) != where), default=-1) + 1
    assert left < first_dead, f"never at {where} before the death"
    for atoms in seen.atoms[left:first_dead]:
        assert place(atoms) == where and "(alive)" in atoms  # no false place on the way
    for atoms in seen.atoms[first_dead:respawn]:
        assert "(dead)" in atoms and "(alive)" not in atoms
        assert place(atoms) == where  # where the fall ends never counts
    ram = seen.ram[respawn]
    assert ram[RAM_BYTES["lives"]] == seen.ram[0][RAM_BYTES["lives"]] - 1
    assert (ram[RAM_BYTES["player_x"]], ram[RAM_BYTES["player_y"]]) == (77, 225)
    assert set(seen.atoms[respawn]) == {"(at start-platform)", "(alive)", "(key-available)"}
    bottom = next(i for i in range(respawn, len(seen.ram)) if seen.ram[i][43] == 192)
    assert {place(a) for a in seen.atoms[respawn:bottom]} == {"start-platform"}
    assert place(seen.atoms[bottom]) == "middle-ladder-bottom"


@pytest.mark.parametrize(
    "actions",
    [
        pytest.param([LEFT] * 8, id="left-edge"),  # lands on left-conveyor
        pytest.param([RIGHT] * 8, id="right-edge"),  # lands on right-conveyor
        # Jump onto the ledge right of the platform (x 100), walk back off it: the death
        # begins on the last emulator frame of a step, so its first screen still shows the
        # player in the air over right-conveyor, the HUD unchanged. Only the length of
        # the fall (FATAL_FALL_STEPS) tells the pixel detector.
        pytest.param([RIGHT, UPRIGHTFIRE] + [LEFT] * 8, id="back-off-the-right-ledge"),
    ],
)
@pytest.mark.parametrize("detector", DETECTORS)
def test_a_fall_off_the_start_platform_is_a_death_not_a_place(
    detector: str, actions: list[int]
) -> None:
    """The fall lands on the conveyor level, in a place's rectangle, and kills. The
    screen's first frame of the death shows the living player: the pixel detector must
    read the lost hat, or the fall."""
    seen = die(detector, actions)
    assert seen.ram[seen.dead[0]][RAM_BYTES["player_y"]] == 192
    assert_dead_then_respawned(seen, "start-platform")


@pytest.mark.parametrize("detector", DETECTORS)
def test_a_fall_off_the_left_conveyor_respawns_at_the_start_platform(detector: str) -> None:
    """The place of the death is not the start platform, so a sticky place held through
    the respawn (first seen on the ladder, in no rectangle) would be wrong for the whole
    climb down."""
    seen = die(detector, TO_LEFT_CONVEYOR + [LEFT] * 8)
    assert seen.ram[seen.dead[0]][RAM_BYTES["player_y"]] == 148  # the fall ends on the floor
    assert_dead_then_respawned(seen, "left-conveyor")


@pytest.mark.parametrize("detector", DETECTORS)
def test_touching_the_skull_is_a_death_at_the_place_of_the_touch(detector: str) -> None:
    """Off the right ladder along the stored path, then left into the skull. Its death
    sprite dissolves the player into a few dots: no face, the pixel detector counts them."""
    seen = die(detector, TO_LOWER_RIGHT_FLOOR + [LEFT] * 10)
    assert {int(seen.ram[i][RAM_BYTES["player_status"]]) for i in seen.dead} <= SKULL_DEATH
    assert_dead_then_respawned(seen, "lower-right-floor")


def test_a_fatal_fall_reaches_no_floor_but_the_rope() -> None:
    """The frame before a fatal landing can be in a floor's rectangle (a fall of 2 a
    frame, 8 a step); from ram[88] = FATAL_FALL on, only the rope can be reached."""
    detector = make_ram_detector()
    ram = np.zeros(128, dtype=np.uint8)
    ram[[RAM_BYTES["room"], RAM_BYTES["player_status"]]] = 1, 0xA5
    for x, y, atom in [(89, 193, "(at right-conveyor)"), (109, 200, "(at rope)")]:
        ram[[RAM_BYTES["player_x"], RAM_BYTES["player_y"]]] = x, y
        for falling, expected in [(FATAL_FALL - 1, atom), (FATAL_FALL, "(at rope)")]:
            detector.reset()
            detector.places.place_of("player", "(at rope)")
            ram[RAM_BYTES["falling"]] = falling
            assert detector.atoms(ram)[0] == expected, (x, y, falling)


@pytest.mark.parametrize("when", ["falling", "dying"])
@pytest.mark.parametrize("detector", DETECTORS)
def test_a_snapshot_taken_in_a_fatal_fall_replays_the_same_atoms(detector: str, when: str) -> None:
    """Restored (emulator, then atoms) into an instance that has already seen the death
    and the respawn, a snapshot gives the same atoms again: the atoms' state holds all
    they remember (a death under way, the hats last seen, the fall so far)."""
    actions = TO_LEFT_CONVEYOR + [LEFT] * 8 + [DOWN] * 30
    env = base_env()
    env.reset(seed=PATH["seed"])
    ale = env.unwrapped.ale
    atoms = montezuma_atoms(detector)
    atoms(env)
    snapshots, seen, dead = [], [], []
    for action in actions:
        env.step(action)
        seen.append(atoms(env))
        dead.append(ram_dead(ale.getRAM()))
        snapshots.append((ale.cloneState(), atoms.get_state()))
    first_dead = dead.index(True)
    respawn = dead.index(False, first_dead)
    assert set(seen[respawn]) == {"(at start-platform)", "(alive)", "(key-available)"}
    # The step before the landing (the lost hat shows next); or the last frame of the
    # animation (the respawn shows next).
    start = first_dead - 1 if when == "falling" else respawn - 1
    emulator, state = snapshots[start]
    ale.restoreState(emulator)
    atoms.set_state(state)
    assert atoms.get_state() == state  # all of it put back, nothing of the later frames
    again = []
    for action in actions[start + 1 :]:
        env.step(action)
        again.append(atoms(env))
    env.close()
    assert again == seen[start + 1 :]


def test_atoms_read_the_emulator_whatever_the_observation() -> None:
    env = make_montezuma_base_env(
        "pixels", ale_kwargs={"repeat_action_probability": 0.0}, noop_max=0
    )
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4, 84, 84)
    for detector in ("ram", "pixels"):
        assert set(montezuma_atoms(detector)(env, obs, {})) == {
            "(at start-platform)",
            "(alive)",
            "(key-available)",
        }


def test_base_env_passes_ale_settings_through() -> None:
    settings = {"repeat_action_probability": 0.0, "frameskip": 2}
    env = make_montezuma_base_env("ram", ale_kwargs=settings)
    assert settings == {"repeat_action_probability": 0.0, "frameskip": 2}  # not consumed
    assert env.observation_space.shape == (128,)
    assert env.spec.kwargs["repeat_action_probability"] == 0.0
    assert env.spec.kwargs["frameskip"] == 2
    assert make_montezuma_base_env().spec.kwargs["repeat_action_probability"] == 0.25
    with pytest.raises(ValueError, match="obs must be"):
        make_montezuma_base_env("grey")


@pytest.mark.parametrize("detector", ["ram", "pixels"])
def test_the_stored_path_through_the_prl_wrapper_reaches_the_goal(detector: str) -> None:
    """Each subgoal of the plan, reached in turn by the stored actions."""
    env = make_montezuma_env(detector=detector, ale_kwargs={"repeat_action_probability": 0.0})
    _, info = env.reset(seed=PATH["seed"])
    assert info["subgoal"] == "(move start-platform rope)"
    assert len(info["plan"]) == 20
    assert "(take-key left-ladder-top)" in info["plan"]
    outcomes, game_over = [], False
    for action in [*PATH["actions"], 0]:  # the screen shows the open door a step late
        _, _, terminated, truncated, info = env.step(action)
        if info["subgoal_outcome"]:
            outcomes.append(info["subgoal_outcome"])
        if "game_episode" in info:
            game_over = True
            break
        if terminated or truncated:
            env.reset()
    assert game_over and info["is_success"]
    assert info["game_episode"]["r"] == 400.0
    # One controller episode per subgoal, but where the path jumps onto the right ledge
    # and the plan onto the left one (a tie): that is a deviation, a replan, the walk to
    # the right door and the door.
    assert outcomes == ["achieved"] * 17 + ["deviated", "achieved", "achieved"]


def test_the_prl_id_takes_ales_settings_in_ale_kwargs() -> None:
    env = gym.make(
        "sb3_prl/MontezumaRevenge-PRL-v0",
        ale_kwargs={"repeat_action_probability": 0.0, "frameskip": 5},
    )
    ale = env.unwrapped.ale
    assert ale.getFloat("repeat_action_probability") == 0.0
    assert env.unwrapped._frameskip == 5
    env.close()


@pytest.mark.parametrize(
    ("env_id", "factory"),
    [
        ("sb3_prl/MontezumaRevenge-PRL-v0", "make_montezuma_env"),
        ("sb3_prl/MontezumaRevenge-RAM-v0", "make_montezuma_base_env"),
    ],
)
def test_a_bare_ale_setting_is_refused_with_the_ale_kwargs_that_pass_it(
    env_id: str, factory: str
) -> None:
    """One way in for the game's settings, so that none is taken for the wrapper's."""
    expected = rf"{factory}\(\) takes ALE's settings only in ale_kwargs.*frameskip"
    with pytest.raises(TypeError, match=expected) as refused:
        gym.make(env_id, frameskip=5, repeat_action_probability=0.0)
    assert "ale_kwargs={'frameskip': 5, 'repeat_action_probability': 0.0}" in str(refused.value)


def test_an_unknown_keyword_is_refused_with_the_accepted_ones() -> None:
    with pytest.raises(TypeError, match=r"repeat_action_probabilty.*accepted.*'frameskip'"):
        gym.make("sb3_prl/MontezumaRevenge-PRL-v0", repeat_action_probabilty=0.0)
    with pytest.raises(TypeError, match="make_montezuma_base_env\\(\\) takes no bogus"):
        make_montezuma_base_env(bogus=1)


def test_montezuma_atoms_gives_one_class_per_detector() -> None:
    assert type(montezuma_atoms()) is MontezumaRamAtoms
    assert type(montezuma_atoms("pixels")) is MontezumaPixelAtoms
    assert isinstance(montezuma_atoms("pixels"), MontezumaAtoms)
    with pytest.raises(ValueError, match="detector must be"):
        montezuma_atoms("grey")  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="abstract"):
        MontezumaAtoms(make_ram_detector())  # type: ignore[abstract]


def recorded_game(name: str) -> tuple[dict, gym.Env, MontezumaAtoms, MontezumaAtoms]:
    """A greedy game from tests/data, its base env reset as it was played, and one atoms
    reader per detector, each read once as the PRL wrapper does at a reset."""
    game = json.loads((Path(__file__).parent / "data" / name).read_text())
    env = make_montezuma_base_env(
        "ram",
        ale_kwargs={
            "frameskip": game["frameskip"],
            "repeat_action_probability": game["repeat_action_probability"],
        },
        first_frames=True,
    )
    env.reset(seed=game["seed"])
    ram_atoms, pixel_atoms = montezuma_atoms("ram"), montezuma_atoms("pixels")
    ram_atoms(env, None, {}), pixel_atoms(env, None, {})
    return game, env, ram_atoms, pixel_atoms


def test_the_screen_shows_a_door_open_on_the_step_the_key_opens_it() -> None:
    """In the headline model's greedy game the screen that shows the key gone from the
    inventory still draws the door; the pixel atoms open it there, as the RAM does, so
    the attempt at (open-door left-door) succeeds instead of failing on a lost key."""
    game, env, ram_atoms, pixel_atoms = recorded_game("montezuma_headline_game.json")
    reward = 0.0
    for action in game["actions"]:
        _, r, *_ = env.step(action)
        reward += float(r)
        ram, pixels = set(ram_atoms(env, None, {})), set(pixel_atoms(env, None, {}))
    env.close()
    assert reward == 400.0 and "(door-open left-door)" in ram  # the last step opens it
    assert pixels == ram


CLIMB_THEN_JUMP = ["(at right-ladder-bottom)", "(at right-ladder-top)", "(at rope)"]
JUMP_THEN_CLIMB = ["(at rope)", "(at right-ladder-top)", "(at right-ladder-bottom)"]
WALK_THEN_CLIMB = ["(at lower-left-floor)", "(at left-ladder-bottom)", "(at left-ladder-top)"]


@pytest.mark.parametrize(
    ("name", "passage"),
    [
        ("montezuma_ladder_game.json", CLIMB_THEN_JUMP),
        ("montezuma_fall_game.json", JUMP_THEN_CLIMB),
        ("montezuma_walk_game.json", WALK_THEN_CLIMB),
    ],
)
def test_both_detectors_see_the_same_places_in_order_where_a_floor_is_passed_in_a_step(
    name: str, passage: list[str]
) -> None:
    """Greedy games where the player is in a place for one step only. In one it climbs
    off the right ladder and jumps at once; in another a jump from the rope lands on the
    right ladder's top and goes straight on down the ladder. Either way the RAM reads the
    floor for that step and the screen (a frame late) shows the player on either side of
    it, never on it: a rise through the floor, or a fall onto its solid part, counts as
    reaching it. In the third a walk from a stop reaches the left ladder's foot at its
    last unit and turns into the climb: the walk is led by one frame's step. So the
    pixel atoms visit the same places in the same order as the RAM's."""
    game, env, ram_atoms, pixel_atoms = recorded_game(name)
    routes: dict[str, list[str]] = {"ram": [], "pixels": []}
    for action in [*game["actions"], 0]:  # the screen shows the open door a step late
        env.step(action)
        for detector, atoms in (("ram", ram_atoms), ("pixels", pixel_atoms)):
            place = next((a for a in atoms(env, None, {}) if a.startswith("(at ")), None)
            if place is not None and place not in routes[detector][-1:]:
                routes[detector].append(place)
    env.close()
    route = routes["ram"]
    assert any(route[i : i + 3] == passage for i in range(len(route)))
    assert routes["pixels"] == route


def parted_runs(first_frames: bool, seed: int = 1, steps: int = 3_300) -> list[int]:
    """Random play's runs of steps in a row whose places differ between the detectors."""
    env = make_montezuma_base_env("ram", first_frames=first_frames)
    env.reset(seed=seed)
    ram_atoms, pixel_atoms = montezuma_atoms("ram"), montezuma_atoms("pixels")
    ram_atoms(env, None, {}), pixel_atoms(env, None, {})
    runs, run = [], 0
    for action in np.random.default_rng(seed).integers(0, env.action_space.n, steps):
        _, _, terminated, truncated, _ = env.step(int(action))
        same = place(ram_atoms(env, None, {})) == place(pixel_atoms(env, None, {}))
        run = 0 if same else run + 1
        runs.append(run)
        if terminated or truncated:
            env.reset()
            ram_atoms(env, None, {}), pixel_atoms(env, None, {})
    env.close()
    return runs


def test_a_place_the_screen_shows_for_one_frame_parts_the_detectors_for_a_step_only() -> None:
    """At step 3185 of seed 1's random play the player jumps off the middle ladder's
    foot: the last frame, a frame before the RAM is read, still shows it standing on the
    left conveyor, and the RAM, already in the air, never reads that place. With the
    first frame of the next step, which shows the state the RAM read, the sticky place
    is put right a step later; without it the places stay parted until the next landing."""
    assert max(parted_runs(first_frames=True)) <= 2
    assert max(parted_runs(first_frames=False)) >= 10
