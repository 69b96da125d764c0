"""The learning levers: PRLDQN, HDQN, subgoal exploration, n-step buffers, the curriculum.

They know the observation spaces and the contract (:mod:`sb3_prl.common.contract`), not
planners: stock SB3 DQN on a PRL env needs none of them. Importing this package loads
torch and SB3, as ``import sb3_contrib`` does.

>>> from sb3_prl.learn import PRLDQN, DictNStepReplayBuffer, SubgoalCurriculum
"""

from __future__ import annotations

from sb3_prl.learn.buffers import DictNStepReplayBuffer
from sb3_prl.learn.callbacks import SubgoalMetricsCallback
from sb3_prl.learn.curriculum import SubgoalCurriculum
from sb3_prl.learn.dqn import PRLDQN
from sb3_prl.learn.exploration import SubgoalExploration
from sb3_prl.learn.hdqn import HDQN, HDQNPolicy
from sb3_prl.learn.rnd import RNDReward

__all__ = [
    "HDQN",
    "PRLDQN",
    "DictNStepReplayBuffer",
    "HDQNPolicy",
    "RNDReward",
    "SubgoalCurriculum",
    "SubgoalExploration",
    "SubgoalMetricsCallback",
]
