"""A run's model: its algorithm, a new model from the config, a model zip loaded safely.

:func:`load_model` unpickles nothing of a zip unless trusted: it loads through the gate,
:mod:`sb3_prl.run.safe_load`, which rebuilds the zip's pickled entries from the run's
config on its env for SB3's ``load`` (as ``custom_objects``), and checks what the zip
would make it allocate.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
from stable_baselines3 import DQN
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import BasePolicy

from sb3_prl.common.errors import ConfigError
from sb3_prl.common.kwargs import accepted_keywords, unknown_keywords_message
from sb3_prl.run.config import TrainConfig, default_policy
from sb3_prl.run.envs import make_env
from sb3_prl.run.hyperparams import algo_kwargs
from sb3_prl.run.safe_load import (
    TRUSTED,
    ImportPolicy,
    ModelRecipe,
    UntrustedModelError,
    loading_errors,
    read_model_zip,
    rebuilt_entries,
    zip_classes,
)

__all__ = ["ALGOS", "algo_class", "build_model", "load_model", "resolve_policy"]

ALGOS: dict[str, type[BaseAlgorithm]] = {"dqn": DQN}  # hdqn and prl_dqn: on first use


def algo_class(name: str) -> type[BaseAlgorithm]:
    """The algorithm class of ``dqn``, ``hdqn`` or ``prl_dqn``.

    :raises ConfigError: for any other name.
    """
    if name not in ALGOS and name == "hdqn":
        from sb3_prl.learn.hdqn import HDQN

        ALGOS["hdqn"] = HDQN
    if name not in ALGOS and name == "prl_dqn":
        from sb3_prl.learn.dqn import PRLDQN

        ALGOS["prl_dqn"] = PRLDQN
    if name not in ALGOS:
        raise ConfigError(
            f"unknown algo {name!r}; choose from {sorted({*ALGOS, 'hdqn', 'prl_dqn'})}"
        )
    return ALGOS[name]


def resolve_policy(policy: str, algo: type[BaseAlgorithm], imports: ImportPolicy) -> Any:
    """A policy alias of ``algo`` as it is, a dotted name (``sb3_prl.learn.HDQNPolicy``)
    imported."""
    if policy in algo.policy_aliases or "." not in policy:
        return policy
    found = imports.import_object(policy, "policy")
    if not (isinstance(found, type) and issubclass(found, BasePolicy)):
        raise ConfigError(
            f"{imports.source or 'config'}: policy {policy!r} is a {type(found).__name__}, "
            "not a policy class (a subclass of SB3's BasePolicy): refused"
        )
    return found


def build_model(
    config: TrainConfig, env: gym.Env, imports: ImportPolicy = TRUSTED, **overrides: Any
) -> BaseAlgorithm:
    """A new model of the config's algorithm, policy and hyperparameters on ``env``."""
    algo = algo_class(config.algo)
    policy = resolve_policy(config.policy or default_policy(env.observation_space), algo, imports)
    unknown = unknown_keywords_message(
        config.hyperparams or {}, accepted_keywords(algo), f"{config.algo} ({algo.__name__})"
    )
    if unknown:
        raise ConfigError(f"{unknown}: refused before anything was made")
    kwargs = {**algo_kwargs(config.hyperparams or {}, imports), **overrides}
    try:
        return algo(policy, env, **kwargs)
    except (TypeError, ValueError) as error:  # a value the algorithm refuses
        if isinstance(error, ConfigError):
            raise
        raise ConfigError(
            f"{config.algo} with policy {policy!r} on {config.env_id} refuses its "
            f"hyperparameters: {error}"
        ) from error


def _recipe(config: TrainConfig, env: gym.Env, imports: ImportPolicy) -> ModelRecipe:
    """How ``config`` makes its model on ``env``, for the gate to rebuild a zip's entries."""
    algo = algo_class(config.algo)
    return ModelRecipe(
        algo=config.algo,
        algo_class=algo,
        env_id=config.env_id,
        hyperparams=lambda: algo_kwargs(config.hyperparams or {}, imports),
        policy=lambda: resolve_policy(
            config.policy or default_policy(env.observation_space), algo, imports
        ),
    )


def load_model(
    path: str | Path,
    algo: str = "dqn",
    env: gym.Env | None = None,
    *,
    config: TrainConfig | None = None,
    trust: bool = False,
    imports: ImportPolicy | None = None,
) -> BaseAlgorithm:
    """``ALGO.load``, safely by default, with an error that names the file.

    Without ``trust`` nothing in the zip is unpickled (see :mod:`sb3_prl.run.safe_load`):
    its pickled entries are rebuilt from ``config`` on ``env`` (made from ``config`` if
    not given) and handed to SB3 as ``custom_objects``. ``trust=True`` is SB3's own load.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no model file {path}")
    cls = algo_class(algo)
    imports = imports or ImportPolicy(source=str(path))
    saved = read_model_zip(path, algo)  # its JSON only: nothing is unpickled here
    custom = None
    if not trust:
        classes = zip_classes(saved, cls)  # read statically, before anything is made
        if env is None and config is None:
            raise UntrustedModelError(
                f"{path}: its pickled entries {sorted(saved.pickled)} are rebuilt from the "
                "run's config on its env: pass env= and config=, or trust=True"
            )
        config = config or TrainConfig(algo=algo, hyperparams={})
        env = env if env is not None else make_env(config, imports=imports)
        custom = rebuilt_entries(saved, classes, _recipe(config, env, imports), env)
    with loading_errors(path, algo):
        model = cls.load(path, env=env, custom_objects=custom)
    return model
