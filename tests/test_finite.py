"""The NaN check of ``PlannerGuidedWrapper(check_finite=True)``: where the first bad value is."""

from __future__ import annotations

import doctest

import numpy as np
import pytest

from sb3_prl.common import finite
from sb3_prl.common.finite import NonFiniteError, check_step, first_non_finite


def test_its_examples_run() -> None:
    result = doctest.testmod(finite)
    assert result.attempted > 0 and result.failed == 0


@pytest.mark.parametrize(
    ("value", "where"),
    [
        (np.array([[0.0, 1.0], [np.inf, 0.0]]), ("observation[1, 0]", np.inf)),
        ((np.zeros(2), {"pos": np.array([0.0, -np.inf])}), ("observation[1]['pos'][1]", -np.inf)),
        ([0.5, float("nan")], ("observation[1]", float("nan"))),
        ([np.zeros(2), np.array([1.0, np.nan, 2.0])], ("observation[1][1]", float("nan"))),
    ],
    ids=["2-d array", "tuple of a dict", "list of floats", "ragged list"],
)
def test_the_first_nan_or_inf_is_named_by_its_path(value: object, where: tuple[str, float]) -> None:
    found = first_non_finite(value, "observation")
    assert found is not None
    assert found[0] == where[0]
    assert found[1] == where[1] or (np.isnan(found[1]) and np.isnan(where[1]))


def test_values_of_no_float_type_are_finite() -> None:
    image = np.full((84, 84, 3), 255, dtype=np.uint8)
    assert first_non_finite({"image": image, "mission": "open the door", "step": 3}, "obs") is None


def test_a_reset_says_so_and_a_reward_is_checked_after_the_observation() -> None:
    with pytest.raises(NonFiniteError, match=r"^the base env returned nan in observation\[0\] at "):
        check_step(np.array([np.nan]), None, step=0)
    with pytest.raises(NonFiniteError, match=r"observation\[0\] at the reset of the game$"):
        check_step(np.array([np.nan]), None, step=0)
    with pytest.raises(NonFiniteError, match=r"^the base env returned -inf in reward at step 9 "):
        check_step(np.zeros(3), -np.inf, step=9)
