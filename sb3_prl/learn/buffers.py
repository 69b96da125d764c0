"""Replay for PRL envs: n-step returns, goal-balanced minibatches, changed-facts hindsight.

One SB3 ``DictReplayBuffer`` with three levers, each off until asked for:

- ``n_steps``: SB3's ``NStepReplayBuffer`` refuses Dict observations; here its own
  ``_get_samples`` runs on Dict storage, so returns, dones, discounts and timeouts are
  SB3's to the bit (a test compares them). SB3's DQN bootstraps with the sample's
  ``discounts`` (``gamma ** k`` for a k-step return), so pass the model's ``gamma``.
- ``goal_balanced``: a PRL buffer is mostly the first subgoal's steps (every game
  begins with it), so the later subgoals are rare in a uniform minibatch. Sampling a
  desired goal uniformly, then a transition uniformly within it, gives each subgoal
  an equal share.
- ``hindsight``: with ``PlannerGuidedWrapper(hindsight=True)``, a deviation that was
  another valid step (the subgoal of another action applicable at the attempt's start)
  carries that subgoal's desired goal in its info; the attempt is stored again as a
  success of it. Only goals whose facts changed are used: plain HER "future"
  relabelling pays for facts that already held, so it rewards standing still.
- The cost of ``goal_balanced``: one pass over the buffer's goal ids per minibatch
  (about 2 ms for 100k transitions on one CPU core, 20 ms for 1M).

>>> from stable_baselines3 import DQN
>>> from sb3_prl.envs.keydoor import make_keydoor_prl_env
>>> model = DQN(
...     "MultiInputPolicy",
...     make_keydoor_prl_env(hindsight=True),
...     gamma=0.9,
...     replay_buffer_class=DictNStepReplayBuffer,
...     replay_buffer_kwargs={"n_steps": 3, "gamma": 0.9, "hindsight": True},
... )
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3.common.buffers import DictReplayBuffer, NStepReplayBuffer
from stable_baselines3.common.type_aliases import DictReplayBufferSamples
from stable_baselines3.common.vec_env import VecNormalize

from sb3_prl.common import contract as keys
from sb3_prl.core.goals import goal_reached


class _Rows:
    """Dict arrays indexed like one array: ``rows[i, j]`` is ``{key: array[i, j]}``.

    That is all ``NStepReplayBuffer._get_samples`` asks of its observations, so its
    n-step logic runs unchanged on Dict storage. Its two reads, ``rows[batch, envs]``
    with two integer arrays, gather from each (buffer_size, n_envs, ...) array seen as
    one row per slot, with ``np.take``: the same values as NumPy's two-array indexing
    at about half its cost (benchmarks/speed/bench_update_overheads.py).
    """

    def __init__(self, arrays: dict[str, np.ndarray]) -> None:
        self.arrays = arrays
        # A view per array where the array is contiguous; an env's strided view (see
        # _env_view) would be copied whole by reshape, so it keeps NumPy's indexing.
        self._slots = {
            key: array.reshape(-1, *array.shape[2:])
            for key, array in arrays.items()
            if array.flags.c_contiguous and array.ndim >= 2
        }

    def __getitem__(self, index: Any) -> dict[str, np.ndarray]:
        if (
            len(self._slots) == len(self.arrays)
            and isinstance(index, tuple)
            and len(index) == 2
            and all(isinstance(part, np.ndarray) and part.dtype.kind in "iu" for part in index)
        ):
            first = next(iter(self.arrays.values()))
            try:  # SB3's rows and envs are in range; NumPy's indexing wraps or raises
                slots = np.ravel_multi_index(index, first.shape[:2])
            except ValueError:
                return {key: array[index] for key, array in self.arrays.items()}
            return {key: np.take(self._slots[key], slots, axis=0) for key in self.arrays}
        return {key: array[index] for key, array in self.arrays.items()}


class DictNStepReplayBuffer(DictReplayBuffer, NStepReplayBuffer):
    """SB3's n-step replay for Dict observations, with goal balance and hindsight.

    Use it as ``DQN("MultiInputPolicy", env, replay_buffer_class=DictNStepReplayBuffer,
    replay_buffer_kwargs={"n_steps": 3, "gamma": model_gamma})``. The first arguments
    are those SB3's off-policy algorithms pass to every replay buffer.

    :param n_steps: transitions summed into one return, as in SB3's
        ``NStepReplayBuffer``; 1 gives exactly what ``DictReplayBuffer`` gives.
    :param gamma: discount of the n-step sum: the model's ``gamma``, which SB3 does not
        pass on by itself to a replay buffer class given by the user.
    :param goal_balanced: sample minibatches uniformly over the distinct values of
        ``observations[goal_key]`` in the buffer, then uniformly within one, so that
        rare subgoals are learned as often as the first one.
    :param hindsight: store an attempt that ended with ``info["hindsight_goals"]``
        (``PlannerGuidedWrapper(hindsight=True)``) again once per goal, as a success of
        it: reward ``info["hindsight_rewards"]`` and done on its last step, the stored
        rewards on the others. One env only: SB3 stores one row per step for all envs,
        so one env's extra copies would cut the others' n-step sequences.
    :param goal_key: the observation key holding the desired goal.
    """

    def __init__(
        self,
        buffer_size: int,
        observation_space: spaces.Dict,
        action_space: spaces.Space,
        device: th.device | str = "auto",
        n_envs: int = 1,
        optimize_memory_usage: bool = False,
        handle_timeout_termination: bool = True,
        *,
        n_steps: int = 3,
        gamma: float = 0.99,
        goal_balanced: bool = False,
        hindsight: bool = False,
        goal_key: str = keys.DESIRED_GOAL,
    ) -> None:
        super().__init__(
            buffer_size,
            observation_space,
            action_space,
            device=device,
            n_envs=n_envs,
            optimize_memory_usage=optimize_memory_usage,
            handle_timeout_termination=handle_timeout_termination,
        )
        if n_steps < 1:
            raise ValueError(f"n_steps must be >= 1, got {n_steps}")
        needed = {goal_key} if goal_balanced else set()
        needed |= {goal_key, keys.ACHIEVED_GOAL} if hindsight else set()
        missing = needed - set(observation_space.spaces)
        if missing:
            raise ValueError(f"goal_balanced/hindsight need observation keys {sorted(missing)}")
        if hindsight and n_envs != 1:
            raise ValueError(f"hindsight works with one env, got n_envs={n_envs}")
        self.n_steps = n_steps
        self.gamma = gamma
        self.goal_balanced = goal_balanced
        self.hindsight = hindsight
        self.goal_key = goal_key
        self.goal_ids = np.zeros((self.buffer_size, self.n_envs), dtype=np.int64)
        self._goal_index: dict[bytes, int] = {}  # goal vector -> its id
        self._attempt_start = 0
        self._attempt_length = 0

    def reset(self) -> None:
        super().reset()
        self._attempt_length = 0

    # ------------------------------------------------------------------ storing
    def add(  # type: ignore[override]
        self,
        obs: dict[str, np.ndarray],
        next_obs: dict[str, np.ndarray],
        action: np.ndarray,
        reward: np.ndarray,
        done: np.ndarray,
        infos: list[dict[str, Any]],
    ) -> None:
        """Store one step of every env; with ``hindsight``, an ended attempt again per goal."""
        start = self.pos
        self._store(obs, next_obs, action, reward, done, infos)
        if not self.hindsight:
            return
        if self._attempt_length == 0:
            self._attempt_start = start
        self._attempt_length += 1
        if np.asarray(done).reshape(-1)[0]:
            length, self._attempt_length = self._attempt_length, 0
            goals = infos[0].get(keys.HINDSIGHT_GOALS)
            # An attempt longer than the buffer has overwritten its own beginning.
            if goals is not None and length <= self.buffer_size:
                rewards = np.asarray(infos[0][keys.HINDSIGHT_REWARDS])
                self._relabel(length, np.asarray(goals), rewards)

    def _store(self, obs: dict[str, np.ndarray], *step: Any) -> None:
        """Store one step with SB3's ``add`` (``step``: its arguments after ``obs``).

        With ``goal_balanced``, the goal's id is noted first, for goal-balanced sampling.
        """
        if self.goal_balanced:
            goals = np.asarray(obs[self.goal_key], dtype=np.float32).reshape(self.n_envs, -1)
            self.goal_ids[self.pos] = [
                self._goal_index.setdefault(goal.tobytes(), len(self._goal_index)) for goal in goals
            ]
        super().add(obs, *step)

    def _relabel(self, length: int, goals: np.ndarray, rewards: np.ndarray) -> None:
        """Store the attempt that just ended again, once as a success of each goal."""
        rows = (self._attempt_start + np.arange(length)) % self.buffer_size
        obs = {key: array[rows, 0] for key, array in self.observations.items()}
        next_obs = {key: array[rows, 0] for key, array in self.next_observations.items()}
        actions, stored_rewards = self.actions[rows, 0], self.rewards[rows, 0]
        for goal, reward in zip(goals, rewards, strict=True):
            # The env said so, but a goal that held at the start or does not hold at the
            # end would pay for standing still: never store that.
            if goal_reached(obs[keys.ACHIEVED_GOAL][0], goal) or not goal_reached(
                next_obs[keys.ACHIEVED_GOAL][-1], goal
            ):
                continue
            for t in range(length):
                last = t == length - 1
                step_obs = {key: array[t : t + 1].copy() for key, array in obs.items()}
                step_next = {key: array[t : t + 1].copy() for key, array in next_obs.items()}
                step_obs[self.goal_key][0] = goal
                step_next[self.goal_key][0] = goal
                self._store(
                    step_obs,
                    step_next,
                    actions[t : t + 1],
                    np.array([reward if last else stored_rewards[t]], dtype=np.float32),
                    np.array([last]),
                    [{}],
                )

    # ------------------------------------------------------------------ sampling
    def sample(  # type: ignore[override]
        self, batch_size: int, env: VecNormalize | None = None
    ) -> DictReplayBufferSamples:
        """A minibatch: SB3's uniform one, or goal-balanced (see the class docstring)."""
        if not self.goal_balanced:
            return super().sample(batch_size, env=env)
        upper = self.buffer_size if self.full else self.pos
        ids = self.goal_ids[:upper].reshape(-1)
        weights = 1.0 / np.bincount(ids)[ids]  # each goal's slots share one unit
        slots = np.random.choice(ids.size, size=batch_size, p=weights / weights.sum())
        batch_inds, env_indices = np.divmod(slots, self.n_envs)
        return self._samples_at(batch_inds, env_indices, env)

    def _get_samples(  # type: ignore[override]
        self, batch_inds: np.ndarray, env: VecNormalize | None = None
    ) -> DictReplayBufferSamples:
        # A shallow copy shares the arrays; only its observations are seen as rows. It is a
        # duck of the buffer, typed as one.
        rows: Any = copy.copy(self)
        rows.observations = _Rows(self.observations)
        rows.next_observations = _Rows(self.next_observations)
        samples: Any = NStepReplayBuffer._get_samples(rows, batch_inds, env)
        return DictReplayBufferSamples(*samples)

    def _samples_at(
        self, batch_inds: np.ndarray, env_indices: np.ndarray, env: VecNormalize | None
    ) -> DictReplayBufferSamples:
        """Samples at chosen (row, env) slots.

        SB3 draws the env of each sample itself, so each env's rows are read through a
        view of that env alone, and the pieces are put back in the order asked for.
        """
        if self.n_envs == 1:
            return self._get_samples(batch_inds, env)
        parts, order = [], []
        for env_index in np.unique(env_indices):
            where = np.flatnonzero(env_indices == env_index)
            parts.append(self._env_view(int(env_index))._get_samples(batch_inds[where], env))
            order.append(where)
        inverse = th.as_tensor(np.argsort(np.concatenate(order)), device=self.device)
        return DictReplayBufferSamples(
            *(_join(field, inverse) for field in zip(*parts, strict=True))
        )

    def _env_view(self, env_index: int) -> DictNStepReplayBuffer:
        view = copy.copy(self)
        view.n_envs = 1
        one = slice(env_index, env_index + 1)
        view.observations = {key: array[:, one] for key, array in self.observations.items()}
        view.next_observations = {
            key: array[:, one] for key, array in self.next_observations.items()
        }
        view.actions, view.rewards = self.actions[:, one], self.rewards[:, one]
        view.dones, view.timeouts = self.dones[:, one], self.timeouts[:, one]
        return view

    def to_torch(  # type: ignore[override]
        self, array: np.ndarray | dict[str, np.ndarray], copy: bool = True
    ) -> th.Tensor | dict[str, th.Tensor]:
        """Tensors of an array, or of each array of a Dict observation (n-step samples)."""
        to_tensor = super().to_torch  # bound here: a comprehension has no zero-argument super
        if isinstance(array, dict):
            return {key: to_tensor(value, copy) for key, value in array.items()}
        return to_tensor(array, copy)


def _join(values: tuple[Any, ...], inverse: th.Tensor) -> Any:
    """One field of several sample batches, concatenated, in the order ``inverse`` gives."""
    first = values[0]
    if first is None:
        return None
    if isinstance(first, dict):
        return {key: th.cat([value[key] for value in values])[inverse] for key in first}
    return th.cat(values)[inverse]
