"""h-DQN for PRL envs, in sb3-contrib's layout: the algorithm and its goal-conditioned policy.

:class:`HDQNPolicy` is a DQN policy for the goal-augmented observations of
PlannerGuidedWrapper (``DQN(HDQNPolicy, env)``); :class:`HDQN` adds the learned
meta-controller of h-DQN (``meta="learned"``) or a SORL-style one that picks among the
planner's candidates (``meta="planner"``).
"""

from sb3_prl.learn.hdqn.hdqn import HDQN
from sb3_prl.learn.hdqn.policies import GoalQNetwork, GoalStateExtractor, HDQNPolicy

__all__ = ["HDQN", "GoalQNetwork", "GoalStateExtractor", "HDQNPolicy"]
