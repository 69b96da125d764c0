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

The pixel detector sees the same through the screen: its atoms, and the corrections
that a screen drawn a frame before the RAM needs, are in
:mod:`sb3_prl.envs.montezuma_pixels`.
"""

from __future__ import annotations

import operator
from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import DtypeObservation

from sb3_prl.detectors import Flag, PixelDetector, RamDetector, Region
from sb3_prl.detectors.regions import Rect
from sb3_prl.envs.ale_frames import FirstFrames, FrameSkip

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


_ROOM, _DYING, _STATUS = RAM_BYTES["room"], RAM_BYTES["dying"], RAM_BYTES["player_status"]


def _with_any_door(atoms: list[str]) -> list[str]:
    """Add ``(a-door-open)``, the goal, when either door is open."""
    if "(door-open left-door)" in atoms or "(door-open right-door)" in atoms:
        atoms.append("(a-door-open)")
    return atoms


class MontezumaAtoms(ABC):
    """``atoms(env, obs, info)`` for room 1, whatever the observation is.

    It reads the emulator directly, so it works under any observation wrapper. What the
    two detectors share is here: the sticky places are forgotten when the emulator
    starts a new episode (its frame counter goes back), a death under way is remembered
    so that the first living frame after it is seen as a respawn, and snapshots hold
    both. A subclass reads the emulator in :meth:`_read`: :class:`MontezumaRamAtoms`
    the RAM, :class:`~sb3_prl.envs.montezuma_pixels.MontezumaPixelAtoms` the screen.

    The sticky places are state, so give every env its own instance (as
    :func:`montezuma_atoms` and :func:`make_montezuma_env` do).

    :param detector: the detector whose sticky places these are.
    """

    def __init__(self, detector: RamDetector | PixelDetector) -> None:
        self.detector = detector
        self._env: gym.Env | None = None
        self._ale: Any = None
        self._frame = -1
        self._dying = False  # seen dead last call: the next living frame is a respawn

    def __call__(self, env: gym.Env, obs: Any = None, info: Any = None) -> list[str]:
        if env is not self._env:
            self._attach(env)
        frame = self._ale.getEpisodeFrameNumber()
        last_seen = self._frame
        if frame < self._frame or self._frame < 0:
            self._new_episode()
            last_seen = frame  # a new episode: no first frame of it is settled yet
        self._frame = frame
        return _with_any_door(self._read(self._ale, last_seen))

    @abstractmethod
    def _read(self, ale: Any, last_seen: int) -> list[str]:
        """Read the emulator: this frame's atoms, but ``(a-door-open)``.

        :param last_seen: the episode frame number of the last call (this frame's at a
            new episode), to tell a kept first frame of this step from a stale one.
        """

    def _attach(self, env: gym.Env) -> None:
        """Read ``env`` from now on, from the start of an episode. Its emulator is found
        once here: ``env.unwrapped`` walks the wrapper chain."""
        self._env, self._ale = env, env.unwrapped.ale  # type: ignore[attr-defined]
        self._frame = -1

    def _new_episode(self) -> None:
        """Forget what the last episode left: its sticky places and any death."""
        self.detector.reset()
        self._dying = False

    def _respawned(self, dead: bool) -> bool:
        """Whether this living frame is the first after a death; remember a death."""
        respawned = self._dying and not dead
        self._dying = bool(dead)  # a numpy bool from RAM: snapshots hold plain ones
        return respawned

    def get_state(self) -> dict[str, Any]:
        """Everything the atoms remember, for a snapshot: the detector's sticky places
        (and its last positions), the frame seen last and whether a death is under way.

        An emulator restore rewinds the frame counter, which on its own would look like
        a new episode and wipe the places; restoring this after the emulator keeps them.
        A snapshot taken mid-death must also know it, or the respawn would go unseen.
        """
        return {"detector": self.detector.get_state(), "frame": self._frame, "dying": self._dying}

    def set_state(self, state: dict[str, Any]) -> None:
        self.detector.set_state(state["detector"])
        self._frame = int(state["frame"])
        self._dying = bool(state["dying"])


class MontezumaRamAtoms(MontezumaAtoms):
    """Room 1's atoms from the 128 RAM bytes (``ale.getRAM()`` into a reused buffer):
    exact, and a few microseconds a step."""

    detector: RamDetector

    def __init__(self) -> None:
        super().__init__(make_ram_detector())
        self._buffer = np.zeros(128, dtype=np.uint8)

    def _read(self, ale: Any, last_seen: int) -> list[str]:
        buffer = self._buffer
        ale.getRAM(buffer)
        # No single bit tells death apart (the last animation frame has dying == 0),
        # hence code rather than a Flag: the dying counter or a non-living sprite.
        dead = buffer[_DYING] != 0 or int(buffer[_STATUS]) not in ALIVE_STATUSES
        # The first living frame after a death: the player is back at the respawn place.
        # Set before the regions are read, so that a respawn seen on a rectangle agrees,
        # and one seen between rectangles (already on the ladder) does not keep the place
        # of the death. Only room 1 has the start platform; elsewhere the place is kept.
        if self._respawned(dead) and int(buffer[_ROOM]) == 1:
            self.detector.places.place_of("player", RESPAWN_PLACE)
        atoms = self.detector.atoms(buffer)
        atoms.append("(dead)" if dead else "(alive)")
        return atoms


def montezuma_atoms(detector: Literal["ram", "pixels"] = "ram") -> MontezumaAtoms:
    """The atoms function of room 1 for :class:`~sb3_prl.core.wrapper.PlannerGuidedWrapper`.

    :param detector: ``"ram"`` (exact, fast) or ``"pixels"`` (OpenCV on the screen).
    """
    if detector == "ram":
        return MontezumaRamAtoms()
    if detector == "pixels":
        # Imported here: the pixel module builds on this one's tables and base class.
        from sb3_prl.envs.montezuma_pixels import MontezumaPixelAtoms

        return MontezumaPixelAtoms()
    raise ValueError(f"detector must be 'ram' or 'pixels', got {detector!r}")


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


ALE_KWARGS = frozenset(
    {
        "repeat_action_probability",
        "frameskip",
        "max_num_frames_per_episode",
        "mode",
        "difficulty",
        "full_action_space",
        "continuous",
        "continuous_action_threshold",
        "sound_obs",
    }
)
"""ALE's own settings (``gym.make("ALE/...")``'s keywords): the factories take them only in
``ale_kwargs``, so that a keyword of the game is never read as one of the wrapper's."""


