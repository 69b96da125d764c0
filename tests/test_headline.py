"""The headline model, as a newcomer meets it: a published folder that opens the door.

models/montezuma-prl-dqn/ is benchmarks/montezuma.py's best seed, published with
benchmarks/publish_headline.py. It loads with the safe default loader and no flag.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from sb3_prl.cli import main
from sb3_prl.evaluation import evaluate_games
from sb3_prl.publish import load_published

pytest.importorskip("ale_py")
HEADLINE = Path(__file__).resolve().parents[1] / "models" / "montezuma-prl-dqn"


def test_the_published_headline_loads_safely_and_opens_the_door() -> None:
    model, env = load_published(HEADLINE)
    result = evaluate_games(model, env, n_games=1, seed=0)
    env.close()
    assert result.success_rate == 1.0  # the door opened
    assert result.mean_reward == 400.0  # key 100, door 300
    assert result.mean_length < 400  # about 210 steps a game


def test_sb3_prl_evaluate_shows_the_door_rate_with_no_flag(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["evaluate", str(HEADLINE), "--games", "1"]) == 0
    out = capsys.readouterr().out
    assert "success rate 100% (games that reach the planning goal (a-door-open))" in out
