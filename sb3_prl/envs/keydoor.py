"""Key-door: a two-room grid world small enough to plan over exactly.

The agent starts in the left room, must pick up the key and open the locked door in the
wall between the rooms. Three symbolic steps (reach key, pick up, open) over a handful of
cells make it the smallest domain on which a planner-guided agent differs visibly from a
flat one, and small enough that every test runs in milliseconds.

Cells are ``(x, y)`` with ``x`` the column from the left and ``y`` the row from the top.
The layout is a pure function of ``size``, so the env, the atoms and the PDDL problem
text all read one :class:`KeyDoorLayout` and cannot drift apart.

>>> layout = keydoor_layout(7)
>>> print(layout.ascii())
#######
#K.#..#
#..#..#
#..D..#
#..#..#
#..#..#
#######
>>> env = KeyDoorEnv()
>>> obs, info = env.reset(seed=0)
>>> info["key_pos"], info["door_pos"]
((1, 1), (3, 3))
"""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

Cell = tuple[int, int]

# Action ids; the four moves are also indices into MOVES.
UP, RIGHT, DOWN, LEFT, PICKUP, OPEN = range(6)
MOVES: tuple[Cell, ...] = ((0, -1), (1, 0), (0, 1), (-1, 0))

MIN_SIZE, MAX_SIZE = 5, 15
CELL_PX = 16


