"""The meta-controller of h-DQN: a DQN over subgoals, masked to the subgoals allowed.

Pure pieces of :class:`~sb3_prl.learn.hdqn.HDQN` that know nothing of its rollout: the subgoal
list and its preconditions as goal-slot masks, the masked ε-greedy choice, the meta
replay buffer and the masked TD loss. ``docs/hdqn.md`` tells the whole story.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictReplayBuffer
from stable_baselines3.common.type_aliases import DictReplayBufferSamples
from stable_baselines3.dqn.policies import QNetwork
from torch.nn import functional as F

from sb3_prl.common import contract as keys

META_KEYS: tuple[str, ...] = (keys.OBSERVATION, keys.ACHIEVED_GOAL)
MASK_KEY = "subgoal_mask"


def read_subgoals(task: Any, subgoals: list[str] | None) -> tuple[list[str], np.ndarray]:
    """The subgoal names (the task's spelling) and their preconditions as goal-slot masks.

    :param task: the env's :class:`~sb3_prl.planning.GroundedTask`.
    :param subgoals: ground action names in any case and spacing; None: all actions.
    :raises ValueError: for names the task lacks, repeated names, or no action at all.
    """
    if subgoals is None:
        names = [action.name for action in task.actions]
    else:
        found = [task.find_action(name) for name in subgoals]
        unknown = [name for name, action in zip(subgoals, found, strict=True) if action is None]
        if unknown:
            example = task.actions[0].name if task.actions else "(none)"
            raise ValueError(
                f"no ground action(s) {unknown} in the domain; names look like {example!r}"
            )
        names = [action.name for action in found]
        if len(set(names)) != len(names):
            raise ValueError(f"subgoals repeat a name: {names}")
    if not names:
        raise ValueError("the domain has no ground actions to use as subgoals")
    preconditions = np.zeros((len(names), len(task.facts)), dtype=np.float32)
    for row, name in enumerate(names):
        for fact in task.action_by_name[name].preconditions:
            if fact in task.fact_index:
                preconditions[row, task.fact_index[fact]] = 1.0
    return names, preconditions


def precondition_mask(preconditions: np.ndarray, achieved_goal: np.ndarray) -> np.ndarray:
    """Subgoals whose preconditions all hold in the state ``achieved_goal`` encodes."""
    holds = (np.asarray(achieved_goal, dtype=np.float32).reshape(-1) > 0.5).astype(np.float32)
    return preconditions @ holds >= preconditions.sum(axis=1) - 0.5


def masked_choice(
    q_values: np.ndarray, mask: np.ndarray, epsilon: float, deterministic: bool
) -> np.ndarray:
    """Per row, the best allowed subgoal (a random allowed one with probability ``epsilon``
    unless ``deterministic``); -1 where the mask allows nothing."""
    q_values = np.where(mask, q_values, -np.inf)
    choice = np.where(mask.any(axis=1), q_values.argmax(axis=1), -1)
    if not deterministic:
        for row in range(len(choice)):
            allowed = np.flatnonzero(mask[row])
            if len(allowed) and np.random.rand() < epsilon:
                choice[row] = np.random.choice(allowed)
    return choice


def meta_buffer(
    size: int, meta_space: spaces.Dict, n_subgoals: int, device: th.device | str
) -> DictReplayBuffer:
    """The meta replay buffer: one env's transitions at a time (meta transitions of
    different envs end at different steps), the mask stored with each state for the
    masked TD target."""
    mask_space = spaces.Box(0.0, 1.0, shape=(n_subgoals,), dtype=np.float32)
    return DictReplayBuffer(
        size,
        spaces.Dict({**meta_space.spaces, MASK_KEY: mask_space}),
        spaces.Discrete(n_subgoals),
        device=device,
        n_envs=1,
        handle_timeout_termination=False,
    )


def meta_td_loss(
    q_net: QNetwork, q_net_target: QNetwork, data: DictReplayBufferSamples, gamma: float
) -> th.Tensor:
    """DQN's Huber loss, the next state's maximum taken over its valid subgoals only."""
    obs = {key: data.observations[key] for key in META_KEYS}
    next_obs = {key: data.next_observations[key] for key in META_KEYS}
    next_mask = data.next_observations[MASK_KEY] > 0.5
    with th.no_grad():
        next_q = q_net_target(next_obs).masked_fill(~next_mask, -th.inf)
        next_best = next_q.max(dim=1).values
        next_best = th.where(th.isfinite(next_best), next_best, 0.0).reshape(-1, 1)
        target = data.rewards + (1 - data.dones) * gamma * next_best
    current = th.gather(q_net(obs), dim=1, index=data.actions.long())
    return F.smooth_l1_loss(current, target)


def meta_buffer_path(path: str | Path | io.BufferedIOBase) -> Path | None:
    """``buffer.pkl`` -> ``buffer_meta.pkl`` (SB3 adds ``.pkl`` to a bare name too)."""
    if not isinstance(path, str | Path):
        return None
    path = Path(path)
    if path.suffix == "":
        path = Path(f"{path}.pkl")
    return path.with_name(f"{path.stem}_meta.pkl")
