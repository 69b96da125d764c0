"""What the MiniGrid domains share: the DQN observation, layout seeds, success, env makers.

The observation is built from the agent's egocentric 7x7 view (minigrid's partial view,
through ``ImgObsWrapper``), which has one size and one meaning on every grid. Fed to a
network raw, it still does not transfer: on 5x5 and 6x6 grids the key or the goal is
never more than a few cells away, so the inputs for "key, five cells ahead" are never
seen in training, and on 8x8 the trained DQN met such views with arbitrary Q-values
(a flat one-hot 7x7 view: 4-6% zero-shot success on DoorKey-8x8, greedy; a small CNN
over it: 16%). :class:`EgocentricFeatures` keeps what reads the same at every
distance and every size:

- the 3x3 cells around and ahead of the agent, one-hot (object type, colour, door state:
  the encoding of minigrid's ``OneHotPartialObsWrapper``): walls, the door, the object
  right in front, what it carries (drawn on its own cell);
- for each object type (key, door, goal, box, ball), the nearest one *in view*: seen at
  all, to the left, straight ahead or to the right, level with the agent, adjacent. A key
  five cells ahead-left reads as a key three cells ahead-left does.

Still a partial view: only what the agent sees counts (no positions, no heading, no
map). The same observation goes to every method (PRL-DQN, flat DQN, h-DQN).

minigrid is imported here only, and this module only when a MiniGrid env is made.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Generic, TypeVar

import gymnasium as gym
import minigrid  # noqa: F401  (registers the MiniGrid-* ids)
import numpy as np
from gymnasium import spaces
from minigrid.core.constants import COLOR_TO_IDX, OBJECT_TO_IDX, STATE_TO_IDX
from minigrid.core.world_object import Door, WorldObj
from minigrid.minigrid_env import MiniGridEnv
from minigrid.wrappers import ImgObsWrapper

from sb3_prl.common import contract as keys
from sb3_prl.core.wrapper import AtomsFn, PlannerGuidedWrapper, ProblemFn
from sb3_prl.envs.minigrid_memory import MAP_SIZE, STACK, with_memory

NEAR = 3  # cells per side of the one-hot window around the agent
COMPASS_OBJECTS = ("key", "door", "goal", "box", "ball")

# MiniGrid's action ids (minigrid.core.actions.Actions), for scripted play and tests.
LEFT, RIGHT, FORWARD, PICKUP, DROP, TOGGLE, DONE = range(7)


def front_object(base: MiniGridEnv) -> WorldObj | None:
    """What is in the cell the agent faces (None: empty floor)."""
    x, y = base.front_pos
    return base.grid.get(int(x), int(y))


def door_state(door: Door) -> str:
    """``"locked"``, ``"closed"`` or ``"open"``: the three exclusive states of a door."""
    return "locked" if door.is_locked else "open" if door.is_open else "closed"


def carried_type(base: MiniGridEnv) -> str | None:
    """The type of what the agent carries (``"key"``, ``"ball"``, ``"box"``) or None."""
    return None if base.carrying is None else base.carrying.type


LayoutT = TypeVar("LayoutT")


class LayoutCache(Generic[LayoutT]):
    """The layout facts of the current grid, found once per layout.

    MiniGrid builds a new ``Grid`` object at every reset, so the grid's identity tells a
    new layout from the old one, and atoms() need not search the grid on every step.

    :param find: ``find(base_env) -> layout``, run once per new grid.
    """

    def __init__(self, find: Callable[[MiniGridEnv], LayoutT]) -> None:
        self.find = find
        self._grid: Any = None
        self._layout: LayoutT | None = None

    def get(self, base: MiniGridEnv) -> LayoutT:
        """The layout of ``base``'s current grid, found once per grid."""
        if self._layout is None or base.grid is not self._grid:
            self._layout = self.find(base)
            self._grid = base.grid
        return self._layout


