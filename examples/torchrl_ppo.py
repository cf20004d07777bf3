"""PPO written with TorchRL's components on a StressBot adapter id, then a held-out evaluation.

    pip install -e ".[torchrl]"
    python examples/torchrl_ppo.py --total-steps 100000

The env is ``torchrl.envs.GymEnv("stressbot_gym:<id>")`` with ``is_success``, ``travel`` and
``collisions`` read from the info (``stressbot_gym.integrations.torchrl.make_env``); the collector,
GAE and the clipped PPO loss are TorchRL's.  Training envs are seeded from ``TRAIN_SEED``; the last
line is the greedy success rate on seeds 0..N-1.
"""

from __future__ import annotations

import argparse

import numpy as np

from stressbot_gym.integrations.common import TRAIN_SEED, held_out_success_rate, report, require
from stressbot_gym.integrations.torchrl import make_env


def main(argv: list[str] | None = None) -> float:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="StressBot-OneRobot-Discrete-v0", help="a Discrete adapter id")
    p.add_argument("--total-steps", type=int, default=100_000, help="env steps to train for")
    p.add_argument("--frames-per-batch", type=int, default=1024)
    p.add_argument("--epochs", type=int, default=4)
    p.add_argument("--minibatch", type=int, default=256)
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--seed", type=int, default=0, help="seed of the networks")
    p.add_argument("--eval-episodes", type=int, default=50, help="held-out episodes, seeds 0..N-1")
    p.add_argument("--threads", type=int, default=1, help="torch threads (small MLPs run best on one)")
    args = p.parse_args(argv)
    require("torchrl", "torchrl")
    import torch
    from tensordict.nn import TensorDictModule
    from torch import nn
    from torchrl.collectors import Collector
    from torchrl.modules import OneHotCategorical, ProbabilisticActor, ValueOperator
    from torchrl.objectives import ClipPPOLoss
    from torchrl.objectives.value import GAE

    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    env = make_env(args.env)
    env.set_seed(TRAIN_SEED)
    n_obs = env.observation_spec["observation"].shape[-1]
    n_act = env.action_spec.shape[-1]

    def mlp(n_out: int) -> nn.Module:
        return nn.Sequential(
            nn.Linear(n_obs, 64), nn.Tanh(), nn.Linear(64, 64), nn.Tanh(), nn.Linear(64, n_out)
        )

    logits_net = mlp(n_act)
    actor = ProbabilisticActor(
        TensorDictModule(logits_net, in_keys=["observation"], out_keys=["logits"]),
        in_keys=["logits"],
        distribution_class=OneHotCategorical,
        spec=env.action_spec,
        return_log_prob=True,
    )
    critic = ValueOperator(mlp(1), in_keys=["observation"])
    frames = min(args.frames_per_batch, max(args.total_steps, 1))
    collector = Collector(env, actor, frames_per_batch=frames, total_frames=args.total_steps)
    advantage = GAE(gamma=0.99, lmbda=0.95, value_network=critic, average_gae=True)
    loss_fn = ClipPPOLoss(actor, critic, clip_epsilon=0.2, entropy_coeff=0.01)
    optim = torch.optim.Adam(loss_fn.parameters(), lr=args.lr)
    steps = 0
    for data in collector:
        steps += data.numel()
        with torch.no_grad():
            advantage(data)
        flat = data.reshape(-1)
        for _ in range(args.epochs):
            for idx in torch.randperm(flat.numel()).split(args.minibatch):
                out = loss_fn(flat[idx])
                loss = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
                optim.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(loss_fn.parameters(), 0.5)
                optim.step()
        collector.update_policy_weights_()
        done = data["next", "done"].squeeze(-1)
        wins = data["next", "is_success"].reshape(done.shape)[done]
        rate = float(wins.float().mean()) if wins.numel() else float("nan")
        print(f"env steps {steps:>8}  episodes {int(done.sum()):>4}  train success {rate:.3f}", flush=True)
    collector.shutdown()

    def act(obs: np.ndarray) -> int:
        with torch.no_grad():
            return int(torch.argmax(logits_net(torch.as_tensor(obs, dtype=torch.float32))))

    rate = held_out_success_rate(act, args.env, args.eval_episodes)
    print(report(rate, args.eval_episodes))
    return rate


if __name__ == "__main__":
    main()
