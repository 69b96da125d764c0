# Hyperparameters for sb3-prl's HDQN (the h-DQN baseline): rl-zoo and `sb3-prl train --algo hdqn`.
#   sb3-prl zoo train --algo hdqn --env sb3_prl/KeyDoor-v0 -conf zoo_configs/hdqn.yml
# (registers HDQN in rl_zoo3.ALGOS, then runs rl-zoo's own train).

sb3_prl/KeyDoor-PRL-v0: &keydoor
  policy: sb3_prl.learn.HDQNPolicy
  meta: learned                  # or "planner": the sorl-style reconstruction
  n_timesteps: !!float 1e4
  learning_rate: !!float 1e-3
  buffer_size: 50000
  learning_starts: 500
  batch_size: 64
  gamma: 0.9
  train_freq: 1
  target_update_interval: 500
  exploration_fraction: 0.3
  exploration_final_eps: 0.05

sb3_prl/KeyDoor-v0:
  <<: *keydoor
  env_wrapper:
    - sb3_prl.core.wrapper.PlannerGuidedWrapper:
        domain: keydoor
        problem: keydoor
        atoms: sb3_prl.envs.keydoor:keydoor_atoms
    - sb3_prl.core.games.GameStatistics
  callback: sb3_prl.run.game_metrics.GameMetricsCallback

sb3_prl/MontezumaRevenge-PRL-v0: &montezuma
  env_kwargs:
    scale_ram: true
    max_subgoal_steps: 200
  policy: sb3_prl.learn.HDQNPolicy
  meta: learned
  n_timesteps: !!float 1e6
  learning_rate: !!float 1e-4
  buffer_size: 200000
  learning_starts: 10000
  batch_size: 64
  gamma: 0.99
  train_freq: 4
  target_update_interval: 2000
  exploration_fraction: 0.2
  exploration_final_eps: 0.05
  policy_kwargs: "dict(net_arch=[256, 256])"

sb3_prl/MontezumaRevenge-RAM-v0:
  <<: *montezuma
  env_kwargs: {}
  env_wrapper:
    - sb3_prl.core.wrapper.PlannerGuidedWrapper:
        domain: montezuma
        problem: montezuma
        atoms: sb3_prl.envs.montezuma:MontezumaRamAtoms
        max_subgoal_steps: 200
    - sb3_prl.core.games.GameStatistics
  callback: sb3_prl.run.game_metrics.GameMetricsCallback
