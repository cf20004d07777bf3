"""Closed-loop control of imperfect robots: ``mpc`` against NC-CA and ``nc`` on three scenarios.

    .venv/bin/python -m benchmarks.robustness_mpc               # 50 Random5 + 20 ObstaclesA + 20 ObstaclesB
    .venv/bin/python -m benchmarks.robustness_mpc --quick       # 2 cases each, levels 0 and 0.05
    .venv/bin/python -m benchmarks.robustness_mpc --cases 10,5,5 --levels 0.05 0.25 --policies mpc
    .venv/bin/python -m benchmarks.robustness_mpc --resume      # finish an interrupted run

(from the repository root: ``-m`` puts it on ``sys.path``, so ``benchmarks.robustness`` imports).

The extended sweep of issue 13.  Imperfections are those of ``benchmarks/robustness.py`` (its
``BASE`` scaled by the level, :func:`benchmarks.robustness.actuation`; ``--sweeps`` picks the combined
sweep or one source at a time as there).  Case ``i`` of a scenario is ``env.reset(seed=seed0 + i)``
with the policy reset to the same seed, so every policy and level faces the same layouts
(``--seed``, default 0).  Policies are the registry's names (``agents/registry.py``): ``mpc``
(:class:`agents.mpc.MPCPolicy`), ``ncca`` and ``nc`` (re-planning minimum effort), all on the
scenario's default ``collision="stop"``, each with ``time_budget = --time-budget`` seconds of
planning (default 30; NC-CA's own default is 120 since issue 12).  Episodes are played by the one
episode loop, :func:`stressbot_gym.evaluation.runner.run_episode`.

Per episode (``episodes.csv``, one row as each finishes; ``--resume`` keeps the rows recorded with the
same ``agents/`` and ``stressbot_gym/`` sources and runs the rest): success (every robot within the
goal tolerance), final largest robot-goal distance, collisions (contact events the env counted
from the realised, noisy motion), travel, steps, planning time, and for ``mpc`` the cost of its
warm re-plans against its cold NC solves and the final radius-estimate error.  ``summary.csv``, the
printed table and ``robustness_mpc.png`` (success and median final error against the level, one
column per scenario) aggregate them per scenario, sweep, level and policy.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections.abc import Sequence  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from benchmarks.robustness import (  # noqa: E402
    NOISE_FIELDS,
    SWEEPS,
    _mean,
    _median,
    _parse_list,
    actuation,
    code_version,
    plot,
    print_summary,
    resumed_rows,
    write_summary,
)
from stressbot_gym.evaluation.runner import run_episode as play_episode  # noqa: E402
from stressbot_gym.sim.uncertainty import Actuation  # noqa: E402

SCENARIOS = ("StressBot-Random5-v0", "StressBot-ObstaclesA-v0", "StressBot-ObstaclesB-v0")
CASES = (50, 20, 20)
QUICK_CASES = (2, 2, 2)
LEVELS = (0.0, 0.01, 0.05, 0.25, 1.0)
QUICK_LEVELS = (0.0, 0.05)
POLICIES = ("mpc", "ncca", "nc")
TIME_BUDGET = 30.0
OUT = Path("results/robustness_mpc")

FIELDS = (
    "env",
    "policy",
    "sweep",
    "level",
    "case",
    "seed",
    *NOISE_FIELDS,
    "success",
    "final_error",
    "end",
    "steps",
    "collisions",
    "travel",
    "misfires",
    "timed_out",
    "planning_time",
    "nc_time",
    "n_nc_calls",
    "warm_time",
    "n_warm_replans",
    "radius_error",
    "wall_time",
    "code",
)


def _key(env_id: str, policy: str, case: int | str, values: dict[str, Any] | Actuation) -> tuple[str, ...]:
    get = values.get if isinstance(values, dict) else lambda f: getattr(values, f)
    # repr(float) round-trips, so keys read back from the CSV equal freshly built ones.
    return (env_id, policy, str(int(case)), *(repr(float(get(f))) for f in NOISE_FIELDS))


def run_episode(
    env_id: str, policy_name: str, sweep: str, level: float, case: int, seed0: int, budget: float, code: str
) -> dict[str, Any]:
    """Play one episode; an exception ends it as a failure (``end`` holds it), not the whole sweep."""
    from agents.registry import make_policy

    act = actuation(sweep, level)
    env = gym.make(env_id, **{f: getattr(act, f) for f in NOISE_FIELDS})
    sim = env.unwrapped
    seed = seed0 + case
    t0 = time.perf_counter()
    misfires = 0
    row: dict[str, Any] = {"steps": 0, "collisions": 0}
    policy: Any = None

    def on_step(step: int, action: Any, obs: Any, reward: float, info: dict[str, Any]) -> None:
        nonlocal misfires
        misfires += int(np.count_nonzero(info["misfires"]))

    def stop(policy: Any, info: dict[str, Any]) -> str | None:
        return "timed_out" if policy.info.get("timed_out") else None  # the policy only holds from here on

    try:
        policy = make_policy(policy_name, env, seed=seed, time_budget=budget)
        row, _ = play_episode(policy, env, seed, on_step=on_step, stop=stop)
        end = f"error: {row['error']}" if row["error"] else row["end"]
    except Exception as e:  # one broken episode (here: the policy's constructor) must not end a long sweep
        end = f"error: {type(e).__name__}: {e}"
    steps, collisions = int(row["steps"]), int(row["collisions"])
    final = math.nan if sim.positions is None else float(np.hypot(*(sim.positions - sim.goals).T).max())
    pinfo: dict[str, Any] = dict(getattr(policy, "info", {}) or {})
    est = pinfo.get("radius_estimates")
    radius_error = (
        float(np.abs(np.asarray(est) / sim.true_turning_radius - 1.0).max()) if est is not None else math.nan
    )
    env.close()
    return {
        "env": env_id,
        "policy": policy_name,
        "sweep": sweep,
        "level": level,
        "case": case,
        "seed": seed,
        **{f: getattr(act, f) for f in NOISE_FIELDS},
        "success": int(final <= float(sim.scenario.goal_tolerance) and not end.startswith("error")),
        "final_error": final,
        "end": end,
        "steps": steps,
        "collisions": collisions,
        "travel": round(float(sim.travel), 4),
        "misfires": misfires,
        "timed_out": int(bool(pinfo.get("timed_out", False))),
        "planning_time": round(float(pinfo.get("planning_time", math.nan)), 4),
        "nc_time": round(float(pinfo.get("nc_time", math.nan)), 4),
        "n_nc_calls": int(pinfo.get("n_nc_calls", 0)),
        "warm_time": round(float(pinfo.get("warm_time", math.nan)), 4),
        "n_warm_replans": int(pinfo.get("n_warm_replans", 0)),
        "radius_error": radius_error,
        "wall_time": round(time.perf_counter() - t0, 4),
        "code": code,
    }


def _finite(xs: Sequence[float]) -> list[float]:
    return [x for x in xs if math.isfinite(x)]


def summarise(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per scenario, sweep, level and policy (in the order first seen)."""
    groups: dict[tuple[str, str, float, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["env"], r["sweep"], float(r["level"]), r["policy"]), []).append(r)
    out = []
    for (env_id, sweep, level, policy), eps in sorted(groups.items(), key=lambda kv: kv[0][:3]):

        def col(name: str, eps: list[dict[str, Any]] = eps) -> list[float]:
            return [float(e[name]) for e in eps]

        warm, n_warm = sum(_finite(col("warm_time"))), sum(col("n_warm_replans"))
        cold, n_cold = sum(_finite(col("nc_time"))), sum(col("n_nc_calls"))
        out.append(
            {
                "env": env_id.removeprefix("StressBot-").removesuffix("-v0"),
                "sweep": sweep,
                "level": level,
                "policy": policy,
                "episodes": len(eps),
                "success_rate": round(_mean(col("success")), 3),
                "mean_error": round(_mean(col("final_error")), 4),
                "median_error": round(_median(col("final_error")), 4),
                "collisions_per_ep": round(_mean(col("collisions")), 3),
                "median_travel": round(_median(col("travel")), 1),
                "timeouts": int(sum(col("timed_out"))),
                "median_plan_s": round(_median(col("planning_time")), 2),
                "warm_ms": round(1e3 * warm / n_warm, 2) if n_warm else math.nan,
                "cold_ms": round(1e3 * cold / n_cold, 1) if n_cold else math.nan,
                "max_radius_err": round(max(_finite(col("radius_error")), default=math.nan), 5),
            }
        )
    return out


