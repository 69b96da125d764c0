# Hyperparameters for sb3_prl.learn.PRLDQN (`--algo prl_dqn`: DQN with ε per subgoal) where they
# differ from dqn.yml's; an env with no entry here uses its dqn.yml entry.
#   sb3-prl train --algo prl_dqn --env sb3_prl/MontezumaRevenge-PRL-v0
#   sb3-prl zoo train --algo prl_dqn --env sb3_prl/MontezumaRevenge-PRL-v0 -conf zoo_configs/prl_dqn.yml

# Montezuma's Revenge, room 1: the recipe that opens the door under the standard protocol
# (no restores; docs/results.md, "Montezuma ablation"): ε per subgoal, terminal subgoal
# timeouts, 3-step returns, γ 0.95, Double DQN targets, Polyak target updates, an ε
# floor of 0.01 per subgoal and a learning rate of 2e-4 decayed to 1e-4 by 300k steps.
sb3_prl/MontezumaRevenge-PRL-v0:
  env_kwargs:
    scale_ram: true
    max_subgoal_steps: 200
    timeout_terminates: true     # a subgoal's step limit is a failure, not a truncation
  policy: MultiInputPolicy
  n_timesteps: !!float 1e6
  learning_rate: !!float 2e-4    # fast while the skills are first learned...
  learning_rate_decay:           # ...then down to 1e-4 over the first 30% of the run and
    final: !!float 1e-4          # kept there (PRLDQN's; rl-zoo reads a number or lin_X)
    fraction: 0.3
  buffer_size: 200000
  learning_starts: 10000
  batch_size: 64
  gamma: 0.95                    # the no-op gap (1 - γ)·V is 5x wider than at 0.99
  train_freq: 4
  target_update_interval: 4      # each gradient step moves the target network...
  tau: 0.005                     # ...0.5% of the way: a Polyak average, not a copy
  exploration_fraction: 0.2
  exploration_final_eps: 0.01    # DQN's schedule, unused beside subgoal_exploration
  policy_kwargs: "dict(net_arch=[256, 256])"
  replay_buffer_class: sb3_prl.learn.buffers.DictNStepReplayBuffer
  replay_buffer_kwargs: "dict(n_steps=3, gamma=0.95)"
  subgoal_exploration:
    anneal_attempts: 500
    final_eps: 0.01              # a mastered skill explores 1% of its steps, not 5%
  double_q: true                 # with tau and the 0.01 floor: stable on 5 of 5 seeds
