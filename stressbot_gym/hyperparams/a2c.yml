# A2C hyperparameters, rl-zoo3 layout (see ppo.yml).
# For the batched env: 64 envs x 8 steps = 512 samples per update (one gradient step each).
default: &default
  n_envs: 64
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  n_steps: 8
  learning_rate: !!float 7e-4
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.01
  normalize_advantage: true
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]))"

StressBot-OneRobot-Discrete-v0:
  <<: *default

StressBot-OneRobot-MultiDiscrete-v0:
  <<: *default

StressBot-OneRobot-Box-v0:
  <<: *default

StressBot-TwoRobots-Discrete-v0:
  <<: *default

StressBot-TwoRobots-MultiDiscrete-v0:
  <<: *default

StressBot-TwoRobots-Box-v0:
  <<: *default

StressBot-ThreeRobots-Discrete-v0:
  <<: *default

StressBot-ThreeRobots-MultiDiscrete-v0:
  <<: *default

StressBot-ThreeRobots-Box-v0:
  <<: *default

StressBot-Random5Easy-Discrete-v0:
  <<: *default

StressBot-Random5Easy-MultiDiscrete-v0:
  <<: *default

StressBot-Random5Easy-Box-v0:
  <<: *default

StressBot-ObstaclesEasy-Discrete-v0:
  <<: *default

StressBot-ObstaclesEasy-MultiDiscrete-v0:
  <<: *default

StressBot-ObstaclesEasy-Box-v0:
  <<: *default

StressBot-Random5-Discrete-v0:
  <<: *default

StressBot-Random5-MultiDiscrete-v0:
  <<: *default

StressBot-Random5-Box-v0:
  <<: *default

StressBot-ObstaclesA-Discrete-v0:
  <<: *default

StressBot-ObstaclesA-MultiDiscrete-v0:
  <<: *default

StressBot-ObstaclesA-Box-v0:
  <<: *default

StressBot-ObstaclesB-Discrete-v0:
  <<: *default

StressBot-ObstaclesB-MultiDiscrete-v0:
  <<: *default

StressBot-ObstaclesB-Box-v0:
  <<: *default

StressBot-Paper6-Discrete-v0:
  <<: *default

StressBot-Paper6-MultiDiscrete-v0:
  <<: *default

StressBot-Paper6-Box-v0:
  <<: *default
