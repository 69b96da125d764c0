"""What the zero-shot study runs: its config, its task families, its methods' envs.

A :class:`GeneralizeConfig` names a family (:data:`FAMILIES`: DoorKey, KeyCorridor,
UnlockPickup), the variants and layout seeds trained and tested on, the methods, the
budget and the hyperparameters; :data:`ENV_MAKERS` makes each method's env of a variant.
The study itself is :mod:`sb3_prl.studies.generalize`.
"""

from __future__ import annotations

import ast
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Final

import gymnasium as gym

METHODS = ("prl-dqn", "dqn", "hdqn")  # run by default
ALL_METHODS = (*METHODS, "random")

# Shared by the three methods; gamma is per method (GAMMAS): PRL's subgoals are a few
# steps away, flat DQN's one reward is a whole game away.
DOORKEY_DQN: dict[str, Any] = {
    "learning_rate": 5e-4,
    "buffer_size": 100_000,
    "learning_starts": 2_000,
    "batch_size": 64,
    "train_freq": 4,
    "target_update_interval": 1_000,
    "exploration_fraction": 0.3,
    "exploration_final_eps": 0.05,
    "policy_kwargs": {"net_arch": [256, 256]},
}
GAMMAS: dict[str, float | None] = {"prl-dqn": 0.95, "hdqn": 0.95, "dqn": 0.99, "random": None}


RECORD_OBSERVATION: Final = "observation"
"""The field of a record that names the observation its methods saw."""


@dataclass
class GeneralizeConfig:
    """One study: what to train on, what to test on, which methods, what budget."""

    env: str = "doorkey"  # a key of FAMILIES
    train_sizes: tuple[int | str, ...] = (5, 6)  # the family's variants (DoorKey: sizes)
    train_seeds: tuple[int, int] = (0, 200)  # range(start, stop)
    test_sizes: tuple[int | str, ...] = (5, 6, 8, 16)
    test_seeds: tuple[int, int] = (1000, 1100)
    methods: tuple[str, ...] = METHODS
    steps: int = 100_000
    seed: int = 0
    max_subgoal_steps: int = 100
    near: int = 3  # the observation's one-hot window around the agent (EgocentricFeatures)
    prl_gamma: float | None = None  # PRL-DQN's and h-DQN's gamma instead of GAMMAS
    view_size: int = 7  # MiniGrid's agent_view_size
    epsilon: float = 0.05
    hyperparams: dict[str, Any] = field(default_factory=lambda: dict(DOORKEY_DQN))
    overrides: dict[str, Any] = field(default_factory=dict)  # on top of hyperparams
    out: str = "benchmarks/results/generalization.json"
    plot: str | None = "benchmarks/results/generalization_{env}.png"  # see write_results
    command: str = ""

    @property
    def family(self) -> Family:
        if self.env not in FAMILIES:
            raise ValueError(f"unknown env {self.env!r}; choose from {sorted(FAMILIES)}")
        return FAMILIES[self.env]

    def train_set(self) -> str:
        variants = "+".join(self.family.variant(v) for v in self.train_sizes)
        return f"{self.family.prefix}{variants} seeds {_seed_range(self.train_seeds)}"

    def test_set(self, size: int | str) -> str:
        variant = self.family.variant(size)
        return f"{self.family.prefix}{variant} seeds {_seed_range(self.test_seeds)}"


@dataclass(frozen=True)
class Family:
    """A MiniGrid task family: its ids, its PRL env maker, how its variants are named.

    :param name: the record's ``env`` field, e.g. ``"MiniGrid-DoorKey"``.
    :param prefix: what train and test sets start with, e.g. ``"DoorKey-"``.
    :param variant: a variant (DoorKey: a size; KeyCorridor: ``"S3R1"``) as it is written
        in a train or test set, e.g. ``5`` -> ``"5x5"``.
    :param env_id: a variant's MiniGrid id.
    :param make_prl: ``make(env_id, seeds=..., max_subgoal_steps=...)``: the PRL env.
    :param train: the variants trained on by default (``--train-sizes``).
    :param test: the variants tested by default (``--test-sizes``).
    """

    name: str
    prefix: str
    variant: Callable[[int | str], str]
    env_id: Callable[[int | str], str]
    make_prl: Callable[..., gym.Env]
    train: str
    test: str


def _doorkey_prl(env_id: str, **kwargs: Any) -> gym.Env:
    from sb3_prl.envs.minigrid_doorkey import make_doorkey_prl_env

    return make_doorkey_prl_env(env_id=env_id, **kwargs)


