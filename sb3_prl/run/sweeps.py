"""rl-zoo sweeps over PRL's own options: ``prl_dqn``'s sampler and its converter.

rl-zoo's convention for an algorithm of its own is an entry in ``rl_zoo3.ALGOS``, a
sampler in ``HYPERPARAMS_SAMPLER`` and a converter in ``HYPERPARAMS_CONVERTER`` (rl-zoo's
``hyperparams_opt.py``; :func:`sb3_prl.run.zoo.register_algos` puts these there).
``prl_dqn`` is :class:`~sb3_prl.learn.dqn.PRLDQN`, whose ``prl_options`` take the PRL
wrapper's options as hyperparameters, so Optuna samples them next to DQN's own.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any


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
