"""SubgoalStatistics: the one count of attempts per subgoal that every lever reads."""

from __future__ import annotations

from collections import deque

import pytest

from sb3_prl.common.statistics import SubgoalRecord, SubgoalStatistics

KEY = "(pickup key)"
DOOR = "(open door)"


def test_it_counts_all_attempts_and_a_window_of_recent_ones() -> None:
    statistics: SubgoalStatistics[str] = SubgoalStatistics(window=3)
    for achieved in [False, False, True, True, True]:
        statistics.record(KEY, achieved)
    assert statistics.attempts(KEY) == 5 and statistics.successes(KEY) == 3
    assert statistics.rate(KEY) == pytest.approx(0.6)  # over all five
    assert statistics.recent_rate(KEY) == 1.0  # over the last three
    assert list(statistics.records[KEY].recent) == [True, True, True]


def test_a_subgoal_never_attempted_has_no_rate_and_no_row() -> None:
    statistics: SubgoalStatistics[str] = SubgoalStatistics()
    statistics.record(KEY, True)
    assert statistics.attempts(DOOR) == statistics.successes(DOOR) == 0
    assert statistics.rate(DOOR) is None and statistics.recent_rate(DOOR) is None
    assert DOOR not in statistics and KEY in statistics and len(statistics) == 1


def test_the_summary_has_a_row_per_subgoal_in_order_of_name() -> None:
    statistics: SubgoalStatistics[str] = SubgoalStatistics(window=2)
    for name, achieved in [(KEY, True), (DOOR, False), (KEY, False), (KEY, False)]:
        statistics.record(name, achieved)
    summary = statistics.summary()
    assert list(summary) == [DOOR, KEY]  # in order of name, not of the first attempt
    assert summary == {
        DOOR: {"attempts": 1, "successes": 0, "success_rate": 0.0, "recent_success": 0.0},
        KEY: {"attempts": 3, "successes": 1, "success_rate": 1 / 3, "recent_success": 0.0},
    }


def test_counts_kept_elsewhere_start_it_within_its_window() -> None:
    kept = {KEY: SubgoalRecord(attempts=4, successes=3, recent=deque([False, True, True, True]))}
    statistics = SubgoalStatistics(window=2, records=kept)
    assert statistics.attempts(KEY) == 4 and statistics.recent_rate(KEY) == 1.0
    statistics.record(KEY, False)
    assert statistics.attempts(KEY) == 5 and statistics.recent_rate(KEY) == 0.5
    assert kept[KEY].attempts == 4  # the records given are copied, not shared


def test_a_window_of_no_attempts_is_refused() -> None:
    with pytest.raises(ValueError, match="window"):
        SubgoalStatistics(window=0)
