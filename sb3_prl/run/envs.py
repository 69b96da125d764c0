"""A run's env, made from its config: gym packages, ``gym.make``, its Monitor, its wrappers.

:func:`make_env` is the one way ``train``, ``evaluate`` and ``publish`` make an env: the
base env logs its games to a Monitor (inside the PRL wrapper, so that its episodes are
games), rl-zoo's ``env_wrapper`` spec is applied as rl-zoo does, and a PRL env gets
:class:`~sb3_prl.core.games.GameStatistics` outside. A config from elsewhere imports only
what its :class:`~sb3_prl.run.safe_load.ImportPolicy` allows and names no file of yours:
its kwargs, its PDDL and a published folder's env pass the gate
(:func:`~sb3_prl.run.safe_load.confined_kwargs`,
:func:`~sb3_prl.run.safe_load.folder_pddl`, :func:`~sb3_prl.run.safe_load.published_env`).
"""

from __future__ import annotations

import importlib
import inspect
import os
import re
import sys
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
from stable_baselines3.common.monitor import Monitor, ResultsWriter

from sb3_prl.common.errors import ConfigError
from sb3_prl.common.kwargs import accepted_keywords, named_keywords, unknown_keywords_message
from sb3_prl.core.games import GameStatistics
from sb3_prl.core.wrapper import PlannerGuidedWrapper, find_prl_wrapper
from sb3_prl.planning import PlanningError
from sb3_prl.run.config import TrainConfig
from sb3_prl.run.safe_load import (
    TRUSTED,
    ImportPolicy,
    UntrustedModelError,
    confined_kwargs,
    folder_pddl,
    published_env,
)


def import_gym_packages(names: list[str], imports: ImportPolicy = TRUSTED) -> None:
    """Import the modules that register envs (rl-zoo's ``--gym-packages``), from the
    current folder too, as ``python -m rl_zoo3.train`` would find them.

    The current folder is searched last and only while these are imported: run from
    inside a downloaded folder, its files must not shadow an installed module (a
    ``minigrid.py``) that something imports later.
    """
    here = os.getcwd()
    added = bool(names) and here not in sys.path and "" not in sys.path
    if added:
        sys.path.append(here)
    try:
        for name in names:
            imports.check(name, f"gym package {name!r}")
            try:
                importlib.import_module(name)
            except ImportError as error:
                raise ConfigError(f"gym package {name!r} cannot be imported: {error}") from error
    finally:
        if added:
            sys.path.remove(here)


def _accepts_monitor_file(env_id: str) -> bool:
    """Whether the registered factory takes ``monitor_file=`` (sb3_prl's do; a user's
    plain factory need not)."""
    try:
        entry_point = gym.spec(env_id).entry_point
        if isinstance(entry_point, str):
            module = entry_point.partition(":")[0]
            creator: Any = gym.envs.registration.load_env_creator(entry_point)
        else:
            module = getattr(entry_point, "__module__", "")
            creator = entry_point
        parameters = inspect.signature(creator).parameters
    except (gym.error.Error, ValueError, TypeError, ImportError, AttributeError):
        return False
    if "monitor_file" in parameters:
        return True
    var_kw = any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values())
    return var_kw and module.startswith("sb3_prl.")


def _find_wrapper(env: gym.Env, kind: type) -> Any:
    while True:
        if isinstance(env, kind):
            return env
        if not isinstance(env, gym.Wrapper):
            return None
        env = env.env


