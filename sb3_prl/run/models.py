"""A run's model: its algorithm, a new model from the config, a model zip loaded safely.

:func:`load_model` unpickles nothing of a zip unless trusted (see
:mod:`sb3_prl.run.safe_load`): its pickled entries are rebuilt from the run's config on
its env, and handed to SB3's ``load`` as ``custom_objects``.
"""

from __future__ import annotations

import importlib
import inspect
import json
import os
import pickle
import sys
import zipfile
import zlib
from itertools import pairwise
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3 import DQN, HerReplayBuffer
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.buffers import ReplayBuffer
from stable_baselines3.common.policies import BasePolicy

from sb3_prl.common.errors import ConfigError
from sb3_prl.common.kwargs import accepted_keywords, unknown_keywords_message
from sb3_prl.run.config import TrainConfig, default_policy
from sb3_prl.run.envs import make_env
from sb3_prl.run.hyperparams import algo_kwargs
from sb3_prl.run.safe_load import (
    TRUST_HINT,
    TRUSTED,
    ImportPolicy,
    UntrustedModelError,
    inspect_entries,
    pickled_globals,
    rebuilt_objects,
    serialized_entries,
)

ALGOS: dict[str, type[BaseAlgorithm]] = {"dqn": DQN}  # hdqn and prl_dqn: on first use


class ModelLoadError(ConfigError):
    """A model zip that cannot be read: truncated, corrupt or not an SB3 model."""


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


# What SB3's load raises on a zip that :func:`serialized_entries` could read but that is
# still no model of this algorithm: a damaged member (zip, deflate, pickle, torch's
# RuntimeError), or spaces and parameters that do not fit (ValueError).
_LOAD_ERRORS = (
    zipfile.BadZipFile,
    zlib.error,
    EOFError,
    ValueError,
    RuntimeError,
    OSError,
    pickle.UnpicklingError,
)


def _rebuilt_from(config: TrainConfig, entries: dict[str, bytes]) -> str:
    """Where rebuilt entries come from, with the algo to name when the zip is another's."""
    saved_by = next((algo for key, algo in _ENTRY_OF_ALGO.items() if key in entries), None)
    if saved_by is not None and saved_by != config.algo:
        return f"the run's config (it was saved by {saved_by}: pass --algo {saved_by})"
    return "the run's config"


# Pickled entries only one algorithm's saves hold: their presence names the algorithm.
_ENTRY_OF_ALGO = {"subgoal_exploration": "prl_dqn"}


def _fresh_model(
    path: Path,
    config: TrainConfig,
    env: gym.Env,
    imports: ImportPolicy,
    policy_ref: Any,
    buffer_class: type | None = None,
) -> BaseAlgorithm:
    """A model built from the config on ``env``, whose attributes stand in for the zip's
    pickled entries. Its replay buffers are tiny: only its spaces and schedules count."""
    algo = algo_class(config.algo)
    small = {"buffer_size": 16, "learning_starts": 0, "tensorboard_log": None}
    if "meta_buffer_size" in inspect.signature(algo.__init__).parameters:
        small["meta_buffer_size"] = 16
    kwargs = {**algo_kwargs(config.hyperparams or {}, imports), **small}
    if buffer_class is not None and "replay_buffer_class" not in kwargs:
        kwargs["replay_buffer_class"] = buffer_class
        if "replay_buffer_kwargs" not in kwargs:
            kwargs["replay_buffer_kwargs"] = _plain_entry(path, "replay_buffer_kwargs") or {}
    kwargs.pop("seed", None)
    policy = policy_ref or resolve_policy(
        config.policy or default_policy(env.observation_space), algo, imports
    )
    try:
        return algo(policy, env, device="cpu", verbose=0, **kwargs)
    except (TypeError, ValueError) as error:
        raise ModelLoadError(
            f"{path}: cannot rebuild its pickled entries from the config "
            f"({config.algo}, {config.env_id}): {error}"
        ) from error


def _plain_entry(path: Path, key: str) -> Any:
    """An entry of the zip's ``data`` stored as plain JSON (no pickle), else None."""
    with zipfile.ZipFile(path) as archive:
        item = json.loads(archive.read("data")).get(key)
    return None if isinstance(item, dict) and ":serialized:" in item else item


def _single_global(raw: bytes | None) -> tuple[str, str] | None:
    """The one ``(module, name)`` a pickled class reference names, read statically."""
    if raw is None:
        return None
    refs = pickled_globals(raw)
    return next(iter(refs)) if len(refs) == 1 else None


