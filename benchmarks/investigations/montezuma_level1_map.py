"""Map Montezuma's Revenge level 1 on the emulator: rooms, exits, items, doors, hazards.

Issue 34 (the first level, 24 rooms, as a PRL env) needs facts checked on the emulator,
not taken from annotations (AtariARI, OC_Atari, Go-Explore's and DAQN's code disagree
in places). This script gathers them with a Go-Explore-style search (Ecoffet et al.,
2019; own code) over ALE states, restored with ``cloneState``/``restoreState``, sticky
actions off and the frameskip of room 1's path (4), so every action sequence it saves
replays exactly from ``reset(seed=...)``.

* A cell is (level, room, x // 8, y // 8, inventory) of the RAM (``ram[57]``, ``ram[3]``,
  ``ram[42]``, ``ram[43]``, ``ram[65]``); lives are not part of it. A cell keeps the
  first state that reached it, replaced by one with a higher score or, at the same
  score, a shorter action sequence. Only states where the player stands, climbs or
  hangs are kept: not in the air or falling (``ram[88]`` > 0), and never after a life
  was lost (a death ends an exploration; it is recorded, never expanded).
* Each iteration picks a zone, (level, room, inventory), with weight (1 + keys held) /
  sqrt(1 + times chosen), so a new room or a new inventory is explored at once, then a
  cell in it, weighted toward rarely chosen and rarely seen cells, and plays random
  actions from it (each kept with probability ``--repeat-action``).
* The archive starts from reset and from every step of tests/data/montezuma_path.json
  (room 1's key taken, its right door opened).
* The emulator is stepped one frame at a time inside each agent step (the same game as
  ALE's frameskip: ``AtariEnv.step`` calls ``ale.act`` frameskip times), so room changes,
  inventory and score changes and deaths are seen on their exact frame.

It records, as it goes: every room reached; every room change (the player's RAM (x, y)
on the last frame in the old room and on the frame after ram[3] changed, when x, y and
ram[66] have caught up, and the RAM bytes that changed); every inventory, score or
level change (room, position, inventory before/after, the BCD score's delta against
ALE's reward on that frame, the object-type byte ``ram[49]`` before, the bytes that
changed then and 8 frames later);
every death (room, last living position, sprite, frames fallen, last standing
position; the first deaths of each room are followed with NOOPs to the respawn);
the positions stood on (per room and sprite ``ram[30]``); how often each RAM byte
changes from one frame to the next (so that the bytes an event changes can be told from
counters); the RAM on entering each room; one replayable action sequence from reset per
room (the shortest found), the deepest path (most rooms, then score) and the best
score. Every fact in map.json carries its count of observations.

Output, in ``--out`` (benchmarks/results/montezuma_level1/ by default):
  map.json        the facts, summarised (rewritten every --save-every seconds)
  raw.json.gz     the raw counts, for resuming and re-summarising
  paths.json      action sequences from reset, each replayed through ``env.step`` and
                  checked (room, x and y reached, no life lost) at the end of a run
  archive.pkl.gz  the archive of cells with their emulator states (not committed: a rerun
                  resumes from it; without it, from paths.json's sequences)

Run (each run adds to the same records; --minutes is wall time):
    python benchmarks/investigations/montezuma_level1_map.py --minutes 12 --seed 0
    python benchmarks/investigations/montezuma_level1_map.py --summary-only  # map.json again
"""

from __future__ import annotations

import gzip
import json
import math
import os
import pickle
import random
import re
import sys
import time
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sb3_prl.envs.montezuma import ENV_ID, make_montezuma_base_env

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import parse_args

REPO = Path(__file__).resolve().parents[2]
PATH_FILE = REPO / "tests" / "data" / "montezuma_path.json"
OUT = REPO / "benchmarks" / "results" / "montezuma_level1"

# RAM bytes read by the search (their meanings are what this script checks).
ROOM, STATUS, X, Y, OBJ_TYPE, DYING, LEVEL, LIVES, INV, FALL = 3, 30, 42, 43, 49, 55, 57, 58, 65, 88
OBJ, OBJ_TABLE = 66, 67
"""ram[66]: the current room's objects (a nibble); ram[67 + room // 2]: every room's, the
high nibble for an even room, the low one for an odd room (the hypothesis checked)."""
SCORE = (19, 20, 21)
AIR = 0xA5
FALLING = 0x100  # a position while ram[88] > 0 (falling), whatever the sprite
KEY_BITS = 0x02 | 0x04 | 0x08 | 0x10  # what may be keys (the emulator shows 0x02, 0x04)
DEATH_SPRITES = frozenset({0xBA, 0xC9, 0xC8, 0xDD})
STAND = (0x00, 0x2A)  # standing, running (the repo's room-1 reading of ram[30])
LADDER = (0x3E, 0x52)
ROPE = (0x7B, 0x90)
ACTIONS = (0, 1, 2, 3, 4, 5, 11, 12)  # NOOP FIRE UP RIGHT LEFT DOWN RIGHTFIRE LEFTFIRE
DIFF_DELAY = 8  # frames after an event for the second byte diff

# Public annotations this script checks (read from the projects' code, not copied).
GO_EXPLORE_PYRAMID = [
    [-1, -1, -1, 0, 1, 2, -1, -1, -1],
    [-1, -1, 3, 4, 5, 6, 7, -1, -1],
    [-1, 8, 9, 10, 11, 12, 13, 14, -1],
    [15, 16, 17, 18, 19, 20, 21, 22, 23],
]
OC_ATARI_OBJECT_TYPES = {
    1: "jewel",
    2: "sword",
    3: "amulet",
    4: "key",
    5: "skull",
    6: "torch",
    7: "snake",
    8: "snake",
    9: "spider",
    10: "spider",
}
"""ram[49], the current room's object, as OC_Atari's montezuma RAM detector reads it."""
OC_ATARI_INVENTORY_BITS = {0x80: "torch", 0x40: "sword 1", 0x20: "sword 2", 0x10: "key 1"}
OC_ATARI_INVENTORY_BITS[0x08] = "key 2"
GO_EXPLORE_KEY_BITS = 0x02 | 0x04 | 0x08
ATARIARI = {"items_in_inventory_count": 61, "room_state": 62, "level": 57, "num_lives": 58}


@dataclass
class Args:
    minutes: float = 12.0  # wall-clock budget of this run's search (the summary comes after)
    out: Path = OUT  # the results folder (resumed from if it holds a previous run)
    seed: int = 0  # of the emulator's reset and, with the run's index, of the search
    frameskip: int = 4  # emulator frames per action (room 1's path: 4)
    explore_steps: int = 100  # actions of random exploration from a restored cell
    repeat_action: float = 0.9  # chance to keep the previous random action
    cell_size: int = 8  # a cell's side in RAM x and y
    save_every: float = 60.0  # seconds between saves of map.json and raw.json.gz
    archive_every: float = 240.0  # seconds between saves of archive.pkl.gz
    follow_deaths: int = 12  # deaths per room followed with NOOPs to the respawn
    diff_cap: int = 200  # byte diffs kept per room change or event kind
    entry_cap: int = 300  # room entries whose RAM is counted, per room
    summary_only: bool = False  # only rewrite map.json (and the table) from raw.json.gz
    verify: bool = True  # replay paths.json's sequences through env.step at the end


# ----------------------------------------------------------------------------- records


def new_raw() -> dict[str, Any]:
    return {
        "version": 1,
        "runs": [],
        "rooms": {},  # room -> {"first": {...}, "entries": n}
        "positions": Counter(),  # (room, sprite or FALLING, x, y) -> steps ending there, alive
        "positions_version": 3,  # ram[88] > 0 counts as FALLING; a room-change frame is skipped
        "transitions": {},  # (from, to) -> counts
        "entry_ram": {},  # room -> {"n": n, "bytes": {byte: Counter(value)}}
        "events": {},  # (room, inv_b, inv_a, dscore, level_b, level_a, obj_type) -> counts
        "deaths": {},  # room -> counts
        "byte_changes": {},  # room -> per byte, sampled frames where it differs from the last
        "byte_frames": {},  # room -> frames sampled (each step's last frame)
        "score_frames": Counter(),  # (bcd delta, ALE reward) on frames with either
        "lives_values": Counter(),
        "level_values": Counter(),
        "inventory_values": Counter(),  # (room, inventory) over kept cells' steps
        "object_table_on_entry": Counter(),  # (room, ram[66] == the room's table nibble)
        "totals": {"steps": 0, "frames": 0, "iterations": 0, "cpu_s": 0.0, "wall_s": 0.0},
    }


