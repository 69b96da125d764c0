"""Memory for the MiniGrid controller, in the observation: a seen-so-far map, or a stack.

:class:`~sb3_prl.envs.minigrid_base.EgocentricFeatures` has no memory: once the key,
the locked door or the goal is out of view the policy cannot tell where it was, and on
a large grid it loops where it would have to search. Two SB3-native remedies, chosen by
the ``memory=`` keyword of every MiniGrid PRL family (and of
:func:`~sb3_prl.envs.minigrid_base.make_base_env`), so stock DQN and PRL-DQN run on them
unchanged:

- ``memory="map"``: :class:`SeenMap` keeps, for every cell of the grid, what the agent
  last saw there, and only cells that were in its view (MiniGrid's partial view, with
  walls hiding what lies behind them, placed by the agent's pose); the true grid is
  never read. :class:`SeenMapFeatures` appends to the features an egocentric crop of
  that map (``map_size`` cells a side, the agent in the centre facing up, one-hot
  :data:`MAP_CHANNELS`) and a *memory compass*: for each object type the nearest one on
  the map, even out of view, as left / straight / right and ahead / level / behind.
- ``memory="visits"``: the map, and what the agent has done there: how often it has
  stood on its cell facing this way (at least 2, 3, 5 times) and on the cell ahead (at
  least 1, 2, 4 times) in this game. A greedy policy whose view does not change while it
  turns in place would repeat itself; with these it sees that it is going round.
- ``memory="stack"``: the last ``stack`` feature vectors, oldest first (gymnasium's
  ``FrameStackObservation``, padded with the first one at a game's start), flattened.

Both belong to the game, not to a subgoal: they live in the base env, under
:class:`~sb3_prl.core.wrapper.PlannerGuidedWrapper`, so a subgoal's reset (which
continues the game) keeps them, and only a new game (the base env's reset) clears them.
A search for something out of view spans subgoals, and what was seen on the way to the
key is what the way to the door needs.

>>> from sb3_prl.envs.minigrid_doorkey import make_doorkey_prl_env
>>> env = make_doorkey_prl_env(size=8, memory="map", map_size=9)
>>> obs, info = env.reset(seed=0)
>>> obs["observation"].shape  # 210 features + 9 * 9 * 9 map cells + 5 * 7 compass
(974,)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from minigrid.core.constants import OBJECT_TO_IDX, STATE_TO_IDX
from minigrid.minigrid_env import MiniGridEnv

Memory = Literal["none", "map", "stack", "visits"]
MEMORIES: tuple[str, ...] = ("none", "map", "stack", "visits")

MAP_SIZE = 13  # cells a side of the egocentric crop of the seen map (odd)
POSE_VISITS = (2, 3, 5)  # memory="visits": thresholds on the current cell and heading
AHEAD_VISITS = (1, 2, 4)  # and on the cell ahead, any heading
STACK = 4  # feature vectors stacked by memory="stack"

# One-hot channels of a map cell; an unseen cell is all zeros, seen floor is "seen" only.
MAP_CHANNELS = ("seen", "wall", "locked", "closed", "open", "key", "ball", "box", "goal")
COMPASS_OBJECTS = ("key", "door", "goal", "box", "ball")
_UNSEEN, _EMPTY, _WALL = OBJECT_TO_IDX["unseen"], OBJECT_TO_IDX["empty"], OBJECT_TO_IDX["wall"]
_DOOR = OBJECT_TO_IDX["door"]
_DOOR_CHANNEL = {STATE_TO_IDX[name]: MAP_CHANNELS.index(name) for name in STATE_TO_IDX}
_OBJECT_CHANNEL = {
    OBJECT_TO_IDX[name]: MAP_CHANNELS.index(name) for name in ("wall", "key", "ball", "box", "goal")
}


class SeenMap(gym.Wrapper):
    """Record what the agent has seen so far in this game, cell by cell; pass obs on.

    Wraps an env with MiniGrid's dict observation (``obs["image"]``, the partial view,
    ``0`` = unseen). After every reset and step it writes each visible view cell into
    the world map at the cell the agent's pose puts it at (the inverse of MiniGrid's
    ``get_view_coords``). The agent's own cell is not written: the view draws what the
    agent carries there, not the floor under it. A cell keeps what was last seen in it
    until it is seen again (a key seen and left stays on the map).

    :attr codes: ``(width, height, 3)`` the last view encoding (type, colour, state) seen
        at each cell, ``0`` where never seen. Reset with the game.
    :attr visits: ``(width, height, 4)`` the observations the agent has had at each cell
        and heading in this game (its reset's and one per step).
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.codes = np.zeros((0, 0, 3), dtype=np.uint8)
        self.visits = np.zeros((0, 0, 4), dtype=np.int32)

    @property
    def base(self) -> MiniGridEnv:
        return self.env.unwrapped  # type: ignore[return-value]

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self.codes = np.zeros((self.base.width, self.base.height, 3), dtype=np.uint8)
        self.visits = np.zeros((self.base.width, self.base.height, 4), dtype=np.int32)
        self._record(obs["image"])
        return obs, info

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._record(obs["image"])
        return obs, reward, terminated, truncated, info

    def view_cells(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """World ``(x, y)`` of every view cell ``(i, j)``, flattened: ``x, y, i, j``."""
        base = self.base
        size = base.agent_view_size
        i, j = np.indices((size, size)).reshape(2, -1)
        (ax, ay), (dx, dy), (rx, ry) = base.agent_pos, base.dir_vec, base.right_vec
        ahead, side = (size - 1) - j, i - size // 2
        return ax + dx * ahead + rx * side, ay + dy * ahead + ry * side, i, j

    def _record(self, image: np.ndarray) -> None:
        (ax, ay), heading = self.base.agent_pos, self.base.agent_dir
        self.visits[ax, ay, heading] += 1
        x, y, i, j = self.view_cells()
        size = self.base.agent_view_size
        keep = (
            (image[i, j, 0] != _UNSEEN)
            & (x >= 0)
            & (y >= 0)
            & (x < self.base.width)
            & (y < self.base.height)
        )
        keep &= ~((i == size // 2) & (j == size - 1))  # the agent's own cell
        self.codes[x[keep], y[keep]] = image[i[keep], j[keep]]


class SeenMapFeatures(gym.ObservationWrapper):
    """Append an egocentric crop of a :class:`SeenMap` and a memory compass to a vector.

    Output (``uint8``, all values 0 or 1): the inner features, then ``map_size ** 2 * 9``
    one-hot map values (rows from ahead to behind, columns left to right, the agent in the
    centre cell, channels :data:`MAP_CHANNELS`; cells off the grid read as seen walls),
    then 7 values per :data:`COMPASS_OBJECTS` type for the nearest one on the map
    (Manhattan distance): ``[on map, left, straight, right, ahead, level, behind]``;
    with ``visits``, then whether the agent's cell and heading has been observed at least
    :data:`POSE_VISITS` times and the cell ahead (any heading) :data:`AHEAD_VISITS` times.

    :param env: an env with a flat feature vector, above ``seen_map`` in the chain.
    :param seen_map: the recorder below, whose map this reads at every step.
    :param map_size: the crop's side, odd.
    """

    def __init__(
        self, env: gym.Env, seen_map: SeenMap, map_size: int = MAP_SIZE, visits: bool = False
    ) -> None:
        super().__init__(env)
        if map_size % 2 != 1 or map_size < 1:
            raise ValueError(f"map_size must be odd and positive, got {map_size}")
        self.seen_map, self.map_size, self.visits = seen_map, map_size, visits
        inner = int(np.prod(env.observation_space.shape))  # type: ignore[arg-type]
        size = inner + map_size**2 * len(MAP_CHANNELS) + 7 * len(COMPASS_OBJECTS)
        size += len(POSE_VISITS) + len(AHEAD_VISITS) if visits else 0
        # 0/1 values: bytes, so a replay buffer of 100k map observations stays small.
        self.observation_space = spaces.Box(0, 1, shape=(size,), dtype=np.uint8)
        half = map_size // 2
        self._ahead, self._side = np.mgrid[half : -half - 1 : -1, -half : half + 1]
        self._compass_ids = [OBJECT_TO_IDX[name] for name in COMPASS_OBJECTS]

    def channels(self) -> np.ndarray:
        """The whole seen map as ``(width, height, channels)`` one-hot values."""
        codes = self.seen_map.codes
        onehot = np.zeros((*codes.shape[:2], len(MAP_CHANNELS)), dtype=np.float32)
        kind, state = codes[..., 0], codes[..., 2]
        onehot[..., 0] = kind != _UNSEEN
        for object_id, channel in _OBJECT_CHANNEL.items():
            onehot[..., channel] = kind == object_id
        for state_id, channel in _DOOR_CHANNEL.items():
            onehot[..., channel] = (kind == _DOOR) & (state == state_id)
        return onehot

    def observation(self, observation: np.ndarray) -> np.ndarray:
        base: MiniGridEnv = self.seen_map.base
        (ax, ay), (dx, dy), (rx, ry) = base.agent_pos, base.dir_vec, base.right_vec
        onehot = self.channels()
        x = ax + dx * self._ahead + rx * self._side
        y = ay + dy * self._ahead + ry * self._side
        inside = (x >= 0) & (y >= 0) & (x < base.width) & (y < base.height)
        crop = np.zeros((self.map_size, self.map_size, len(MAP_CHANNELS)), dtype=np.float32)
        crop[inside] = onehot[x[inside], y[inside]]
        crop[~inside, 0] = crop[~inside, 1] = 1.0  # off the grid: a wall, as MiniGrid draws it
        compass = np.zeros((len(self._compass_ids), 7), dtype=np.float32)
        kind = self.seen_map.codes[..., 0]
        for row, object_id in enumerate(self._compass_ids):
            xs, ys = np.nonzero(kind == object_id)
            if xs.size == 0:
                continue
            nearest = int(np.argmin(np.abs(xs - ax) + np.abs(ys - ay)))
            ox, oy = int(xs[nearest]) - int(ax), int(ys[nearest]) - int(ay)
            ahead, side = dx * ox + dy * oy, rx * ox + ry * oy
            compass[row] = (1, side < 0, side == 0, side > 0, ahead > 0, ahead == 0, ahead < 0)
        flat = np.asarray(observation).ravel()
        parts = [flat, crop.ravel(), compass.ravel()]
        if self.visits:
            visits = self.seen_map.visits
            here = visits[ax, ay, base.agent_dir]
            fx, fy = ax + dx, ay + dy
            inside_ahead = 0 <= fx < base.width and 0 <= fy < base.height
            ahead_count = int(visits[fx, fy].sum()) if inside_ahead else 0
            parts.append(np.array([here >= n for n in POSE_VISITS], dtype=np.float32))
            parts.append(np.array([ahead_count >= n for n in AHEAD_VISITS], dtype=np.float32))
        return np.concatenate(parts).astype(np.uint8)


def with_memory(
    env: gym.Env,
    features: Any,
    memory: str = "none",
    *,
    map_size: int = MAP_SIZE,
    stack: int = STACK,
) -> gym.Env:
    """``features(env)`` with the chosen memory: the observation chain of the base env.

    :param env: a MiniGrid env with its dict observation.
    :param features: ``features(env) -> env`` with a flat vector (the egocentric
        features of :func:`~sb3_prl.envs.minigrid_base.minigrid_observation`).
    :param memory: ``"none"``, ``"map"``, ``"visits"`` or ``"stack"`` (see the module
        docstring).
    """
    if memory not in MEMORIES:
        raise ValueError(f"memory must be one of {MEMORIES}, got {memory!r}")
    if memory in ("map", "visits"):
        seen = SeenMap(env)
        return SeenMapFeatures(features(seen), seen, map_size, visits=memory == "visits")
    flat = features(env)
    if memory == "stack":
        if stack < 1:
            raise ValueError(f"stack must be at least 1, got {stack}")
        stacked = gym.wrappers.FrameStackObservation(flat, stack)
        return gym.wrappers.FlattenObservation(stacked)
    return flat


def memory_name(memory: str, map_size: int = MAP_SIZE, stack: int = STACK) -> str:
    """How results name an observation's memory: ``"map13"``, ``"visits13"``,
    ``"stack4"``, ``"none"``."""
    names = {"map": f"map{map_size}", "visits": f"visits{map_size}", "stack": f"stack{stack}"}
    return names.get(memory, "none")


__all__: Sequence[str] = (
    "MAP_CHANNELS",
    "MEMORIES",
    "SeenMap",
    "SeenMapFeatures",
    "memory_name",
    "with_memory",
)
