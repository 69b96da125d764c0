"""Publish the headline Montezuma model as a Hub folder, offline: models/montezuma-prl-dqn/.

The model is one seed of benchmarks/montezuma/montezuma.py's run of the shipped recipe: the
Montezuma entry of zoo_configs/prl_dqn.yml under the standard protocol (no restores),
1M steps, whose five seeds all ended at 100% greedy doors (docs/results.md; the test
tests/test_montezuma_recipe.py checks that this run built exactly that entry). Its
config here is that entry, read from the file, so the folder says what
``sb3-prl train --algo prl_dqn --env sb3_prl/MontezumaRevenge-PRL-v0`` trains and the
safe loader rebuilds every pickled entry from it. Its env kwargs add the 1,500-step game
cap of the benchmark's greedy evaluation (sticky actions on, as in ALE v5). Then anyone
can watch it with the default loader::

    sb3-prl evaluate models/montezuma-prl-dqn --games 20

Run from the repository root: ``python benchmarks/montezuma/publish_headline.py`` (about a minute:
50 greedy games for results.json and one for the video).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from sb3_prl.run.config import TrainConfig, apply_zoo_defaults
from sb3_prl.run.publish import build_model_repo
from sb3_prl.run.sources import ModelSource

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: script_args
from script_args import parse_args

ROOT = Path(__file__).resolve().parents[2]
ENV_ID = "sb3_prl/MontezumaRevenge-PRL-v0"
VARIANT = "prl-eps+tt+nstep3+ledges+g95+ddqn+polyak+floor01+lin2to1e-4at300k"
"""benchmarks/montezuma/montezuma.py's name of the run that trained the shipped recipe."""
SEED = 0
MODEL = ROOT / f"benchmarks/results/montezuma/{VARIANT}_standard_s{SEED}_model.zip"
EVAL_GAME_STEPS = 1_500  # a greedy game opens the door in ~210 steps or not at all


def headline_config(seed: int = SEED) -> TrainConfig:
    """The shipped zoo entry, as ``sb3-prl train`` fills it, with the evaluation's cap."""
    config = TrainConfig(
        env_id=ENV_ID,
        algo="prl_dqn",
        total_timesteps=1_000_000,
        seed=seed,
        env_kwargs={"max_game_steps": EVAL_GAME_STEPS},
        name="montezuma-prl-dqn",
    )
    apply_zoo_defaults(config)
    return config


@dataclass
class Args:
    out: str = str(ROOT / "models/montezuma-prl-dqn")  # the Hub folder written
    games: int = 50  # greedy games for results.json


def main(args: Args) -> None:
    source = ModelSource(headline_config(), MODEL, "model zip")
    folder = build_model_repo(
        MODEL, "sb3-prl/montezuma-prl-dqn", args.out, n_games=args.games, source=source
    )
    print(f"wrote {folder}")


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
