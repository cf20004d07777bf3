"""Large swarms: NC and NC-CA from 5 to 254 robots at the paper's 5-robot density (docs/scale.md).

    python -m benchmarks.scale                                  # every size and method (hours)
    python -m benchmarks.scale --n 5,14,30 --methods nc,nc-scale --cases 5
    python -m benchmarks.scale --n 62 --methods ncca,ncca-scale --cases 5 --out results/scale

Case ``i`` of size ``n`` is ``gym.make("StressBot-Random<n>-v0").reset(seed=i)`` (n = 5 is the
paper's ``StressBot-Random5-v0``; the others are the large-swarm ids of family ``"scale"``: square
arena of side ``sqrt(80 n)``, r = 0.05, tolerance 0.1, the fewest groups of Table I).

Methods (``--methods``, comma separated; see :data:`METHODS`):

* ``nc``          NC's first solver (``solve_min_effort(..., scale=False)``): the baseline;
* ``nc-scale``    NC with :data:`stressbot_gym.planning.nc.NC_SCALE_OPTIONS`;
* ``ncca-paper``  NC-CA as the paper's Algorithm 1 (:data:`stressbot_gym.agents.ncca.NCCA_PAPER`);
* ``ncca``        NC-CA with its defaults;
* ``ncca-subgoal`` NC-CA with :data:`stressbot_gym.agents.ncca.NCCA_SUBGOAL` (sub-goals alone, the
  ``ncca-scale`` of the 2026-12-15 table);
* ``ncca-scale``  NC-CA with :data:`stressbot_gym.agents.ncca.NCCA_SCALE` (sub-goals, NC's clearance
  term with repairs, capped leading drives);
* ``--variant NAME:key=value,...`` adds an NC method with those options (ablations), e.g.
  ``--variant nc-nolp:adjoint=True,steps_per_robot=6``;
* ``--ncca-variant NAME:key=value,...`` adds an NC-CA method: ``ncca-scale`` with those
  :class:`~stressbot_gym.agents.ncca.NCCAPolicy` options changed, e.g. ``--ncca-variant
  ncca-c8:n_candidates=8``;
  ``nc.KEY=value`` changes one of its ``nc_options``, ``base='ncca-subgoal'`` starts from another
  NC-CA method.

Every NC plan and every NC-CA episode is re-checked by the independent replay checker
(:func:`stressbot_gym.verification.replay.replay`): ``success`` is the replay's goal test (every
robot within the tolerance), ``collisions`` the overlaps it finds along the continuous motion (NC
alone ignores collisions, so its plans usually have some; NC-CA's must have none).  ``travel`` is
divided by the straight-line bound ``sum_j |g_j - p_j|``; ``group_bound_ratio`` is the same for the
group-drive bound (:func:`stressbot_gym.planning.nc.group_drive_bound`), below which no
group-based plan can go.  ``time_s`` is planning time: the NC
call, or NC-CA's time inside ``predict``.

Outputs under ``--out`` (default ``results/scale``): ``scale_runs.csv`` (one row per case and
method, appended as it finishes: a re-run skips the rows already there, so the benchmark resumes
and can run in pieces), ``scale.csv`` and ``scale.md`` (medians per size and method, rewritten after
every row), ``scale.png`` (log-log time and travel ratio against n).  Run it under ``nice -n 10`` on
a shared machine; timings are wall-clock and the table quotes medians.
"""

from __future__ import annotations

import argparse
import ast
import functools
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmarks import harness

harness.pin_blas_threads()

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import stressbot_gym  # noqa: E402, F401  (registers the ids)
from stressbot_gym.verification.replay import replay  # noqa: E402

SIZES: tuple[int, ...] = (5, 14, 30, 62, 126, 254)
FIELDS = (
    "n",
    "method",
    "case",
    "success",
    "collisions",
    "travel",
    "lower_bound",
    "travel_ratio",
    "time_s",
    "steps",
    "nc_success",
    "first_collision",
    "nc_calls",
    "walk_steps",
    "note",
)


def env_id(n: int) -> str:
    """The registered id of size ``n`` (the paper's Random5 at n = 5)."""
    return f"StressBot-Random{n}-v0"


