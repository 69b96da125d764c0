"""rl-zoo sweeps over PRL's own options: :class:`ZooPRLDQN`, its sampler and its converter.

rl-zoo's convention for an algorithm of its own is an entry in ``rl_zoo3.ALGOS``, a
sampler in ``HYPERPARAMS_SAMPLER`` and a converter in ``HYPERPARAMS_CONVERTER`` (rl-zoo's
``hyperparams_opt.py``; :func:`sb3_prl.run.zoo.register_algos` puts these there).
``prl_dqn`` is :class:`~sb3_prl.learn.dqn.PRLDQN` with the PRL wrapper's options as
hyperparameters, so Optuna samples them next to DQN's own.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from stable_baselines3.common.type_aliases import MaybeCallback

from sb3_prl.common.errors import ConfigError
from sb3_prl.core.wrapper import find_prl_wrapper
from sb3_prl.learn.dqn import PRLDQN

# PRL options a sweep may set: the keywords of PlannerGuidedWrapper.configure.
PRL_OPTIONS = ("max_subgoal_steps", "intrinsic_reward", "deviation_penalty", "step_penalty")


def configure_prl(env: Any, options: Mapping[str, Any]) -> None:
    """Set PRL options on the PlannerGuidedWrapper of every env of a VecEnv (or of one env)."""
    unknown = sorted(set(options) - set(PRL_OPTIONS))
    if unknown:
        raise ConfigError(f"unknown PRL options {unknown}; known: {sorted(PRL_OPTIONS)}")
    if not options:
        return
    while hasattr(env, "venv"):  # VecEnv wrappers (VecTransposeImage, ...)
        env = env.venv
    if not hasattr(env, "envs") and hasattr(env, "env_method"):  # SubprocVecEnv
        env.env_method("configure", **options)
        return
    for sub in getattr(env, "envs", [env]):
        prl = find_prl_wrapper(sub)
        if prl is None:
            raise ConfigError(f"prl_options need a PlannerGuidedWrapper in the env, got {sub}")
        prl.configure(**options)


class ZooPRLDQN(PRLDQN):
    """:class:`~sb3_prl.learn.dqn.PRLDQN` whose PRL wrapper options are hyperparameters.

    rl-zoo passes sampled hyperparameters to the algorithm, not to the env; this class
    sets them on the PlannerGuidedWrapper of the training env, and on the evaluation
    env of any ``EvalCallback`` (rl-zoo's Optuna trials score games there), before
    learning. Registered in rl-zoo as ``prl_dqn`` (DummyVecEnv only).

    :param prl_options: ``max_subgoal_steps``, ``intrinsic_reward``,
        ``deviation_penalty``, ``step_penalty`` (see :class:`PlannerGuidedWrapper`).
    """

    def __init__(
        self, *args: Any, prl_options: Mapping[str, Any] | None = None, **kwargs: Any
    ) -> None:
        self.prl_options = dict(prl_options or {})
        super().__init__(*args, **kwargs)
        if self.env is not None:
            configure_prl(self.env, self.prl_options)

    def learn(
        self,
        total_timesteps: int,
        callback: MaybeCallback = None,
        log_interval: int = 4,
        tb_log_name: str = "DQN",
        reset_num_timesteps: bool = True,
        progress_bar: bool = False,
    ) -> ZooPRLDQN:
        pending: list[Any] = [callback]
        while pending:
            item = pending.pop()
            if isinstance(item, (list, tuple)):
                pending.extend(item)
            elif item is not None:
                pending.extend(getattr(item, "callbacks", []))
                if getattr(item, "eval_env", None) is not None:
                    configure_prl(item.eval_env, self.prl_options)
        return super().learn(
            total_timesteps, callback, log_interval, tb_log_name, reset_num_timesteps, progress_bar
        )


def sample_prl_dqn_params(
    trial: Any, n_actions: int, n_envs: int, additional_args: dict[str, Any]
) -> dict[str, Any]:
    """rl-zoo's DQN search space plus PRL's own options (an rl-zoo sampler, same signature).

    PRL's options: the subgoal step limit, the intrinsic reward, the deviation penalty,
    and the exploration schedule: DQN's global ε (rl-zoo samples its fraction and floor)
    or ε per subgoal (:class:`~sb3_prl.learn.exploration.SubgoalExploration`).
    """
    from rl_zoo3.hyperparams_opt import sample_dqn_params

    hyperparams = sample_dqn_params(trial, n_actions, n_envs, additional_args)
    prl = {
        "max_subgoal_steps": trial.suggest_categorical(
            "max_subgoal_steps", [25, 50, 100, 200, 500]
        ),
        "intrinsic_reward": trial.suggest_float("intrinsic_reward", 0.1, 10.0, log=True),
        "deviation_penalty": trial.suggest_float("deviation_penalty", 0.0, 1.0),
        "exploration": trial.suggest_categorical("exploration", ["global", "per_subgoal"]),
    }
    if prl["exploration"] == "per_subgoal":
        prl["subgoal_anneal_attempts"] = trial.suggest_int(
            "subgoal_anneal_attempts", 10, 2000, log=True
        )
    return {**hyperparams, **_prl_hyperparams(prl)}


def _prl_hyperparams(params: Mapping[str, Any]) -> dict[str, Any]:
    prl_options = {
        k: params[k]
        for k in ("max_subgoal_steps", "intrinsic_reward", "deviation_penalty")
        if k in params
    }
    out: dict[str, Any] = {"prl_options": prl_options}
    if params.get("exploration") == "per_subgoal":
        out["subgoal_exploration"] = {"anneal_attempts": int(params["subgoal_anneal_attempts"])}
    return out


_PRL_PARAMS = (
    "max_subgoal_steps",
    "intrinsic_reward",
    "deviation_penalty",
    "exploration",
    "subgoal_anneal_attempts",
)


def convert_prl_dqn_params(sampled: dict[str, Any]) -> dict[str, Any]:
    """A trial's raw parameters back to hyperparameters (rl-zoo's ``--trial-id`` path)."""
    from rl_zoo3.hyperparams_opt import convert_offpolicy_params

    dqn = {k: v for k, v in sampled.items() if k not in _PRL_PARAMS}
    return {**convert_offpolicy_params(dqn), **_prl_hyperparams(sampled)}
