"""The headline model, as a newcomer meets it: a published folder that opens the door.

models/montezuma-prl-dqn/ is a seed of benchmarks/montezuma/montezuma.py's run of the shipped
recipe, published with benchmarks/montezuma/publish_headline.py. It loads with the safe default
loader and no flag, and its config is what `sb3-prl train --algo prl_dqn` trains.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from sb3_prl.core.evaluation import evaluate_games
from sb3_prl.run.cli import main
from sb3_prl.run.config import TrainConfig, apply_zoo_defaults, load_config
from sb3_prl.run.publish import load_published

pytest.importorskip("ale_py")
HEADLINE = Path(__file__).resolve().parents[1] / "models" / "montezuma-prl-dqn"


def test_the_headline_was_trained_with_the_shipped_recipe() -> None:
    """Its config is zoo_configs/prl_dqn.yml's entry (the benchmark run that trained it
    built that entry: tests/test_montezuma_recipe.py), so the newcomer's first model and
    the one `sb3-prl train --algo prl_dqn` trains are the same recipe."""
    from benchmark_scripts import load_script
    from test_montezuma_recipe import RECIPES

    published = load_config(HEADLINE)
    shipped = TrainConfig(env_id=published.env_id, algo="prl_dqn")
    apply_zoo_defaults(shipped)
    assert published.algo == "prl_dqn" and published.hyperparams == shipped.hyperparams
    assert published.env_kwargs == {**shipped.env_kwargs, "max_game_steps": 1_500}
    script = load_script("publish_headline.py", "publish_headline")
    assert f"--variant {script.VARIANT.removeprefix('prl-eps+')} " in RECIPES["prl_dqn"][2]
    assert script.MODEL.name.endswith(f"_standard_s{published.seed}_model.zip")
    # ...and the published weights are that run's final model, byte for byte.
    assert (HEADLINE / "model.zip").read_bytes() == script.MODEL.read_bytes()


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