@dataclass(frozen=True)
class KeyDoorLayout:
    """Where the walls, the key and the door are for one grid size.

    :param size: side length of the square grid, border walls included.
    """

    size: int

    def __post_init__(self) -> None:
        if not MIN_SIZE <= self.size <= MAX_SIZE:
            raise ValueError(f"size must be in {MIN_SIZE}..{MAX_SIZE}, got {self.size}")

    @property
    def wall_x(self) -> int:
        """Column of the inner wall; the left room is the columns to its left."""
        return self.size // 2

    @property
    def door_pos(self) -> Cell:
        """Middle row of the inner wall, so the door is reachable from any left-room cell."""
        return (self.wall_x, self.size // 2)

    @property
    def key_pos(self) -> Cell:
        """Top-left corner of the left room: a corner, so fetching it is a detour from the door."""
        return (1, 1)

    def is_wall(self, cell: Cell) -> bool:
        """Border and inner wall; the door cell is not a wall (it is a door)."""
        x, y = cell
        if x in (0, self.size - 1) or y in (0, self.size - 1):
            return True
        return x == self.wall_x and cell != self.door_pos

    def floor_cells(self) -> list[Cell]:
        """Cells one can stand on when the door is closed, both rooms, row-major."""
        return [
            (x, y)
            for y in range(self.size)
            for x in range(self.size)
            if not self.is_wall((x, y)) and (x, y) != self.door_pos
        ]

    def start_cells(self) -> list[Cell]:
        """Left-room floor minus the key cell: Minigrid never places the agent on an object."""
        return [c for c in self.floor_cells() if c[0] < self.wall_x and c != self.key_pos]

    def neighbours(self, cell: Cell) -> list[Cell]:
        """Orthogonal neighbours that are floor (the closed door counts as blocked)."""
        x, y = cell
        floor = set(self.floor_cells())
        return [(x + dx, y + dy) for dx, dy in MOVES if (x + dx, y + dy) in floor]

    def door_neighbours(self) -> list[Cell]:
        """Floor cells from which the door can be opened (one on each side)."""
        x, y = self.door_pos
        return [(x - 1, y), (x + 1, y)]

    def ascii(self) -> str:
        """``#`` wall, ``K`` key, ``D`` door, ``.`` floor."""
        marks = {self.key_pos: "K", self.door_pos: "D"}
        return "\n".join(
            "".join(
                marks.get((x, y), "#" if self.is_wall((x, y)) else ".") for x in range(self.size)
            )
            for y in range(self.size)
        )


def keydoor_layout(size: int = 7) -> KeyDoorLayout:
    """The layout for ``size``; a function so callers need not know the dataclass."""
    return KeyDoorLayout(size)


def cell_name(cell: Cell) -> str:
    """PDDL object name of a cell, e.g. ``c1-2``; keydoor_atoms() inlines the same format."""
    return f"c{cell[0]}-{cell[1]}"


class KeyDoorEnv(gym.Env[np.ndarray, np.int64]):
    """Pick up the key in the left room and open the door to the right room.

    Observation ``[x/(size-1), y/(size-1), has_key, door_open]``; actions 0 up, 1 right,
    2 down, 3 left, 4 pickup (on the key's cell), 5 open (next to the door, with the key).
    Reward 1.0 and ``terminated`` when the door opens; ``truncated`` after ``max_steps``.

    :param size: grid side length incl. border walls, 5..15.
    :param max_steps: steps before truncation; the env truncates itself, so register it
        without a gymnasium ``TimeLimit``.
    :param render_mode: ``None`` or ``"rgb_array"``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 8}

    def __init__(self, size: int = 7, max_steps: int = 100, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unsupported render_mode {render_mode!r}")
        self.layout = keydoor_layout(size)
        self.size = size
        self.max_steps = max_steps
        self.render_mode = render_mode
        self.key_pos: Cell = self.layout.key_pos
        self.door_pos: Cell = self.layout.door_pos
        self._starts = self.layout.start_cells()
        self._floor = frozenset(self.layout.floor_cells())
        self.observation_space = spaces.Box(0.0, 1.0, shape=(4,), dtype=np.float32)
        self.action_space = spaces.Discrete(6)
        self.agent: Cell = self._starts[0]
        self.has_key = False
        self.door_open = False
        self.steps = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        index = int(self.np_random.integers(len(self._starts)))
        self.agent = self._starts[index]
        self.has_key = False
        self.door_open = False
        self.steps = 0
        return self._obs(), self._info()

    def step(
        self, action: np.int64 | int
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        action = int(action)
        reward = 0.0
        terminated = False
        if action < len(MOVES):
            dx, dy = MOVES[action]
            target = (self.agent[0] + dx, self.agent[1] + dy)
            # An open door is passable too, so stepping on after termination stays sane.
            if target in self._floor or (self.door_open and target == self.door_pos):
                self.agent = target
        elif action == PICKUP:
            if self.agent == self.key_pos and not self.has_key:
                self.has_key = True
        elif action == OPEN:
            if self.has_key and not self.door_open and self._next_to_door():
                self.door_open = True
                reward, terminated = 1.0, True
        else:
            raise ValueError(f"invalid action {action}")
        self.steps += 1
        truncated = not terminated and self.steps >= self.max_steps
        return self._obs(), reward, terminated, truncated, self._info()

    def get_state(self) -> tuple[Cell, bool, bool]:
        """Where the agent is and what it has done (:class:`sb3_prl.core.snapshots.Snapshottable`).

        The step counter is left out on purpose: a restored attempt is still the same game,
        so its time limit keeps counting from the real reset.
        """
        return self.agent, self.has_key, self.door_open

    def set_state(self, state: tuple[Cell, bool, bool]) -> None:
        """Put back a state of :meth:`get_state`."""
        agent, has_key, door_open = state
        self.agent = (int(agent[0]), int(agent[1]))
        self.has_key, self.door_open = bool(has_key), bool(door_open)

    def _next_to_door(self) -> bool:
        (ax, ay), (dx, dy) = self.agent, self.door_pos
        return abs(ax - dx) + abs(ay - dy) == 1

    def _obs(self) -> np.ndarray:
        scale = self.size - 1
        return np.array(
            [self.agent[0] / scale, self.agent[1] / scale, self.has_key, self.door_open],
            dtype=np.float32,
        )

    def _info(self) -> dict[str, Any]:
        return {
            "agent": (int(self.agent[0]), int(self.agent[1])),
            "has_key": bool(self.has_key),
            "door_open": bool(self.door_open),
            "key_pos": self.key_pos,
            "door_pos": self.door_pos,
        }

    def render(self) -> np.ndarray | None:
        """An RGB frame, ``CELL_PX`` pixels per cell, for video recorders."""
        if self.render_mode != "rgb_array":
            return None
        grid = np.zeros((self.size, self.size, 3), dtype=np.uint8)
        for y in range(self.size):
            for x in range(self.size):
                if self.layout.is_wall((x, y)):
                    grid[y, x] = (100, 100, 100)
        grid[self.door_pos[1], self.door_pos[0]] = (
            (40, 160, 40) if self.door_open else (160, 90, 30)
        )
        if not self.has_key:
            grid[self.key_pos[1], self.key_pos[0]] = (230, 200, 0)
        frame = np.kron(grid, np.ones((CELL_PX, CELL_PX, 1), dtype=np.uint8))
        # The agent is an inset square so a held key can show as a yellow core.
        ax, ay, m = self.agent[0] * CELL_PX, self.agent[1] * CELL_PX, CELL_PX // 4
        frame[ay + m : ay + CELL_PX - m, ax + m : ax + CELL_PX - m] = (220, 40, 40)
        if self.has_key:
            c = CELL_PX // 2
            frame[ay + c - 2 : ay + c + 2, ax + c - 2 : ax + c + 2] = (230, 200, 0)
        return frame


def keydoor_atoms(env: gym.Env, obs: Any, info: dict[str, Any]) -> list[str]:
    """W(s): the fluent PDDL facts that hold now, e.g. ``["(at c2-3)", "(has-key)"]``.

    Reads ``info`` because wrappers pass it along unchanged; falls back to the unwrapped
    env for callers (such as a reset without info) that lack it. Runs every step, so it
    only formats a few strings.
    """
    if "agent" in info:
        agent, has_key, door_open = info["agent"], info["has_key"], info["door_open"]
        key_pos = info["key_pos"]
    else:
        base: Any = env.unwrapped  # a KeyDoorEnv; Any because gym.Env lacks its attributes
        agent, has_key, door_open = base.agent, base.has_key, base.door_open
        key_pos = base.key_pos
    facts = [f"(at c{agent[0]}-{agent[1]})"]
    facts.append("(has-key)" if has_key else f"(key-at c{key_pos[0]}-{key_pos[1]})")
    if door_open:
        facts.append("(door-open)")
    return facts


def keydoor_problem_text(size: int = 7) -> str:
    """PDDL problem for the layout of ``size``, so every size gets one without hand-writing.

    Objects are all floor cells of both rooms plus the door cell. The door cell gets no
    ``adjacent`` facts, which is how the STRIPS domain keeps it unenterable without
    negative preconditions. The fluent ``:init`` facts (agent at the bottom-left of the
    left room, key on its cell) are placeholders the PRL wrapper replaces with atoms();
    they make the file solvable by ``pyperplan domain.pddl problem.pddl`` as it is.
    The shipped size-7 file is this text, checked by a test; regenerate it with
    ``python -c "from sb3_prl.envs.keydoor import *; print(keydoor_problem_text(7), end='')"``.
    """
    layout = keydoor_layout(size)
    cells = [*layout.floor_cells(), layout.door_pos]
    objects = "\n".join(f"    {cell_name(c)}" for c in cells)
    init = [f"(at {cell_name((1, size - 2))})", f"(key-at {cell_name(layout.key_pos)})"]
    init.append(f"(door-at {cell_name(layout.door_pos)})")
    init += [
        f"(door-adjacent {cell_name(c)} {cell_name(layout.door_pos)})"
        for c in layout.door_neighbours()
    ]
    init += [
        f"(adjacent {cell_name(a)} {cell_name(b)})"
        for a in layout.floor_cells()
        for b in layout.neighbours(a)
    ]
    init_text = "\n".join(f"    {fact}" for fact in init)
    return (
        f"(define (problem keydoor-{size})\n"
        "  (:domain keydoor)\n"
        f"  (:objects\n{objects}\n    - cell)\n"
        f"  (:init\n{init_text})\n"
        "  (:goal (door-open)))\n"
    )


def keydoor_problem_file(size: int = 7) -> Path:
    """The problem file of ``size``: the shipped one for 7, else generated once and kept.

    Generated files go to the temporary folder under a name that depends only on the
    size, written atomically so that parallel workers never read half a file.
    """
    from sb3_prl.planning.domains import domain_files

    if size == 7:
        return domain_files("keydoor")[1]
    path = Path(tempfile.gettempdir()) / "sb3-prl" / f"keydoor-{size}.pddl"
    text = keydoor_problem_text(size)
    if not path.is_file() or path.read_text(encoding="utf-8") != text:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile("w", dir=path.parent, delete=False, suffix=".tmp") as f:
            f.write(text)
        os.replace(f.name, path)
    return path


def make_keydoor_prl_env(
    size: int = 7,
    max_steps: int = 100,
    render_mode: str | None = None,
    monitor_file: str | None = None,
    domain: str | Path | None = None,
    problem: str | Path | None = None,
    **wrapper_kwargs: Any,
) -> gym.Env:
    """The key-door env under PRL: ``PlannerGuidedWrapper(Monitor(KeyDoorEnv))``.

    The Monitor sits on the base env, so SB3 logs *game* returns and lengths, not
    controller episodes. ``domain`` and ``problem`` default to the bundled files (a
    published model brings its own); ``wrapper_kwargs`` go to :class:`PlannerGuidedWrapper`.
    """
    from stable_baselines3.common.monitor import Monitor

    from sb3_prl.core.wrapper import PlannerGuidedWrapper
    from sb3_prl.planning.domains import domain_files

    base = Monitor(KeyDoorEnv(size, max_steps, render_mode), monitor_file)
    return PlannerGuidedWrapper(
        base,
        domain or domain_files("keydoor")[0],
        problem or keydoor_problem_file(size),
        keydoor_atoms,
        **wrapper_kwargs,
    )
