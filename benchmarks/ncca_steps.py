"""Where NC-CA's steps go on one rung: plan steps, random walks, creeps and re-plans, per episode.

    .venv/bin/python -m benchmarks.ncca_steps --env StressBot-ObstaclesEasy-v0 --seeds 0 12
    .venv/bin/python -m benchmarks.ncca_steps --seeds 0 12 --options '{"live_turn": 0, "n_candidates": 4}'

Plays NC-CA (:class:`stressbot_gym.agents.ncca.NCCAPolicy`, options ``--options`` as JSON over its defaults)
on the seeds ``[a, b)`` of a rung with the one episode loop
(:func:`stressbot_gym.evaluation.runner.run_episode`) and prints one line per episode: how it ended, its
steps, the env's collisions, travel, and the policy's own counts (``n_plan_steps``, ``n_random_walk_steps``,
``n_walks``, ``n_creep_steps``, ``n_replans``, ``n_nc_calls``, ``n_dead_ends``, ``n_walk_stalls``, planning
time), then the median steps of the successful and of the failed episodes.
``{"live_turn": 0, "n_candidates": 4}`` is NC-CA's former default, before the ObstaclesEasy fix
(action for action; docs/planners.md).
"""

from __future__ import annotations

import json
from collections.abc import Sequence

import gymnasium as gym

import stressbot_gym  # noqa: F401  (registers the ids)
from benchmarks import harness
from stressbot_gym.agents.ncca import NCCAPolicy
from stressbot_gym.evaluation.runner import run_episode

COUNTS = (
    "n_plan_steps",
    "n_random_walk_steps",
    "n_walks",
    "n_creep_steps",
    "n_replans",
    "n_nc_calls",
    "n_dead_ends",
    "n_walk_stalls",
)


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (see the module docstring); returns the exit status."""
    ap = harness.parser(__doc__)
    ap.add_argument("--env", default="StressBot-ObstaclesEasy-v0")
    ap.add_argument("--seeds", type=int, nargs=2, default=(0, 12), metavar=("A", "B"), help="seeds [A, B)")
    ap.add_argument("--options", type=json.loads, default={}, help="NCCAPolicy options as a JSON object")
    args = ap.parse_args(argv)
    if not isinstance(args.options, dict):
        ap.error("--options must be a JSON object")
    steps: dict[bool, list[int]] = {True: [], False: []}
    print("seed end steps collisions travel " + " ".join(c.removeprefix("n_") for c in COUNTS) + " plan_s")
    for seed in range(*args.seeds):
        env = gym.make(args.env)
        policy = NCCAPolicy(env, seed=seed, **args.options)
        row, _ = run_episode(policy, env, seed)
        info = policy.info
        steps[bool(row["success"])].append(int(row["steps"]))
        counts = " ".join(str(info[c]) for c in COUNTS)
        print(
            f"{seed} {row['end']} {row['steps']} {row['collisions']} {row['travel']:.1f} {counts} "
            f"{info['planning_time']:.1f}",
            flush=True,
        )
        env.close()
    for ok, name in ((True, "successful"), (False, "failed")):
        xs = steps[ok]
        med = harness.median(xs)
        print(
            f"{name}: {len(xs)} episodes, median steps {med}, range {min(xs, default=0)}-{max(xs, default=0)}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
