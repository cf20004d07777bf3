# sb3-contrib MaskablePPO hyperparameters in rl-zoo3's layout: one entry per env id trained on, here the
# RL option ids StressBot-X-EgoSafe-v0 (egocentric observation, 7-bin Discrete action, collision-aware
# clip, collision-free action mask; stressbot_gym.registration.RL_OPTIONS). train.py --algo maskable_ppo
# trains only on such ids (a native id stands for its EgoSafe id); the `default` entry is for ids listed
# nowhere.
# The settings are benchmarks/rl_ablation.py's (docs/rl.md), which reached 90 % greedy success with zero
# collisions on ThreeRobots in 1.5M steps: 8 envs x 256 steps (2,048 samples per update), minibatches of
# 256, 4 epochs, learning rate 3e-4, gamma 0.99, GAE 0.95, entropy 0.01, a 64x64 MLP for policy and value.
# n_timesteps per rung is the budget that fits the issue's <= 60 minutes on the shared 2-core machine
# with dummy envs (rl_ablation measured 1.5M steps in ~25 min on ThreeRobots and 1M in ~20 min on
# Random5Easy at load average 8-10): OneRobot 0.2M, TwoRobots 0.5M, ThreeRobots 1.5M, the 5-robot rungs
# 2M; the paper's scenarios (a stretch goal) 2M as well.
# Since issue 12's third round ThreeRobots and the LiveSafe ids (StressBot-X-LiveSafe-v0: the mask also
# refuses actions that lock the swarm one step ahead) take 10 epochs per update: on Random5Easy, seed 0,
# 1M steps, EgoSafe held-out success went from 62 % (4 epochs) to 73 % (10), on ThreeRobots from 82 % to
# 90 % (1.5M); a 256x256 network did not help (57 %). Figures: README "RL results", docs/rl.md.
default: &default
  n_envs: 8
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  n_steps: 256
  batch_size: 256
  n_epochs: 4
  learning_rate: !!float 3e-4
  gamma: 0.99
  gae_lambda: 0.95
  ent_coef: 0.01
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=dict(pi=[64, 64], vf=[64, 64]))"

StressBot-OneRobot-EgoSafe-v0:
  <<: *default
  n_timesteps: !!float 2e5

StressBot-TwoRobots-EgoSafe-v0:
  <<: *default
  n_timesteps: !!float 5e5

StressBot-ThreeRobots-EgoSafe-v0:
  <<: *default
  n_timesteps: !!float 1.5e6
  n_epochs: 10

StressBot-Random5Easy-EgoSafe-v0:
  <<: *default
  n_timesteps: !!float 2e6

StressBot-ObstaclesEasy-EgoSafe-v0:
  <<: *default
  n_timesteps: !!float 2e6

# The large ladder rungs (14 and 30 robots at Random5Easy's density): the 5-robot rungs' settings, not
# tuned there (issue 27 plays them zero-shot with a policy trained on at most 6 robots).
StressBot-Random14Easy-EgoSafe-v0:
  <<: *default
  n_timesteps: !!float 2e6

StressBot-Random30Easy-EgoSafe-v0:
  <<: *default
  n_timesteps: !!float 2e6

# LiveSafe on the 5-robot rungs (no empty group there, so the swarm can lock; on ThreeRobots, whose G1 is
# empty, LiveSafe is EgoSafe).
StressBot-Random5Easy-LiveSafe-v0:
  <<: *default
  n_timesteps: !!float 1e6
  n_epochs: 10

StressBot-ObstaclesEasy-LiveSafe-v0:
  <<: *default
  n_timesteps: !!float 2e6
  n_epochs: 10

# Live8Safe (the mask keeps the actions whose successor starts the longest chain of unlocking steps,
# searched 8 steps deep): 1M steps, 10 epochs on both 5-robot rungs; held-out over 3 seeds 98.7 %
# (Random5Easy) and 95.7 % (ObstaclesEasy), against LiveSafe's 81.7 % (1M) and 32.3 % (2M)
# (docs/rl.md "Deeper look-ahead").
StressBot-Random5Easy-Live8Safe-v0:
  <<: *default
  n_timesteps: !!float 1e6
  n_epochs: 10

StressBot-ObstaclesEasy-Live8Safe-v0:
  <<: *default
  n_timesteps: !!float 1e6
  n_epochs: 10

StressBot-Random5-EgoSafe-v0:
  <<: *default

StressBot-ObstaclesA-EgoSafe-v0:
  <<: *default

StressBot-ObstaclesB-EgoSafe-v0:
  <<: *default

StressBot-Paper6-EgoSafe-v0:
  <<: *default

# The generalist (stressbot_gym/networks.py, docs/generalist.md): one size-agnostic network trained on the
# mixture of swarms of 2 to 6 robots; Live8Safe's settings (10 epochs) with the GeneralistPolicy
# (H = 64 wide everywhere).
StressBot-SmallSwarms-Generalist-v0:
  <<: *default
  n_timesteps: !!float 2e6
  n_epochs: 10
  policy: 'GeneralistPolicy'
  policy_kwargs: "dict(embed_dim=64)"
