"""Greedy games during training (``--eval-freq``): logged, written, plotted, and
played on an env of their own, so that training goes exactly as it would without them."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
from stable_baselines3 import DQN
from stable_baselines3.common.logger import configure

from sb3_prl.common.errors import ConfigError
from sb3_prl.run import cli, config
from sb3_prl.run.cli import main
from sb3_prl.run.config import TrainConfig
from sb3_prl.run.envs import make_env
from sb3_prl.run.game_eval import GameEvalCallback, read_evaluations
from sb3_prl.run.training import train

# Learning from step 50 on, so that the evaluations run between real gradient steps.
QUICK = ["--steps", "300", "--eval-games", "2", "--checkpoint-freq", "0", "--no-progress"]
QUICK += ["--hyperparams", '{"learning_starts": 50, "target_update_interval": 50}']


def _train(runs: Path, name: str, *extra: str) -> Path:
    assert main(["train", *QUICK, "--runs-dir", str(runs), "--name", name, *extra]) == 0
    return runs / name


def test_eval_freq_writes_a_row_per_evaluation_and_leaves_training_as_it_was(
    tmp_path: Path,
) -> None:
    run = _train(tmp_path, "evaluated", "--eval-freq", "100", "--eval-freq-games", "3")
    rows = pd.read_csv(run / "evaluations.csv")
    assert rows["timesteps"].tolist() == [100, 200, 300]
    assert rows["n_games"].tolist() == [3, 3, 3]
    assert rows["success_rate"].between(0, 1).all() and rows["mean_length"].gt(0).all()
    assert (run / "learning_curve.png").stat().st_size > 0
    # The games were played on an env of their own: the training games (the monitor
    # CSV) and the trained model (the final evaluation) are those of a run without them.
    plain = _train(tmp_path, "plain")
    assert not (plain / "evaluations.csv").exists()
    monitor = "train-from-0.monitor.csv"
    games, plain_games = (pd.read_csv(r / monitor, skiprows=1) for r in (run, plain))
    assert games[["r", "l"]].equals(plain_games[["r", "l"]])
    final, plain_final = (json.loads((r / "results.json").read_text()) for r in (run, plain))
    assert final["evaluation"] == plain_final["evaluation"]


def test_each_evaluation_is_logged_under_eval_callbacks_keys(tmp_path: Path) -> None:
    env_config = TrainConfig()
    model = DQN("MultiInputPolicy", make_env(env_config), learning_starts=50, seed=0)
    model.set_logger(configure(str(tmp_path), ["csv"]))
    evaluator = GameEvalCallback(
        lambda: make_env(env_config), 100, 2, tmp_path / "evaluations.csv", seed=10_000
    )
    try:
        model.learn(250, callback=evaluator)
    finally:
        evaluator.close()
    logged = pd.read_csv(tmp_path / "progress.csv").dropna(subset=["eval/mean_reward"])
    assert logged["time/total_timesteps"].tolist() == [100, 200]
    assert logged[["eval/mean_ep_length", "eval/success_rate"]].notna().all().all()
    written = read_evaluations(tmp_path)
    assert written is not None
    assert written["mean_reward"].tolist() == logged["eval/mean_reward"].tolist()


def test_a_resumed_run_keeps_its_evaluations_up_to_the_checkpoint(tmp_path: Path) -> None:
    csv = tmp_path / "evaluations.csv"
    csv.write_text(
        "timesteps,n_games,mean_reward,std_reward,success_rate,mean_length\n"
        "100,2,0.0,0.0,0.0,100.0\n200,2,1.0,0.0,1.0,9.0\n"
    )
    evaluator = GameEvalCallback(lambda: make_env(TrainConfig()), 100, 2, csv)
    model = DQN("MultiInputPolicy", make_env(TrainConfig()), learning_starts=50)
    model.num_timesteps = 150  # the checkpoint's step: the row of step 200 came after it
    evaluator.init_callback(model)
    evaluator.close()
    assert pd.read_csv(csv)["timesteps"].tolist() == [100]


def test_eval_freq_is_off_by_default_and_a_negative_one_is_refused(tmp_path: Path) -> None:
    args = cli._build_parser().parse_args(["train"])
    assert args.eval_freq == 0 and TrainConfig().eval_freq == 0
    assert args.eval_freq_games == cli.DEFAULT_EVAL_FREQ_GAMES == config.DEFAULT_EVAL_FREQ_GAMES
    with pytest.raises(ConfigError, match="eval_freq must be 0"):
        train(TrainConfig(eval_freq=-1, runs_dir=str(tmp_path)), progress_bar=False)
