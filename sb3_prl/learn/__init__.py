"""The learning levers: PRLDQN, HDQN, subgoal exploration, n-step buffers, the curriculum.

They know the observation spaces and the contract (:mod:`sb3_prl.common.contract`), not
planners: stock SB3 DQN on a PRL env needs none of them.
"""
