"""Why NC-CA's first plans fail on a rung: where NC's plans collide, leave the arena, enter the tolerance.

    .venv/bin/python -m benchmarks.ncca_plans                                  # Random5Easy, 12 starts
    .venv/bin/python -m benchmarks.ncca_plans --env StressBot-Random5-v0 --starts 12 --plans 4 --k 40

For each start ``env.reset(seed=i)`` (i < ``--starts``) it solves ``--plans`` NC plans of ``--k`` steps
(NC-CA's own solver call: :meth:`stressbot_gym.agents.ncca.NCCAPolicy._solve_reaching`) and prints, over all
plans: how many reach the goals, how many leave the arena, the mean index of the first predicted collision
(:meth:`~stressbot_gym.agents.ncca.NCCAPolicy._first_collision`, the plan's end if none) and the mean step
after which every robot is within the goal tolerance
(:meth:`~stressbot_gym.agents.ncca.NCCAPolicy._tolerance_index`). One row per plan is written to ``--out``
(CSV) as it is solved.

``--replay N`` instead runs NC-CA (its defaults) on episodes ``0 .. N-1`` and re-checks each with the
independent checker :func:`stressbot_gym.verification.replay.replay`, printing successes, the
environment's collision count and the episodes the checker finds a contact in (one row per episode in
``--out``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import gymnasium as gym
import numpy as np

import stressbot_gym  # noqa: F401  (registers the ids)
from benchmarks import harness
from stressbot_gym.agents.ncca import NCCAPolicy

FIELDS = ("start", "plan", "reaches", "leaves_arena", "first_collision", "tolerance_step", "k", "travel")


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (see the module docstring); returns the exit status."""
    ap = harness.parser(__doc__)
    ap.add_argument("--env", default="StressBot-Random5Easy-v0")
    ap.add_argument("--starts", type=int, default=12)
    ap.add_argument("--plans", type=int, default=4)
    ap.add_argument("--k", type=int, default=40)
    ap.add_argument("--out", type=Path, default=Path("results") / "ncca_plans.csv")
    ap.add_argument("--replay", type=int, default=0, metavar="N", help="replay-check N NC-CA episodes")
    args = ap.parse_args(argv)
    if args.replay:
        return replay_check(args.env, args.replay, args.out)
    env = gym.make(args.env)
    log = harness.ResultRows(args.out, lambda r: (r["start"], r["plan"]), FIELDS, resume=False)
    rows = []
    for start in harness.progress(range(args.starts), desc=args.env):
        env.reset(seed=start)
        policy = NCCAPolicy(env, seed=start, n_steps=args.k)
        snap = env.unwrapped.snapshot()
        P, H, G = (np.array(a, dtype=np.float64) for a in (snap.positions, snap.headings, snap.goals))
        w, h = policy.scenario.arena_size
        for j in range(args.plans):
            plan = policy._solve_reaching(P, H, G)
            row = {"start": start, "plan": j, "reaches": plan is not None, "k": args.k}
            if plan is not None:
                c = policy._first_collision(plan)
                x, y = plan.positions[..., 0], plan.positions[..., 1]
                row |= {
                    "leaves_arena": bool(((x < 0) | (x > w) | (y < 0) | (y > h)).any()),
                    "first_collision": len(plan.u) if c is None else c,
                    "tolerance_step": policy._tolerance_index(plan, G),
                    "travel": plan.travel,
                }
            log.add(row)
            rows.append(row)
    ok = [r for r in rows if r["reaches"]]
    print(f"{args.env}, k = {args.k}: {len(ok)} / {len(rows)} plans reach the goals")
    if ok:
        print(f"  leave the arena:           {sum(r['leaves_arena'] for r in ok)} / {len(ok)}")
        print(f"  first predicted collision: step {np.mean([r['first_collision'] for r in ok]):.1f} (mean)")
        print(f"  all within the tolerance:  step {np.mean([r['tolerance_step'] for r in ok]):.1f} (mean)")
        print(f"  travel:                    {np.mean([r['travel'] for r in ok]):.1f} (mean)")
    print(f"rows in {args.out}")
    return 0


def replay_check(env_id: str, n: int, out: Path) -> int:
    """NC-CA on episodes ``0 .. n-1`` of ``env_id``, each re-checked by the independent replay."""
    from stressbot_gym.agents.recording import record_episode, replay

    env = gym.make(env_id)
    fields = ("seed", "success", "steps", "env_collisions", "replay_collision_free", "replay_success")
    log = harness.ResultRows(out, lambda r: r["seed"], (*fields, "min_gap"), resume=False)
    rows = []
    for seed in harness.progress(range(n), desc=f"{env_id} replay"):
        rec = record_episode(env, NCCAPolicy(env, seed=seed), seed=seed, policy_seed=seed)
        res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
        row = {
            "seed": seed,
            "success": bool(rec.terminated and rec.is_success),
            "steps": rec.n_steps,
            "env_collisions": rec.env_collisions,
            "replay_collision_free": res.collision_free,
            "replay_success": res.success,
            "min_gap": res.min_gap,
        }
        log.add(row)
        rows.append(row)
    ok = sum(r["success"] for r in rows)
    print(
        f"{env_id}: {ok} / {n} successes, {sum(r['env_collisions'] for r in rows)} env collisions, "
        f"replay: {sum(r['replay_collision_free'] for r in rows)} / {n} collision-free, "
        f"{sum(r['replay_success'] for r in rows)} / {n} at the goals, "
        f"min gap {min(r['min_gap'] for r in rows):.4f}"
    )
    print(f"rows in {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