@dataclass(frozen=True)
class Method:
    """One planner of the table: ``kind`` "nc" (one open-loop plan) or "ncca" (a closed-loop episode)."""

    kind: str
    options: Callable[[], dict[str, Any]]
    description: str


def _nc_scale() -> dict[str, Any]:
    from stressbot_gym.planning.nc import NC_SCALE_OPTIONS

    return dict(NC_SCALE_OPTIONS)


def _ncca_paper() -> dict[str, Any]:
    from stressbot_gym.agents.ncca import NCCA_PAPER

    return NCCA_PAPER.changes()


def _ncca_scale() -> dict[str, Any]:
    from stressbot_gym.agents.ncca import NCCA_SCALE

    return NCCA_SCALE.changes()


def _ncca_subgoal() -> dict[str, Any]:
    from stressbot_gym.agents.ncca import NCCA_SUBGOAL

    return NCCA_SUBGOAL.changes()


METHODS: dict[str, Method] = {
    "nc": Method("nc", dict, "NC's first solver (scale=False): the baseline"),
    "nc-scale": Method("nc", _nc_scale, "NC with planning.nc.NC_SCALE_OPTIONS"),
    "ncca-paper": Method("ncca", _ncca_paper, "NC-CA, the paper's Algorithm 1"),
    "ncca": Method("ncca", dict, "NC-CA with its defaults"),
    "ncca-subgoal": Method(
        "ncca", _ncca_subgoal, "NC-CA with stressbot_gym.agents.ncca.NCCA_SUBGOAL (sub-goals only)"
    ),
    "ncca-scale": Method("ncca", _ncca_scale, "NC-CA with stressbot_gym.agents.ncca.NCCA_SCALE"),
}


REPLAY_SUBSTEP = 0.25
"""``max_substep`` of the replay [length units].  The replay certifies the continuous motion between
samples either way (Lipschitz bound, refined where it is not conclusive); finer samples only cost
time: on a 30-robot NC plan 0.01 took 25 s and 0.5 took 0.6 s, finding the same 820 overlaps."""


def _split_items(spec: str) -> list[str]:
    """``spec`` split at the commas outside brackets, so that tuple values keep theirs."""
    items, depth, start = [], 0, 0
    for i, ch in enumerate(spec):
        depth += ch in "([{"
        depth -= ch in ")]}"
        if ch == "," and depth == 0:
            items.append(spec[start:i])
            start = i + 1
    items.append(spec[start:])
    return items


def parse_variant(text: str, kind: str = "nc") -> tuple[str, Method]:
    """``"NAME:key=value,key=value"`` -> an extra method with those options.

    ``kind="nc"`` (``--variant``): ``solve_min_effort`` options.  ``kind="ncca"``
    (``--ncca-variant``): :class:`stressbot_gym.agents.ncca.NCCAPolicy` keywords over ``ncca-scale``'s
    (:data:`stressbot_gym.agents.ncca.NCCA_SCALE`), e.g. ``ncca-c8:n_candidates=8``; a key ``nc.NAME`` sets
    one of its ``nc_options`` (``ncca-w10:nc.clearance_weight=10.0``), and ``base=METHOD`` starts from
    another NC-CA method's options (``ncca-c8:base='ncca-subgoal',n_candidates=8``).  Values are
    Python literals read by :func:`ast.literal_eval` (numbers, booleans, strings, None), never
    evaluated as code.
    """
    flag = "--variant" if kind == "nc" else "--ncca-variant"
    name, sep, spec = text.partition(":")
    if not sep or not name or name in METHODS:
        raise SystemExit(f"scale.py: error: {flag} must be NAME:key=value,... with a new NAME, got {text!r}")
    options: dict[str, Any] = {}
    for item in filter(None, _split_items(spec)):
        key, eq, value = item.partition("=")
        try:
            options[key.strip()] = ast.literal_eval(value.strip())
        except (ValueError, SyntaxError):
            raise SystemExit(f"scale.py: error: {flag} value {item!r} is not key=<literal>") from None
        if not eq:
            raise SystemExit(f"scale.py: error: {flag} item {item!r} is not key=value")
    if kind == "nc":
        return name, Method("nc", lambda: dict(options), f"NC with {options}")
    from stressbot_gym.agents.ncca import NCCAOptions
    from stressbot_gym.planning.nc import NCOptions

    base_name = options.pop("base", "ncca-scale")
    if base_name not in METHODS or METHODS[base_name].kind != "ncca":
        ncca = [k for k, m in METHODS.items() if m.kind == "ncca"]
        raise SystemExit(f"scale.py: error: {flag} {name}: base must be one of {ncca}, got {base_name!r}")
    base_options = METHODS[base_name].options
    nc = {k[3:]: options.pop(k) for k in [k for k in options if k.startswith("nc.")]}
    known = set(NCCAOptions.field_names())
    unknown = sorted(set(options) - known) + sorted(
        f"nc.{k}" for k in set(nc) - set(NCOptions.__dataclass_fields__)
    )
    if unknown:
        raise SystemExit(f"scale.py: error: {flag} {name}: unknown NCCAPolicy option(s) {unknown}")

    def merged() -> dict[str, Any]:
        base = {**base_options(), **options}
        if nc:
            base["nc_options"] = {**dict(base.get("nc_options") or {}), **nc}
        return base

    return name, Method("ncca", merged, f"{base_name} with {options}" + (f", nc_options {nc}" if nc else ""))


