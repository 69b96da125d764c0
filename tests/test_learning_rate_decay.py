"""PRLDQN's ``learning_rate_decay``: a learning rate high while the agent first learns and
lower once it must keep what it knows, written the same way for sb3-prl and for rl-zoo."""

from __future__ import annotations

from pathlib import Path

import pytest
from stable_baselines3.common.utils import ConstantSchedule, LinearSchedule

from sb3_prl.envs.keydoor import make_keydoor_prl_env
from sb3_prl.learn.dqn import PRLDQN

DECAY = {"final": 1e-4, "fraction": 0.3}  # 2e-4 down to 1e-4 over the first 30%, then 1e-4


def _rates(model: PRLDQN) -> list[float]:
    """The rate at the start, half-way down the decay, at its end and at the run's end
    (SB3's progress runs from 1 to 0)."""
    return [model.lr_schedule(progress) for progress in (1.0, 0.85, 0.7, 0.0)]


def test_the_rate_decays_to_its_floor_then_stays_and_a_saved_model_keeps_it(
    tmp_path: Path,
) -> None:
    model = PRLDQN(
        "MultiInputPolicy",
        make_keydoor_prl_env(),
        learning_rate=2e-4,
        learning_rate_decay=DECAY,
        learning_starts=10,
    )
    assert _rates(model) == pytest.approx([2e-4, 1.5e-4, 1e-4, 1e-4])
    model.learn(60)
    assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(1e-4)  # at the end
    model.save(tmp_path / "model.zip")
    loaded = PRLDQN.load(tmp_path / "model.zip")
    assert _rates(loaded) == pytest.approx([2e-4, 1.5e-4, 1e-4, 1e-4])
    assert loaded.learning_rate_decay == DECAY


def test_rl_zoos_constant_schedule_decays_the_same() -> None:
    """rl-zoo turns a config's ``learning_rate: 2.0e-4`` into ``ConstantSchedule(2e-4)``
    before the algorithm sees it: its own preprocessing, then PRLDQN (``prl_dqn``)."""
    from rl_zoo3.exp_manager import ExperimentManager

    hyperparams = ExperimentManager._preprocess_schedules({"learning_rate": 2e-4})
    assert isinstance(hyperparams["learning_rate"], ConstantSchedule)
    model = PRLDQN(
        "MultiInputPolicy", make_keydoor_prl_env(), learning_rate_decay=DECAY, **hyperparams
    )
    assert _rates(model) == pytest.approx([2e-4, 1.5e-4, 1e-4, 1e-4])


def test_a_published_model_rebuilds_its_decay_from_its_config(tmp_path: Path) -> None:
    from sb3_prl.run.config import TrainConfig
    from sb3_prl.run.publish import build_model_repo, load_published
    from sb3_prl.run.training import train

    config = TrainConfig(
        algo="prl_dqn",
        total_timesteps=200,
        n_eval_games=1,
        runs_dir=str(tmp_path / "runs"),
        hyperparams={"learning_starts": 100, "learning_rate": 2e-4, "learning_rate_decay": DECAY},
        checkpoint_freq=0,
    )
    run = train(config, progress_bar=False).run_dir
    model, _ = load_published(build_model_repo(run, "them/kd", tmp_path / "dl", video=False))
    assert isinstance(model.learning_rate, LinearSchedule)  # rebuilt, nothing unpickled
    assert _rates(model) == pytest.approx([2e-4, 1.5e-4, 1e-4, 1e-4])


@pytest.mark.parametrize(
    ("rate", "decay", "said"),
    [
        (2e-4, {"final": 1e-4}, "give exactly 'final' and 'fraction'"),
        (2e-4, {"final": 1e-4, "fraction": 0.3, "start": 1}, "exactly 'final' and 'fraction'"),
        (2e-4, {"final": 3e-4, "fraction": 0.3}, "final=0.0003: a rate in (0, 0.0002]"),
        (2e-4, {"final": 0, "fraction": 0.3}, "final=0: a rate"),
        (2e-4, {"final": 1e-4, "fraction": 0}, "fraction=0: a fraction in (0, 1]"),
        (2e-4, {"final": 1e-4, "fraction": 1.5}, "fraction=1.5"),
        (LinearSchedule(2e-4, 0, 1), DECAY, "needs a constant learning_rate to decay"),
    ],
)
def test_a_decay_that_cannot_be_followed_is_named(
    rate: object, decay: dict[str, float], said: str
) -> None:
    with pytest.raises(ValueError, match="learning_rate_decay") as error:
        PRLDQN(
            "MultiInputPolicy",
            make_keydoor_prl_env(),
            learning_rate=rate,
            learning_rate_decay=decay,
        )
    assert said in str(error.value)


def test_a_positional_learning_rate_is_not_silently_ignored() -> None:
    with pytest.raises(TypeError, match="learning_rate_decay needs learning_rate as a keyword"):
        PRLDQN("MultiInputPolicy", make_keydoor_prl_env(), 2e-4, learning_rate_decay=DECAY)
