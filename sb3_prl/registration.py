"""The ``sb3_prl/`` gymnasium ids, registered in this one place (as in Minigrid).

Entry points are strings, so registering imports nothing but gymnasium: ``import
sb3_prl`` registers the ids (see :mod:`sb3_prl`), and ``import sb3_prl.envs`` does too.
Each env's module is imported when it is made.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym


def _register(env_id: str, entry_point: str, **kwargs: Any) -> None:
    """Register once: re-importing (tests, notebooks, subprocess vec envs) must not warn."""
    if env_id not in gym.registry:
        gym.register(id=env_id, entry_point=entry_point, **kwargs)


def register_envs() -> None:
    """Register every ``sb3_prl/`` id; safe to call any number of times."""
    # KeyDoorEnv truncates itself after max_steps, so no gymnasium TimeLimit is added
    # (two limits would disagree as soon as someone passes max_steps to make()).
    _register("sb3_prl/KeyDoor-v0", "sb3_prl.envs.keydoor:KeyDoorEnv")

    # The PRL-wrapped ids: the base env under Monitor, under PlannerGuidedWrapper.
    _register("sb3_prl/KeyDoor-PRL-v0", "sb3_prl.envs.keydoor:make_keydoor_prl_env")
    # Montezuma's Revenge, room 1; ale-py is imported only when the env is made.
    _register("sb3_prl/MontezumaRevenge-PRL-v0", "sb3_prl.envs.montezuma:make_montezuma_env")
    # Montezuma's Revenge, level 1 (22 rooms, the torch route as the default goal).
    _register(
        "sb3_prl/MontezumaRevenge-Level1-PRL-v0",
        "sb3_prl.envs.montezuma_level1:make_montezuma_level1_env",
    )
    # MiniGrid (minigrid is imported only when one is made; kwargs: size or env_id, seeds).
    _register(
        "sb3_prl/MiniGrid-DoorKey-PRL-v0", "sb3_prl.envs.minigrid_doorkey:make_doorkey_prl_env"
    )
    _register(
        "sb3_prl/MiniGrid-UnlockPickup-PRL-v0",
        "sb3_prl.envs.minigrid_unlockpickup:make_unlockpickup_prl_env",
    )
    _register(
        "sb3_prl/MiniGrid-KeyCorridor-PRL-v0",
        "sb3_prl.envs.minigrid_keycorridor:make_keycorridor_prl_env",
    )
    _register(
        "sb3_prl/MiniGrid-ObstructedMaze-PRL-v0",
        "sb3_prl.envs.minigrid_obstructedmaze:make_obstructedmaze_prl_env",
    )
    # Gymnasium's Taxi, the destination as the layout (Taxi-v4: gymnasium 1.4 has no v3).
    _register("sb3_prl/Taxi-PRL-v0", "sb3_prl.envs.taxi:make_taxi_prl_env")
    # The plain game on scaled RAM, for rl-zoo configs that add the wrapper themselves.
    _register(
        "sb3_prl/MontezumaRevenge-RAM-v0",
        "sb3_prl.envs.montezuma:make_montezuma_base_env",
        kwargs={"obs": "ram", "scale_ram": True},
    )