_NUMERIC_KEY = re.compile(r"^-?\d+(,-?\d+)*$")


def encode(obj: Any) -> Any:
    """JSON-able: tuple keys as "a,b,c", Counters as dicts, numpy ints as ints."""
    if isinstance(obj, dict):
        return {
            (",".join(str(int(k)) for k in key) if isinstance(key, tuple) else str(key)): encode(
                value
            )
            for key, value in obj.items()
        }
    if isinstance(obj, (list, tuple)):
        return [encode(v) for v in obj]
    if isinstance(obj, (bytes, bytearray)):
        return list(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def decode(obj: Any) -> Any:
    """The inverse of :func:`encode`: numeric keys back to ints or tuples, and a dict
    of numeric keys and int values back to a Counter."""
    if isinstance(obj, dict):
        if not obj:
            return Counter()  # an empty record of counts (a Counter is a dict too)
        out: dict[Any, Any] = {}
        numeric = True
        for key, value in obj.items():
            if _NUMERIC_KEY.match(key):
                parts = tuple(int(p) for p in key.split(","))
                out[parts[0] if len(parts) == 1 else parts] = decode(value)
            else:
                numeric = False
                out[key] = decode(value)
        if numeric and all(isinstance(v, int) for v in out.values()):
            return Counter(out)
        return out
    if isinstance(obj, list):
        return [decode(v) for v in obj]
    return obj


def relative(value: Any) -> str:
    """A setting as text; a path inside the repository relative to its root."""
    if isinstance(value, Path) and value.resolve().is_relative_to(REPO):
        return str(value.resolve().relative_to(REPO))
    return str(value)


def atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def bcd_score(ram: np.ndarray) -> int:
    total = 0
    for index in SCORE:
        byte = int(ram[index])
        total = total * 100 + (byte >> 4) * 10 + (byte & 15)
    return total


def bits(value: int) -> list[str]:
    return [f"0x{1 << b:02x}" for b in range(8) if value >> b & 1]


# ----------------------------------------------------------------------------- search


class Cell:
    __slots__ = ("chosen", "mask", "score", "seen", "state", "traj")

    def __init__(self, state: Any, traj: bytes, score: int, mask: int) -> None:
        self.state, self.traj, self.score, self.mask = state, traj, score, mask
        self.chosen = 0
        self.seen = 0


class Search:
    def __init__(self, args: Args, raw: dict[str, Any], paths: dict[str, Any]) -> None:
        self.args = args
        self.raw = raw
        self.paths = paths
        self.env = make_montezuma_base_env(
            "ram",
            ale_kwargs={"frameskip": args.frameskip, "repeat_action_probability": 0.0},
        )
        self.env.reset(seed=args.seed)
        self.ale = self.env.unwrapped.ale  # type: ignore[attr-defined]
        action_set = self.env.unwrapped._action_set  # type: ignore[attr-defined]
        self.ale_actions = [action_set[a] for a in range(len(action_set))]
        self.reset_state = self.ale.cloneState()
        self.cur = np.zeros(128, np.uint8)
        self.other = np.zeros(128, np.uint8)
        self.ale.getRAM(self.cur)
        self.changes = np.zeros((256, 128), np.int64)
        self.change_frames = np.zeros(256, np.int64)
        self.cells: dict[tuple[int, ...], Cell] = {}
        self.zones: dict[tuple[int, int, int], list[tuple[int, ...]]] = {}
        self.zone_chosen: Counter[tuple[int, int, int]] = Counter()
        self.pending: list[list[Any]] = []  # [frames left, kind, payload]
        self.run_index = len(raw["runs"])
        self.t0 = time.perf_counter()
        self.cpu0 = time.process_time()
        self.steps = self.frames = self.iterations = 0
        # the exploration under way
        self.traj = bytearray()
        self.score = 0
        self.mask = 0
        self.last_ground = (0, 0)
        self.settled_room = -1

    # -- bookkeeping of the exploration under way

    def load_from(self, cell: Cell) -> None:
        self.ale.restoreState(cell.state)
        self.ale.getRAM(self.cur)
        self.traj = bytearray(cell.traj)
        self.score, self.mask = cell.score, cell.mask
        self.last_ground = (int(self.cur[X]), int(self.cur[Y]))
        self.settled_room = int(self.cur[ROOM])
        self.pending.clear()

    def load_reset(self) -> None:
        self.ale.restoreState(self.reset_state)
        self.ale.getRAM(self.cur)
        self.traj = bytearray()
        self.score = bcd_score(self.cur)
        self.mask = 1 << int(self.cur[ROOM])
        self.last_ground = (int(self.cur[X]), int(self.cur[Y]))
        self.settled_room = int(self.cur[ROOM])
        self.pending.clear()

    def stamp(self) -> dict[str, Any]:
        return {
            "run": self.run_index,
            "run_wall_s": round(time.perf_counter() - self.t0, 1),
            "run_steps": self.steps,
            "total_steps": self.raw["totals"]["steps"] + self.steps,
            "actions_from_reset": len(self.traj),
        }

    # -- one action, frame by frame

    def step(self, action: int) -> bool:
        """Play one action; False when the player started dying (or the game ended)."""
        ale, fire = self.ale, self.ale_actions[action]
        self.traj.append(action)
        self.steps += 1
        for _ in range(self.args.frameskip):
            reward = ale.act(fire)
            prev, cur = self.cur, self.other
            ale.getRAM(cur)
            self.cur, self.other = cur, prev
            self.frames += 1
            if self.pending:
                self._run_pending(cur)
            if (
                reward
                or cur[ROOM] != prev[ROOM]
                or cur[INV] != prev[INV]
                or cur[DYING] != 0
                or cur[LIVES] != prev[LIVES]
                or cur[LEVEL] != prev[LEVEL]
                or cur[21] != prev[21]
                or cur[20] != prev[20]
                or cur[19] != prev[19]
            ) and not self._event(reward, prev, cur):
                return False
        return True

    def _run_pending(self, cur: np.ndarray) -> None:
        keep = []
        for item in self.pending:
            item[0] -= 1
            if item[0] > 0:
                keep.append(item)
                continue
            kind, payload = item[1], item[2]
            if kind == "second-frame":
                self._entered(payload[0], payload[1], cur, payload[2])
            elif kind == "later-diff":
                record, before = payload
                self._count_diff(record, "diff_later", before, cur)
        self.pending = keep

    def _count_diff(self, record: dict[str, Any], name: str, a: np.ndarray, b: np.ndarray) -> None:
        diff = record.setdefault(name, {})
        for index in np.flatnonzero(a != b):
            diff.setdefault(int(index), Counter())[(int(a[index]), int(b[index]))] += 1
        record[name + "_n"] = record.get(name + "_n", 0) + 1

    def _event(self, reward: float, prev: np.ndarray, cur: np.ndarray) -> bool:
        raw, cap = self.raw, self.args.diff_cap
        room_b, room_a = int(prev[ROOM]), int(cur[ROOM])
        if room_a != room_b:
            self._transition(prev, cur)
        dscore = bcd_score(cur) - bcd_score(prev)
        if reward or dscore:
            raw["score_frames"][(dscore, int(reward))] += 1
        if (
            dscore
            or reward
            or cur[INV] != prev[INV]
            or cur[LEVEL] != prev[LEVEL]
            or cur[LIVES] > prev[LIVES]
        ):
            key = (
                room_a,
                int(prev[INV]),
                int(cur[INV]),
                dscore,
                int(prev[LEVEL]),
                int(cur[LEVEL]),
                int(prev[OBJ_TYPE]),
            )
            record = raw["events"].get(key)
            if record is None:
                record = raw["events"][key] = {"count": 0, "where": Counter(), "reward": Counter()}
                record["first"] = self.stamp()
            record["count"] += 1
            record["where"][(int(prev[X]), int(prev[Y]))] += 1
            record["reward"][int(reward)] += 1
            if cur[LIVES] > prev[LIVES]:
                record["lives_up"] = record.get("lives_up", 0) + 1
            if record.get("diff_n", 0) < cap:
                self._count_diff(record, "diff", prev, cur)
                self.pending.append([DIFF_DELAY, "later-diff", (record, prev.copy())])
            self.score = bcd_score(cur)
        if cur[DYING] != 0 or cur[LIVES] < prev[LIVES]:
            self._death(prev, cur)
            return False
        return not self.ale.game_over()

    def _transition(self, prev: np.ndarray, cur: np.ndarray) -> None:
        raw = self.raw
        room_b, room_a = int(prev[ROOM]), int(cur[ROOM])
        key = (room_b, room_a)
        record = raw["transitions"].get(key)
        if record is None:
            record = raw["transitions"][key] = {
                "count": 0,
                "pairs": Counter(),
                "xy_on_room_frame_same_as_before": Counter(),
                "dying": 0,
            }
            record["first"] = self.stamp()
        record["count"] += 1
        # The room byte changes a frame before the position: on this frame x, y are
        # still the old room's; the new room's position is read on the next frame.
        record["xy_on_room_frame_same_as_before"][
            int(int(cur[X]) == int(prev[X]) and int(cur[Y]) == int(prev[Y]))
        ] += 1
        if cur[DYING] != 0:
            record["dying"] += 1
        self.pending.append([1, "second-frame", (record, prev.copy(), room_a)])
        self.mask |= 1 << room_a
        rooms = raw["rooms"]
        if room_a not in rooms:
            rooms[room_a] = {"first": self.stamp(), "entries": 0}
            print(
                f"  new room {room_a:2d} from {room_b:2d} at run {self.run_index} "
                f"{time.perf_counter() - self.t0:6.1f}s (steps {self.steps})",
                flush=True,
            )
        rooms[room_a]["entries"] += 1

    def _entered(
        self, record: dict[str, Any], prev: np.ndarray, cur: np.ndarray, room: int
    ) -> None:
        """The frame after a room change: the positions, the bytes changed, the RAM."""
        record["pairs"][(int(prev[X]), int(prev[Y]), int(cur[X]), int(cur[Y]))] += 1
        if record.get("diff_n", 0) < self.args.diff_cap:
            self._count_diff(record, "diff", prev, cur)
        if int(cur[ROOM]) == room and room < 2 * (128 - OBJ_TABLE):
            # ram[66] against the nibble of the per-room table (the hypothesis checked)
            table = int(cur[OBJ_TABLE + room // 2])
            nibble = table >> 4 if room % 2 == 0 else table & 15
            self.raw["object_table_on_entry"][(room, int(int(cur[OBJ]) == nibble))] += 1
        entry = self.raw["entry_ram"].setdefault(room, {"n": 0, "bytes": {}})
        if entry["n"] < self.args.entry_cap and int(cur[ROOM]) == room:
            entry["n"] += 1
            for index, value in enumerate(cur.tolist()):
                entry["bytes"].setdefault(index, Counter())[value] += 1

    def _death(self, prev: np.ndarray, cur: np.ndarray) -> None:
        """A death started (ram[55] set, or a life lost): record it, follow the first few
        with NOOPs to the respawn (the player's position jumps), never expand it."""
        raw = self.raw
        room = int(cur[ROOM])
        record = raw["deaths"].get(room)
        if record is None:
            record = raw["deaths"][room] = {
                "count": 0,
                "where": Counter(),
                "lives_drop_on_start_frame": Counter(),
                "ram55_on_start_frame": Counter(),
                "followed": 0,
                "ram55_zero_after": Counter(),
                "respawn_after": Counter(),
                "respawn": Counter(),
                "lives_drop_during_follow": Counter(),
            }
        record["count"] += 1
        record["where"][
            (
                int(prev[X]),
                int(prev[Y]),
                int(prev[STATUS]),
                int(prev[FALL]),
                self.last_ground[0],
                self.last_ground[1],
            )
        ] += 1
        record["lives_drop_on_start_frame"][int(prev[LIVES]) - int(cur[LIVES])] += 1
        record["ram55_on_start_frame"][int(cur[DYING])] += 1
        if record["followed"] >= self.args.follow_deaths:
            return
        record["followed"] += 1
        ale, noop = self.ale, self.ale_actions[0]
        lives0, x0, y0, room0 = int(cur[LIVES]), int(cur[X]), int(cur[Y]), int(cur[ROOM])
        ram = np.zeros(128, np.uint8)
        zero_at = respawn_at = None
        for frame in range(1, 400):
            ale.act(noop)
            ale.getRAM(ram)
            self.frames += 1
            if zero_at is None and ram[DYING] == 0:
                zero_at = frame
            x, y = int(ram[X]), int(ram[Y])
            if abs(x - x0) + abs(y - y0) > 4 or int(ram[ROOM]) != room0:
                respawn_at = frame
                record["respawn"][(int(ram[ROOM]), x, y)] += 1
                break
        record["ram55_zero_after"][-1 if zero_at is None else zero_at] += 1
        record["respawn_after"][-1 if respawn_at is None else respawn_at] += 1
        record["lives_drop_during_follow"][lives0 - int(ram[LIVES])] += 1

    # -- the archive

    def offer(self) -> None:
        """Keep the current state as its cell's if it is new or better (and grounded)."""
        cur = self.cur
        status = int(cur[STATUS])
        if cur[FALL] != 0 or cur[DYING] != 0 or status == AIR or status in DEATH_SPRITES:
            return
        x, y = int(cur[X]), int(cur[Y])
        self.last_ground = (x, y)
        size = self.args.cell_size
        key = (int(cur[LEVEL]), int(cur[ROOM]), x // size, y // size, int(cur[INV]))
        cell = self.cells.get(key)
        if cell is not None and (
            self.score < cell.score
            or (self.score == cell.score and len(self.traj) >= len(cell.traj))
        ):
            cell.seen += 1
            return
        self.raw["inventory_values"][(key[1], key[4])] += 1
        if cell is None:
            cell = Cell(self.ale.cloneState(), bytes(self.traj), self.score, self.mask)
            self.cells[key] = cell
            self.zones.setdefault(key[:2] + key[4:], []).append(key)
        else:
            cell.state, cell.traj = self.ale.cloneState(), bytes(self.traj)
            cell.score, cell.mask = self.score, self.mask
        self._best_paths(cell)

    def _best_paths(self, cell: Cell) -> None:
        rooms = bin(cell.mask).count("1")
        for name, rank in (
            ("deepest", (rooms, cell.score, -len(cell.traj))),
            ("best_score", (cell.score, rooms, -len(cell.traj))),
        ):
            old = self.paths.get(name)
            if old is None or tuple(rank) > tuple(old["rank"]):
                self.paths[name] = self._path_record(cell.traj, cell.score, cell.mask)
                self.paths[name]["rank"] = list(rank)

    def _path_record(self, traj: bytes, score: int, mask: int) -> dict[str, Any]:
        cur = self.cur
        return {
            "actions": bytes(traj),
            "length": len(traj),
            "score": score,
            "rooms_visited": [r for r in range(128) if mask >> r & 1],
            "end": {
                "room": int(cur[ROOM]),
                "x": int(cur[X]),
                "y": int(cur[Y]),
                "inventory": int(cur[INV]),
                "level": int(cur[LEVEL]),
            },
            "found": self.stamp(),
            "verified": None,
        }

    def room_path(self) -> None:
        """Keep the current sequence as its room's if it is the first or the shortest."""
        room = int(self.cur[ROOM])
        old = self.paths["rooms"].get(room)
        if old is None or len(self.traj) < old["length"]:
            self.paths["rooms"][room] = self._path_record(self.traj, self.score, self.mask)

    def choose(self, rng: random.Random) -> Cell:
        zones = list(self.zones)
        # A zone is (level, room, inventory): rarely chosen first, and one more share for
        # each key held, since keys open doors, the way to the rooms not reached yet.
        zone = rng.choices(
            zones,
            [
                (1 + bin(z[2] & KEY_BITS).count("1")) / math.sqrt(1 + self.zone_chosen[z])
                for z in zones
            ],
        )[0]
        self.zone_chosen[zone] += 1
        keys = self.zones[zone]
        cells = [self.cells[k] for k in keys]
        weights = [1 / math.sqrt(1 + c.chosen) + 0.5 / math.sqrt(1 + c.seen / 10) for c in cells]
        cell = rng.choices(cells, weights)[0]
        cell.chosen += 1
        return cell

    def play(self, actions: list[int] | bytes) -> int:
        """Play a sequence from the state loaded, offering every step; how many played."""
        for done, action in enumerate(actions):
            if not self.step(int(action)):
                return done
            self.after_step(count_positions=False)
        return len(actions)

    def after_step(self, count_positions: bool) -> None:
        """At the end of a step: count the position, keep the state, the room's path."""
        if self.pending and any(item[1] == "second-frame" for item in self.pending):
            return  # ram[3] changed on the step's last frame: x, y, ram[66] are still old
        cur = self.cur
        room = int(cur[ROOM])
        if count_positions:
            self.changes[room] += cur != self.other
            self.change_frames[room] += 1
            sprite = int(cur[STATUS]) if cur[FALL] == 0 else FALLING
            self.raw["positions"][(room, sprite, int(cur[X]), int(cur[Y]))] += 1
        if room != self.settled_room:
            self.settled_room = room
            self.room_path()
        self.offer()

    def seed_archive(self, saved: bool) -> None:
        """The reset state, room 1's stored path and (``saved``) paths.json's sequences."""
        self.load_reset()
        self.raw["rooms"].setdefault(int(self.cur[ROOM]), {"first": self.stamp(), "entries": 0})
        self.room_path()
        self.offer()
        sequences = [json.loads(PATH_FILE.read_text())["actions"]]
        if saved:
            sequences += [p["actions"] for p in self.paths["rooms"].values()]
            sequences += [
                self.paths[n]["actions"] for n in ("deepest", "best_score") if n in self.paths
            ]
        for actions in sequences:
            self.load_reset()
            played = self.play(actions)
            if played < len(actions):
                print(f"  a seeding sequence died after {played} of {len(actions)} actions")

    def explore(self, rng: random.Random) -> None:
        cell = self.choose(rng)
        self.load_from(cell)
        action = rng.choice(ACTIONS)
        for _ in range(self.args.explore_steps):
            if rng.random() > self.args.repeat_action:
                action = rng.choice(ACTIONS)
            if not self.step(action):
                break
            self.after_step(count_positions=True)
            if self.ale.game_over():
                break
        self.iterations += 1

    # -- saving

    def archive_path(self) -> Path:
        return self.args.out / "archive.pkl.gz"

    def archive_checks(self) -> None:
        """Read the RAM of every kept state (all alive, grounded) to test byte meanings."""
        ram = np.zeros(128, np.uint8)
        record: dict[str, Counter] = {
            name: Counter()
            for name in (
                "inv_ram101",
                "inv_ram61",
                "room_ram62",
                "lives",
                "level",
                "room_nibble_agrees",
                "ram101_is_popcount_inv",
                "nibble_mismatch_is_a_neighbours",
            )
        }
        neighbours: dict[int, set[int]] = {}
        for a, b in self.raw["transitions"]:
            neighbours.setdefault(b, set()).add(a)

        def nibble_of(ram: np.ndarray, room: int) -> int:
            table = int(ram[OBJ_TABLE + room // 2])
            return table >> 4 if room % 2 == 0 else table & 15

        for cell in self.cells.values():
            self.ale.restoreState(cell.state)
            self.ale.getRAM(ram)
            inv, room = int(ram[INV]), int(ram[ROOM])
            record["inv_ram101"][(inv, int(ram[101]))] += 1
            record["inv_ram61"][(inv, int(ram[61]))] += 1
            record["room_ram62"][(room, int(ram[62]))] += 1
            record["lives"][int(ram[LIVES])] += 1
            record["level"][int(ram[LEVEL])] += 1
            agrees = int(ram[OBJ]) == nibble_of(ram, room)
            record["room_nibble_agrees"][int(agrees)] += 1
            if not agrees:  # a state on the frame ram[3] changed: ram[66] still the old room's?
                old = {nibble_of(ram, r) for r in neighbours.get(room, ())}
                record["nibble_mismatch_is_a_neighbours"][int(int(ram[OBJ]) in old)] += 1
            record["ram101_is_popcount_inv"][int(int(ram[101]) == bin(inv).count("1"))] += 1
        self.raw["archive_checks"] = {"cells": len(self.cells), **record}

    def save_archive(self) -> None:
        cells = {
            key: (c.state, c.traj, c.score, c.mask, c.chosen, c.seen)
            for key, c in self.cells.items()
        }
        data = pickle.dumps(
            {"seed": self.args.seed, "frameskip": self.args.frameskip, "cells": cells}
        )
        atomic_write(self.archive_path(), gzip.compress(data, compresslevel=1))

    def load_archive(self) -> bool:
        path = self.archive_path()
        if not path.exists():
            return False
        data = pickle.loads(gzip.decompress(path.read_bytes()))
        if data["seed"] != self.args.seed or data["frameskip"] != self.args.frameskip:
            print("  archive.pkl.gz was made with another seed or frameskip: not used")
            return False
        for key, (state, traj, score, mask, chosen, seen) in data["cells"].items():
            cell = Cell(state, traj, score, mask)
            cell.chosen, cell.seen = chosen, seen
            self.cells[key] = cell
            self.zones.setdefault(key[:2] + key[4:], []).append(key)
        for zone, keys in self.zones.items():
            self.zone_chosen[zone] = sum(self.cells[k].chosen for k in keys)
        return True

    def flush_counters(self, final: bool = False) -> dict[str, Any]:
        """Move this run's step counters into the raw totals (idempotent per call)."""
        raw = self.raw
        totals = dict(raw["totals"])
        wall = time.perf_counter() - self.t0
        cpu = time.process_time() - self.cpu0
        totals["steps"] += self.steps
        totals["frames"] += self.frames
        totals["iterations"] += self.iterations
        totals["cpu_s"] = round(totals["cpu_s"] + cpu, 1)
        totals["wall_s"] = round(totals["wall_s"] + wall, 1)
        run = {
            "run": self.run_index,
            "seed": self.args.seed,
            "minutes": self.args.minutes,
            "wall_s": round(wall, 1),
            "cpu_s": round(cpu, 1),
            "steps": self.steps,
            "frames": self.frames,
            "iterations": self.iterations,
            "cells": len(self.cells),
            "rooms_known": sorted(raw["rooms"]),
            "finished": final,
            "settings": {k: relative(v) for k, v in asdict(self.args).items()},
        }
        changes = {room: list(counts) for room, counts in raw["byte_changes"].items()}
        frames = dict(raw["byte_frames"])
        for room in np.flatnonzero(self.change_frames).tolist():
            old = changes.get(room, [0] * 128)
            changes[room] = [a + b for a, b in zip(old, self.changes[room].tolist(), strict=True)]
            frames[room] = frames.get(room, 0) + int(self.change_frames[room])
        return {
            **raw,
            "totals": totals,
            "runs": [*raw["runs"], run],
            "byte_changes": changes,
            "byte_frames": frames,
        }

    def save(self, final: bool = False) -> dict[str, Any]:
        snapshot = self.flush_counters(final)
        save_all(self.args.out, snapshot, self.paths, archive_cells=len(self.cells))
        return snapshot


# ----------------------------------------------------------------------------- files


def load_state(out: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    raw, paths = new_raw(), {"rooms": {}}
    raw_file, paths_file = out / "raw.json.gz", out / "paths.json"
    if raw_file.exists():
        loaded = decode(json.loads(gzip.decompress(raw_file.read_bytes())))
        for name, value in loaded.items():
            raw[name] = value
        if loaded.get("positions_version") != new_raw()["positions_version"]:
            raw["positions"] = Counter()  # an older reading of the sprites: counted again
            raw["positions_version"] = new_raw()["positions_version"]
        for name in ("rooms", "transitions", "events", "deaths", "entry_ram"):
            raw[name] = dict(raw[name])  # Counters only for counts
        raw["runs"] = list(loaded["runs"])
    if paths_file.exists():
        loaded = json.loads(paths_file.read_text())
        paths = {"rooms": {int(k): v for k, v in loaded["rooms"].items()}}
        for name in ("deepest", "best_score"):
            if name in loaded:
                paths[name] = loaded[name]
        for record in [
            *paths["rooms"].values(),
            *(paths.get(n) for n in ("deepest", "best_score")),
        ]:
            if record:
                record["actions"] = bytes(record["actions"])
    return raw, paths


def paths_json(paths: dict[str, Any], frameskip: int, seed: int) -> str:
    header = {
        "env_id": ENV_ID,
        "frameskip": frameskip,
        "repeat_action_probability": 0.0,
        "seed": seed,
        "replay": "env = make_montezuma_base_env('ram', ale_kwargs={'frameskip': 4, "
        "'repeat_action_probability': 0.0}); env.reset(seed=0); then env.step(a) for a in "
        "actions (indices of the minimal action set); the last step ends in the room",
        "note": "rooms: the shortest sequence found into each room, alive, all lives kept",
    }
    lines = ["{", f'  "header": {json.dumps(header)},', '  "rooms": {']
    rooms = sorted(paths["rooms"].items())
    for i, (room, record) in enumerate(rooms):
        comma = "," if i < len(rooms) - 1 else ""
        lines.append(f'    "{room}": {json.dumps(encode(record))}{comma}')
    lines.append("  }" + ("," if any(n in paths for n in ("deepest", "best_score")) else ""))
    named = [n for n in ("deepest", "best_score") if n in paths]
    for i, name in enumerate(named):
        comma = "," if i < len(named) - 1 else ""
        lines.append(f'  "{name}": {json.dumps(encode(paths[name]))}{comma}')
    lines.append("}")
    return "\n".join(lines) + "\n"


def save_all(out: Path, raw: dict[str, Any], paths: dict[str, Any], archive_cells: int) -> None:
    settings = raw["runs"][-1]["settings"] if raw["runs"] else {}
    frameskip = int(settings.get("frameskip", 4))
    seed = int(settings.get("seed", 0))
    atomic_write(out / "raw.json.gz", gzip.compress(json.dumps(encode(raw)).encode(), 6))
    atomic_write(out / "paths.json", paths_json(paths, frameskip, seed).encode())
    summary = summarise(raw, paths)
    summary["search"]["archive_cells"] = archive_cells
    atomic_write(out / "map.json", (compact_json(summary) + "\n").encode())


# ----------------------------------------------------------------------------- summary


def segments(values: list[int], gap: int) -> list[list[int]]:
    """Sorted values split where consecutive ones differ by more than ``gap``."""
    out: list[list[int]] = []
    for v in sorted(set(values)):
        if out and v - out[-1][1] <= gap:
            out[-1][1] = v
        else:
            out.append([v, v])
    return out


def pyramid_xy(room: int) -> tuple[int, int] | None:
    for row, line in enumerate(GO_EXPLORE_PYRAMID):
        if room in line:
            return line.index(room), row
    return None


def direction(pairs: Counter) -> str:
    """left/right/up/down from the positions before and after a room change."""
    dx = dy = n = 0
    for (xo, yo, xn, yn), count in pairs.items():
        dx += (xn - xo) * count
        dy += (yn - yo) * count
        n += count
    dx, dy = dx / n, dy / n
    if abs(dx) >= abs(dy):
        return "left" if dx > 0 else "right"  # leaving left, the player enters on the right
    return "down" if dy > 0 else "up"  # y grows upwards: leaving downwards, enters at the top


def top(counter: Counter, n: int = 5) -> list[list[Any]]:
    return [[*k, v] if isinstance(k, tuple) else [k, v] for k, v in counter.most_common(n)]


def rate_of(raw: dict[str, Any]) -> dict[Any, list[float]]:
    """Per room and over all rooms ("all"): the share of sampled frames on which each
    byte differed from the frame before."""
    rates: dict[Any, list[float]] = {}
    total = [0] * 128
    for room, counts in raw["byte_changes"].items():
        frames = max(1, raw["byte_frames"].get(room, 0))
        rates[room] = [c / frames for c in counts]
        total = [a + b for a, b in zip(total, counts, strict=True)]
    frames = max(1, sum(raw["byte_frames"].values()))
    rates["all"] = [c / frames for c in total]
    return rates


def event_bytes(record: dict[str, Any], name: str, rate: list[float]) -> dict[str, Any]:
    """Bytes from ram[59] on (the player's, the rooms' objects, the inventory) that changed
    in >= 80% of the observed diffs and change on < 5% of the room's frames otherwise
    (``rate``); the bytes below are the score's (19..21) and the screen's."""
    n = record.get(name + "_n", 0)
    out = {}
    for index, pairs in sorted(record.get(name, {}).items()):
        seen = sum(pairs.values())
        if index >= 59 and n and seen >= 0.8 * n and rate[index] < 0.05:
            out[str(index)] = {
                "changed_in": f"{seen}/{n}",
                "frame_change_rate": round(rate[index], 4),
                "before_after": [
                    [f"0x{a:02x}", f"0x{b:02x}", c] for (a, b), c in pairs.most_common(3)
                ],
            }
    return out


def bbox_of(points: list[tuple[int, int]]) -> list[int] | None:
    if not points:
        return None
    xs, ys = [p[0] for p in points], [p[1] for p in points]
    return [min(xs), min(ys), max(xs), max(ys)]


def compact_json(obj: Any, indent: int = 0) -> str:
    """JSON with one key a line, but a list of scalars (or of such lists) on one line."""
    pad, inner = " " * indent, " " * (indent + 1)

    def flat(value: Any) -> bool:
        return not isinstance(value, dict) and (
            not isinstance(value, list) or all(flat(v) and not isinstance(v, list) for v in value)
        )

    if isinstance(obj, dict):
        if not obj:
            return "{}"
        items = [
            f"{inner}{json.dumps(str(k))}: {compact_json(v, indent + 1)}" for k, v in obj.items()
        ]
        return "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(obj, list) and not all(flat(v) for v in obj):
        if not obj:
            return "[]"
        items = [f"{inner}{compact_json(v, indent + 1)}" for v in obj]
        return "[\n" + ",\n".join(items) + "\n" + pad + "]"
    return json.dumps(obj)


def room_positions(raw: dict[str, Any]) -> dict[int, dict[str, Any]]:
    by_room: dict[int, dict[str, Any]] = {}
    for (room, sprite, x, y), count in raw["positions"].items():
        r = by_room.setdefault(
            room,
            {"stand": {}, "ladder": {}, "rope": {}, "air": [], "falling": [], "other": Counter()},
        )
        if sprite in STAND:
            r["stand"].setdefault(y, Counter())[x] += count
        elif sprite in LADDER:
            r["ladder"].setdefault(x, Counter())[y] += count
        elif sprite in ROPE:
            r["rope"].setdefault(x, Counter())[y] += count
        elif sprite == AIR:
            r["air"].append((x, y))
        elif sprite == FALLING:
            r["falling"].append((x, y))
        else:
            r["other"][f"0x{sprite:02x}"] += count
    out = {}
    for room, r in sorted(by_room.items()):
        floors = []
        for y, xs in sorted(r["stand"].items(), reverse=True):
            total = sum(xs.values())
            if total < 3:
                continue
            floors.append(
                {"y": y, "x_segments": segments(list(xs), 4), "steps": total, "distinct_x": len(xs)}
            )
        ladders = []
        for x, ys in sorted(r["ladder"].items()):
            if sum(ys.values()) >= 3:
                ladders.append(
                    {"x": x, "y_segments": segments(list(ys), 6), "steps": sum(ys.values())}
                )
        ropes = []
        for x, ys in sorted(r["rope"].items()):
            if sum(ys.values()) >= 3:
                ropes.append(
                    {"x": x, "y_segments": segments(list(ys), 6), "steps": sum(ys.values())}
                )
        alive = [(x, y) for y, xs in r["stand"].items() for x in xs]
        alive += [(x, y) for x, ys in r["ladder"].items() for y in ys]
        alive += [(x, y) for x, ys in r["rope"].items() for y in ys]
        bbox = None
        if alive:
            bbox = [min(p[0] for p in alive), min(p[1] for p in alive)]
            bbox += [max(p[0] for p in alive), max(p[1] for p in alive)]
        samples = []
        for floor in floors[:6]:
            xs = r["stand"][floor["y"]]
            samples.append([xs.most_common(1)[0][0], floor["y"]])
        air = r["air"]
        out[room] = {
            "bbox_x0_y0_x1_y1": bbox,
            "floors_standing": floors,
            "ladders": ladders,
            "ropes": ropes,
            "air_bbox": bbox_of(air),
            "falling_bbox": bbox_of(r["falling"]),
            "other_sprites": dict(r["other"]),
            "sample_positions": samples,
        }
    return out


def summarise(raw: dict[str, Any], paths: dict[str, Any]) -> dict[str, Any]:
    rates = rate_of(raw)
    rate = rates["all"]
    positions = room_positions(raw)
    rooms_out: dict[str, Any] = {}
    transitions_out = []
    for (a, b), t in sorted(raw["transitions"].items()):
        pairs = t["pairs"]
        xo = [k[0] for k in pairs]
        yo = [k[1] for k in pairs]
        xn = [k[2] for k in pairs]
        yn = [k[3] for k in pairs]
        dirn = direction(pairs)
        both = np.maximum(rates.get(a, rate), rates.get(b, rate)).tolist()
        pa, pb = pyramid_xy(a), pyramid_xy(b)
        expected = None
        if pa and pb:
            step = (pb[0] - pa[0], pb[1] - pa[1])
            expected = {(-1, 0): "left", (1, 0): "right", (0, 1): "down", (0, -1): "up"}.get(step)
        transitions_out.append(
            {
                "from": a,
                "to": b,
                "direction": dirn,
                "count": t["count"],
                "while_dying": t.get("dying", 0),
                "positions_note": "old: the last frame with the old ram[3]; new: the frame "
                "after ram[3] changed (on that frame x, y still hold the old room's)",
                "last_frame_old_room_x": [min(xo), max(xo)],
                "last_frame_old_room_y": [min(yo), max(yo)],
                "first_frame_new_room_x": [min(xn), max(xn)],
                "first_frame_new_room_y": [min(yn), max(yn)],
                "top_pairs_xold_yold_xnew_ynew_count": top(pairs, 6),
                "xy_on_room_change_frame_still_old": dict(t["xy_on_room_frame_same_as_before"]),
                "bytes_changed_at_room_change": event_bytes(t, "diff", both),
                "go_explore_pyramid_direction": expected,
                "agrees_with_go_explore_pyramid": expected == dirn,
                "first_found": t.get("first"),
            }
        )
    events_out = []
    for key, e in sorted(raw["events"].items(), key=lambda kv: (kv[0][0], kv[0][3])):
        room, inv_b, inv_a, dscore, level_b, level_a, obj = key
        events_out.append(
            {
                "room": room,
                "kind": event_kind(inv_b, inv_a, dscore, obj),
                "inventory_before": f"0x{inv_b:02x}",
                "inventory_after": f"0x{inv_a:02x}",
                "bits_gained": bits(inv_a & ~inv_b),
                "bits_lost": bits(inv_b & ~inv_a),
                "score_delta_bcd": dscore,
                "ale_reward_on_frame": dict(e["reward"]),
                "level_before_after": [level_b, level_a],
                "ram49_before": obj,
                "ram49_oc_atari_name": OC_ATARI_OBJECT_TYPES.get(obj),
                "lives_up": e.get("lives_up", 0),
                "count": e["count"],
                "where_x_y_count": top(e["where"], 5),
                "bytes_changed_on_frame": event_bytes(e, "diff", rates.get(room, rate)),
                "bytes_changed_8_frames_later": event_bytes(e, "diff_later", rates.get(room, rate)),
                "first_found": e.get("first"),
            }
        )
    deaths_out = {}
    for room, d in sorted(raw["deaths"].items()):
        where = d["where"]
        falls = sum(c for k, c in where.items() if k[3] >= 8)
        deaths_out[room] = {
            "count": d["count"],
            "after_fall_of_8_frames_or_more": falls,
            "top_last_alive_x_y_sprite_fallframes_groundx_groundy_count": top(where, 8),
            "death_x_segments_by_y": {
                str(y): segments([k[0] for k in where if k[1] == y], 8)
                for y in sorted({k[1] for k in where}, reverse=True)
                if sum(c for k, c in where.items() if k[1] == y) >= 2
            },
            "lives_drop_on_start_frame": dict(d["lives_drop_on_start_frame"]),
            "ram55_on_start_frame": dict(d["ram55_on_start_frame"]),
            "followed_with_noops": d["followed"],
            "frames_to_ram55_zero": dict(d["ram55_zero_after"]),
            "frames_to_respawn": dict(d["respawn_after"]),
            "respawn_room_x_y_count": top(d["respawn"], 5),
            "lives_drop_while_followed": dict(d["lives_drop_during_follow"]),
        }
    entry_out = {}
    for room, e in sorted(raw["entry_ram"].items()):
        constant = {
            str(i): f"0x{next(iter(vals)):02x}"
            for i, vals in sorted(e["bytes"].items())
            if len(vals) == 1 and rates.get(room, rate)[i] < 0.05
        }
        entry_out[room] = {"entries_counted": e["n"], "constant_slow_bytes_on_entry": constant}
    # bytes constant within a room's entries but different between rooms: per-room tables
    by_room_bytes = {}
    for index in range(128):
        values = {}
        for room, e in raw["entry_ram"].items():
            vals = e["bytes"].get(index, Counter())
            if len(vals) == 1:
                values[room] = next(iter(vals))
        if len(set(values.values())) > 1 and rate[index] < 0.05:
            by_room_bytes[str(index)] = {str(r): f"0x{v:02x}" for r, v in sorted(values.items())}
    for room in sorted(raw["rooms"]):
        exits = [
            {"to": t["to"], "direction": t["direction"], "count": t["count"]}
            for t in transitions_out
            if t["from"] == room
        ]
        items = [
            {
                "kind": ev["kind"],
                "score_delta": ev["score_delta_bcd"],
                "inventory": f"{ev['inventory_before']}->{ev['inventory_after']}",
                "ram49": ev["ram49_before"],
                "count": ev["count"],
            }
            for ev in events_out
            if ev["room"] == room
        ]
        path = paths["rooms"].get(room)
        rooms_out[str(room)] = {
            "first_reached": raw["rooms"][room].get("first"),
            "entries": raw["rooms"][room]["entries"],
            "exits": exits,
            "entered_from": sorted({t["from"] for t in transitions_out if t["to"] == room}),
            "items_and_score": items,
            "deaths": raw["deaths"].get(room, {}).get("count", 0),
            "positions": positions.get(room),
            "replay_path_length": path["length"] if path else None,
            "replay_path_verified": path.get("verified") if path else None,
        }
    object_bytes: dict[str, list[dict[str, Any]]] = {}
    for ev in events_out:
        for index, info in ev["bytes_changed_on_frame"].items():
            if not 66 <= int(index) <= 100:
                continue
            before, after, _ = info["before_after"][0]
            b, a = int(before, 16), int(after, 16)
            object_bytes.setdefault(index, []).append(
                {
                    "room": ev["room"],
                    "event": f"score +{ev['score_delta_bcd']}, inventory "
                    f"{ev['inventory_before']}->{ev['inventory_after']}, "
                    f"ram49 {ev['ram49_before']}",
                    "before_after": [before, after],
                    "bits_cleared": bits(b & ~a),
                    "bits_set": bits(a & ~b),
                    "observations": info["changed_in"],
                }
            )
    score_frames = raw["score_frames"]
    agree = sum(c for (d, r), c in score_frames.items() if d == r)
    inv_bits = Counter()
    for (_, inv), count in raw["inventory_values"].items():
        for b in bits(inv):
            inv_bits[b] += count
    totals = raw["totals"]
    checks = build_checks(raw, transitions_out, events_out, deaths_out, rate, agree)
    return {
        "about": (
            "Montezuma's Revenge level 1 mapped on the emulator by "
            "benchmarks/investigations/montezuma_level1_map.py (ALE "
            f"{ENV_ID}, sticky actions off). Positions are RAM x = ram[42] (grows right), "
            "y = ram[43] (grows up). Counts are observations: frames for events, steps for "
            "positions. See README.md in this folder."
        ),
        "search": {
            "runs": raw["runs"],
            "totals": totals,
            "rooms_reached": sorted(raw["rooms"]),
            "deepest": {k: v for k, v in paths.get("deepest", {}).items() if k != "actions"},
            "best_score": {k: v for k, v in paths.get("best_score", {}).items() if k != "actions"},
        },
        "checks": checks,
        "rooms": rooms_out,
        "transitions": transitions_out,
        "events": events_out,
        "deaths": deaths_out,
        "ram": {
            "frame_change_rate_all_rooms": {str(i): round(r, 4) for i, r in enumerate(rate)},
            "frame_change_rate_by_room_bytes_over_0.05": {
                str(room): {str(i): round(r, 3) for i, r in enumerate(rr) if r >= 0.05}
                for room, rr in sorted(rates.items(), key=lambda kv: str(kv[0]))
                if room != "all"
            },
            "frames_sampled_for_rate": {str(k): v for k, v in sorted(raw["byte_frames"].items())},
            "constant_on_entry_by_room": entry_out,
            "slow_bytes_constant_per_room_but_differing_between_rooms": by_room_bytes,
            "object_bytes_changed_by_events_66_to_100": dict(sorted(object_bytes.items())),
            "score_frames_bcd_delta_vs_ale_reward": top(score_frames, 20),
            "score_frames_agreeing": f"{agree}/{sum(score_frames.values())}",
            "inventory_values_in_kept_states_room_inv_count": [
                [room, f"0x{inv:02x}", count]
                for (room, inv), count in sorted(raw["inventory_values"].items())
            ],
            "inventory_bits_in_kept_states": dict(inv_bits),
        },
    }


def build_checks(
    raw: dict[str, Any],
    transitions: list[dict[str, Any]],
    events: list[dict[str, Any]],
    deaths: dict[int, dict[str, Any]],
    rate: list[float],
    agree: int,
) -> list[dict[str, Any]]:
    checks = []
    n_frames = sum(raw["score_frames"].values())
    checks.append(
        {
            "fact": "score = BCD ram[19], ram[20], ram[21] (6 digits)",
            "observations": n_frames,
            "how": "on every frame where the BCD score changed or ALE paid a reward, the "
            "BCD delta was compared with that frame's ale.act reward",
            "holds": agree == n_frames,
            "agreeing": agree,
        }
    )
    n_trans = sum(t["count"] for t in transitions)
    at_edge = not_edge = 0
    for (_, _), t in raw["transitions"].items():
        for (xo, yo, xn, yn), count in t["pairs"].items():
            sides = (xo <= 5 and xn >= 149, xo >= 149 and xn <= 5)
            ladder = (yo <= 134 and yn >= 254, yo >= 254 and yn <= 134)
            if any(sides) or (xo == xn and any(ladder)):
                at_edge += count
            else:
                not_edge += count
    checks.append(
        {
            "fact": "room = ram[3]",
            "observations": n_trans,
            "how": "on every change of ram[3] the player went from one screen edge to the "
            "opposite one (x <= 5 to x >= 149 or back; or on the ladder, y <= 134 to y >= 254 "
            "or back), read on the frame after the change",
            "changes_at_an_edge": at_edge,
            "changes_elsewhere": not_edge,
            "room_pairs": len(transitions),
        }
    )
    mismatched = [
        f"{t['from']}->{t['to']} ({t['direction']}, "
        f"pyramid says {t['go_explore_pyramid_direction']})"
        for t in transitions
        if not t["agrees_with_go_explore_pyramid"]
    ]
    checks.append(
        {
            "fact": "Go-Explore's PYRAMID layout of the 24 rooms (4 rows: 0-2, 3-7, 8-14, 15-23)",
            "observations": n_trans,
            "how": "each room change's direction (from the player's positions) against the "
            "layout's neighbour in that direction",
            "holds": not mismatched,
            "contradicted_by": mismatched,
        }
    )
    drop_on_start, drop_later, ram55, respawn_after = Counter(), Counter(), Counter(), Counter()
    for d in deaths.values():
        drop_on_start.update({int(k): v for k, v in d["lives_drop_on_start_frame"].items()})
        drop_later.update({int(k): v for k, v in d["lives_drop_while_followed"].items()})
        ram55.update({int(k): v for k, v in d["ram55_on_start_frame"].items()})
        respawn_after.update({int(k): v for k, v in d["frames_to_respawn"].items()})
    checks.append(
        {
            "fact": "lives = ram[58]: it drops on the frame a death starts (ram[55] set)",
            "observations": sum(d["count"] for d in deaths.values()),
            "lives_drop_on_the_death_start_frame": dict(sorted(drop_on_start.items())),
            "ram55_on_the_death_start_frame": dict(sorted(ram55.items())),
            "followed_with_noops": sum(d["followed_with_noops"] for d in deaths.values()),
            "lives_drop_after_the_start_while_followed": dict(sorted(drop_later.items())),
            "frames_from_death_start_to_respawn": dict(sorted(respawn_after.items())),
        }
    )
    checks.append(object_table_check(raw))
    checks.extend(archive_check_summary(raw))
    key_events = [e for e in events if e["ram49_oc_atari_name"] == "key" and e["bits_gained"]]
    checks.append(
        {
            "fact": "OC_Atari's ram[49] codes (4 = key, 1 = jewel, 2 = sword, 3 = amulet, "
            "6 = torch) and inventory bits (0x80 torch, 0x40/0x20 swords, 0x10/0x08 keys)",
            "observations": sum(e["count"] for e in events if e["bits_gained"]),
            "item_pickups": [
                {
                    "room": e["room"],
                    "ram49": e["ram49_before"],
                    "oc_atari_name": e["ram49_oc_atari_name"],
                    "bits_gained": e["bits_gained"],
                    "oc_atari_bit_names": [
                        OC_ATARI_INVENTORY_BITS.get(int(b, 16), "?") for b in e["bits_gained"]
                    ],
                    "score": e["score_delta_bcd"],
                    "count": e["count"],
                }
                for e in events
                if e["bits_gained"]
            ],
            "key_bits_in_go_explore_KEY_BITS_0x0e": [
                all(int(b, 16) & GO_EXPLORE_KEY_BITS for b in e["bits_gained"]) for e in key_events
            ],
        }
    )
    for name, index in ATARIARI.items():
        changed = [
            e
            for e in events
            if str(index) in e["bytes_changed_on_frame"]
            or str(index) in e["bytes_changed_8_frames_later"]
        ]
        checks.append(
            {
                "fact": f"AtariARI's {name} = ram[{index}]",
                "observations": sum(e["count"] for e in events),
                "events_that_changed_it": [
                    f"room {e['room']} {e['inventory_before']}->{e['inventory_after']} "
                    f"score +{e['score_delta_bcd']}"
                    for e in changed
                ],
                "frame_change_rate": round(rate[index], 4),
            }
        )
    return checks


def archive_check_summary(raw: dict[str, Any]) -> list[dict[str, Any]]:
    """What the RAM of every kept state says (the last run's archive)."""
    record = raw.get("archive_checks")
    if not record:
        return []
    cells = record["cells"]

    def as_hex(counter: Counter) -> list[list[Any]]:
        return [[f"0x{a:02x}", f"0x{b:02x}", c] for (a, b), c in sorted(counter.items())]

    popcount = record["ram101_is_popcount_inv"]
    return [
        {
            "fact": "ram[101] = the number of items held (bits set in ram[65])",
            "observations": cells,
            "how": "the RAM of every state kept in the archive",
            "agreeing": f"{popcount.get(1, 0)}/{cells}",
            "inventory_ram101_count": as_hex(record["inv_ram101"]),
        },
        {
            "fact": "AtariARI's items_in_inventory_count = ram[61], room_state = ram[62]",
            "observations": cells,
            "how": "the RAM of every state kept in the archive: ram[61] against the "
            "inventory, ram[62] against the room",
            "inventory_ram61_count": as_hex(record["inv_ram61"]),
            "room_ram62_count": [
                [r, f"0x{v:02x}", c] for (r, v), c in sorted(record["room_ram62"].items())
            ],
        },
        {
            "fact": "kept states: lives ram[58] and level ram[57]",
            "observations": cells,
            "lives": dict(record["lives"]),
            "level": dict(record["level"]),
            "ram66_equals_the_room_nibble": dict(record["room_nibble_agrees"]),
            "where_not_ram66_equals_a_neighbour_rooms_nibble": dict(
                record.get("nibble_mismatch_is_a_neighbours", {})
            ),
            "note": "a state kept on the frame ram[3] changed still has the old room's x, y "
            "and ram[66]; they follow a frame later",
        },
    ]


def object_table_check(raw: dict[str, Any]) -> dict[str, Any]:
    """ram[66] is the current room's objects and ram[67 + room // 2] holds every room's
    (even room: high nibble, odd room: low nibble): on entering a room, ram[66] equals the
    nibble; when an event changes ram[66], the nibble loses or gains the same bits."""
    entry = Counter()
    per_room: dict[int, list[int]] = {}
    for (room, agree), count in raw["object_table_on_entry"].items():
        entry[agree] += count
        per_room.setdefault(room, [0, 0])[agree] += count
    agree_events, disagree_events = Counter(), []
    for key, record in raw["events"].items():
        room = key[0]
        diff = record.get("diff", {})
        if OBJ not in diff:
            continue
        table_pairs = diff.get(OBJ_TABLE + room // 2, Counter())
        shift = 4 if room % 2 == 0 else 0
        for (b66, a66), count in diff[OBJ].items():
            match = [
                (b, a)
                for (b, a) in table_pairs
                if ((b ^ a) >> shift) & 15 == b66 ^ a66 and ((a >> shift) & 15) == a66
            ]
            if match:
                agree_events[room] += count
            else:
                disagree_events.append([room, f"0x{b66:02x}", f"0x{a66:02x}", count])
    nibbles = {}
    for room, e in sorted(raw["entry_ram"].items()):
        vals = e["bytes"].get(OBJ, Counter())
        nibbles[str(room)] = {f"0x{v:02x}": c for v, c in sorted(vals.items())}
    return {
        "fact": "objects: ram[66] = the current room's (4 bits); ram[67 + room // 2] = every "
        "room's, high nibble for an even room, low nibble for an odd one",
        "observations": sum(entry.values()) + sum(agree_events.values()) + len(disagree_events),
        "how": "on the frame after each room change, ram[66] against the room's nibble; for "
        "each event that changed ram[66], the nibble's change on the same frame",
        "room_entries_agreeing": f"{entry[1]}/{entry[0] + entry[1]}",
        "room_entries_by_room_disagree_agree": {str(r): v for r, v in sorted(per_room.items())},
        "events_agreeing_by_room": {str(r): v for r, v in sorted(agree_events.items())},
        "events_disagreeing_room_66before_66after_count": disagree_events,
        "ram66_on_entry_by_room": nibbles,
        "oc_atari": "OC_Atari draws room 1's skull when ram[67] & 2 and room 5's when "
        "ram[69] & 2: the low nibbles of 67 + 1 // 2 and 67 + 5 // 2, as here",
        "sb3_prl": "sb3_prl.envs.montezuma reads ram[66] as room 1's objects (0x01 key, "
        "0x04 right door, 0x08 left door): true only while the player is in room 1",
    }


def event_kind(inv_b: int, inv_a: int, dscore: int, obj: int) -> str:
    """A name for an inventory or score change, from what the emulator showed."""
    gained, lost = inv_a & ~inv_b, inv_b & ~inv_a
    if gained & 0x0E and not lost:
        return "key"
    if gained == 0x20:
        return "sword"
    if gained == 0x80:
        return "torch"
    if gained == 0x01:
        return "amulet"
    if dscore == 300 and lost & 0x0E:
        return "door"
    if dscore in (2000, 3000) and lost & 0x20:
        name = OC_ATARI_OBJECT_TYPES.get(obj)
        return f"sword kill ({name})" if name in ("skull", "snake", "spider") else "sword kill"
    if dscore == 1000 and not (gained or lost):
        return "jewel"
    if lost == 0x01 and not dscore:
        return "amulet ran out"
    return "other"


def print_table(summary: dict[str, Any]) -> None:
    print()
    header = f"{'room':>4} {'entries':>7}  {'exits (to:dir)':22} {'items, score seen':58}"
    print(f"{header} {'deaths':>6}")
    for room, r in sorted(summary["rooms"].items(), key=lambda kv: int(kv[0])):
        exits = " ".join(f"{e['to']}:{e['direction'][0]}" for e in r["exits"])
        kinds = Counter()
        for item in r["items_and_score"]:
            kinds[item["kind"]] += item["count"]
        kinds.pop("amulet ran out", None)
        items = ", ".join(f"{k} x{c}" for k, c in sorted(kinds.items()))
        print(f"{room:>4} {r['entries']:>7}  {exits:22} {items[:58]:58} {r['deaths']:>6}")
    search = summary["search"]
    totals = search["totals"]
    print(
        f"\nrooms {len(search['rooms_reached'])}: {search['rooms_reached']}; "
        f"steps {totals['steps']}, cpu {totals['cpu_s']} s over {len(search['runs'])} run(s)"
    )
    for name in ("deepest", "best_score"):
        p = search.get(name) or {}
        if p:
            print(
                f"{name}: {len(p['rooms_visited'])} rooms, score {p['score']}, "
                f"{p['length']} actions, verified {p.get('verified')}"
            )


# ----------------------------------------------------------------------------- verify


def verify_paths(paths: dict[str, Any], args: Args) -> None:
    """Replay each sequence through env.step from reset: the room is reached, no life lost,
    the last position is the recorded one. A sequence whose last step ends on the frame
    ram[3] changed (x, y still the old room's) gets one NOOP more, and is replayed again."""
    env = make_montezuma_base_env(
        "ram", ale_kwargs={"frameskip": args.frameskip, "repeat_action_probability": 0.0}
    )
    ale = env.unwrapped.ale  # type: ignore[attr-defined]
    records = [
        *paths["rooms"].values(),
        *(paths[n] for n in ("deepest", "best_score") if n in paths),
    ]
    for record in records:
        if record.get("verified") is not None and "settled" in record:
            continue
        for _ in range(2):
            ok, total, settled, ram = replay_record(env, ale, record, args)
            end = record["end"]
            if ok and not settled:  # one NOOP more: the first frames in the new room
                record["actions"] = bytes(record["actions"]) + bytes([0])
                record["length"] = len(record["actions"])
                record["extended_by_a_noop"] = True
                end.update({"x": int(ram[X]), "y": int(ram[Y])})  # refreshed on the replay
                record["verified"] = None
                continue
            break
        record["settled"] = bool(settled)
        if record.get("extended_by_a_noop"):
            end.update({"x": int(ram[X]), "y": int(ram[Y])})
        record["verified"] = bool(
            ok
            and int(ram[ROOM]) == end["room"]
            and int(ram[X]) == end["x"]
            and int(ram[Y]) == end["y"]
            and ram[DYING] == 0
        )
        record["replayed_reward"] = total
    env.close()


def replay_record(
    env: Any, ale: Any, record: dict[str, Any], args: Args
) -> tuple[bool, float, bool, np.ndarray]:
    """(no life lost, reward, last step not ending on a room change, RAM at the end)."""
    env.reset(seed=args.seed)
    lives = int(ale.getRAM()[LIVES])
    total, ok = 0.0, True
    actions = bytes(record["actions"])
    before = None
    for index, action in enumerate(actions):
        if index == len(actions) - 1:
            before = ale.cloneState()
        _, reward, terminated, truncated, _ = env.step(int(action))
        total += float(reward)
        if int(ale.getRAM()[LIVES]) < lives or terminated or truncated:
            ok = False
            break
    ram = ale.getRAM().copy()
    settled = True
    if ok and before is not None:  # the last step again, frame by frame
        after = ale.cloneState()
        ale.restoreState(before)
        fire = env.unwrapped._action_set[actions[-1]]  # type: ignore[attr-defined]
        rooms = []
        for _ in range(args.frameskip):
            ale.act(fire)
            rooms.append(int(ale.getRAM()[ROOM]))
        settled = len(rooms) < 2 or rooms[-1] == rooms[-2]
        ale.restoreState(after)
    return ok, total, settled, ram


# ----------------------------------------------------------------------------- main


def main(args: Args) -> None:
    args.out.mkdir(parents=True, exist_ok=True)
    raw, paths = load_state(args.out)
    if args.summary_only:
        summary = summarise(raw, paths)
        summary["search"]["archive_cells"] = raw["runs"][-1]["cells"] if raw["runs"] else 0
        atomic_write(args.out / "map.json", (compact_json(summary) + "\n").encode())
        print_table(summary)
        return
    search = Search(args, raw, paths)
    resumed = search.load_archive()
    print(
        f"run {search.run_index}: {'resumed' if resumed else 'new'} archive with "
        f"{len(search.cells)} cells, rooms known {sorted(raw['rooms'])}",
        flush=True,
    )
    search.seed_archive(saved=not resumed)
    rng = random.Random(f"{args.seed}-{search.run_index}")
    budget = args.minutes * 60.0
    last_save = last_archive = last_print = time.perf_counter()
    try:
        while time.perf_counter() - search.t0 < budget:
            search.explore(rng)
            now = time.perf_counter()
            if now - last_print > 30:
                last_print = now
                cpu = time.process_time() - search.cpu0
                print(
                    f"{now - search.t0:6.0f}s cpu {cpu:6.0f}s iter {search.iterations:6d} "
                    f"steps {search.steps:8d} cells {len(search.cells):6d} "
                    f"zones {len(search.zones):4d} rooms {len(raw['rooms']):2d} "
                    f"best {paths.get('best_score', {}).get('score')}",
                    flush=True,
                )
            if now - last_save > args.save_every:
                last_save = now
                search.save()
            if now - last_archive > args.archive_every:
                last_archive = now
                search.save_archive()
    except KeyboardInterrupt:
        print("interrupted: saving")
    if args.verify:
        verify_paths(paths, args)
    search.archive_checks()
    final = search.save(final=True)
    search.save_archive()
    print_table(summarise(final, paths))


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
