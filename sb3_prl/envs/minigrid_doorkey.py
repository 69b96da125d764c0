"""MiniGrid DoorKey under PRL: abstract places, so one task serves every layout and size.

DoorKey-NxN splits the grid with a wall at a random column, puts a locked door in it at a
random row, the key and the agent at random in the left room, and the goal square in the
bottom-right corner. The symbolic state names places that exist on every layout:

=========================  ===============================================================
fact                       holds when
=========================  ===============================================================
``(in key-room)``          the agent is left of the wall
``(in goal-room)``         the agent is on the door cell or right of it
``(facing-key key)``       the key is in the cell ahead, and the door is still locked
``(carrying key)``         the agent holds the key
``(facing-door door)``     the door is ahead, the agent is in the key room, and it holds
                           the key or the door is no longer locked
``(locked|closed|open door)``  the door's state
``(at-goal)``              the agent stands on the goal square
=========================  ===============================================================

Facts hold only while they matter: the controller's episode fails at the first change of
the symbolic state that is not its subgoal, so a fact that flipped every time the agent
glanced at the locked door on its way to the key would make fetching the key look like a
failure. Every subgoal is then a short, local skill (find and face the key, face the
door, step through it, walk to the goal) that the egocentric view is enough for, on any
size. With places rather than cells, the goal vector has 9 slots on every grid: the
network trained on 5x5 and 6x6 layouts runs unchanged on 8x8 and 16x16 ones.

>>> env = make_doorkey_prl_env(size=5)
>>> obs, info = env.reset(seed=0)
>>> info["plan"][:2]
['(go-to-key key door key-room)', '(pick-up-key key)']
>>> len(env.encoding.facts), obs["observation"].shape
(9, (210,))
"""

from __future__ import annotations

from typing import Any, cast

import gymnasium as gym
from minigrid.minigrid_env import MiniGridEnv

from sb3_prl.envs.minigrid_base import (
    LayoutCache,
    TwoRoomLayout,
    carried_type,
    door_state,
    front_object,
    make_prl_env,
    minigrid_env_id,
)

SIZES = (5, 6, 8, 16)  # the sizes MiniGrid registers


class DoorKeyAtoms:
    """W for DoorKey: ``atoms(env, obs, info)`` -> the facts above, from ``env.unwrapped``.

    A callable object rather than a function because it keeps the layout it found (door,
    key, dividing column) until the base env builds a new grid; a step then costs a few
    attribute reads.
    """

    def __init__(self) -> None:
        self.layouts = LayoutCache(TwoRoomLayout.find)

    def __call__(self, env: gym.Env, obs: Any, info: dict[str, Any]) -> list[str]:
        base = cast(MiniGridEnv, env.unwrapped)
        layout = self.layouts.get(base)
        x, y = int(base.agent_pos[0]), int(base.agent_pos[1])
        in_key_room = x < layout.split_x
        door = layout.door
        holding = carried_type(base)
        facts = ["(in key-room)" if in_key_room else "(in goal-room)"]
        facts.append(f"({door_state(door)} door)")
        if holding == "key":
            facts.append("(carrying key)")
        ahead = front_object(base)
        if ahead is not None:
            if ahead.type == "key" and door.is_locked and holding is None:
                facts.append("(facing-key key)")
            elif ahead is door and in_key_room and (holding == "key" or not door.is_locked):
                facts.append("(facing-door door)")
        if (x, y) == layout.goal_pos:
            facts.append("(at-goal)")
        return facts


def make_doorkey_prl_env(
    size: int = 8,
    env_id: str | None = None,
    **kwargs: Any,
) -> gym.Env:
    """``PlannerGuidedWrapper(Monitor(view(MiniGrid-DoorKey-{size}x{size}-v0)))``.

    :param size: the grid size (5, 6, 8 or 16 are registered by MiniGrid).
    :param env_id: a MiniGrid id instead of ``size`` (any DoorKey variant).
    :param kwargs: ``seeds``, ``max_steps``, ``render_mode``, ``monitor_file`` (see
        :func:`~sb3_prl.envs.minigrid_base.make_prl_env`) and PlannerGuidedWrapper's.
    """
    from sb3_prl.planning.domains import domain_files

    domain, problem = domain_files("minigrid-doorkey")
    return make_prl_env(
        env_id or minigrid_env_id("DoorKey", size), domain, problem, DoorKeyAtoms(), **kwargs
    )