def _attach_monitor(env: gym.Env, monitor_file: str) -> gym.Env:
    """Log games to ``monitor_file`` for a factory that takes no ``monitor_file=``: into
    its own Monitor, else a new Monitor on the base env (inside the PRL wrapper, so that
    its episodes are games)."""
    monitor = _find_wrapper(env, Monitor)
    prl = find_prl_wrapper(env)
    if monitor is not None:
        if monitor.results_writer is None:
            spec_id = monitor.env.spec.id if monitor.env.spec is not None else None
            monitor.results_writer = ResultsWriter(
                monitor_file,
                header={"t_start": monitor.t_start, "env_id": str(spec_id)},
                extra_keys=monitor.reset_keywords + monitor.info_keywords,
            )
        if prl is not None and find_prl_wrapper(monitor) is not None:
            warnings.warn(
                "the env's Monitor is outside its PlannerGuidedWrapper: SB3's ep_rew_mean "
                "counts subgoal episodes, not games (put the Monitor on the base env)",
                stacklevel=3,
            )
        return env
    if prl is None:
        return Monitor(env, monitor_file)
    prl.env = Monitor(prl.env, monitor_file)
    return env


def make_env(
    config: TrainConfig,
    monitor_file: str | None = None,
    pddl_folder: Path | None = None,
    imports: ImportPolicy = TRUSTED,
    **extra: Any,
) -> gym.Env:
    """The run's env, from its config.

    A PRL env gets :class:`~sb3_prl.core.games.GameStatistics` outside, so that SB3's
    success rate is a rate of games. ``pddl_folder`` (a published model's) brings its
    own domain.pddl and problem.pddl; ``extra`` kwargs go over the config's;
    ``imports`` decides which modules the config may import (a model from elsewhere).
    """
    import_gym_packages(list(config.gym_packages), imports)
    own = confined_kwargs(config.env_kwargs, imports, "env_kwargs")
    kwargs = {**own, **extra}
    imports.check_strings(kwargs, "env_kwargs")
    imports.check_strings(config.env_id, "env id")
    pddl = None
    if pddl_folder is not None:
        pddl = folder_pddl(pddl_folder)
    if config.env_wrapper:
        # rl-zoo's order: the base env, its Monitor (games), then the wrappers.
        env: gym.Env = Monitor(_make(config.env_id, kwargs), monitor_file)
        env = apply_env_wrappers(env, config.env_wrapper, imports, pddl)
    else:
        takes_monitor = monitor_file is not None and _accepts_monitor_file(config.env_id)
        if takes_monitor:
            kwargs["monitor_file"] = monitor_file
        if pddl is None:
            env = _make(config.env_id, kwargs)
        else:
            env = published_env(config.env_id, kwargs, pddl, _make)
        if monitor_file is not None and not takes_monitor:
            env = _attach_monitor(env, monitor_file)
    if find_prl_wrapper(env) is not None and _find_wrapper(env, GameStatistics) is None:
        env = GameStatistics(env)
    return env


class EnvBuildError(ConfigError):
    """An env factory refused its kwargs' values (a TypeError or ValueError): ``detail``
    is its own message, without gymnasium's echo of every kwarg (``monitor_file`` too)."""

    def __init__(self, env_id: str, kwargs: Mapping[str, Any], detail: str) -> None:
        super().__init__(f"{env_id} could not be built with env_kwargs {dict(kwargs)}: {detail}")
        self.env_id = env_id
        self.detail = detail


def _make(env_id: str, kwargs: dict[str, Any]) -> gym.Env:
    """``gym.make``, an env factory's refusal of the kwargs turned into a ConfigError."""
    try:
        return gym.make(env_id, **kwargs)
    except (TypeError, ValueError) as error:
        if isinstance(error, ConfigError | PlanningError):
            raise
        # Name the culprit only ("unexpected keyword argument 'bogus'"), not every key.
        culprit = re.search(r"unexpected keyword argument '(\w+)'", str(error))
        if culprit is not None:
            accepted = factory_keywords(env_id)
            message = unknown_keywords_message([culprit[1]], accepted, f"{env_id}")
            if message is not None:
                raise ConfigError(f"env_kwargs: {message}") from error
            raise ConfigError(f"env_kwargs: {env_id} takes no {culprit[1]!r}") from error
        # gymnasium re-raises a factory's TypeError with all the kwargs appended: the
        # factory's own message is its cause.
        own = error.__cause__ if "raised from the environment creator" in str(error) else None
        shown = {key: value for key, value in kwargs.items() if key != "monitor_file"}
        raise EnvBuildError(env_id, shown, str(own or error)) from error


