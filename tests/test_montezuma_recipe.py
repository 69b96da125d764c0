"""The Montezuma recipe travels with the registered id: `--algo prl_dqn` gets it unasked.

zoo_configs/prl_dqn.yml holds what PRLDQN's entries change from dqn.yml's: on Montezuma,
ε per subgoal, terminal subgoal timeouts, 3-step returns and gamma 0.95 (the levers that
open the door without restores, docs/results.md). Envs with no entry there keep dqn.yml's.
"""

from __future__ import annotations

import pytest

from sb3_prl.core.wrapper import find_prl_wrapper
from sb3_prl.learn.buffers import DictNStepReplayBuffer
from sb3_prl.run.config import TrainConfig, apply_zoo_defaults
from sb3_prl.run.envs import make_env
from sb3_prl.run.models import build_model
from sb3_prl.run.zoo_files import zoo_entry

MONTEZUMA = "sb3_prl/MontezumaRevenge-PRL-v0"


def test_prl_dqn_reads_its_own_entry_then_dqns() -> None:
    montezuma, path = zoo_entry(MONTEZUMA, "prl_dqn")
    assert path.name == "prl_dqn.yml" and montezuma is not None
    assert montezuma["gamma"] == 0.95
    assert montezuma["env_kwargs"]["timeout_terminates"] is True
    keydoor, path = zoo_entry("sb3_prl/KeyDoor-PRL-v0", "prl_dqn")
    assert path.name == "dqn.yml" and keydoor == zoo_entry("sb3_prl/KeyDoor-PRL-v0", "dqn")[0]
    stock, _ = zoo_entry(MONTEZUMA, "dqn")  # stock DQN's entry is left as it was
    assert stock is not None and stock["gamma"] == 0.99


def test_the_registered_id_with_prl_dqn_builds_the_whole_recipe() -> None:
    pytest.importorskip("ale_py")
    config = TrainConfig(env_id=MONTEZUMA, algo="prl_dqn")
    apply_zoo_defaults(config)
    env = make_env(config)
    model = build_model(config, env, buffer_size=64, learning_starts=0)
    prl = find_prl_wrapper(env)
    assert prl is not None and prl.timeout_terminates and prl.max_subgoal_steps == 200
    assert isinstance(model.replay_buffer, DictNStepReplayBuffer)
    assert model.replay_buffer.n_steps == 3 and model.gamma == 0.95
    assert model.subgoal_exploration is not None
    env.close()
