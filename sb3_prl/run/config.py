"""A run's config: :class:`TrainConfig`, its defaults from the zoo files, its config.yml.

Hyperparameters come from one place, ``zoo_configs/<algo>.yml`` (rl-zoo reads the same
files): the env's entry (:func:`apply_zoo_defaults`), or SB3's own defaults when the env
has none. A run saves its config as ``config.yml``, read back by :func:`load_config`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from gymnasium import spaces

from sb3_prl.common.errors import ConfigError
from sb3_prl.run.defaults import (
    DEFAULT_CHECKPOINT_MINUTES,
    DEFAULT_EVAL_FREQ_GAMES,
    DEFAULT_EVAL_GAMES,
    DEFAULT_KEEP_CHECKPOINTS,
)
from sb3_prl.run.hyperparams import zoo_hyperparams
from sb3_prl.run.zoo_files import VEC_ONLY_KEYS, read_yaml, split_entry, zoo_entry

DEFAULT_STEPS = 10_000

# The key-door entry of zoo_configs/dqn.yml, as constructor arguments (tests, benchmarks).
KEYDOOR_DQN: dict[str, Any] = zoo_hyperparams("sb3_prl/KeyDoor-PRL-v0", "dqn")


@dataclass
class TrainConfig:
    """Everything that defines a run; saved as config.yml next to the model.

    :param policy: None: the zoo entry's, else chosen by the observation space.
    :param hyperparams: the algorithm's arguments; None: the env's entry in
        ``zoo_configs/<algo>.yml``, else SB3's defaults (:func:`apply_zoo_defaults`).
    :param env_wrapper: rl-zoo's ``env_wrapper`` spec: the env is made, put in a
        Monitor (game statistics), then wrapped, as rl-zoo does.
    :param gym_packages: modules imported before the env is made (they register it).
    :param checkpoint_freq: steps between checkpoints (model and replay buffer); None:
        every ``checkpoint_minutes`` of wall time instead; 0: no checkpoints at all.
    :param checkpoint_minutes: with ``checkpoint_freq`` None, minutes between checkpoints
        (never more than 5% of the run's time: a preallocated buffer is written whole,
        280 MB for the Montezuma recipe's). SIGINT or SIGTERM writes one before it stops.
    :param keep_checkpoints: how many of the newest checkpoints stay on disk (each holds
        the replay buffer); the rest are deleted as new ones are written.
    :param eval_freq: agent steps between greedy evaluations during training (0: none),
        logged as ``eval/*`` and written to ``evaluations.csv`` (see
        :mod:`sb3_prl.run.game_eval`).
    :param eval_freq_games: games of each such evaluation: a few, as they interrupt
        training, where ``n_eval_games`` is the final evaluation's.
    """

    env_id: str = "sb3_prl/KeyDoor-PRL-v0"
    algo: str = "dqn"
    policy: str | None = None
    total_timesteps: int = DEFAULT_STEPS
    seed: int = 0
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    hyperparams: dict[str, Any] | None = None
    n_eval_games: int = DEFAULT_EVAL_GAMES
    name: str | None = None
    runs_dir: str = "runs"
    checkpoint_freq: int | None = None
    checkpoint_minutes: float = DEFAULT_CHECKPOINT_MINUTES
    keep_checkpoints: int = DEFAULT_KEEP_CHECKPOINTS
    eval_freq: int = 0
    eval_freq_games: int = DEFAULT_EVAL_FREQ_GAMES
    subgoal_group: str = "schema"
    tensorboard_log: str | None = None
    env_wrapper: Any = None
    gym_packages: list[str] = field(default_factory=list)

    def run_name(self) -> str:
        """The run folder's name: file-system safe (no ``:`` from ``module:Env-v0`` ids)."""
        name = self.name or f"{self.algo}-{self.env_id.split('/')[-1]}-seed{self.seed}"
        return re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-.") or "run"


def apply_zoo_defaults(config: TrainConfig, conf: str | Path | None = None) -> str | None:
    """Fill ``config.hyperparams`` (and policy, env wrapper, env kwargs) from the env's
    entry in ``conf`` (a YAML of rl-zoo's format; default ``zoo_configs/<algo>.yml``);
    returns a note when there is none (SB3's defaults). Keys it sets were unset: what
    the caller gave stays.

    :raises ConfigError: when ``conf`` is a file of the user's and has no such entry.
    """
    entry, path = zoo_entry(config.env_id, config.algo, conf)
    if entry is None and conf is not None:
        raise ConfigError(f"{path}: no entry for {config.env_id}")
    if entry is None:
        config.hyperparams = {} if config.hyperparams is None else config.hyperparams
        return (
            f"note: {path.name} has no entry for {config.env_id}: "
            f"{config.algo} runs with SB3's default hyperparameters"
        )
    meta, kwargs = split_entry(entry)
    unsupported = sorted(set(meta) & set(VEC_ONLY_KEYS))
    if unsupported:
        raise ConfigError(f"{path}: {config.env_id} uses {unsupported}; use rl-zoo for those")
    if config.hyperparams is None:
        config.hyperparams = kwargs
    config.policy = config.policy or meta.get("policy")
    if config.env_wrapper is None:
        config.env_wrapper = meta.get("env_wrapper")
    config.env_kwargs = {**(meta.get("env_kwargs") or {}), **config.env_kwargs}
    return None


def zoo_steps(env_id: str, algo: str, conf: str | Path | None = None) -> int:
    """The entry's ``n_timesteps`` (of ``conf``, else the shipped file), else
    :data:`DEFAULT_STEPS`."""
    entry, _ = zoo_entry(env_id, algo, conf)
    return int(float((entry or {}).get("n_timesteps", DEFAULT_STEPS)))


def default_policy(space: spaces.Space) -> str:
    """SB3's policy name for an observation space: Dict, image or anything else."""
    if isinstance(space, spaces.Dict):
        return "MultiInputPolicy"
    if isinstance(space, spaces.Box) and len(space.shape) == 3 and space.dtype == "uint8":
        return "CnnPolicy"
    return "MlpPolicy"


def load_config(run_dir: str | Path) -> TrainConfig:
    """The config.yml of an ``sb3-prl train`` run or a published folder.

    :param run_dir: the folder holding ``config.yml``.
    :raises FileNotFoundError: if it has none.
    :raises ConfigError: if it is not valid YAML or not a mapping of TrainConfig fields.
    """
    path = Path(run_dir) / "config.yml"
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: is {run_dir} a run folder of sb3-prl train?")
    values = read_yaml(path)  # safe, with size and alias limits
    if not isinstance(values, dict):
        raise ConfigError(f"{path}: expected a mapping of TrainConfig fields")
    unknown = sorted(set(values) - {f.name for f in fields(TrainConfig)})
    if unknown:
        raise ConfigError(f"{path}: unknown keys {unknown}: not a config.yml of sb3-prl train")
    return TrainConfig(**values)