def _keycorridor_prl(env_id: str, **kwargs: Any) -> gym.Env:
    from sb3_prl.envs.minigrid_keycorridor import make_keycorridor_prl_env

    return make_keycorridor_prl_env(env_id, **kwargs)


def _unlockpickup_prl(env_id: str, **kwargs: Any) -> gym.Env:
    from sb3_prl.envs.minigrid_unlockpickup import make_unlockpickup_prl_env

    return make_unlockpickup_prl_env(env_id, **kwargs)


FAMILIES: dict[str, Family] = {
    "doorkey": Family(
        "MiniGrid-DoorKey",
        "DoorKey-",
        lambda v: f"{v}x{v}",
        lambda v: f"MiniGrid-DoorKey-{v}x{v}-v0",
        _doorkey_prl,
        train="5,6",
        test="5,6,8,16",
    ),
    "keycorridor": Family(
        "MiniGrid-KeyCorridor",
        "KeyCorridor",
        str,  # S3R1, ..., S6R3
        lambda v: f"MiniGrid-KeyCorridor{v}-v0",
        _keycorridor_prl,
        train="S3R1,S3R2",
        test="S3R1,S3R2,S3R3,S4R3",
    ),
    "unlockpickup": Family(
        "MiniGrid-UnlockPickup",
        "UnlockPickup",
        lambda v: "",  # one size: the variant is a placeholder
        lambda v: "MiniGrid-UnlockPickup-v0",
        _unlockpickup_prl,
        train="",
        test="",
    ),
}
"""The families the study runs on (``--env``)."""


def _seed_range(seeds: tuple[int, int]) -> str:
    return f"{seeds[0]}-{seeds[1] - 1}"


def parse_seed_range(text: str) -> tuple[int, int]:
    """``"1000-1099"`` -> ``(1000, 1100)``: inclusive on the command line, a range inside."""
    start, _, stop = text.partition("-")
    first, last = int(start), int(stop or start)
    if last < first:
        raise ValueError(f"seed range {text!r} ends before it starts")
    return first, last + 1


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``["exploration_fraction=0.5"]`` -> ``{"exploration_fraction": 0.5}``.

    :raises ValueError: naming the item that is not ``KEY=VALUE`` with a Python literal.
    """
    overrides = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key.isidentifier():
            raise ValueError(f"--set {item!r}: expected KEY=VALUE, e.g. exploration_fraction=0.5")
        try:
            overrides[key] = ast.literal_eval(text)
        except (ValueError, SyntaxError) as error:
            raise ValueError(f"--set {item!r}: {text!r} is not a Python literal") from error
    return overrides


def prl_env(size: int | str, config: GeneralizeConfig, seeds: Sequence[int] | None) -> gym.Env:
    """The PRL env of variant ``size`` (prl-dqn, hdqn); ``seeds``: its layouts, None: any."""
    family = config.family
    return family.make_prl(
        family.env_id(size),
        seeds=seeds,
        max_subgoal_steps=config.max_subgoal_steps,
        near=config.near,
        view_size=config.view_size,
    )


def flat_env(size: int | str, config: GeneralizeConfig, seeds: Sequence[int] | None) -> gym.Env:
    """The same game and observation without the planner (dqn, random)."""
    from sb3_prl.envs.minigrid_base import make_base_env

    return make_base_env(
        config.family.env_id(size), seeds=seeds, near=config.near, view_size=config.view_size
    )


ENV_MAKERS: dict[str, Callable[[int | str, GeneralizeConfig, Sequence[int] | None], gym.Env]] = {
    "prl-dqn": prl_env,
    "hdqn": prl_env,
    "dqn": flat_env,
    "random": flat_env,
}


def observation_name(near: int, view_size: int) -> str:
    """How a record names its observation (the 7x7 view unnamed, as the first records)."""
    view = f", view={view_size}" if view_size != 7 else ""
    return f"EgocentricFeatures(near={near}{view})"


def method_gamma(method: str, config: GeneralizeConfig) -> float | None:
    """GAMMAS' value for ``method``, or ``config.prl_gamma`` for the PRL methods, or a
    ``--set gamma=`` override for every trained method."""
    if method == "random":
        return None
    if "gamma" in config.overrides:
        return float(config.overrides["gamma"])
    if config.prl_gamma is not None and method in ("prl-dqn", "hdqn"):
        return config.prl_gamma
    return GAMMAS[method]
