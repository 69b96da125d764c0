"""Find the first NaN or infinity in what an env returns, and say exactly where it is.

A NaN in an observation or a reward does not fail: it flows into the replay buffer and
then into every Q-value, and the run goes on learning nothing. SB3's ``VecCheckNan``
finds such values, but only around a VecEnv, and it says "found nan in observations"
without the key, the index or the step. This check sits inside the env (so it also
guards what ``atoms()`` reads), names the first bad value by key and index, and says at
which step of the game it came. It costs one ``np.isfinite`` per array and step, so it is
opt-in (``PlannerGuidedWrapper(check_finite=True)``).

>>> import numpy as np
>>> first_non_finite({"ram": np.array([0.0, np.nan])}, "observation")
("observation['ram'][1]", nan)
>>> check_step({"ram": np.zeros(3)}, 1.0, step=7)  # all finite: nothing happens
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np


class NonFiniteError(ValueError):
    """An observation or a reward that holds NaN or an infinity."""


def first_non_finite(value: Any, name: str) -> tuple[str, float] | None:
    """The first NaN or infinity in ``value``: where it is and what it is, else None.

    Where is an expression that reaches it from ``name``: ``observation['ram'][17]`` for a
    Dict observation, ``observation[0][2, 3]`` for a Tuple of arrays, ``reward`` for a
    number. Values of no float type (integers, images of bytes, strings) are finite.

    :param value: an observation or a reward: a number, an array, or Mappings and tuples
        of them, as gymnasium's spaces make them.
    :param name: what ``value`` is called in the answer.
    """
    if isinstance(value, Mapping):
        items: Any = value.items()
    elif isinstance(value, tuple):
        items = enumerate(value)
    else:
        try:
            array = np.asarray(value)
        except ValueError:  # a ragged list: look at its items one by one
            items = enumerate(value)
        else:
            return _first_in_array(array, name)
    for key, item in items:
        found = first_non_finite(item, f"{name}[{key!r}]")
        if found is not None:
            return found
    return None


def _first_in_array(array: np.ndarray, name: str) -> tuple[str, float] | None:
    if array.dtype.kind not in "fc":  # only floats (and complex numbers) hold NaN or inf
        return None
    finite = np.isfinite(array)
    if finite.all():
        return None
    index = tuple(int(i) for i in np.argwhere(~finite)[0])
    where = name if array.ndim == 0 else f"{name}[{', '.join(map(str, index))}]"
    return where, array[index].item()


def check_step(observation: Any, reward: Any, step: int) -> None:
    """Raise :class:`NonFiniteError` on the first NaN or infinity in a step's result.

    One line names it: ``the base env returned nan in observation['ram'][17] at step 42
    of the game``.

    :param observation: the base env's observation.
    :param reward: its reward, or None after a reset.
    :param step: the step of the game that returned them; 0 for its reset.
    """
    found = first_non_finite(observation, "observation")
    if found is None and reward is not None:
        found = first_non_finite(reward, "reward")
    if found is not None:
        where, value = found
        when = "at the reset of the game" if step == 0 else f"at step {step} of the game"
        raise NonFiniteError(f"the base env returned {value} in {where} {when}")
