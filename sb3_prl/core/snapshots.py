"""Save and restore a game mid-way: the ``get_state()/set_state()`` protocol.

A training protocol that retries a subgoal from where its attempt began needs the
whole game put back as it was: the emulator, the wrappers that remember frames or
lives, the detector's sticky places and the plan. :class:`PRLState` is all of it, as
:meth:`~sb3_prl.core.wrapper.PlannerGuidedWrapper.get_state` takes it
(:func:`save_game`, :func:`restore_game`). The env part works for three kinds of env:

- ALE games (anything whose ``unwrapped`` has ``ale``): ``cloneState``/``restoreState``;
- any env (or wrapper) that implements :class:`Snapshottable`, as the toy envs do;
- the stateful gymnasium wrappers in between (frame stacks, Atari preprocessing, SB3's
  EpisodicLifeEnv), whose remembered frames and lives are copied.

Two kinds of wrapper are deliberately *not* rewound: SB3's ``Monitor`` and gymnasium's
``TimeLimit``. A restore is not a new game: every step is counted, and a game's time
limit counts steps since its real reset, whatever the emulator's frame counter says.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, cast, runtime_checkable

import gymnasium as gym

from sb3_prl.planning.subgoals import SourceState, SubgoalSource


@runtime_checkable
class Snapshottable(Protocol):
    """An env (or atoms function) whose state can be saved and put back."""

    def get_state(self) -> Any:
        """Everything needed to continue from here, as a value that is not mutated later."""
        ...

    def set_state(self, state: Any) -> None:
        """Continue from a state returned by :meth:`get_state`."""
        ...


def _wrapper_fields() -> dict[type, tuple[str, ...]]:
    """Stateful wrappers of gymnasium and SB3, and the attributes that hold their state."""
    from gymnasium.wrappers import AtariPreprocessing, FrameStackObservation

    fields: dict[type, tuple[str, ...]] = {
        FrameStackObservation: ("obs_queue",),
        AtariPreprocessing: ("lives", "game_over", "obs_buffer"),
    }
    try:
        from stable_baselines3.common.atari_wrappers import EpisodicLifeEnv

        fields[EpisodicLifeEnv] = ("lives", "was_real_done")
    except ImportError:  # pragma: no cover - SB3 is a dependency; ale-py may be absent
        pass
    return fields


@dataclass(frozen=True)
class EnvState:
    """A saved env: the innermost state plus the copied fields of stateful wrappers."""

    core: Any
    wrappers: tuple[tuple[int, dict[str, Any]], ...]


def _layers(env: gym.Env) -> list[gym.Env]:
    layers = [env]
    while isinstance(layers[-1], gym.Wrapper):
        layers.append(layers[-1].env)
    return layers


def _core(env: gym.Env) -> tuple[int, gym.Env]:
    """The layer that owns the game's state: the first one with its own snapshot."""
    for depth, layer in enumerate(_layers(env)):
        if _own_snapshot(layer):
            return depth, layer
    unwrapped = env.unwrapped
    if hasattr(unwrapped, "ale"):
        return len(_layers(env)) - 1, unwrapped
    raise TypeError(
        f"{type(unwrapped).__name__} cannot be snapshotted: give it get_state() and "
        "set_state() (sb3_prl.core.snapshots.Snapshottable), or use an ALE game"
    )


def _own_snapshot(layer: gym.Env) -> bool:
    """True when the layer's class itself defines get_state and set_state."""
    cls = type(layer)
    return callable(getattr(cls, "get_state", None)) and callable(getattr(cls, "set_state", None))


def supports_snapshots(env: gym.Env) -> bool:
    """Whether :func:`save_env_state` works on ``env``."""
    try:
        _core(env)
    except TypeError:
        return False
    return True


def save_env_state(env: gym.Env) -> EnvState:
    """Snapshot ``env`` (see the module docstring for what is saved and what is not)."""
    depth, core = _core(env)
    if _own_snapshot(core):
        state = cast(Snapshottable, core).get_state()
    else:
        state = core.unwrapped.get_wrapper_attr("ale").cloneState()
    fields = _wrapper_fields()
    saved = []
    for index, layer in enumerate(_layers(env)[:depth]):
        names = fields.get(type(layer))
        if names:
            saved.append((index, {n: copy.deepcopy(getattr(layer, n)) for n in names}))
    return EnvState(state, tuple(saved))


def restore_env_state(env: gym.Env, state: EnvState) -> None:
    """Put ``env`` back into a state saved by :func:`save_env_state` on the same env."""
    _, core = _core(env)
    if _own_snapshot(core):
        cast(Snapshottable, core).set_state(state.core)
    else:
        core.unwrapped.get_wrapper_attr("ale").restoreState(state.core)
    layers = _layers(env)
    for index, values in state.wrappers:
        for name, value in values.items():
            setattr(layers[index], name, copy.deepcopy(value))


@dataclass(frozen=True)
class PRLState:
    """A snapshot of a PRL game (see :meth:`PlannerGuidedWrapper.get_state`): the env, the
    detector, the planning side (:meth:`SubgoalSource.get_state`), and the latest
    observation and info."""

    env: EnvState
    atoms: Any
    source: SourceState
    obs: Any
    info: dict[str, Any]

    @property
    def plan_names(self) -> tuple[str, ...]:
        """The remaining plan's action names at the snapshot."""
        return self.source.plan_names


def save_game(
    env: gym.Env, atoms: Callable[..., Any], source: SubgoalSource, obs: Any, info: dict[str, Any]
) -> PRLState:
    """Snapshot a game: the base ``env``, the ``atoms`` detector (if it is
    :class:`Snapshottable`), the plan and the attempt of ``source``, the latest ``obs`` and
    ``info``. The game's own counters are not part of it: a restore continues the game."""
    return PRLState(
        env=save_env_state(env),
        atoms=atoms.get_state() if isinstance(atoms, Snapshottable) else None,
        source=source.get_state(),
        obs=copy.deepcopy(obs),
        info=copy.deepcopy(info),
    )


def restore_game(
    snapshot: PRLState, env: gym.Env, atoms: Callable[..., Any], source: SubgoalSource
) -> tuple[Any, dict[str, Any]]:
    """Put a snapshot of :func:`save_game` back; the observation and info it was taken at."""
    restore_env_state(env, snapshot.env)
    if snapshot.atoms is not None:
        cast(Snapshottable, atoms).set_state(snapshot.atoms)
    source.set_state(snapshot.source)
    return copy.deepcopy(snapshot.obs), copy.deepcopy(snapshot.info)