def _policy_reference(path: Path, raw: bytes | None, algo: type[BaseAlgorithm]) -> Any:
    """The policy class the zip names, read statically: ``(module, name)`` of its pickle."""
    named = _single_global(raw)
    if named is None:
        return None
    module, name = named
    if name in algo.policy_aliases and algo.policy_aliases[name].__module__ == module:
        return name
    if module.startswith(("stable_baselines3.", "sb3_prl.", "sb3_contrib.")):
        # inspect_entries refused anything else already; these are installed libraries.
        found = getattr(importlib.import_module(module), name, None)
        if not (isinstance(found, type) and issubclass(found, BasePolicy)):
            raise UntrustedModelError(
                f"{path}: its policy_class names {module}.{name}, which is not a policy "
                "class: refused, nothing was unpickled"
            )
        return found
    return None


def _buffer_reference(raw: bytes | None) -> type | None:
    """The replay buffer class the zip names, read statically, if it is a buffer of an
    installed library: the model is rebuilt with it (a 3-step buffer's ``n_steps``
    means nothing to SB3's own)."""
    named = _single_global(raw)
    if named is None:
        return None
    module, name = named
    if not module.startswith(("stable_baselines3.", "sb3_prl.", "sb3_contrib.")):
        return None
    found = getattr(importlib.import_module(module), name, None)
    return found if isinstance(found, type) and issubclass(found, ReplayBuffer) else None


# Plain (JSON) entries of a zip's data that SB3's load sets on the model before it
# builds the network and the replay buffer, taken from the fresh model instead.
_PLACING = ("n_envs", "device", "subgoal_names", "subgoal_preconditions")
"""The env's, as the fresh model has them: HDQN sizes its meta-controller's output by
``subgoal_names``, which the zip's JSON could make millions long."""


def _allocations(path: Path, data: dict[str, Any], fresh: BaseAlgorithm) -> dict[str, Any]:
    """The fresh model's device and env count, and a refusal where the zip's JSON asks
    SB3's load for a replay buffer larger than the machine's memory (``buffer_size:
    1e13``: a few edited bytes must not exhaust it)."""
    memory = _physical_memory()
    per_step = 2 * _bytes(fresh.observation_space) + _bytes(fresh.action_space)  # obs, next
    per_step += 3 * np.dtype(np.float32).itemsize  # reward, done, timeout
    buffer_class = getattr(fresh, "replay_buffer_class", None)
    if isinstance(buffer_class, type) and issubclass(buffer_class, HerReplayBuffer):
        # HER keeps a Python dict of infos per slot, made when the buffer is built.
        per_step += sys.getsizeof({}) + np.dtype(object).itemsize
    for key in ("buffer_size", "meta_buffer_size"):
        size = data.get(key)
        if memory and isinstance(size, (int, float)) and size * per_step > memory:
            raise UntrustedModelError(
                f"{path}: its {key} {size:,} would take {size * per_step / 1e9:,.1f} GB, more "
                f"than this machine's {memory / 1e9:,.1f} GB: refused; {TRUST_HINT}"
            )
    return {key: getattr(fresh, key) for key in _PLACING if hasattr(fresh, key)}


def _check_network_sizes(
    path: Path, data: dict[str, Any], config: TrainConfig, imports: ImportPolicy, env: gym.Env
) -> None:
    """Refuse a network larger than the zip's weights, asked for by the zip's JSON or by
    the folder's config (``net_arch: [60000, 60000]``, HDQN's ``meta_net_arch``), before
    anything is built: the weights must fit it anyway, and a few edited bytes must not
    exhaust the machine. Weights declared beyond 4x the file are refused too (float32
    weights barely compress: a larger size is forged, or a bomb SB3 would read whole)."""
    with zipfile.ZipFile(path) as archive:
        declared = sum(i.file_size for i in archive.infolist() if i.filename.endswith(".pth"))
    on_disk = path.stat().st_size
    if declared > 4 * on_disk:  # SB3 reads every .pth whole: a deflated block of zeros
        raise UntrustedModelError(
            f"{path}: its .pth entries declare {declared:,} bytes in a {on_disk:,}-byte file "
            f"(weights barely compress): refused unread; {TRUST_HINT}"
        )
    weights = declared
    inputs = gym.spaces.flatdim(env.observation_space)
    ours = algo_kwargs(config.hyperparams or {}, imports)
    for whose, values in (("its", data), ("its config's", ours)):
        for key, value in values.items():
            pickled = isinstance(value, dict) and ":serialized:" in value  # rebuilt, not read
            if pickled or not any(part in key for part in ("net_arch", "policy_kwargs")):
                continue
            least = _least_parameters(value, inputs)
            if 4 * least > weights:
                raise UntrustedModelError(
                    f"{path}: {whose} {key} {value} ask for a network of at least {least:,} "
                    f"parameters, but its weights hold {weights:,} bytes: refused, nothing "
                    f"was built; {TRUST_HINT}"
                )


