"""PPO from RLlib on a StressBot adapter id, with remote env runners, then a held-out evaluation.

    pip install -e ".[rllib]"
    python examples/rllib_ppo.py --total-steps 100000 --num-env-runners 2

``stressbot_gym.integrations.rllib.register()`` makes the bare ids known to every Ray process (the
remote env runners never import stressbot_gym themselves).  Training envs are seeded from
``TRAIN_SEED``; the last line is the greedy success rate on seeds 0..N-1.
"""

from __future__ import annotations

import argparse

from stressbot_gym.integrations import rllib
from stressbot_gym.integrations.common import TRAIN_SEED, held_out_success_rate, report, require


def main(argv: list[str] | None = None) -> float:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="StressBot-OneRobot-Discrete-v0", help="a Discrete adapter id")
    p.add_argument("--total-steps", type=int, default=100_000, help="env steps to train for")
    p.add_argument("--num-env-runners", type=int, default=1, help="remote env runners (>= 1)")
    p.add_argument("--batch", type=int, default=2000, help="train batch size per learner [env steps]")
    p.add_argument("--eval-episodes", type=int, default=50, help="held-out episodes, seeds 0..N-1")
    p.add_argument("--num-cpus", type=int, default=2, help="CPUs of the local Ray cluster")
    p.add_argument("--ray-address", default=None, help="join an existing cluster instead")
    args = p.parse_args(argv)
    if args.num_env_runners < 1:
        p.error("--num-env-runners must be >= 1 (this example shows remote runners)")
    ray = require("ray", "rllib")
    from ray.rllib.algorithms.ppo import PPOConfig

    rllib.register()
    if args.ray_address:
        ray.init(address=args.ray_address)
    else:
        ray.init(num_cpus=args.num_cpus, include_dashboard=False)
    try:
        batch = min(args.batch, max(args.total_steps, 64))
        config = (
            PPOConfig()
            .environment(args.env)  # a bare id: resolved through the Tune registry on every runner
            .env_runners(num_env_runners=args.num_env_runners, num_envs_per_env_runner=1)
            .training(train_batch_size_per_learner=batch, minibatch_size=min(128, batch), num_epochs=5)
            .debugging(seed=TRAIN_SEED)
        )
        algo = config.build_algo()
        sampled = 0
        while sampled < args.total_steps:
            result = algo.train()
            sampled = int(result["env_runners"]["num_env_steps_sampled_lifetime"])
            ret = result["env_runners"].get("episode_return_mean", float("nan"))
            print(f"env steps {sampled:>8}  episode return mean {ret:8.3f}", flush=True)
        rate = held_out_success_rate(rllib.greedy_actor(algo), args.env, args.eval_episodes)
        algo.stop()
    finally:
        ray.shutdown()
    print(report(rate, args.eval_episodes))
    return rate


if __name__ == "__main__":
    main()
