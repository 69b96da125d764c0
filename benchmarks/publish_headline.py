"""Publish the headline Montezuma model as a Hub folder, offline: models/montezuma-prl-dqn/.

The model is benchmarks/montezuma.py's best seed (prl-eps + terminal timeouts + 3-step
returns + ledges + gamma 0.95, curriculum, seed 1, 1M steps). Its config here is the
one that run used, so that the safe loader rebuilds every pickled entry from it, and
its env kwargs are those of the benchmark's greedy evaluation (a 1,500-step game cap,
sticky actions on as in ALE v5). Then anyone can watch it with the default loader::

    sb3-prl evaluate models/montezuma-prl-dqn --games 20

Run from the repository root: ``python benchmarks/publish_headline.py`` (about a minute:
50 greedy games for results.json and one for the video).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from sb3_prl.publish import build_model_repo
from sb3_prl.run.script_args import parse_args
from sb3_prl.sources import ModelSource
from sb3_prl.training import TrainConfig

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "benchmarks/results/montezuma/prl-eps+tt+nstep3+ledges+g95_curriculum_s1_model.zip"
GAMMA = 0.95

CONFIG = TrainConfig(
    env_id="sb3_prl/MontezumaRevenge-PRL-v0",
    algo="prl_dqn",
    policy="MultiInputPolicy",
    total_timesteps=1_000_000,
    seed=1,
    env_kwargs={
        "scale_ram": True,
        "max_subgoal_steps": 200,
        "timeout_terminates": True,
        "max_game_steps": 1_500,  # a greedy game opens the door in ~210 steps or not at all
    },
    hyperparams={
        "learning_rate": 1e-4,
        "buffer_size": 200_000,
        "learning_starts": 10_000,
        "batch_size": 64,
        "gamma": GAMMA,
        "train_freq": 4,
        "target_update_interval": 2_000,
        "exploration_fraction": 0.2,
        "exploration_final_eps": 0.05,
        "policy_kwargs": "dict(net_arch=[256, 256])",
        "replay_buffer_class": "sb3_prl.buffers.DictNStepReplayBuffer",
        "replay_buffer_kwargs": f"dict(n_steps=3, gamma={GAMMA})",
        "subgoal_exploration": {"anneal_attempts": 500, "anneal_on": "attempts"},
    },
    name="montezuma-prl-dqn",
)


@dataclass
class Args:
    out: str = str(ROOT / "models/montezuma-prl-dqn")  # the Hub folder written
    games: int = 50  # greedy games for results.json


def main(args: Args) -> None:
    source = ModelSource(CONFIG, MODEL, "model zip")
    folder = build_model_repo(
        MODEL, "sb3-prl/montezuma-prl-dqn", args.out, n_games=args.games, source=source
    )
    print(f"wrote {folder}")


if __name__ == "__main__":
    main(parse_args(Args, description=__doc__))