def _refuse_bare_ale_keywords(factory: str, keywords: dict[str, Any]) -> None:
    """A clear refusal of ALE's settings passed bare (the factories once took them so)."""
    bare = sorted(ALE_KWARGS & keywords.keys())
    if bare:
        given = ", ".join(f"{name!r}: {keywords[name]!r}" for name in bare)
        raise TypeError(
            f"{factory}() takes ALE's settings only in ale_kwargs, got {', '.join(bare)} "
            f"bare: pass ale_kwargs={{{given}}}"
        )


def make_montezuma_base_env(
    obs: Literal["ram", "pixels"] = "ram",
    *,
    ale_kwargs: dict[str, Any] | None = None,
    render_mode: str | None = None,
    noop_max: int = 30,
    scale_ram: bool = False,
    terminal_on_life_loss: bool = False,
    first_frames: bool = False,
    **refused: Any,
) -> gym.Env:
    """Create the plain ALE game, before any planner guidance.

    :param obs: ``"ram"``: the 128 RAM bytes of ``ALE/MontezumaRevenge-v5`` with its
        defaults (frameskip 4, sticky actions 0.25). ``"pixels"``: the standard Atari
        preprocessing, 84x84 greyscale, max-pooled frame skip, 4 frames stacked.
    :param ale_kwargs: ALE's settings (:data:`ALE_KWARGS`: ``repeat_action_probability``,
        ``frameskip``, ``max_num_frames_per_episode``, ...), passed to ``gymnasium.make``.
        With pixels, ``frameskip`` goes to the preprocessing, which needs the emulator
        itself to skip none; with ``first_frames`` on RAM, to
        :class:`~sb3_prl.envs.ale_frames.FrameSkip`.
    :param render_mode: gymnasium's, passed to ``gymnasium.make``.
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
    :param refused: any other keyword is refused; an ALE setting with the ``ale_kwargs``
        that would pass it.
    """
    _refuse_bare_ale_keywords("make_montezuma_base_env", refused)
    if refused:
        raise TypeError(f"make_montezuma_base_env() takes no {', '.join(sorted(refused))}")
    _import_ale()
    game = {**(ale_kwargs or {}), "render_mode": render_mode}  # a copy: frameskip is popped
    if obs == "ram":
        if first_frames:
            skip = game.pop("frameskip", 4)
            try:
                skip = operator.index(skip)
            except TypeError:
                raise ValueError(
                    f"first_frames needs a fixed frameskip (a whole number), got {skip!r}"
                ) from None
            env = gym.make(ENV_ID, obs_type="ram", frameskip=1, **game)
            env = FrameSkip(FirstFrames(env), skip)
        else:
            env = gym.make(ENV_ID, obs_type="ram", **game)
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

        frame_skip = game.pop("frameskip", 4)
        env = gym.make(ENV_ID, obs_type="rgb", frameskip=1, **game)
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


