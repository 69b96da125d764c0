"""MiniGrid UnlockPickup under PRL: unlock the door, then swap the key for the box.

UnlockPickup has two 4x4 rooms joined by a locked door in a random row, the key and the
agent in the left room, a box in the right one; the game is won by picking up the box.
The agent carries one thing at a time, so the key must be put down first: the one step
DoorKey does not have. It is put down in the key room, once the door is unlocked: in the
box room it could block the doorway, and the box may stand right behind the door, where
only free hands can take it. The symbolic state uses the same abstract places as DoorKey
(see :mod:`sb3_prl.envs.minigrid_doorkey` for why facts hold only while they matter):

=============================  ==========================================================
fact                           holds when
=============================  ==========================================================
``(in key-room|box-room)``     left of the wall / on the door cell or right of it
``(hands-free)``               the agent carries nothing
``(carrying-key key)``         it carries the key
``(carrying-box box)``         it carries the box (the goal)
``(facing-key key)``           the key is ahead, the door still locked, the hands free
``(facing-door door)``         the door is ahead, in the key room, and usable: locked
                               with the key in hand, or unlocked with free hands
``(facing-box box)``           the box is ahead and the hands are free
``(box-present box)``          the box is on the floor (toggling a box destroys it)
``(locked|closed|open door)``  the door's state
=============================  ==========================================================

>>> env = make_unlockpickup_prl_env()
>>> obs, info = env.reset(seed=0)
>>> len(info["plan"]), info["plan"][4]
(9, '(drop-key key door)')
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
    on_grid,
)


class UnlockPickupAtoms:
    """W for UnlockPickup: the facts above, read from ``env.unwrapped``.

    Keeps the layout (door, dividing column) until the base env builds a new grid.
    """

    def __init__(self) -> None:
        self.layouts = LayoutCache(TwoRoomLayout.find)

    def __call__(self, env: gym.Env, obs: Any, info: dict[str, Any]) -> list[str]:
        base = cast(MiniGridEnv, env.unwrapped)
        layout = self.layouts.get(base)
        in_key_room = int(base.agent_pos[0]) < layout.split_x
        door = layout.door
        holding = carried_type(base)
        facts = ["(in key-room)" if in_key_room else "(in box-room)", f"({door_state(door)} door)"]
        if holding is None:
            facts.append("(hands-free)")
        elif holding in ("key", "box"):
            facts.append(f"(carrying-{holding} {holding})")
        if on_grid(base, layout.box):
            facts.append("(box-present box)")
        ahead = front_object(base)
        if ahead is not None:
            if ahead.type == "key" and door.is_locked and holding is None:
                facts.append("(facing-key key)")
            elif ahead is door and in_key_room:
                if (holding == "key") if door.is_locked else (holding is None):
                    facts.append("(facing-door door)")
            elif ahead.type == "box" and holding is None:
                facts.append("(facing-box box)")
        return facts


def make_unlockpickup_prl_env(env_id: str = "MiniGrid-UnlockPickup-v0", **kwargs: Any) -> gym.Env:
    """``PlannerGuidedWrapper(Monitor(view(MiniGrid-UnlockPickup-v0)))``.

    :param env_id: the MiniGrid id (``BabyAI-UnlockPickup-v0`` has the same layout).
    :param kwargs: ``seeds``, ``max_steps``, ``render_mode``, ``monitor_file`` (see
        :func:`~sb3_prl.envs.minigrid_base.make_prl_env`) and PlannerGuidedWrapper's.
    """
    from sb3_prl.planning.domains import domain_files

    domain, problem = domain_files("minigrid-unlockpickup")
    return make_prl_env(env_id, domain, problem, UnlockPickupAtoms(), **kwargs)
