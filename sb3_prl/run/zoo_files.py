"""rl-zoo's files, read safely: YAML with its tags, the hyperparameter files, its run folders.

- ``zoo_configs/<algo>.yml`` is the one source of hyperparameters: rl-zoo reads it with
  ``-conf``, ``sb3-prl train`` reads the env's entry from it (:func:`zoo_entry`).
- rl-zoo's run folders (``logs/dqn/<env>_1``) are read without rl-zoo and without
  unsafe YAML (:func:`read_zoo_run`): their ``config.yml`` and ``args.yml`` carry
  ``!!python/object/apply:collections.OrderedDict`` tags, read here as plain dicts.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from sb3_prl.common.errors import ConfigError

# Keys of an rl-zoo entry that are not the algorithm's constructor arguments.
ZOO_META_KEYS = (
    "n_timesteps",
    "policy",
    "env_wrapper",
    "vec_env_wrapper",
    "normalize",
    "normalize_kwargs",
    "n_envs",
    "frame_stack",
    "callback",
    "monitor_kwargs",
    "env_kwargs",
)
# rl-zoo features that act on a VecEnv: sb3-prl's single-env train and evaluate refuse them.
VEC_ONLY_KEYS = ("vec_env_wrapper", "normalize", "frame_stack")
# An algorithm whose entries live in another algorithm's file.
CONFIG_FILE_OF = {"prl_dqn": "dqn"}


def zoo_configs_root() -> Path:
    """``zoo_configs/`` of a source checkout, or the copy installed as ``sb3_prl.zoo_configs``."""
    checkout = Path(__file__).resolve().parents[2] / "zoo_configs"
    if (checkout / "__init__.py").is_file():
        return checkout
    installed = importlib.import_module("sb3_prl.zoo_configs")
    return Path(str(installed.__file__)).parent


# ----------------------------------------------------------------------------- YAML
# A config is a few kilobytes; these limits stop a hostile one (a 1.5 KB "billion
# laughs" of nested aliases expands to gigabytes once walked) with one line.
MAX_YAML_BYTES = 1_000_000
MAX_YAML_ALIASES = 32  # the shipped zoo_configs use 3; a bomb needs hundreds
# PyYAML composes a node by recursion, a few frames per level: 5,000 "[" (10 kB) end in a
# RecursionError. The shipped zoo_configs nest 6 levels.
MAX_YAML_DEPTH = 64


class _ZooLoader(yaml.SafeLoader):
    """SafeLoader plus the two Python tags rl-zoo writes (OrderedDict and tuple), and
    limits on aliases and on nesting."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self.aliases = 0
        self.depth = 0
        self.key = ""  # the top-level key being read, to name in an error

    def compose_node(self, parent: yaml.Node | None, index: Any) -> yaml.Node:
        if self.check_event(yaml.AliasEvent):
            self.aliases += 1
            if self.aliases > MAX_YAML_ALIASES:
                raise yaml.YAMLError(
                    f"more than {MAX_YAML_ALIASES} aliases (*name): refused, as an alias bomb"
                )
        if self.depth == 1 and isinstance(index, yaml.ScalarNode):
            self.key = str(index.value)
        if self.depth >= MAX_YAML_DEPTH:
            raise yaml.YAMLError(
                f"{self.key or 'the document'} nests deeper than the limit of "
                f"{MAX_YAML_DEPTH} levels (sb3_prl.run.zoo_files.MAX_YAML_DEPTH)"
            )
        self.depth += 1
        try:
            return super().compose_node(parent, index)
        finally:
            self.depth -= 1


def _ordered_dict(loader: yaml.SafeLoader, node: yaml.Node) -> dict[str, Any]:
    # rl-zoo dumps OrderedDict(list of [key, value]): the one argument is that list.
    assert isinstance(node, yaml.SequenceNode)
    (pairs,) = loader.construct_sequence(node, deep=True)
    return {key: value for key, value in pairs}


def _tuple(loader: yaml.SafeLoader, node: yaml.Node) -> tuple[Any, ...]:
    assert isinstance(node, yaml.SequenceNode)
    return tuple(loader.construct_sequence(node, deep=True))


_ZooLoader.add_constructor(
    "tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict
)
_ZooLoader.add_constructor("tag:yaml.org,2002:python/tuple", _tuple)


def read_yaml(path: str | Path) -> Any:
    """A YAML file of rl-zoo's or sb3-prl's, safely: any other Python tag is an error
    naming the file (rl-zoo itself reads these with ``UnsafeLoader``)."""
    path = Path(path)
    size = path.stat().st_size
    if size > MAX_YAML_BYTES:
        raise ConfigError(f"{path}: {size:,} bytes, over the {MAX_YAML_BYTES:,} a config may hold")
    try:
        return yaml.load(path.read_text(encoding="utf-8"), Loader=_ZooLoader)
    except yaml.YAMLError as error:
        detail = str(error).replace("\n", " ")
        raise ConfigError(f"{path}: not YAML that can be read safely: {detail}") from error
    except UnicodeDecodeError as error:
        raise ConfigError(f"{path}: not a UTF-8 text file: {error}") from error