def make_montezuma_env(
    obs: Literal["ram", "pixels"] = "ram",
    detector: Literal["ram", "pixels"] = "ram",
    *,
    planner: str = "pyperplan",
    render_mode: str | None = None,
    ale_kwargs: dict[str, Any] | None = None,
    scale_ram: bool = False,
    noop_max: int = 30,
    terminal_on_life_loss: bool = False,
    monitor: bool = True,
    monitor_file: str | None = None,
    domain: str | Path | None = None,
    problem: str | Path | None = None,
    first_frames: bool | None = None,
    **options: Any,
) -> gym.Env:
    """Room 1 under PRL: the base env (in SB3's Monitor) in a PlannerGuidedWrapper.

    :param ale_kwargs: ALE's settings (:data:`ALE_KWARGS`), for the game: see
        :func:`make_montezuma_base_env`. Passed bare, they are refused with the
        ``ale_kwargs`` that would pass them.
    :param scale_ram: divide the RAM bytes by 255 (float32 in [0, 1]) for an MLP; the
        detector reads the emulator itself, so it is unaffected.
    :param noop_max: the base env's (pixels only); likewise ``terminal_on_life_loss``.
    :param monitor_file: where SB3's Monitor writes the game episodes' CSV.
    :param domain: the PDDL domain (default: the bundled one); likewise ``problem``.
    :param first_frames: keep each step's first frame (see
        :func:`make_montezuma_base_env`); default: with the pixel detector, which uses it
        (unless the frameskip is random).
        Set it with the RAM detector to read the pixel atoms beside it on the same game.
    :param options: for :class:`~sb3_prl.core.wrapper.PlannerGuidedWrapper`. An unknown
        keyword is refused with the list of accepted ones.
    """
    import inspect

    from sb3_prl.core.wrapper import PlannerGuidedWrapper
    from sb3_prl.planning.domains import domain_files

    _refuse_bare_ale_keywords("make_montezuma_env", options)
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
        own = [
            name for name in inspect.signature(make_montezuma_env).parameters if name != "options"
        ]
        raise TypeError(
            f"make_montezuma_env() got unexpected keyword arguments {unknown}; accepted: "
            f"its own ({', '.join(own)}), the PRL wrapper's {sorted(accepted)} and, "
            f"in ale_kwargs, ALE's {sorted(ALE_KWARGS)}"
        )
    ale_kwargs = ale_kwargs or {}
    if first_frames is None:
        first_frames = _keeps_first_frames(detector, ale_kwargs)
    env = make_montezuma_base_env(
        obs,
        ale_kwargs=ale_kwargs,
        render_mode=render_mode,
        noop_max=noop_max,
        scale_ram=scale_ram,
        terminal_on_life_loss=terminal_on_life_loss,
        first_frames=first_frames,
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
