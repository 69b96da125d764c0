env_id: sb3_prl/MontezumaRevenge-PRL-v0
algo: prl_dqn
policy: MultiInputPolicy
total_timesteps: 1000000
seed: 0
env_kwargs:
  scale_ram: true
  max_subgoal_steps: 200
  timeout_terminates: true
  max_game_steps: 1500
hyperparams:
  learning_rate: 0.0002
  learning_rate_decay:
    final: 0.0001
    fraction: 0.3
  buffer_size: 200000
  learning_starts: 10000
  batch_size: 64
  gamma: 0.95
  train_freq: 4
  target_update_interval: 4
  tau: 0.005
  exploration_fraction: 0.2
  exploration_final_eps: 0.01
  policy_kwargs: dict(net_arch=[256, 256])
  replay_buffer_class: sb3_prl.learn.buffers.DictNStepReplayBuffer
  replay_buffer_kwargs: dict(n_steps=3, gamma=0.95)
  subgoal_exploration:
    anneal_attempts: 500
    final_eps: 0.01
  double_q: true
n_eval_games: 50
name: montezuma-prl-dqn
runs_dir: runs
checkpoint_freq: 5000
keep_checkpoints: 2
subgoal_group: schema
tensorboard_log: null
env_wrapper: null
gym_packages: []