def check_env_id(env_id: str) -> None:
    """Refuse an id gymnasium has not registered before anything is read or made, naming
    the registered id it likely means: the same name in a namespace (``KeyDoor-PRL-v0``
    is ``sb3_prl/KeyDoor-PRL-v0``), which gymnasium's own message does not suggest.

    :raises ConfigError: when a registered id has that name in another namespace.
    :raises gymnasium.error.Error: gymnasium's own refusal otherwise.
    """
    if ":" in env_id:  # module:Env-v0: gym.make imports the module first
        return
    try:
        gym.spec(env_id)
    except gym.error.Error as error:
        name = env_id.rpartition("/")[2]
        meant = sorted(key for key in gym.registry if key.rpartition("/")[2] == name)
        if meant:
            raise ConfigError(
                f"{env_id} is not registered: did you mean {' or '.join(meant)}?"
            ) from error
        raise


def factory_keywords(env_id: str) -> set[str] | None:
    """The keywords a registered id's entry point takes, where its signature says."""
    try:
        entry_point = gym.spec(env_id).entry_point
        creator = (
            gym.envs.registration.load_env_creator(entry_point)
            if isinstance(entry_point, str)
            else entry_point
        )
    except (gym.error.Error, ImportError, AttributeError, ValueError):
        return None
    if creator is None:
        return None
    names = accepted_keywords(creator)
    if names is None and getattr(creator, "__module__", "").startswith("sb3_prl."):
        # sb3_prl's factories hand their **kwargs to the PlannerGuidedWrapper.
        wrapper = accepted_keywords(PlannerGuidedWrapper) or set()
        names = named_keywords(creator) | (wrapper - {"env", "domain", "problem", "atoms"})
    return names


# ----------------------------------------------------------------------- env wrappers
def wrapper_specs(spec: Any) -> list[tuple[str, dict[str, Any]]]:
    """rl-zoo's ``env_wrapper`` (a name, a ``{name: kwargs}``, or a list of them) as pairs."""
    if spec is None:
        return []
    items = spec if isinstance(spec, list) else [spec]
    pairs: list[tuple[str, dict[str, Any]]] = []
    for item in items:
        if isinstance(item, str):
            pairs.append((item, {}))
        elif isinstance(item, Mapping) and len(item) == 1:
            ((name, kwargs),) = item.items()
            pairs.append((str(name), dict(kwargs or {})))
        else:
            raise ConfigError(
                f"env_wrapper entry {item!r}: expected 'module.Class' or {{class: kwargs}}"
            )
    return pairs


def apply_env_wrappers(
    env: gym.Env,
    spec: Any,
    policy: ImportPolicy,
    pddl: tuple[str, str] | None = None,
) -> gym.Env:
    """Wrap ``env`` as rl-zoo does with ``env_wrapper``; ``pddl`` (domain, problem) goes
    over the PRL wrapper's own (a published model brings its files)."""
    for name, kwargs in wrapper_specs(spec):
        wrapper = policy.import_object(name, "env_wrapper")
        if not policy.trust and not (
            isinstance(wrapper, type) and issubclass(wrapper, gym.Wrapper)
        ):
            raise UntrustedModelError(
                f"{policy.source}: env_wrapper {name!r} is a {type(wrapper).__name__}, not a "
                "gymnasium Wrapper class: refused from a model not loaded with --trust"
            )
        kwargs = confined_kwargs(kwargs, policy, f"env_wrapper {name} kwargs")
        policy.check_strings(kwargs, f"env_wrapper {name}")
        if (
            pddl is not None
            and isinstance(wrapper, type)
            and issubclass(wrapper, PlannerGuidedWrapper)
        ):
            kwargs = {**kwargs, "domain": pddl[0], "problem": pddl[1]}
        env = wrapper(env, **kwargs)
    return env
