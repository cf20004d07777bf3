# DQN hyperparameters, rl-zoo3 layout (see ppo.yml).  DQN takes the discrete adapter only.
# For the batched env: 16 envs per step call, 4 gradient steps per call, so the replay ratio (one
# gradient step per 4 transitions) is that of the former 4 envs x 1 step; an off-policy run is
# bound by its gradient steps, so more envs alone would change the learning, not just the speed.
default: &default
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  buffer_size: 100000
  learning_starts: 5000
  batch_size: 128
  learning_rate: !!float 5e-4
  gamma: 0.99
  train_freq: 1
  gradient_steps: 4
  target_update_interval: 2000
  exploration_fraction: 0.2
  exploration_final_eps: 0.05
  policy_kwargs: "dict(net_arch=[64, 64])"

StressBot-OneRobot-Discrete-v0:
  <<: *default

StressBot-TwoRobots-Discrete-v0:
  <<: *default

StressBot-ThreeRobots-Discrete-v0:
  <<: *default

StressBot-Random5Easy-Discrete-v0:
  <<: *default

StressBot-ObstaclesEasy-Discrete-v0:
  <<: *default

StressBot-Random5-Discrete-v0:
  <<: *default

StressBot-ObstaclesA-Discrete-v0:
  <<: *default

StressBot-ObstaclesB-Discrete-v0:
  <<: *default

StressBot-Paper6-Discrete-v0:
  <<: *default
