# Hyperparameters for DQN under PRL: the one source for rl-zoo and for `sb3-prl train`.
#   python -m rl_zoo3.train --algo dqn --env sb3_prl/KeyDoor-v0 --gym-packages sb3_prl \
#       -conf zoo_configs/dqn.yml --num-threads 1
#   sb3-prl train --env sb3_prl/KeyDoor-PRL-v0        (reads the entry of its --env)
# rl-zoo puts its Monitor on the base env and env_wrapper around it, so its logged
# episode rewards and lengths are games; GameStatistics makes success_rate a rate of
# games too (time/episodes still counts subgoal attempts; game/games counts games).
# The *-PRL-v0 ids are already wrapped (Monitor inside): they are for `sb3-prl train`,
# rl-zoo takes the base ids below. `--algo prl_dqn` (sb3-prl zoo) reads this file too.

sb3_prl/KeyDoor-PRL-v0: &keydoor
  policy: MultiInputPolicy
  n_timesteps: !!float 1e4
  learning_rate: !!float 1e-3
  buffer_size: 50000
  learning_starts: 500
  batch_size: 64
  gamma: 0.9                     # subgoals are a few steps away
  train_freq: 1
  target_update_interval: 500
  exploration_fraction: 0.3
  exploration_final_eps: 0.05
  policy_kwargs: "dict(net_arch=[64, 64])"

sb3_prl/KeyDoor-v0:
  <<: *keydoor
  env_wrapper:
    - sb3_prl.core.wrapper.PlannerGuidedWrapper:
        domain: keydoor          # a bundled domain's name, or a path
        problem: keydoor
        atoms: sb3_prl.envs.keydoor:keydoor_atoms
        planner: pyperplan
    - sb3_prl.core.games.GameStatistics
  callback: sb3_prl.run.game_metrics.GameMetricsCallback

# Room 1 on the 128 RAM bytes (scaled to [0, 1]) with the RAM detector. HER is not
# used: plain "future" relabelling paid the agent for facts that already held.
# Stock DQN's share of the recipe (docs/results.md, "Montezuma ablation"): terminal
# subgoal timeouts, 3-step returns and γ 0.95. With them stock DQN opens the door (500k
# steps: 100%, 0% and 76% of the final greedy games on seeds 0-2; seed 1 stuck at one
# jump, 78% at ε 0.05), where γ 0.99 alone opened none (300k, seed 0). `--algo prl_dqn`
# (prl_dqn.yml) adds ε per subgoal and Double DQN targets: use it for greedy play.
sb3_prl/MontezumaRevenge-PRL-v0: &montezuma
  env_kwargs:
    scale_ram: true
    max_subgoal_steps: 200
    timeout_terminates: true     # a subgoal's step limit is a failure, not a truncation
  policy: MultiInputPolicy
  n_timesteps: !!float 1e6
  learning_rate: !!float 1e-4
  buffer_size: 200000
  learning_starts: 10000
  batch_size: 64
  gamma: 0.95                    # the no-op gap (1 - γ)·V is 5x wider than at 0.99
  train_freq: 4
  target_update_interval: 2000
  tau: 1.0                       # a copy of the online network, no Polyak average
  exploration_fraction: 0.1      # ε at 0.05 after 100k steps, as in the measured runs
  exploration_final_eps: 0.05
  policy_kwargs: "dict(net_arch=[256, 256])"
  replay_buffer_class: sb3_prl.learn.buffers.DictNStepReplayBuffer
  replay_buffer_kwargs: "dict(n_steps=3, gamma=0.95)"

# Plain rl-zoo evaluates a buffer class's name in its own module, where sb3_prl is not
# imported (`sb3-prl zoo` puts it there), so its run of room 1 keeps SB3's buffer.
sb3_prl/MontezumaRevenge-RAM-v0:
  <<: *montezuma
  env_kwargs: {}                 # the RAM id scales its bytes itself
  replay_buffer_class: null
  replay_buffer_kwargs: "dict()"
  env_wrapper:
    - sb3_prl.core.wrapper.PlannerGuidedWrapper:
        domain: montezuma
        problem: montezuma
        atoms: sb3_prl.envs.montezuma:MontezumaRamAtoms
        max_subgoal_steps: 200
        timeout_terminates: true
    - sb3_prl.core.games.GameStatistics
  callback: sb3_prl.run.game_metrics.GameMetricsCallback
