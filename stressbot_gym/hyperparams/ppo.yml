# PPO hyperparameters in rl-zoo3's layout: one entry per env id trained on (the adapter ids).
# train.py reads this file (default: the `default` entry for ids listed nowhere); rl-zoo3 reads it with
#   python -m rl_zoo3.train --algo ppo --env StressBot-TwoRobots-Discrete-v0 --gym-packages stressbot_gym \
#       -conf stressbot_gym/hyperparams/ppo.yml
# policy_kwargs may be a mapping or rl-zoo3's string form; train.py parses the string as data (literals,
# dict(...), whitelisted nn.* / optim.* names; see stressbot_gym/training/policy_kwargs.py), never eval.
# The defaults are for train.py's batched vector env (--vec-env batched) on 2 CPU cores: many envs and
# short rollouts (256 envs x 16 steps = 4,096 samples per update), large minibatches (4,096: one per epoch),
# 3 epochs with a larger learning rate (1e-3) to make up for the fewer gradient steps, a 64x64 MLP and one
# torch thread. Throughput (benchmarks/train_throughput.py) and the default TwoRobots run: README, RL results.
default: &default
  n_envs: 256
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  n_steps: 16
  batch_size: 4096
  n_epochs: 3
  learning_rate: !!float 1e-3
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.01
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]))"

StressBot-OneRobot-Discrete-v0:
  <<: *default
  n_timesteps: !!float 5e5

StressBot-OneRobot-MultiDiscrete-v0:
  <<: *default
  n_timesteps: !!float 5e5

StressBot-OneRobot-Box-v0:
  <<: *default
  n_timesteps: !!float 5e5

# The default run of train.py (shipped as stressbot_gym/models/ppo_StressBot-TwoRobots-v0.zip).
StressBot-TwoRobots-Discrete-v0:
  <<: *default
  n_timesteps: !!float 1.5e6

StressBot-TwoRobots-MultiDiscrete-v0:
  <<: *default
  n_timesteps: !!float 1.5e6

StressBot-TwoRobots-Box-v0:
  <<: *default
  n_timesteps: !!float 1.5e6

StressBot-ThreeRobots-Discrete-v0:
  <<: *default
  n_timesteps: !!float 2e6

StressBot-ThreeRobots-MultiDiscrete-v0:
  <<: *default
  n_timesteps: !!float 2e6

StressBot-ThreeRobots-Box-v0:
  <<: *default
  n_timesteps: !!float 2e6

StressBot-Random5Easy-Discrete-v0:
  <<: *default
  n_timesteps: !!float 2e6

StressBot-Random5Easy-MultiDiscrete-v0:
  <<: *default
  n_timesteps: !!float 2e6

StressBot-Random5Easy-Box-v0:
  <<: *default
  n_timesteps: !!float 2e6

StressBot-ObstaclesEasy-Discrete-v0:
  <<: *default
  n_timesteps: !!float 2e6

StressBot-ObstaclesEasy-MultiDiscrete-v0:
  <<: *default
  n_timesteps: !!float 2e6

StressBot-ObstaclesEasy-Box-v0:
  <<: *default
  n_timesteps: !!float 2e6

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