def run_nc(
    n: int, case: int, options: dict[str, Any], time_limit: float | None, substep: float = REPLAY_SUBSTEP
) -> dict[str, Any]:
    """One NC plan for case ``case`` of size ``n``, replay-verified."""
    from stressbot_gym.planning.nc import solve_min_effort

    env = gym.make(env_id(n))
    _, info = env.reset(seed=case)
    sc = env.unwrapped.scenario
    s, h, g = info["positions"], info["headings"], info["goals"]
    # Every NC method starts from the solver's first defaults (scale=False), at every size:
    # ``nc`` is that baseline and the variants are options over it (nc-scale gives NC_SCALE_OPTIONS).
    opts = {"scale": False, **options}
    if time_limit is not None:
        opts.setdefault("time_limit", time_limit)
    res = solve_min_effort(
        s, h, g, sc.groups, u_max=sc.u_max, turning_radius=sc.turning_radius, seed=case, **opts
    )
    actions = list(zip(res.sequence.tolist(), res.u.tolist(), strict=True))
    check = replay(sc, s, h, g, actions, max_substep=substep)
    # How far NC-CA could follow this plan: the first step at which two robots overlap, as a
    # fraction of the plan (1: never).  It shrinks with n, and NC-CA re-plans at every such point.
    hits = [c.step for c in check.collisions if c.kind == "robot" and c.step >= 0]
    return {
        "first_collision": (min(hits) / len(res.u)) if hits else 1.0,
        "success": int(check.success and res.success),
        "collisions": len(check.collisions),
        "travel": check.travel,
        "time_s": res.solve_time,
        "steps": len(res.u),
        "nc_success": int(res.success),
        "note": f"{res.method}/{res.solver} seqs={res.n_sequences} viol={res.violation:.1e}",
    }


def run_ncca(
    n: int, case: int, options: dict[str, Any], time_budget: float | None, substep: float = REPLAY_SUBSTEP
) -> dict[str, Any]:
    """One NC-CA episode on case ``case`` of size ``n``, replay-verified."""
    from stressbot_gym.agents.ncca import NCCAPolicy
    from stressbot_gym.agents.recording import record_episode

    env = gym.make(env_id(n))
    opts = dict(options)
    if time_budget is not None:
        opts.setdefault("time_budget", time_budget)
    policy = NCCAPolicy(env, seed=case, **opts)
    rec = record_episode(env, policy, seed=case, policy_seed=case)
    check = replay(
        env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions, max_substep=substep
    )
    pinfo = rec.policy_info
    return {
        "success": int(check.success and not check.collisions),
        "collisions": len(check.collisions),
        "travel": check.travel,
        "time_s": float(pinfo.get("planning_time", rec.wall_time)),
        "steps": rec.n_steps,
        "nc_success": "",
        "first_collision": "",
        "nc_calls": pinfo.get("n_nc_calls", ""),
        "walk_steps": pinfo.get("n_random_walk_steps", ""),
        "note": f"status={pinfo.get('status')} walks={pinfo.get('n_walks')} "
        f"walk_steps={pinfo.get('n_random_walk_steps')} nc_calls={pinfo.get('n_nc_calls')}",
    }


