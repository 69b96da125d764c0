"""The subgoals h-DQN's meta-controller chooses among, and the env it may drive.

:func:`read_subgoals` reads the subgoal names and their preconditions (as goal-slot
masks) from the env's task; :func:`check_subgoal_env` refuses an env the meta-controller
cannot drive, saying what to do instead. Both read HDQN's env once, at construction
(and the check again in ``set_env``), apart from :mod:`~sb3_prl.learn.hdqn.meta`'s
per-step choice.
"""

from __future__ import annotations

import warnings
from typing import Any

from stable_baselines3.common.vec_env import VecEnv, unwrap_vec_normalize

from sb3_prl.common import contract as keys

__all__ = ["check_subgoal_env", "read_subgoals"]


def check_subgoal_env(env: VecEnv) -> None:
    """Refuse envs the meta-controller cannot drive, with what to do instead.

    :param env: HDQN's VecEnv of PlannerGuidedWrapper envs, one controller episode per
        subgoal (``end_on_subgoal``), rewarding the controller by the intrinsic reward.
    """
    if unwrap_vec_normalize(env) is not None:
        raise ValueError(
            "HDQN does not support VecNormalize: subgoals are set through env_method, "
            "past the normalisation"
        )
    missing = [name for name in keys.SUBGOAL_ENV_MEMBERS if not env.has_attr(name)]
    if missing:
        raise TypeError(
            f"HDQN needs a PlannerGuidedWrapper-wrapped env (it lacks {missing}), "
            "e.g. gym.make('sb3_prl/KeyDoor-PRL-v0')"
        )
    if not all(env.get_attr("end_on_subgoal")):
        raise ValueError(
            "HDQN needs PlannerGuidedWrapper(end_on_subgoal=True): one controller "
            "episode per subgoal, so that the meta-controller picks each one"
        )
    modes = set(env.get_attr("reward_mode"))
    if modes != {"intrinsic"}:
        warnings.warn(
            f"the wrapper's reward_mode is {sorted(modes)}; h-DQN's controller learns "
            "from the intrinsic reward alone (reward_mode='intrinsic'), the "
            "meta-controller reads the extrinsic one from info either way",
            UserWarning,
            stacklevel=3,
        )


def read_subgoals(task: Any, subgoals: list[str] | None) -> list[str]:
    """The subgoal names, in the task's spelling.

    :param task: the env's :class:`~sb3_prl.planning.GroundedTask`.
    :param subgoals: ground action names in any case and spacing; None: all actions.
    :raises ValueError: for names the task lacks, repeated names, or no action at all.
    """
    if subgoals is None:
        names = [action.name for action in task.actions]
    else:
        found = [task.find_action(name) for name in subgoals]
        unknown = [name for name, action in zip(subgoals, found, strict=True) if action is None]
        if unknown:
            example = task.actions[0].name if task.actions else "(none)"
            raise ValueError(
                f"no ground action(s) {unknown} in the domain; names look like {example!r}"
            )
        names = [action.name for action in found]
        if len(set(names)) != len(names):
            raise ValueError(f"subgoals repeat a name: {names}")
    if not names:
        raise ValueError("the domain has no ground actions to use as subgoals")
    return names