def _ints(text: str) -> tuple[int, ...]:
    vals = tuple(int(s) for s in text.split(","))
    if len(vals) != len(SCENARIOS) or min(vals) < 0:
        raise argparse.ArgumentTypeError(f"--cases takes {len(SCENARIOS)} counts >= 0 (Random5,A,B)")
    return vals


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (see the module docstring); returns the exit status."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=_ints, default=None, help="cases per scenario: R5,A,B (default 50,20,20)")
    ap.add_argument("--levels", type=float, nargs="+", default=None, help=f"levels (default {LEVELS})")
    ap.add_argument(
        "--sweeps",
        type=lambda s: _parse_list(s, list(SWEEPS), "sweep"),
        default=["combined"],
        help="as robustness.py",
    )
    ap.add_argument(
        "--policies",
        type=lambda s: _parse_list(s, POLICIES, "policy"),
        default=list(POLICIES),
        help="comma-separated: mpc,ncca,nc (default all)",
    )
    ap.add_argument("--seed", type=int, default=0, help="case i uses seed SEED + i (default 0)")
    ap.add_argument("--time-budget", type=float, default=TIME_BUDGET, help="planning s per episode (30)")
    ap.add_argument("--quick", action="store_true", help="2 cases each, levels 0 and 0.05")
    ap.add_argument("--resume", action="store_true", help="keep finished episodes of --out, run the rest")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--no-plot", action="store_true")
    args = ap.parse_args(argv)
    cases = args.cases or (QUICK_CASES if args.quick else CASES)
    levels = sorted(args.levels if args.levels is not None else (QUICK_LEVELS if args.quick else LEVELS))
    if any(not (math.isfinite(x) and x >= 0) for x in levels):
        ap.error("--levels must be finite and >= 0")
    if not args.time_budget > 0:
        ap.error("--time-budget must be > 0")
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "episodes.csv"
    code = code_version()
    old = resumed_rows(path, FIELDS, args.resume, ap.error)
    done = {_key(r["env"], r["policy"], r["case"], r): r for r in old if r["code"] == code}
    jobs: dict[tuple[str, ...], tuple[str, str, str, float, int]] = {}
    for level in levels:  # cheap levels first
        for sweep in args.sweeps:
            act = actuation(sweep, level)
            for env_id, n in zip(SCENARIOS, cases, strict=True):
                for case in range(n):
                    for policy in args.policies:
                        jobs.setdefault(_key(env_id, policy, case, act), (env_id, policy, sweep, level, case))
    todo = [k for k in jobs if k not in done]
    print(f"{len(jobs)} episodes ({len(jobs) - len(todo)} already in {path}), code {code}", file=sys.stderr)
    mode = "a" if args.resume and path.exists() else "w"
    with open(path, mode, newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(FIELDS))
        if mode == "w":
            writer.writeheader()
        for k in tqdm(todo, desc="episodes", unit="ep", disable=None):
            row = run_episode(*jobs[k], args.seed, args.time_budget, code)
            writer.writerow(row)
            f.flush()
            done[k] = {c: str(v) for c, v in row.items()}
    # The sweep label of a shared level-0 episode is that of its first sweep.
    rows = [{**done[k], "sweep": jobs[k][2]} for k in jobs]
    summary = summarise(rows)
    # robustness.py's table, CSV and figure, one block / column per scenario and sweep.
    panels = [
        {"sweep": f"{r['env']}, {r['sweep']}", **{k: v for k, v in r.items() if k not in ("env", "sweep")}}
        for r in summary
    ]
    print_summary(panels)
    write_summary(args.out / "summary.csv", panels)
    if not args.no_plot:
        plot(args.out / "robustness_mpc.png", panels, title="closed-loop control of imperfect robots")
    print(f"wrote {path}, {args.out / 'summary.csv'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