def zoo_entry(
    env_id: str, algo: str = "dqn", conf: str | Path | None = None
) -> tuple[dict[str, Any] | None, Path]:
    """The env's entry in ``conf`` (a YAML of rl-zoo's format; default the shipped
    ``zoo_configs/<algo>.yml``, then the file of the algorithm it builds on, such as
    ``dqn.yml`` for ``prl_dqn``), None if it has none, and that file."""
    if conf is None and algo in CONFIG_FILE_OF:
        own, path = zoo_entry(env_id, algo, zoo_configs_root() / f"{algo}.yml")
        if own is not None:
            return own, path
    path = (
        Path(conf)
        if conf is not None
        else zoo_configs_root() / f"{CONFIG_FILE_OF.get(algo, algo)}.yml"
    )
    if not path.is_file():
        if conf is not None:
            raise FileNotFoundError(f"{path} not found (--conf)")
        return None, path
    entries = read_yaml(path) or {}
    if not isinstance(entries, Mapping):
        raise ConfigError(f"{path}: expected a mapping of env ids to hyperparameters")
    entry = entries.get(env_id)
    if entry is not None and not isinstance(entry, Mapping):
        raise ConfigError(f"{path}: the entry of {env_id} is not a mapping of hyperparameters")
    return (dict(entry) if entry is not None else None), path


def split_entry(entry: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(rl-zoo's own keys, the algorithm's keyword arguments) of one entry."""
    meta = {k: v for k, v in entry.items() if k in ZOO_META_KEYS}
    kwargs = {k: v for k, v in entry.items() if k not in ZOO_META_KEYS}
    return meta, kwargs


# ------------------------------------------------------------------ rl-zoo run folders
@dataclass
class ZooRun:
    """What an rl-zoo run folder says about its model (read by :func:`read_zoo_run`)."""

    folder: Path
    model_zip: Path
    env_id: str
    algo: str
    seed: int
    n_timesteps: int
    hyperparams: dict[str, Any]
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    gym_packages: list[str] = field(default_factory=list)


def is_zoo_run(folder: Path) -> bool:
    """Whether ``folder`` is an rl-zoo run folder (a sub-folder with ``args.yml``)."""
    return any((sub / "args.yml").is_file() for sub in folder.iterdir() if sub.is_dir())


def read_zoo_run(folder: str | Path, model_zip: str | Path | None = None) -> ZooRun:
    """An rl-zoo run folder: ``<env>.zip`` (else ``best_model.zip``, else the newest
    ``rl_model_*_steps.zip``), ``<env>/args.yml`` and ``<env>/config.yml``."""
    folder = Path(folder)
    params = [sub for sub in sorted(folder.iterdir()) if (sub / "args.yml").is_file()]
    if len(params) != 1:
        raise ConfigError(
            f"{folder}: expected one sub-folder with args.yml (rl-zoo), found {len(params)}"
        )
    args = read_yaml(params[0] / "args.yml")
    config_file = params[0] / "config.yml"
    if not config_file.is_file():
        raise FileNotFoundError(f"{config_file} not found: rl-zoo writes it next to args.yml")
    hyperparams = read_yaml(config_file)
    if not isinstance(args, dict) or "env" not in args or not isinstance(hyperparams, dict):
        raise ConfigError(f"{params[0]}: args.yml / config.yml are not rl-zoo's")
    env_id = str(args["env"])
    if model_zip is None:
        candidates = [folder / f"{env_id.replace('/', '-')}.zip", folder / "best_model.zip"]
        steps = sorted(folder.glob("rl_model_*_steps.zip"), key=lambda p: int(p.stem.split("_")[2]))
        found = [p for p in candidates if p.is_file()] + steps[::-1]
        if not found:
            raise FileNotFoundError(
                f"{folder}: no model zip ({candidates[0].name}, best_model.zip)"
            )
        model_zip = found[0]
    return ZooRun(
        folder=folder,
        model_zip=Path(model_zip),
        env_id=env_id,
        algo=str(args.get("algo", "dqn")),
        seed=int(args.get("seed") or 0),
        n_timesteps=int(float(args.get("n_timesteps") or hyperparams.get("n_timesteps") or 0)),
        hyperparams=hyperparams,
        env_kwargs=dict(args.get("env_kwargs") or {}),
        gym_packages=[str(p) for p in args.get("gym_packages") or []],
    )
