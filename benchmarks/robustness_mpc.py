"""Closed-loop control of imperfect robots: every policy on three scenarios under robot imperfections.

    .venv/bin/python -m benchmarks.robustness_mpc               # 50 Random5 + 20 ObstaclesA + 20 ObstaclesB
    .venv/bin/python -m benchmarks.robustness_mpc --quick       # 2 cases each, levels 0 and 0.05
    .venv/bin/python -m benchmarks.robustness_mpc --cases 10,5,5 --levels 0.05 0.25 --policies mpc
    .venv/bin/python -m benchmarks.robustness_mpc --sweeps misfire,drive,turn,radius --cases 10,5,5
    .venv/bin/python -m benchmarks.robustness_mpc --policies models --model
    Random5=stressbot_gym/models/ppo_X.zip
    .venv/bin/python -m benchmarks.robustness_mpc --resume      # finish an interrupted run
    .venv/bin/python -m benchmarks.robustness_mpc --resume --time-limit 0   # only the table and figure

The extended robustness sweep of issue 13; :mod:`benchmarks.robustness` is its one-scenario
predecessor (open-loop NC on ``collision="pass"``) and owns what both share: the imperfection levels
(its ``BASE`` scaled by the level, :func:`benchmarks.robustness.actuation`; ``--sweeps`` picks the
combined sweep or one source at a time), the episode core (:func:`benchmarks.robustness.play_case`,
which plays through the one episode loop :func:`stressbot_gym.evaluation.runner.run_episode`), the
table, the CSV and the figure.  Case ``i`` of a scenario is ``env.reset(seed=seed0 + i)`` with the
policy reset to the same seed, so every policy and level faces the same layouts (``--seed``,
default 0).

Policies (``--policies``) are the registry's names (``stressbot_gym/agents/registry.py``): ``mpc``
(:class:`stressbot_gym.agents.mpc.MPCPolicy`), ``ncca`` and ``nc`` (re-planning minimum effort), all on the
scenario's default ``collision="stop"``, each with ``time_budget = --time-budget`` seconds of
planning (default 30; NC-CA's own default is 120); and ``models``: the learned models that apply to
a scenario, i.e. the shipped ``stressbot_gym/models/<algo>_<id>.zip`` whose id (native or adapter, e.g.
``StressBot-Random5-EgoSafe-v0``) belongs to it, plus any ``--model SCENARIO=PATH``.  None is
shipped for these scenarios yet; the run says so and goes on.

Per episode (``episodes.csv``, one row as each finishes; ``--resume`` keeps the rows recorded with the
same ``agents/`` and ``stressbot_gym/`` sources and runs the rest): success (every robot within the
goal tolerance at the end), final largest robot-goal distance, collisions (the contact events the env
counts while sweeping the realised, noisy drives of every step), travel, steps, planning time, and
for ``mpc`` the cost of its warm re-plans against its cold NC solves and the final radius-estimate
error.  Episodes run the most informative cells first (:func:`priority`), so a run cut short by
``--time-limit`` or Ctrl-C has them; ``summary.csv``, the printed table and ``robustness_mpc.png``
(success and median final error against the level, one column per scenario and sweep) aggregate
what has run, per scenario, sweep, level and policy, with ``travel_vs_ncca`` (a policy's travel over
NC-CA's on the cases both ran at that level).
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from benchmarks import harness

harness.pin_blas_threads()

import numpy as np  # noqa: E402

from benchmarks.robustness import (  # noqa: E402
    NOISE_FIELDS,
    SWEEPS,
    _parse_list,
    actuation,
    code_version,
    play_case,
    plot,
    print_summary,
)
from stressbot_gym.agents.registry import MODELS_DIR, is_model_path, label  # noqa: E402
from stressbot_gym.registration import native_id  # noqa: E402
from stressbot_gym.sim.uncertainty import Actuation  # noqa: E402

SCENARIOS = ("StressBot-Random5-v0", "StressBot-ObstaclesA-v0", "StressBot-ObstaclesB-v0")
CASES = (50, 20, 20)
QUICK_CASES = (2, 2, 2)
LEVELS = (0.0, 0.01, 0.05, 0.25, 1.0)
QUICK_LEVELS = (0.0, 0.05)
POLICIES = ("mpc", "ncca", "nc", "models")
TIME_BUDGET = 30.0
OUT = Path("results/robustness_mpc")
MODELS = MODELS_DIR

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


def shipped_models(env_id: str, models_dir: Path = MODELS) -> list[Path]:
    """The model files ``<algo>_<id>.zip`` in ``models_dir`` whose id (native or adapter) is ``env_id``."""
    if not models_dir.is_dir():
        return []
    found = []
    for path in sorted(models_dir.glob("*.zip")):
        i = path.stem.find("_StressBot-")
        if i > 0 and native_id(path.stem[i + 1 :]) == env_id:
            found.append(path)
    return found


def parse_model(text: str) -> tuple[str, Path]:
    """``SCENARIO=PATH`` of ``--model`` (``Random5=...`` or ``StressBot-Random5-v0=...``)."""
    name, sep, path = text.partition("=")
    env_id = name if name.startswith("StressBot-") else f"StressBot-{name}-v0"
    if not sep or env_id not in SCENARIOS or not path:
        raise argparse.ArgumentTypeError(
            f"--model takes SCENARIO=PATH with SCENARIO one of {', '.join(SCENARIOS)}, got {text!r}"
        )
    if not Path(path).is_file():
        raise argparse.ArgumentTypeError(f"--model: model file {path!r} does not exist")
    return env_id, Path(path)


def policy_specs(
    policies: Sequence[str], extra: Sequence[tuple[str, Path]] = (), models_dir: Path = MODELS
) -> dict[str, list[tuple[str, str]]]:
    """Per scenario, the ``(column label, registry spec)`` pairs to run.

    ``"models"`` in ``policies`` stands for the learned models that apply to the scenario: the
    shipped ones (:func:`shipped_models`) and those given as ``extra`` ``(scenario, path)`` pairs.
    """
    out: dict[str, list[tuple[str, str]]] = {}
    for env_id in SCENARIOS:
        specs = [(p, p) for p in policies if p != "models"]
        if "models" in policies:
            paths = [*shipped_models(env_id, models_dir), *(p for e, p in extra if e == env_id)]
            specs += [(label(str(p)), str(p)) for p in dict.fromkeys(paths)]
        out[env_id] = specs
    return out


def priority(env_id: str, policy: str, level: float) -> int:
    """Run order of a cell, most informative first (an interrupted sweep has the cells that matter).

    0: ``mpc`` at levels 0.05 and 0.25 on Random5 and ObstaclesA (the issue's targets); 1: level 0
    (the equivalence of ``mpc`` and NC-CA, and the exact baselines); 2: the rest of ``mpc``; 3: the
    learned models; 4: NC-CA and ``nc`` under noise, which mostly run out of their budget.
    """
    if policy == "mpc" and level in (0.05, 0.25) and env_id in SCENARIOS[:2]:
        return 0
    if level == 0.0:
        return 1
    if policy == "mpc":
        return 2
    return 4 if policy in ("ncca", "nc") else 3


def episode_row(
    env_id: str,
    policy: str,
    sweep: str,
    level: float,
    case: int,
    seed0: int,
    budget: float,
    code: str,
    spec: str | None = None,
) -> dict[str, Any]:
    """Play one episode (:func:`benchmarks.robustness.play_case`) and return its :data:`FIELDS` row.

    ``policy`` is the column label and ``spec`` what :func:`stressbot_gym.agents.registry.make_policy` builds
    (default: the label); scripted policies get ``time_budget = budget``, model files run as given.
    """
    from stressbot_gym.agents.registry import make_policy

    spec = spec or policy
    act = actuation(sweep, level)
    options = {} if is_model_path(spec) else {"time_budget": budget}
    seed = seed0 + case
    out = play_case(
        env_id,
        {f: getattr(act, f) for f in NOISE_FIELDS},
        lambda env, seed: make_policy(spec, env, seed=seed, **options),
        seed,
    )
    pinfo, true_r = out["info"], out["true_turning_radius"]
    est = pinfo.get("radius_estimates")
    ok = est is not None and true_r is not None
    row = {
        "env": env_id,
        "policy": policy,
        "sweep": sweep,
        "level": level,
        "case": case,
        "seed": seed,
        **{f: getattr(act, f) for f in NOISE_FIELDS},
        "warm_time": round(float(pinfo.get("warm_time", math.nan)), 4),
        "n_warm_replans": int(pinfo.get("n_warm_replans", 0)),
        "radius_error": float(np.abs(np.asarray(est) / true_r - 1.0).max()) if ok else math.nan,
        "code": code,
    }
    return {f: row[f] if f in row else out[f] for f in FIELDS}


def summary_rows(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per scenario, sweep, level and policy (in the order first seen)."""
    groups: dict[tuple[str, str, float, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["env"], r["sweep"], float(r["level"]), r["policy"]), []).append(r)
    out = []
    for (env_id, sweep, level, policy), eps in sorted(groups.items(), key=lambda kv: kv[0][:3]):
        # NC-CA's travel on the same cases: the level-0 target is "travel within 10 % of NC-CA's".
        base = {e["case"]: float(e["travel"]) for e in groups.get((env_id, sweep, level, "ncca"), [])}
        common = [e for e in eps if e["case"] in base]
        ratio = (
            sum(float(e["travel"]) for e in common) / sum(base[e["case"]] for e in common)
            if common and sum(base[e["case"]] for e in common) > 0
            else math.nan
        )

        def col(name: str, eps: list[dict[str, Any]] = eps) -> list[float]:
            return [float(e[name]) for e in eps]

        warm, n_warm = sum(harness.finite(col("warm_time"))), sum(col("n_warm_replans"))
        cold, n_cold = sum(harness.finite(col("nc_time"))), sum(col("n_nc_calls"))
        out.append(
            {
                "env": env_id.removeprefix("StressBot-").removesuffix("-v0"),
                "sweep": sweep,
                "level": level,
                "policy": policy,
                "episodes": len(eps),
                "success_rate": round(harness.mean(col("success"), finite=True), 3),
                "mean_error": round(harness.mean(col("final_error"), finite=True), 4),
                "median_error": round(harness.median(col("final_error"), finite=True), 4),
                "collisions_per_ep": round(harness.mean(col("collisions"), finite=True), 3),
                "median_travel": round(harness.median(col("travel"), finite=True), 1),
                "travel_vs_ncca": round(ratio, 3),
                "timeouts": int(sum(col("timed_out"))),
                "median_plan_s": round(harness.median(col("planning_time"), finite=True), 2),
                "warm_ms": round(1e3 * warm / n_warm, 2) if n_warm else math.nan,
                "cold_ms": round(1e3 * cold / n_cold, 1) if n_cold else math.nan,
                "max_radius_err": round(max(harness.finite(col("radius_error")), default=math.nan), 5),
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
    ap = harness.parser(__doc__, out=OUT, quick="2 cases each, levels 0 and 0.05")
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
        help="comma-separated: mpc,ncca,nc,models (default all; models: the learned ones that apply)",
    )
    ap.add_argument(
        "--model",
        type=parse_model,
        action="append",
        default=[],
        metavar="SCENARIO=PATH",
        help="a learned model for a scenario beside the shipped ones (repeatable; with --policies models)",
    )
    ap.add_argument("--models-dir", type=Path, default=MODELS, help="where shipped models are found")
    ap.add_argument("--seed", type=int, default=0, help="case i uses seed SEED + i (default 0)")
    ap.add_argument("--time-budget", type=float, default=TIME_BUDGET, help="planning s per episode (30)")
    ap.add_argument(
        "--time-limit",
        type=float,
        default=None,
        metavar="MIN",
        help="start no episode after MIN minutes (the rest is left to --resume; 0: only summarise)",
    )
    ap.add_argument("--resume", action="store_true", help="keep finished episodes of --out, run the rest")
    ap.add_argument("--no-plot", action="store_true")
    args = ap.parse_args(argv)
    cases = args.cases or (QUICK_CASES if args.quick else CASES)
    levels = sorted(args.levels if args.levels is not None else (QUICK_LEVELS if args.quick else LEVELS))
    if any(not (math.isfinite(x) and x >= 0) for x in levels):
        ap.error("--levels must be finite and >= 0")
    if not args.time_budget > 0:
        ap.error("--time-budget must be > 0")
    if args.time_limit is not None and not args.time_limit >= 0:
        ap.error("--time-limit must be >= 0")
    t_start = time.monotonic()
    path = harness.out_dir(args.out) / "episodes.csv"
    code = code_version()
    try:
        log = harness.ResultRows(
            path, lambda r: _key(r["env"], r["policy"], r["seed"], r), FIELDS, args.resume,
            lambda r: r["code"] == code,
        )  # fmt: skip
    except ValueError as e:
        ap.error(str(e))
    specs = policy_specs(args.policies, args.model, args.models_dir)
    if "models" in args.policies:
        for env_id in SCENARIOS:
            if not any(is_model_path(spec) for _, spec in specs[env_id]):
                harness.say(f"no learned model applies to {env_id} (none in {args.models_dir})")
    jobs: dict[tuple[str, ...], tuple[str, str, str, float, int, str]] = {}
    for level in levels:
        for sweep in args.sweeps:
            act = actuation(sweep, level)
            for env_id, n in zip(SCENARIOS, cases, strict=True):
                for case in range(n):
                    for name, spec in specs[env_id]:
                        key = _key(env_id, name, args.seed + case, act)
                        jobs.setdefault(key, (env_id, name, sweep, level, case, spec))
    # Most informative cells first (stable: within a rank, by level, scenario, case).
    order = sorted(jobs, key=lambda k: priority(jobs[k][0], jobs[k][1], jobs[k][3]))
    todo = [k for k in order if k not in log]
    harness.say(f"{len(jobs)} episodes ({len(jobs) - len(todo)} already in {path}), code {code}")
    left = 0
    for n_run, k in enumerate(harness.progress(todo, desc="episodes", unit="ep")):
        if args.time_limit is not None and time.monotonic() - t_start >= 60.0 * args.time_limit:
            left = len(todo) - n_run
            break
        env_id, name, sweep, level, case, spec = jobs[k]
        log.add(episode_row(env_id, name, sweep, level, case, args.seed, args.time_budget, code, spec))
    if left:
        harness.say(f"--time-limit reached: {left} episodes left for --resume")
    # The sweep label of a shared level-0 episode is that of its first sweep.
    rows = [{**log.done[k], "sweep": jobs[k][2]} for k in jobs if k in log]
    summary = summary_rows(rows)
    # robustness.py's table, CSV and figure, one block / column per scenario and sweep.
    panels = [
        {"sweep": f"{r['env']}, {r['sweep']}", **{k: v for k, v in r.items() if k not in ("env", "sweep")}}
        for r in summary
    ]
    print_summary(panels)
    harness.write_csv(args.out / "summary.csv", panels)
    if not args.no_plot:
        plot(args.out / "robustness_mpc.png", panels, title="closed-loop control of imperfect robots")
    harness.say(f"wrote {path}, {args.out / 'summary.csv'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
