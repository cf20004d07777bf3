# TD3 hyperparameters, rl-zoo3 layout (see ppo.yml).  TD3 takes the box adapter only.
# For the batched env: 16 envs per step call, 4 gradient steps per call, so the replay ratio (one
# gradient step per 4 transitions) is that of the former 4 envs x 1 step; an off-policy run is
# bound by its gradient steps, so more envs alone would change the learning, not just the speed.
default: &default
  n_envs: 16
  n_timesteps: !!float 5e5
  policy: 'MlpPolicy'
  buffer_size: 100000
  learning_starts: 5000
  batch_size: 256
  learning_rate: !!float 1e-3
  gamma: 0.99
  train_freq: 1
  gradient_steps: 4
  noise_type: 'normal'
  noise_std: 0.2
  policy_kwargs: "dict(net_arch=[64, 64])"

StressBot-OneRobot-Box-v0:
  <<: *default

StressBot-TwoRobots-Box-v0:
  <<: *default

StressBot-ThreeRobots-Box-v0:
  <<: *default

StressBot-Random5Easy-Box-v0:
  <<: *default

StressBot-ObstaclesEasy-Box-v0:
  <<: *default

StressBot-Random5-Box-v0:
  <<: *default

StressBot-ObstaclesA-Box-v0:
  <<: *default

StressBot-ObstaclesB-Box-v0:
  <<: *default

StressBot-Paper6-Box-v0:
  <<: *default
