"""Concrete domains for PRL, registered with gymnasium under the ``sb3_prl/`` namespace.

Registration lives in this one place (as in Minigrid) and runs at import, so
``import sb3_prl.envs`` is all a script needs before ``gymnasium.make("sb3_prl/...")``.
"""

from __future__ import annotations

from sb3_prl.envs.keydoor import KeyDoorEnv, keydoor_atoms, keydoor_problem_text
from sb3_prl.registration import register_envs

__all__ = ["KeyDoorEnv", "keydoor_atoms", "keydoor_problem_text", "register_envs"]

register_envs()