@dataclass(frozen=True)
class TwoRoomLayout:
    """Two rooms split by a wall with one door (DoorKey, UnlockPickup).

    :param split_x: the column of the dividing wall; the door cell belongs to the room on
        its right, where the plan is going once the agent steps through.
    :param door: the door object (its ``is_locked`` / ``is_open`` are read every step).
    :param goal_pos: the goal square, where there is one (DoorKey).
    :param box: the box, where there is one (UnlockPickup).
    """

    split_x: int
    door: Door
    goal_pos: tuple[int, int] | None
    box: WorldObj | None = None

    @classmethod
    def find(cls, base: MiniGridEnv) -> TwoRoomLayout:
        """Read the layout off a freshly built two-room grid."""
        doors, goal, box = [], None, None
        for index, obj in enumerate(base.grid.grid):
            if obj is not None and obj.type in ("door", "goal", "box"):
                pos = (index % base.width, index // base.width)
                if obj.type == "door":
                    doors.append((pos, obj))
                elif obj.type == "goal":
                    goal = pos
                else:
                    box = obj
        if len(doors) != 1:
            raise ValueError(f"expected one door in a two-room layout, found {len(doors)}")
        (split_x, _), door = doors[0]
        return cls(split_x, door, goal, box)  # type: ignore[arg-type]


def on_grid(base: MiniGridEnv, obj: WorldObj | None) -> bool:
    """Whether ``obj`` still lies where it was put (not carried, not destroyed)."""
    if obj is None or obj.cur_pos is None:
        return False
    x, y = int(obj.cur_pos[0]), int(obj.cur_pos[1])
    return 0 <= x < base.width and 0 <= y < base.height and base.grid.get(x, y) is obj


class LayoutSeeds(gym.Wrapper):
    """Draw every new layout from a fixed set of seeds: the training layouts.

    Game ``n`` is seeded with ``seeds[n % len(seeds)]``, so a run sees each layout of
    the set in turn and never one outside it. A seed passed to ``reset`` picks
    ``seeds[seed % len(seeds)]`` (SB3 seeds the first reset), so it stays in the set too.
    Unlike minigrid's ``ReseedWrapper`` it does not warn at every seeded reset.

    :param env: a MiniGrid env (or a wrapper of one).
    :param seeds: the layout seeds, e.g. ``range(200)``.
    """

    def __init__(self, env: gym.Env, seeds: Iterable[int]) -> None:
        super().__init__(env)
        self.seeds = [int(s) for s in seeds]
        if not self.seeds:
            raise ValueError("LayoutSeeds needs at least one seed")
        self._next = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        if seed is not None:
            self._next = seed % len(self.seeds)
        layout_seed = self.seeds[self._next]
        self._next = (self._next + 1) % len(self.seeds)
        return self.env.reset(seed=layout_seed, options=options)


class SuccessInfo(gym.Wrapper):
    """Add ``info["is_success"]``: the episode ended with a positive reward.

    MiniGrid pays a reward only when the mission is done, and says nothing else about
    success; SB3's Monitor and :func:`~sb3_prl.core.evaluation.evaluate_games` read this key.
    """

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        info[keys.IS_SUCCESS] = bool(terminated and float(reward) > 0)
        return obs, reward, terminated, truncated, info


class EgocentricFeatures(gym.ObservationWrapper):
    """The egocentric view as size-independent features (see the module docstring).

    Input: minigrid's view image, ``(view, view, 3)`` integers (type, colour, state),
    the agent at the bottom centre looking up. Output: ``near * near * 20`` one-hot
    values of the window around the agent, then 6 values per object type: ``[seen,
    left, ahead, right, level, adjacent]`` of the nearest one seen (Manhattan distance
    in the view), all zero when none is in view.

    :param env: an env whose observation is the view image (``ImgObsWrapper``).
    :param near: the side of the one-hot window, odd, at most the view's side.
    :param objects: the object types to give a compass entry each.
    """

    def __init__(
        self, env: gym.Env, near: int = NEAR, objects: Sequence[str] = COMPASS_OBJECTS
    ) -> None:
        super().__init__(env)
        view = int(env.observation_space.shape[0])  # type: ignore[index]
        if near % 2 != 1 or near > view:
            raise ValueError(f"near must be odd and at most {view}, got {near}")
        self.view, self.near = view, near
        self.object_ids = [OBJECT_TO_IDX[name] for name in objects]
        self.colours, self.types = len(COLOR_TO_IDX), len(OBJECT_TO_IDX)
        bits = self.types + self.colours + len(STATE_TO_IDX)
        size = near * near * bits + 6 * len(self.object_ids)
        self.observation_space = spaces.Box(0.0, 1.0, shape=(size,), dtype=np.float32)
        across, rows = np.mgrid[0:view, 0:view]  # the image is indexed [x, y] of the view
        self._side = across - view // 2  # < 0: left of the agent, > 0: right
        self._ahead = (view - 1) - rows  # 0: level with the agent
        self._distance = np.abs(self._side) + self._ahead
        self._window = (
            slice(view // 2 - near // 2, view // 2 + near // 2 + 1),
            slice(view - near, view),
        )
        self._bits = bits

    def observation(self, observation: np.ndarray) -> np.ndarray:
        image = np.asarray(observation)
        window = image[self._window]
        onehot = np.zeros((self.near, self.near, self._bits), dtype=np.float32)
        i, j = np.indices((self.near, self.near))
        onehot[i, j, window[..., 0]] = 1.0
        onehot[i, j, self.types + window[..., 1]] = 1.0
        onehot[i, j, self.types + self.colours + window[..., 2]] = 1.0
        compass = np.zeros((len(self.object_ids), 6), dtype=np.float32)
        for row, object_id in enumerate(self.object_ids):
            where = image[..., 0] == object_id
            if where.any():
                nearest = np.unravel_index(
                    np.argmin(np.where(where, self._distance, 1 << 20)), where.shape
                )
                side, ahead = self._side[nearest], self._ahead[nearest]
                compass[row] = (1, side < 0, side == 0, side > 0, ahead == 0, side**2 + ahead == 1)
        return np.concatenate([onehot.ravel(), compass.ravel()])


def minigrid_observation(env: gym.Env, near: int = NEAR) -> gym.Env:
    """``EgocentricFeatures(ImgObsWrapper(env))``: the observation of every MiniGrid method.

    A flat float vector, so SB3 feeds it to an MLP.
    """
    return EgocentricFeatures(ImgObsWrapper(env), near)


def make_base_env(
    env_id: str,
    *,
    seeds: Sequence[int] | None = None,
    max_steps: int | None = None,
    near: int = NEAR,
    view_size: int | None = None,
    render_mode: str | None = None,
    monitor_file: str | None = None,
    memory: str = "none",
    map_size: int = MAP_SIZE,
    stack: int = STACK,
) -> gym.Env:
    """``Monitor(view(SuccessInfo(LayoutSeeds?(MiniGrid env))))``: the flat-DQN env.

    :param env_id: a MiniGrid id, e.g. ``"MiniGrid-DoorKey-8x8-v0"``.
    :param seeds: draw layouts from these seeds only (training sets); None: any layout.
    :param max_steps: the game's step limit; None keeps MiniGrid's (``10 * size**2``
        for DoorKey).
    :param near: the side of the observation's one-hot window (see
        :class:`EgocentricFeatures`).
    :param view_size: MiniGrid's ``agent_view_size`` (odd; None keeps its 7). The compass
        sees what the view sees: a wider view finds a target that a 7x7 one would have
        to search for.
    :param memory: ``"none"`` (the features alone), ``"map"`` (with a crop of the map of
        what was seen so far in this game, ``map_size`` cells a side) or ``"stack"`` (the
        last ``stack`` feature vectors): see :mod:`sb3_prl.envs.minigrid_memory`. It
        lives in the base env, so it persists across subgoals and clears at a new game.
    """
    from stable_baselines3.common.monitor import Monitor

    kwargs: dict[str, Any] = {"render_mode": render_mode}
    if max_steps is not None:
        kwargs["max_steps"] = max_steps
    if view_size is not None:
        kwargs["agent_view_size"] = view_size
    env: gym.Env = gym.make(env_id, **kwargs)
    if seeds is not None:
        env = LayoutSeeds(env, seeds)
    env = with_memory(
        SuccessInfo(env),
        lambda inner: minigrid_observation(inner, near),
        memory,
        map_size=map_size,
        stack=stack,
    )
    return Monitor(env, monitor_file, info_keywords=(keys.IS_SUCCESS,))


def make_prl_env(
    env_id: str,
    domain: str | Path,
    problem: str | Path,
    atoms: AtomsFn,
    *,
    problem_fn: ProblemFn | None = None,
    seeds: Sequence[int] | None = None,
    max_steps: int | None = None,
    near: int = NEAR,
    view_size: int | None = None,
    render_mode: str | None = None,
    monitor_file: str | None = None,
    memory: str = "none",
    map_size: int = MAP_SIZE,
    stack: int = STACK,
    **wrapper_kwargs: Any,
) -> PlannerGuidedWrapper:
    """The same base env as :func:`make_base_env`, under :class:`PlannerGuidedWrapper`.

    The Monitor sits on the base env (inside the wrapper), so SB3 logs games, not
    controller episodes. ``atoms`` and ``problem_fn`` receive the Monitor; they read the
    MiniGrid state through ``env.unwrapped``.
    """
    base = make_base_env(
        env_id,
        seeds=seeds,
        max_steps=max_steps,
        near=near,
        view_size=view_size,
        render_mode=render_mode,
        monitor_file=monitor_file,
        memory=memory,
        map_size=map_size,
        stack=stack,
    )
    return PlannerGuidedWrapper(
        base, domain, problem, atoms, problem_fn=problem_fn, **wrapper_kwargs
    )


def minigrid_env_id(name: str, size: int | None = None) -> str:
    """``("DoorKey", 8)`` -> ``"MiniGrid-DoorKey-8x8-v0"``; ``("UnlockPickup", None)`` likewise."""
    suffix = f"-{size}x{size}" if size is not None else ""
    return f"MiniGrid-{name}{suffix}-v0"
