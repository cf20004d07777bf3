"""How often policies lock the swarm on a rung, and whether the locks are what fails their episodes.

    .venv/bin/python -m benchmarks.locks --env StressBot-ObstaclesEasy-v0 --episodes 50 \\
        --policies runs/train/maskable_ppo_StressBot-ObstaclesEasy-EgoSafe-v0_s0/model.zip \\
                   runs/train/maskable_ppo_StressBot-ObstaclesEasy-LiveSafe-v0_s0/model.zip ncca

A state is *locked* when every non-empty group has a member that cannot drive the smallest positive
input of the 7-bin adapter (``u_max / 7``) without a contact (:func:`stressbot_gym.options.wrappers.
group_free_inputs`): nothing moves without a collision and a collision-aware policy is stuck (see
:mod:`stressbot_gym.options.live`).  Per policy, over episodes ``reset(seed=seed + i)`` (held out,
evaluate.py's default episodes) it prints success, collisions per episode, the share of episodes that
were ever locked, the share of the *failed* episodes that were, and the median step of the first lock.
Scenarios with an empty group never lock.  Progress goes to stderr; ``--csv`` writes one row per episode.

``--lookaheads live live8`` plays every model policy behind each of these masks instead of its own
(``SB3Policy(lookahead=...)``: a model trained on LiveSafe, say, behind the 8-step search of
:func:`stressbot_gym.options.live.live_masks`), one row per model and mask; ``own`` keeps the model's.

    .venv/bin/python -m benchmarks.locks --env StressBot-ObstaclesEasy-v0 --episodes 100 \
        --policies runs/train/maskable_ppo_StressBot-ObstaclesEasy-LiveSafe-v0_s0/model.zip \
        --lookaheads own live2 live4 live8
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import stressbot_gym
from stressbot_gym.agents import registry
from stressbot_gym.envs.adapters import DEFAULT_N_BINS
from stressbot_gym.evaluation.runner import run_episode
from stressbot_gym.options.wrappers import CollisionFreeMask, group_free_inputs

FIELDS = ("policy", "seed", "success", "collisions", "steps", "locked_steps", "first_lock")
OWN = "own"
"""``--lookaheads`` value: the model's own mask."""


def locked(env: gym.Env, u_live: float) -> bool:
    """Whether ``env``'s current state is locked (module docstring)."""
    members = np.asarray(env.unwrapped.scenario.members, dtype=bool)
    nonempty = members.any(axis=1)
    if not nonempty.all():
        return False
    return bool(np.all(group_free_inputs(env)[nonempty] < u_live))


def play(spec: str, env_id: str, seed: int, lookahead: str = OWN) -> dict[str, Any]:
    """One episode of ``spec`` (behind the mask ``lookahead``, a model only) with the lock count of
    every state it passed through."""
    env = gym.make(env_id)
    u_live = float(env.unwrapped.scenario.u_max) / DEFAULT_N_BINS
    options = {} if lookahead == OWN else {"lookahead": _mask_value(lookahead)}
    policy = registry.make_policy(spec, env, seed=seed, **options)
    lock_steps: list[int] = []

    def on_step(step: int, _action: Any, _obs: Any, _reward: float, _info: dict[str, Any]) -> None:
        if locked(env, u_live):
            lock_steps.append(step)

    row, _ = run_episode(policy, env, seed, on_step=on_step)
    if row["error"]:
        raise RuntimeError(f"{spec} failed on seed {seed}: {row['error']}")
    return {
        "policy": _label(spec, lookahead),
        "seed": seed,
        "success": bool(row["success"]),
        "collisions": int(row["collisions"]),
        "steps": int(row["steps"]),
        "locked_steps": len(lock_steps),
        "first_lock": lock_steps[0] if lock_steps else "",
    }


def _mask_value(lookahead: str) -> bool | str:
    return True if lookahead == "collision-free" else lookahead


def _label(spec: str, lookahead: str) -> str:
    return registry.label(spec) + ("" if lookahead == OWN else f" [{lookahead}]")


def summarize(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Success, collisions, locked shares and the median first lock of one policy's rows."""
    n = len(rows)
    failed = [r for r in rows if not r["success"]]
    firsts = [int(r["first_lock"]) for r in rows if r["first_lock"] != ""]
    return {
        "episodes": n,
        "success": sum(r["success"] for r in rows) / n,
        "collisions": sum(r["collisions"] for r in rows) / n,
        "locked": sum(r["first_lock"] != "" for r in rows) / n,
        "failed": len(failed),
        "failed_locked": (sum(r["first_lock"] != "" for r in failed) / len(failed))
        if failed
        else float("nan"),
        "first_lock_median": statistics.median(firsts) if firsts else float("nan"),
    }


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (see the module docstring); returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--env", default="StressBot-ObstaclesEasy-v0", help="native env id")
    ap.add_argument("--policies", nargs="+", default=["ncca"], help="policy names or model .zip paths")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0, help="episode i is reset(seed=seed + i)")
    ap.add_argument("--csv", type=Path, help="write one row per episode here")
    ap.add_argument(
        "--lookaheads",
        nargs="+",
        default=[OWN],
        choices=[OWN, "collision-free", *CollisionFreeMask.LOOKAHEADS[1:]],
        help="play every model behind each of these masks (own: its training id's; collision-free: the "
        "plain mask; live, live2, live4, live8: look-ahead depths); scripted policies play once",
    )
    args = ap.parse_args(argv)
    if args.episodes < 1:
        ap.error("--episodes must be >= 1")
    if args.env not in stressbot_gym.registered_ids():
        ap.error(f"--env must be a native id, one of {', '.join(stressbot_gym.registered_ids())}")
    for spec in args.policies:
        if not registry.available(spec):
            ap.error(f"unknown policy or missing model file {spec!r}")
    runs = [
        (spec, la)
        for spec in args.policies
        for la in (args.lookaheads if registry.is_model_path(registry.resolve(spec)) else [OWN])
    ]
    rows: list[dict[str, Any]] = []
    for spec, la in runs:
        for i in range(args.episodes):
            rows.append(play(spec, args.env, args.seed + i, la))
            print(f"\r{_label(spec, la)}: {i + 1}/{args.episodes}", end="", file=sys.stderr, flush=True)
        print(file=sys.stderr)
    if args.csv is not None:
        with args.csv.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=FIELDS)
            w.writeheader()
            w.writerows(rows)
    print(f"{args.env}, episodes {args.seed}..{args.seed + args.episodes - 1}")
    print(
        "| policy | success | collisions / ep | episodes locked | failed ones locked | first lock (median) |"
    )
    print("|---|---|---|---|---|---|")
    for spec, la in runs:
        label = _label(spec, la)
        s = summarize([r for r in rows if r["policy"] == label])
        failed = f"{s['failed_locked']:.0%} of {s['failed']}" if s["failed"] else "no failure"
        print(
            f"| {label} | {s['success']:.0%} | {s['collisions']:.2f} | {s['locked']:.0%} | {failed} | "
            f"{s['first_lock_median']} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
