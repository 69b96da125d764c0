"""Hyperparameters as a config writes them, turned into constructor arguments, without eval.

rl-zoo writes ``policy_kwargs`` as Python text (``"dict(net_arch=[64, 64])"``), classes
by dotted name and schedules as ``lin_X``: :func:`algo_kwargs` reads them all, importing
only what the :class:`~sb3_prl.run.safe_load.ImportPolicy` allows.
"""

from __future__ import annotations

import ast
import importlib
import math
from collections.abc import Mapping
from typing import Any

from stable_baselines3.common.utils import LinearSchedule

from sb3_prl.common.errors import ConfigError
from sb3_prl.run.safe_load import TRUSTED, ImportPolicy
from sb3_prl.run.zoo_files import split_entry, zoo_entry

_NN_PREFIXES = ("nn.", "th.nn.", "torch.nn.")
_SB3_NAMES = {
    "HerReplayBuffer": "stable_baselines3.HerReplayBuffer",
    "DictReplayBuffer": "stable_baselines3.common.buffers.DictReplayBuffer",
    "ReplayBuffer": "stable_baselines3.common.buffers.ReplayBuffer",
}


def literal(text: str, policy: ImportPolicy, what: str) -> Any:
    """rl-zoo's Python-expression strings (``"dict(net_arch=[64, 64])"``) without ``eval``:
    literals, ``dict(...)``, ``nn.ReLU``-style torch names and importable dotted names."""

    def value(node: ast.AST) -> Any:
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id == "dict"
        ):
            if node.args:
                raise ValueError("dict() with positional arguments")
            return {kw.arg: value(kw.value) for kw in node.keywords}
        if isinstance(node, ast.Dict):
            return {value(k): value(v) for k, v in zip(node.keys, node.values, strict=True) if k}
        if isinstance(node, (ast.List, ast.Tuple)):
            items = [value(item) for item in node.elts]
            return items if isinstance(node, ast.List) else tuple(items)
        if isinstance(node, (ast.Attribute, ast.Name)):
            dotted = ast.unparse(node)
            if dotted in ("True", "False", "None"):
                return ast.literal_eval(dotted)
            if dotted.startswith(_NN_PREFIXES):
                import torch.nn

                found = getattr(torch.nn, dotted.rpartition(".")[2])
                if not isinstance(found, type):  # nn.ReLU, nn.Tanh: classes, not modules
                    raise ValueError(f"{dotted} is not a torch.nn class")
                return found
            if dotted in _SB3_NAMES or dotted in _SB3_NAMES.values():
                # A fixed set of SB3's own buffer classes: allowed from any config, so that
                # a model trained with HER loads (and publishes) without --trust.
                module, _, name = _SB3_NAMES.get(dotted, dotted).rpartition(".")
                return getattr(importlib.import_module(module), name)
            return policy.import_object(dotted, what)
        return ast.literal_eval(node)

    try:
        return value(ast.parse(text, mode="eval").body)
    except (ValueError, SyntaxError, TypeError, AttributeError) as error:
        raise ConfigError(f"{policy.source}: {what}={text!r} cannot be read: {error}") from error


def learning_rate(value: float | str, what: str = "learning_rate") -> float | LinearSchedule:
    """A learning rate as a config writes it: a number, or rl-zoo's ``lin_X`` (X decayed
    linearly to 0 over the run, SB3's progress from 1 to 0). A rate that decays to a
    floor is PRLDQN's ``learning_rate_decay: {final: F, fraction: X}``, beside a number,
    which rl-zoo reads too.

    :raises ConfigError: naming ``what`` and the value, for anything else.
    """
    if isinstance(value, str) and value.startswith("lin_"):
        if value.count("_") > 1:
            raise ConfigError(
                f"{what}={value!r}: a number or lin_X is needed; for a rate that decays to "
                "a floor write learning_rate: X with learning_rate_decay: "
                "{final: Y, fraction: F} (prl_dqn and hdqn take it)"
            )
        return LinearSchedule(_rate(value[4:], value, what), 0.0, 1.0)
    return _rate(value, value, what)


def _number(text: object, value: object, what: str) -> float:
    try:
        if isinstance(text, bool) or (isinstance(text, str) and "_" in text):
            raise ValueError(text)  # float() would read "1_0" as 10
        return float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ConfigError(f"{what}={value!r}: a number or rl-zoo's lin_X is needed") from None


def _rate(text: object, value: object, what: str) -> float:
    rate = _number(text, value, what)
    if not (math.isfinite(rate) and rate > 0):
        raise ConfigError(f"{what}={value!r}: a learning rate must be a finite number > 0")
    return rate


def algo_kwargs(
    hyperparams: Mapping[str, Any], policy: ImportPolicy | None = None
) -> dict[str, Any]:
    """Hyperparameters as written in a config, turned into constructor arguments:
    rl-zoo's ``lin_X`` schedules, string ``policy_kwargs`` and ``*_class`` names."""
    policy = policy or TRUSTED
    kwargs = dict(hyperparams)
    for key, item in hyperparams.items():
        if not isinstance(item, str):
            continue
        if key in ("learning_rate", "meta_learning_rate"):
            # YAML reads 2e-4 (no dot) as a string: the same parser takes it and lin_X.
            kwargs[key] = learning_rate(item, key)
        elif key in ("policy_kwargs", "replay_buffer_kwargs") or key.endswith("_class"):
            kwargs[key] = literal(item, policy, key)
    return kwargs


def zoo_hyperparams(env_id: str, algo: str = "dqn") -> dict[str, Any]:
    """The algorithm's constructor arguments from the env's entry, for scripts:
    ``DQN("MultiInputPolicy", env, **zoo_hyperparams("sb3_prl/KeyDoor-PRL-v0"))``."""
    entry, path = zoo_entry(env_id, algo)
    if entry is None:
        raise KeyError(f"{path} has no entry for {env_id}")
    return algo_kwargs(split_entry(entry)[1])