def lower_bound(n: int, case: int) -> float:
    """Straight-line bound of case ``case``: every robot drives straight to its goal."""
    env = gym.make(env_id(n))
    _, info = env.reset(seed=case)
    return float(np.linalg.norm(info["goals"] - info["positions"], axis=1).sum())


@functools.cache
def group_bound_ratio(n: int, case: int) -> float:
    """:func:`~stressbot_gym.planning.nc.group_drive_bound` of the case over its straight-line bound.

    No group-based plan can travel less than the group-drive bound (each robot drives only with its
    groups), so this is the floor of ``travel_ratio`` for every method.
    """
    from stressbot_gym.planning.nc import group_drive_bound

    env = gym.make(env_id(n))
    _, info = env.reset(seed=case)
    d = np.linalg.norm(info["goals"] - info["positions"], axis=1)
    return group_drive_bound(env.unwrapped.scenario.groups, d)[0] / float(d.sum())


def summary_table(rows: list[dict[str, str]]) -> list[dict[str, Any]]:
    """Medians per (n, method): success rate, collisions, travel ratio and planning time."""
    groups: dict[tuple[int, str], list[dict[str, str]]] = {}
    for r in rows:
        groups.setdefault((int(r["n"]), r["method"]), []).append(r)
    order = list(METHODS)
    rank = {m: order.index(m) if m in order else len(order) for _, m in groups}
    table = []
    for (n, method), rs in sorted(groups.items(), key=lambda kv: (kv[0][0], rank[kv[0][1]], kv[0][1])):
        ok = [r for r in rs if r["success"] == "1"]
        table.append(
            {
                "n": n,
                "method": method,
                "cases": len(rs),
                "success_rate": len(ok) / len(rs),
                "collision_free": sum(r["collisions"] == "0" for r in rs) / len(rs),
                "median_travel_ratio": harness.median([float(r["travel_ratio"]) for r in ok]),
                "group_bound_ratio": harness.median([group_bound_ratio(n, int(r["case"])) for r in rs]),
                "median_time_s": harness.median([float(r["time_s"]) for r in rs]),
                "max_time_s": max(float(r["time_s"]) for r in rs),
                "median_steps": harness.median([float(r["steps"]) for r in rs]),
                "median_first_collision": harness.median(
                    [float(r["first_collision"]) for r in rs if r.get("first_collision")]
                ),
                "median_nc_calls": harness.median([float(r["nc_calls"]) for r in rs if r.get("nc_calls")]),
            }
        )
    return table


def cell(v: Any) -> str:
    """A table cell: 3 significant digits, whole numbers from 1000, ``-`` for NaN."""
    return harness.cell(v, digits=3, big=1000, nan="-")


def markdown(table: list[dict[str, Any]]) -> str:
    if not table:
        return ""
    return "\n".join(harness.markdown(table, fmt=cell)) + "\n"