def _physical_memory() -> int:
    """Bytes of memory the machine has (0 where the OS does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return 0


def _bytes(space: gym.Space) -> int:
    """Bytes one value of ``space`` takes in SB3's replay buffer (its arrays' dtypes)."""
    return sum(
        int(np.prod(leaf.shape or ())) * np.dtype(leaf.dtype or np.float32).itemsize
        for leaf in _leaf_spaces(space)
    )


def _leaf_spaces(space: gym.Space) -> list[gym.Space]:
    if isinstance(space, gym.spaces.Dict):
        return [leaf for sub in space.spaces.values() for leaf in _leaf_spaces(sub)]
    return [space]


def _least_parameters(value: Any, inputs: int = 1) -> int:
    """A lower bound of the parameters ``policy_kwargs`` or a ``net_arch`` ask for on
    ``inputs`` input features: layer widths ``[a, b]`` need ``inputs*a + a*b`` weights,
    and any other width ``w`` at least ``w`` biases.

    >>> _least_parameters({"net_arch": [256, 256], "normalize_images": True}, inputs=128)
    98304
    """
    if isinstance(value, bool):
        return 0
    if isinstance(value, int):
        return max(value, 0)
    if isinstance(value, dict):
        return sum(_least_parameters(item, inputs) for item in value.values())
    if isinstance(value, list):
        widths = [v if isinstance(v, int) and not isinstance(v, bool) else 0 for v in value]
        layers = sum(a * b for a, b in pairwise([inputs, *widths]))
        return max(layers, sum(_least_parameters(item, inputs) for item in value))
    return 0


def _out_of_memory(path: Path, error: MemoryError) -> ModelLoadError:
    return ModelLoadError(
        f"{path}: loading it ran out of memory ({str(error).splitlines()[0]}); its "
        "buffer_size or network may be too large for this machine"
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
    custom = None
    try:  # reads the zip's JSON only: nothing is unpickled here
        entries = serialized_entries(path)
    except ValueError as error:
        raise ModelLoadError(
            f"{path}: not a readable {algo} model zip (truncated or corrupt?): {error}"
        ) from error
    if "policy_class" not in entries:
        raise ModelLoadError(f"{path}: not a readable {algo} model zip: it names no policy_class")
    if not trust:
        inspect_entries(path, entries)
        if entries:
            if env is None and config is None:
                raise UntrustedModelError(
                    f"{path}: its pickled entries {sorted(entries)} are rebuilt from the "
                    "run's config on its env: pass env= and config=, or trust=True"
                )
            config = config or TrainConfig(algo=algo, hyperparams={})
            env = env if env is not None else make_env(config, imports=imports)
            policy_ref = _policy_reference(path, entries.get("policy_class"), cls)
            buffer = _buffer_reference(entries.get("replay_buffer_class"))
            with zipfile.ZipFile(path) as archive:  # its size checked by serialized_entries
                data = json.loads(archive.read("data"))
            _check_network_sizes(path, data, config, imports, env)
            try:
                fresh = _fresh_model(path, config, env, imports, policy_ref, buffer)
            except MemoryError as error:
                raise _out_of_memory(path, error) from error
            custom = rebuilt_objects(path, entries, fresh, _rebuilt_from(config, entries))
            custom.update(_allocations(path, data, fresh))
    try:
        return cls.load(path, env=env, custom_objects=custom)
    except MemoryError as error:  # SB3 builds the replay buffer the zip names
        raise _out_of_memory(path, error) from error
    except _LOAD_ERRORS as error:
        detail = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise ModelLoadError(
            f"{path}: not a readable {algo} model zip (truncated or corrupt, or another "
            f"algorithm or policy?): {detail}"
        ) from error
