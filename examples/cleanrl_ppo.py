"""CleanRL-style single-file PPO (discrete actions) over ``gymnasium.make_vec``, torch only.

    python examples/cleanrl_ppo.py --total-steps 200000 --num-envs 8
    python examples/cleanrl_ppo.py --vectorization-mode async
    python examples/cleanrl_ppo.py --vectorization-mode vector_entry_point   # ids with a batched env

Follows CleanRL's ``ppo.py`` (GAE, clipped surrogate, clipped value loss, entropy bonus, advantage
normalisation, linear learning-rate annealing); unlike CleanRL, and like SB3, a time-limit truncation
is bootstrapped with the value of the final observation, which matters here: most early episodes end
at the time limit.  The vector env comes from ``gymnasium.make_vec``:
``sync`` (default) and ``async`` wrap single envs; ``vector_entry_point`` builds the id's own batched
vector env where one is registered.  Both of gymnasium's autoreset modes are handled: in
``next-step`` mode the step after an episode end only resets, so it is left out of the loss.  Training
envs are seeded from ``TRAIN_SEED``; the last line is the greedy success rate on seeds 0..N-1.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch
from torch import nn
from torch.distributions import Categorical

import stressbot_gym  # noqa: F401  (registers the ids)
from stressbot_gym.integrations.common import TRAIN_SEED, held_out_success_rate, report


def layer(n_in: int, n_out: int, std: float = float(np.sqrt(2))) -> nn.Linear:
    lin = nn.Linear(n_in, n_out)
    nn.init.orthogonal_(lin.weight, std)
    nn.init.constant_(lin.bias, 0.0)
    return lin


class Agent(nn.Module):
    def __init__(self, n_obs: int, n_act: int) -> None:
        super().__init__()
        self.critic = nn.Sequential(layer(n_obs, 64), nn.Tanh(), layer(64, 64), nn.Tanh(), layer(64, 1, 1.0))
        self.actor = nn.Sequential(
            layer(n_obs, 64), nn.Tanh(), layer(64, 64), nn.Tanh(), layer(64, n_act, 0.01)
        )

    def value(self, x: torch.Tensor) -> torch.Tensor:
        return self.critic(x).squeeze(-1)

    def act(
        self, x: torch.Tensor, action: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        dist = Categorical(logits=self.actor(x))
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action), dist.entropy(), self.value(x)


def parse(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="StressBot-OneRobot-Discrete-v0", help="a Discrete adapter id")
    p.add_argument("--total-steps", type=int, default=200_000, help="env steps to train for (all envs)")
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--vectorization-mode", choices=("sync", "async", "vector_entry_point"), default="sync")
    p.add_argument("--num-steps", type=int, default=256, help="steps per env per rollout")
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--gae-lambda", type=float, default=0.95)
    p.add_argument("--num-minibatches", type=int, default=8)
    p.add_argument("--update-epochs", type=int, default=4)
    p.add_argument("--clip-coef", type=float, default=0.2)
    p.add_argument("--ent-coef", type=float, default=0.01)
    p.add_argument("--vf-coef", type=float, default=0.5)
    p.add_argument("--max-grad-norm", type=float, default=0.5)
    p.add_argument("--seed", type=int, default=0, help="seed of the networks and the action sampling")
    p.add_argument("--eval-episodes", type=int, default=50, help="held-out episodes, seeds 0..N-1")
    p.add_argument("--threads", type=int, default=1, help="torch threads (small MLPs run best on one)")
    args = p.parse_args(argv)
    if args.num_envs < 1 or args.num_steps < 1 or args.total_steps < 1:
        p.error("--num-envs, --num-steps and --total-steps must be >= 1")
    if args.vectorization_mode == "vector_entry_point" and gym.spec(args.env).vector_entry_point is None:
        p.error(f"{args.env} has no vector_entry_point (no batched vector env registered); use sync or async")
    return args


def main(argv: list[str] | None = None) -> float:
    args = parse(argv)
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    envs = gym.make_vec(args.env, num_envs=args.num_envs, vectorization_mode=args.vectorization_mode)
    if not isinstance(envs.single_action_space, gym.spaces.Discrete):
        raise SystemExit(
            f"cleanrl_ppo.py: error: {args.env} has no Discrete action space; use a -Discrete- id"
        )
    next_step_reset = envs.metadata.get("autoreset_mode") == gym.vector.AutoresetMode.NEXT_STEP
    n, T = args.num_envs, args.num_steps
    agent = Agent(int(np.prod(envs.single_observation_space.shape)), int(envs.single_action_space.n))
    optim = torch.optim.Adam(agent.parameters(), lr=args.lr, eps=1e-5)
    obs = torch.zeros((T, n, *envs.single_observation_space.shape))
    actions = torch.zeros((T, n), dtype=torch.long)
    logprobs, rewards, dones, values, valid = (torch.zeros((T, n)) for _ in range(5))

    next_obs = torch.as_tensor(envs.reset(seed=TRAIN_SEED)[0], dtype=torch.float32)
    next_done = torch.zeros(n)
    n_updates = max(1, -(-args.total_steps // (n * T)))
    batch = n * T
    minibatch = max(1, batch // args.num_minibatches)
    steps, t0 = 0, time.perf_counter()
    for update in range(n_updates):
        optim.param_groups[0]["lr"] = args.lr * (1.0 - update / n_updates)
        ends = wins = 0
        for t in range(T):
            obs[t], dones[t] = next_obs, next_done
            # next-step autoreset: this step only resets the envs that ended last step
            valid[t] = 1.0 - next_done if next_step_reset else 1.0
            with torch.no_grad():
                action, logprob, _, value = agent.act(next_obs)
            o, r, term, trunc, info = envs.step(action.numpy())
            actions[t], logprobs[t], values[t] = action, logprob, value
            rewards[t] = torch.as_tensor(r, dtype=torch.float32)
            done = np.logical_or(term, trunc)
            cut = trunc & ~term
            if cut.any():  # a time limit is no end of the task: bootstrap from the final observation, as SB3
                final = o[cut] if next_step_reset else np.stack(info["final_obs"][cut])
                with torch.no_grad():
                    rewards[t, cut] += args.gamma * agent.value(torch.as_tensor(final, dtype=torch.float32))
            ends += int(done.sum())
            wins += int(np.sum(term & info.get("is_success", np.zeros(n, dtype=bool))))
            next_obs, next_done = (
                torch.as_tensor(o, dtype=torch.float32),
                torch.as_tensor(done, dtype=torch.float32),
            )
        steps += batch

        with torch.no_grad():  # GAE, cut at every episode end (truncations were bootstrapped above)
            next_value = agent.value(next_obs)
            adv = torch.zeros((T, n))
            last = torch.zeros(n)
            for t in reversed(range(T)):
                nonterminal = 1.0 - (next_done if t == T - 1 else dones[t + 1])
                nv = next_value if t == T - 1 else values[t + 1]
                delta = rewards[t] + args.gamma * nv * nonterminal - values[t]
                last = delta + args.gamma * args.gae_lambda * nonterminal * last
                adv[t] = last
            returns = adv + values

        b_obs, b_act = obs.reshape(batch, -1), actions.reshape(-1)
        b_logp, b_adv, b_ret, b_val = (
            logprobs.reshape(-1),
            adv.reshape(-1),
            returns.reshape(-1),
            values.reshape(-1),
        )
        b_valid = valid.reshape(-1)
        for _ in range(args.update_epochs):
            for idx in torch.randperm(batch).split(minibatch):
                w = b_valid[idx]
                if w.sum() == 0:
                    continue
                _, logp, entropy, v = agent.act(b_obs[idx], b_act[idx])
                ratio = (logp - b_logp[idx]).exp()
                a = b_adv[idx]
                a = (a - a[w > 0].mean()) / (a[w > 0].std(unbiased=False) + 1e-8)
                pg = torch.max(-a * ratio, -a * ratio.clamp(1 - args.clip_coef, 1 + args.clip_coef))
                v_clip = b_val[idx] + (v - b_val[idx]).clamp(-args.clip_coef, args.clip_coef)
                vf = 0.5 * torch.max((v - b_ret[idx]) ** 2, (v_clip - b_ret[idx]) ** 2)
                per = pg + args.vf_coef * vf - args.ent_coef * entropy
                loss = (per * w).sum() / w.sum()
                optim.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                optim.step()
        rate = f"{wins / ends:.3f}" if ends else "-"
        sps = steps / (time.perf_counter() - t0)
        print(
            f"env steps {steps:>8}  episodes {ends:>4}  train success {rate:>5}  {sps:,.0f} steps/s",
            flush=True,
        )
    envs.close()

    def greedy(o: np.ndarray) -> int:
        with torch.no_grad():
            return int(torch.argmax(agent.actor(torch.as_tensor(o, dtype=torch.float32))))

    rate = held_out_success_rate(greedy, args.env, args.eval_episodes)
    print(report(rate, args.eval_episodes))
    return rate


if __name__ == "__main__":
    main()