def plot(table: list[dict[str, Any]], path: Path) -> None:
    plt = harness.pyplot()
    fig, (ax_t, ax_r) = plt.subplots(1, 2, figsize=(11, 4.5))
    for i, method in enumerate(dict.fromkeys(r["method"] for r in table)):
        rs = [r for r in table if r["method"] == method]
        if not rs:
            continue
        ns = [r["n"] for r in rs]
        # Past ten methods the colour cycle repeats: markers and dashes keep every line apart.
        style = {"marker": "os^Dv<>ph*"[i % 10], "ls": ("-", "--", ":")[(i // 10) % 3], "label": method}
        ax_t.plot(ns, [r["median_time_s"] for r in rs], **style)
        ax_r.plot(ns, [r["median_travel_ratio"] for r in rs], **style)
    for ax, ylabel in ((ax_t, "median planning time [s]"), (ax_r, "median travel / straight-line bound")):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("robots n")
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
    fig.suptitle("NC and NC-CA at the 5-robot density (r = 0.05): solved cases only for travel")
    fig.tight_layout()
    harness.save_figure(fig, path, dpi=120)


def write_outputs(out: Path, rows: list[dict[str, str]], plots: bool = True) -> list[dict[str, Any]]:
    table = summary_table(rows)
    if not table:
        return table
    harness.write_csv(out / "scale.csv", table)
    harness.write_text(out / "scale.md", markdown(table))
    if plots:
        plot(table, out / "scale.png")
    return table


# ---------------------------------------------------------------------------------- main
def _ints(text: str, name: str) -> list[int]:
    try:
        return [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise SystemExit(
            f"scale.py: error: --{name} must be comma-separated integers, got {text!r}"
        ) from None


def build_parser() -> argparse.ArgumentParser:
    p = harness.parser(__doc__)
    p.add_argument(
        "--n", default=",".join(map(str, SIZES)), help="swarm sizes, from " + ",".join(map(str, SIZES))
    )
    p.add_argument("--methods", default=",".join(METHODS), help="comma separated, from " + ",".join(METHODS))
    p.add_argument("--cases", type=int, default=5, help="cases per size (reset seeds 0 .. cases-1)")
    p.add_argument("--first-case", type=int, default=0, help="first reset seed")
    p.add_argument("--nc-time-limit", type=float, default=900.0, help="time_limit of every NC solve [s]")
    p.add_argument("--ncca-budget", type=float, default=None, help="NC-CA time_budget [s] (default its own)")
    p.add_argument("--replay-substep", type=float, default=REPLAY_SUBSTEP, help="replay max_substep")
    p.add_argument(
        "--variant",
        action="append",
        default=[],
        help="extra NC method NAME:key=value,... (solve_min_effort options), e.g. nc-k8:adjoint=True",
    )
    p.add_argument(
        "--ncca-variant",
        action="append",
        default=[],
        help="extra NC-CA method NAME:key=value,... (NCCAPolicy options over ncca-scale's), "
        "e.g. ncca-c8:n_candidates=8",
    )
    p.add_argument("--out", default="results/scale", help="output folder (resumes what is there)")
    p.add_argument("--no-plots", action="store_true", help="skip scale.png")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    known = dict(METHODS)
    known.update(parse_variant(text) for text in args.variant)
    known.update(parse_variant(text, "ncca") for text in args.ncca_variant)
    ns = _ints(args.n, "n")
    bad = [n for n in ns if n not in SIZES]
    methods = [m for m in args.methods.split(",") if m]
    unknown = [m for m in methods if m not in known]
    if bad or unknown or args.cases < 1:
        what = f"sizes {bad} (choose from {list(SIZES)})" if bad else ""
        what += f" methods {unknown} (choose from {list(known)})" if unknown else ""
        what += " --cases must be >= 1" if args.cases < 1 else ""
        raise SystemExit(f"scale.py: error: unknown{what}")
    out = harness.out_dir(args.out)
    runs = out / "scale_runs.csv"
    log = harness.ResultRows(runs, lambda r: (r["n"], r["method"], r["case"]), FIELDS)
    cases = range(args.first_case, args.first_case + args.cases)
    todo = [(n, m, i) for n in ns for m in methods for i in cases if (str(n), m, str(i)) not in log]
    print(f"{len(log)} rows in {runs}; {len(todo)} to run ({os.getloadavg()[0]:.1f} load)")
    for n, name, i in harness.progress(todo, desc="scale", disable=args.no_progress):
        method = known[name]
        t0 = time.perf_counter()
        if method.kind == "nc":
            row = run_nc(n, i, method.options(), args.nc_time_limit, args.replay_substep)
        else:
            row = run_ncca(n, i, method.options(), args.ncca_budget, args.replay_substep)
        lb = lower_bound(n, i)
        row.update(n=n, method=name, case=i, lower_bound=lb, travel_ratio=row["travel"] / lb)
        row["note"] += f" wall={time.perf_counter() - t0:.1f}s load={os.getloadavg()[0]:.1f}"
        log.add(row)
        write_outputs(out, log.rows, plots=False)
    table = write_outputs(out, log.rows, plots=not args.no_plots)
    print(markdown(table))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
