"""Reproduce the paper's numerical-control results (Sec. V-A, Fig. 1, Fig. 2, Table II) and scale NC up.

    .venv/bin/python -m benchmarks.nc_paper                  # everything (about 35 minutes on 2 cores)
    .venv/bin/python -m benchmarks.nc_paper --quick          # smoke run (about 3 minutes)
    .venv/bin/python -m benchmarks.nc_paper --sections paper,table2 --out /tmp/nc
    .venv/bin/python -m benchmarks.nc_paper --sections table2,scale --backend ray   # solves as Ray tasks

Sections (``--sections``, comma separated, default all):

* ``paper``   Sec. V-A: 6 robots, 3 groups, k = 40 and 60, 20 seeded random sequences each.
* ``fig2a``   Fig. 2a: k = 20 .. 100, 20 sequences each: mean travel and mean solve time.
* ``table2``  Table II, min-effort column: 200 seeded random 5-robot cases in [0, 20]^2.
* ``scale``   n = 14, 30, 62, 126 (m = 4 .. 7) at the 5-robot density, r = 1 and r = 0.05.
* ``solvers`` the solver comparison behind the default (SLSQP / ALM / trust-constr / IPOPT).
* ``baseline`` plain SLSQP / trust-constr on u from random starts (no relaxation): why the lattice.
* ``figures`` Fig. 1 (trajectories and inputs, k = 40 and 60), Fig. 2b-2d (controllability) as PNG.

Every table is printed beside the paper's figure and saved as CSV under ``--out`` (default
``results/nc``).  Raw per-solve rows are appended to ``*_runs.csv`` as they finish and the summary
CSVs are rewritten after every configuration, so an interrupted run keeps what it finished.

BLAS threads are pinned to 1 (``--threads`` to change) before numpy loads: the problems are small
and, on a shared 2-core machine, OpenBLAS threads spinning against other processes made solves up
to 10x slower.  Timings are wall-clock and noisy; medians are quoted where the paper allows.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import pathlib
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from benchmarks import harness

harness.pin_blas_threads("--threads")

import numpy as np  # noqa: E402

from stressbot_gym.evaluation.backends import Backend  # noqa: E402
from stressbot_gym.planning.nc import NCResult, random_sequence, solve_min_effort  # noqa: E402
from stressbot_gym.render.scene import draw_trails  # noqa: E402
from stressbot_gym.sim.constants import FOOTPRINT_RADIUS, TURNING_RADIUS, U_MAX  # noqa: E402
from stressbot_gym.sim.groups import group_matrix  # noqa: E402
from stressbot_gym.types import FloatArray  # noqa: E402

PAPER_STARTS = np.array([[0.0, float(j)] for j in range(6)])
PAPER_GOALS = np.array([[7, 4], [7, 17], [7, 13], [7, 12], [7, 7], [7, 15]], dtype=float)
PAPER_TRAVEL = {40: 133.34, 60: 142.79}
TABLE2_PAPER = {"travel": 154.1513, "time_s": 9.7456}
IN_PROCESS = harness.in_process()


# ---------------------------------------------------------------------------------- cases
def sample_random_case(
    rng: np.random.Generator, n: int = 5, side: float = 20.0, radius: float = FOOTPRINT_RADIUS
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A Random5-style case: starts and goals in ``[0, side]^2`` (discs of ``radius`` not overlapping
    among starts, nor among goals), headings uniform in ``[0, 2 pi)``.

    NOTE: this mirrors the RANDOM5 description of issue #3.  ``stressbot_gym.scenarios`` now has
    ``RANDOM5``; to use it instead, ``build_scenario(ScenarioConfig(**RANDOM5)).sample(rng)`` (its
    default ``sample_clearance = 0.2`` keeps 0.2 more space between discs than this sampler).
    """

    def points() -> FloatArray:
        pts: list[FloatArray] = []
        while len(pts) < n:
            p = rng.uniform(0.0, side, 2)
            if all(np.hypot(*(p - q)) >= 2 * radius for q in pts):
                pts.append(p)
        return np.array(pts)

    starts = points()
    goals = points()
    headings = rng.uniform(0.0, 2 * np.pi, n)
    return starts, headings, goals


def density_side(n: int) -> float:
    """Arena side that keeps the paper's 5 robots per 20 x 20 density."""
    return 20.0 * float(np.sqrt(n / 5.0))


# ---------------------------------------------------------------------------------- output
def run_log(path: pathlib.Path, fields: Sequence[str]) -> harness.ResultRows:
    """A fresh CSV of raw per-solve rows, one appended as each solve finishes."""
    return harness.ResultRows(path, lambda r: tuple(r.values()), fields, resume=False)


def write_table(path: pathlib.Path, rows: list[dict[str, Any]]) -> None:
    if rows:
        harness.write_csv(path, rows)


def print_table(title: str, rows: list[dict[str, Any]]) -> None:
    print(f"\n== {title}")
    if not rows:
        print("(no rows)")
        return
    print("\n".join(harness.text_table(rows, fmt=lambda v: harness.cell(v, big=1e4))))


def result_row(res: NCResult, **extra: Any) -> dict[str, Any]:
    return {
        **extra,
        "success": int(res.success),
        "travel": res.travel,
        "violation": res.violation,
        "time_s": res.solve_time,
        "attempts": res.n_attempts,
        "sequences": res.n_sequences,
        "method": res.method,
        "solver": res.solver,
    }


# ---------------------------------------------------------------------------------- sections
def solve_paper(k: int, i: int, **options: Any) -> NCResult:
    """Sequence i of length k for the paper scenario: seeded by (k, i), solved with seed i."""
    seq = random_sequence(3, k, np.random.default_rng([k, i]))
    return solve_min_effort(
        PAPER_STARTS, np.zeros(6), PAPER_GOALS, group_matrix(6), sequence=seq, seed=i, **options
    )


def _keyed(
    key: Any, fn: Callable[..., NCResult], args: Sequence[Any], options: dict[str, Any]
) -> tuple[Any, NCResult]:
    """``(key, fn(*args, **options))``: a solve that says which one it was (results come in any order)."""
    return key, fn(*args, **options)


def solve_each(
    backend: Backend,
    tasks: Sequence[tuple[Any, Callable[..., NCResult], Sequence[Any], dict[str, Any]]],
    desc: str,
) -> Iterator[tuple[Any, NCResult]]:
    """``(key, fn(*args, **options))`` of every ``(key, fn, args, options)`` task as it finishes.

    The one place this benchmark's sweeps solve: in this process, in ``--workers`` processes or as
    Ray tasks (``--backend ray``), with a progress bar; each section puts the results back in order.
    """
    yield from harness.run_tasks(backend, _keyed, tasks, desc, leave=False)


def section_paper(
    out: pathlib.Path, n_seq: int, store: dict[str, Any], backend: Backend = IN_PROCESS
) -> list[dict[str, Any]]:
    log = run_log(out / "paper_runs.csv", ["k", "seq", *result_row_fields()])
    table: list[dict[str, Any]] = []
    for k in (40, 60):
        runs: list[Any] = [None] * n_seq
        tasks = [(i, solve_paper, (k, i), {}) for i in range(n_seq)]
        for i, res in solve_each(backend, tasks, f"Sec. V-A k={k}"):
            runs[i] = res
            log.add(result_row(res, k=k, seq=i))
        ok = [r for r in runs if r.success]
        best = min(ok, key=lambda r: r.travel) if ok else None
        store[f"paper_best_{k}"] = best
        table.append(
            {
                "k": k,
                "sequences": n_seq,
                "solved": len(ok),
                "min_travel": best.travel if best else float("nan"),
                "median_travel": harness.median(r.travel for r in ok),
                "paper_travel": PAPER_TRAVEL[k],
                "median_time_s": harness.median(r.solve_time for r in ok),
                "max_time_s": max((r.solve_time for r in ok), default=float("nan")),
                "max_violation": max((r.violation for r in ok), default=float("nan")),
                "paper_time": "seconds",
            }
        )
        write_table(out / "paper.csv", table)
    print_table("Sec. V-A paper scenario (6 robots, r = 0.05, u_max = 3.5) vs paper", table)
    return table


def result_row_fields() -> list[str]:
    return ["success", "travel", "violation", "time_s", "attempts", "sequences", "method", "solver"]


def section_fig2a(
    out: pathlib.Path, ks: Sequence[int], n_seq: int, backend: Backend = IN_PROCESS
) -> list[dict[str, Any]]:
    log = run_log(out / "fig2a_runs.csv", ["k", "seq", *result_row_fields()])
    table: list[dict[str, Any]] = []
    for k in ks:
        runs: list[Any] = [None] * n_seq
        for i, res in solve_each(
            backend, [(i, solve_paper, (k, i), {}) for i in range(n_seq)], f"Fig. 2a k={k}"
        ):
            runs[i] = res
            log.add(result_row(res, k=k, seq=i))
        ok = [r for r in runs if r.success]
        table.append(
            {
                "k": k,
                "solved": f"{len(ok)}/{n_seq}",
                "mean_travel": harness.mean(r.travel for r in ok),
                "min_travel": min((r.travel for r in ok), default=float("nan")),
                "mean_time_s": harness.mean(r.solve_time for r in runs),
                "median_time_s": harness.median(r.solve_time for r in runs),
            }
        )
        write_table(out / "fig2a.csv", table)
    print_table(
        "Fig. 2a: travel and time vs k (paper: travel grows little with k, time drops markedly)", table
    )
    _plot_fig2a(out, table)
    return table


def section_table2(
    out: pathlib.Path, n_cases: int, seed: int, n_sequences: int, backend: Backend = IN_PROCESS
) -> list[dict[str, Any]]:
    log = run_log(out / "table2_runs.csv", ["case", *result_row_fields(), "lower_bound"])
    rng = np.random.default_rng(seed)
    cases = [sample_random_case(rng) for _ in range(n_cases)]
    runs: list[Any] = [None] * n_cases
    G = group_matrix(5)
    options = {"n_steps": 40, "n_sequences": n_sequences}
    tasks = [(i, solve_min_effort, (s, h, g, G), {**options, "seed": i}) for i, (s, h, g) in enumerate(cases)]
    for i, res in solve_each(backend, tasks, "Table II"):
        s, _, g = cases[i]
        runs[i] = res
        log.add(result_row(res, case=i, lower_bound=float(np.linalg.norm(g - s, axis=1).sum())))
    ok = [r for r in runs if r.success]
    table = [
        {
            "method": f"min effort (ours, k=40, {n_sequences} seq.)",
            "cases": n_cases,
            "success_rate": len(ok) / n_cases,
            "mean_travel": harness.mean(r.travel for r in ok),
            "mean_time_s": harness.mean(r.solve_time for r in runs),
            "median_time_s": harness.median(r.solve_time for r in runs),
            "time_out_rate": 1.0 - len(ok) / n_cases,
        },
        {
            "method": "min effort (paper, fmincon)",
            "cases": 200,
            "success_rate": 1.0,
            "mean_travel": TABLE2_PAPER["travel"],
            "mean_time_s": TABLE2_PAPER["time_s"],
            "median_time_s": float("nan"),
            "time_out_rate": 0.0,
        },
    ]
    write_table(out / "table2.csv", table)
    print_table("Table II, minimum-effort column (5 robots, 3 groups, [0,20]^2, r = 0.05)", table)
    return table


def section_scale(
    out: pathlib.Path,
    ns: Sequence[int],
    radii: Sequence[float],
    cases_for: Callable[[int], int],
    seed: int,
    time_limit: float | None,
    backend: Backend = IN_PROCESS,
) -> list[dict[str, Any]]:
    log = run_log(out / "scale_runs.csv", ["n", "m", "r", "k", "case", *result_row_fields(), "lower_bound"])
    table: list[dict[str, Any]] = []
    goals_s = {(30, 1.0): 3.0, (62, 1.0): 15.0}
    for r in radii:
        for n in ns:
            G = group_matrix(n)
            rng = np.random.default_rng([seed, n])
            n_cases = cases_for(n)
            cases = [sample_random_case(rng, n, density_side(n)) for _ in range(n_cases)]
            # scale=False: this table is of the solver's defaults before issue 30 at every size (from
            # SCALE_FROM_N robots on it would take NC_SCALE_OPTIONS by itself).
            opts: dict[str, Any] = {"scale": False}
            if time_limit is not None:
                opts["time_limit"] = time_limit
            tasks = [
                (i, solve_min_effort, (s, h, g, G), {"turning_radius": r, "seed": i, **opts})
                for i, (s, h, g) in enumerate(cases)
            ]
            runs: list[Any] = [None] * n_cases
            for i, res in solve_each(backend, tasks, f"scale n={n} r={r}"):
                s, _, g = cases[i]
                runs[i] = res
                lb = float(np.linalg.norm(g - s, axis=1).sum())
                log.add(result_row(res, n=n, m=G.shape[0], r=r, k=len(res.u), case=i, lower_bound=lb))
            ok = [x for x in runs if x.success]
            goal = goals_s.get((n, r))
            med_t = harness.median(x.solve_time for x in runs)
            table.append(
                {
                    "n": n,
                    "m": G.shape[0],
                    "r": r,
                    "k": len(runs[0].u),
                    "cases": n_cases,
                    "success_rate": len(ok) / n_cases,
                    "median_time_s": med_t,
                    "max_time_s": max(x.solve_time for x in runs),
                    "median_travel": harness.median(x.travel for x in ok),
                    "method": runs[0].method,
                    "solver": runs[0].solver,
                    "goal": "" if goal is None else f"<= {goal:g} s, >= 90%",
                    "goal_met": ""
                    if goal is None
                    else ("yes" if med_t <= goal and len(ok) >= 0.9 * n_cases else "no"),
                }
            )
            write_table(out / "scale.csv", table)
    print_table("Scale: seeded random cases at the 5-robot density (k = 8n)", table)
    return table


def section_solvers(out: pathlib.Path, quick: bool, seed: int) -> list[dict[str, Any]]:
    """Same problems, same seeds, every effort solver: success, travel, time."""
    solvers = ["slsqp", "alm", "trust-constr"]
    if importlib.util.find_spec("casadi") is not None:
        solvers.append("ipopt")
    n_paper = 5 if quick else 20
    n_rand = 10 if quick else 50
    log = run_log(out / "solvers_runs.csv", ["problem", "solver_choice", "case", *result_row_fields()])
    table: list[dict[str, Any]] = []
    rng = np.random.default_rng(seed)
    rand5 = [sample_random_case(rng) for _ in range(n_rand)]
    rng14 = np.random.default_rng([seed, 14])
    scale14 = [sample_random_case(rng14, 14, density_side(14)) for _ in range(2 if quick else 5)]
    problems: list[tuple[str, Callable[[str, int], NCResult], int]] = [
        ("paper k=40 r=0.05", lambda sv, i: solve_paper(40, i, solver=sv), n_paper),
        (
            "random5 r=0.05",
            lambda sv, i: solve_min_effort(*rand5[i], group_matrix(5), n_steps=40, seed=i, solver=sv),
            n_rand,
        ),
        (
            "random5 r=1",
            lambda sv, i: solve_min_effort(
                *rand5[i], group_matrix(5), n_steps=40, seed=i, solver=sv, turning_radius=1.0
            ),
            n_rand,
        ),
        (
            "n=14 r=0.05",
            lambda sv, i: solve_min_effort(*scale14[i], group_matrix(14), seed=i, solver=sv),
            len(scale14),
        ),
        (
            "n=14 r=1",
            lambda sv, i: solve_min_effort(
                *scale14[i], group_matrix(14), seed=i, solver=sv, turning_radius=1.0
            ),
            len(scale14),
        ),
    ]
    for name, fn, count in problems:
        for sv in solvers:
            runs = []
            for i in harness.progress(range(count), desc=f"{name} {sv}", leave=False):
                res = fn(sv, i)
                runs.append(res)
                log.add(result_row(res, problem=name, solver_choice=sv, case=i))
            ok = [r for r in runs if r.success]
            table.append(
                {
                    "problem": name,
                    "solver": sv,
                    "method": runs[0].method,
                    "solved": f"{len(ok)}/{count}",
                    "mean_travel": harness.mean(r.travel for r in ok),
                    "median_time_s": harness.median(r.solve_time for r in runs),
                    "mean_time_s": harness.mean(r.solve_time for r in runs),
                }
            )
            write_table(out / "solvers.csv", table)
    print_table("Effort-phase solver comparison (same cases and seeds)", table)
    return table


def section_baseline(out: pathlib.Path, n_seq: int) -> list[dict[str, Any]]:
    """Why the lattice relaxation: plain local solves of eq. (8) on u, as fmincon would do them.

    SLSQP / trust-constr / IPOPT on the true dynamics from random ``u0``, exact Jacobian, no
    relaxation, no feasibility phase; the result is replayed and judged like the solver's.
    """
    from scipy.optimize import minimize

    from stressbot_gym.planning._nc_core import SwarmModel
    from stressbot_gym.sim.dynamics import as_radii, rollout

    G = group_matrix(6)
    log = run_log(
        out / "baseline_runs.csv", ["solver", "u0", "seq", "success", "travel", "violation", "time_s"]
    )
    table: list[dict[str, Any]] = []
    for u0_hi in (1.0, U_MAX):
        for sv in ("SLSQP", "trust-constr"):
            ok_t, times = [], []
            for i in harness.progress(range(n_seq), desc=f"baseline {sv} u0~U[0,{u0_hi}]", leave=False):
                seq = random_sequence(3, 40, np.random.default_rng([40, i]))
                model = SwarmModel(
                    PAPER_STARTS, np.zeros(6), PAPER_GOALS, G, seq, U_MAX, as_radii(TURNING_RADIUS, 6)
                )
                u0 = np.random.default_rng(i).uniform(0.0, u0_hi, 40)
                t = time.perf_counter()
                res = minimize(
                    lambda u, m=model: float(m.cost @ u),
                    u0,
                    jac=lambda u, m=model: m.cost,
                    bounds=[(0.0, U_MAX)] * 40,
                    constraints=[{"type": "eq", "fun": model.residual, "jac": model.jacobian}],
                    method=sv,
                    options={"maxiter": 500},
                )
                dt = time.perf_counter() - t
                u = np.clip(res.x, 0.0, U_MAX)
                P, _ = rollout(PAPER_STARTS, np.zeros(6), G, seq, u, TURNING_RADIUS)
                viol = float(np.max(np.abs(P[-1] - PAPER_GOALS)))
                times.append(dt)
                if viol <= 1e-6:
                    ok_t.append(model.travel(u))
                log.add(
                    {
                        "solver": sv,
                        "u0": u0_hi,
                        "seq": i,
                        "success": int(viol <= 1e-6),
                        "travel": model.travel(u),
                        "violation": viol,
                        "time_s": dt,
                    }
                )
            table.append(
                {
                    "solver": f"plain {sv}",
                    "u0": f"U[0, {u0_hi}]",
                    "solved": f"{len(ok_t)}/{n_seq}",
                    "min_travel": min(ok_t, default=float("nan")),
                    "median_time_s": harness.median(times),
                }
            )
            write_table(out / "baseline.csv", table)
    print_table("Baseline: plain local solves of eq. (8) on u (paper scenario, k = 40, r = 0.05)", table)
    return table


# ---------------------------------------------------------------------------------- figures
def _plot_fig2a(out: pathlib.Path, table: list[dict[str, Any]]) -> None:
    plt = harness.pyplot()
    ks = [r["k"] for r in table]
    fig, ax = plt.subplots(figsize=(5, 3.4))
    ax.plot(ks, [r["mean_travel"] for r in table], "o-", color="C0")
    ax.set_xlabel("steps k")
    ax.set_ylabel("mean travel", color="C0")
    ax2 = ax.twinx()
    ax2.plot(ks, [r["mean_time_s"] for r in table], "s--", color="C3")
    ax2.set_ylabel("mean solve time [s]", color="C3")
    ax.set_title("Fig. 2a: 20 random sequences per k")
    fig.tight_layout()
    harness.save_figure(fig, out / "fig2a_travel_vs_k.png", dpi=130)


def _plot_plan(ax: Any, P: FloatArray, goals: FloatArray | None, title: str) -> None:
    lw = 0.9 if P.shape[0] < 500 else 0.3
    draw_trails(ax, P, lw=lw, alpha=1.0, starts=True, goals=goals, labels=True)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(title, fontsize=9)


def section_figures(out: pathlib.Path, store: dict[str, Any]) -> None:
    from stressbot_gym.analysis.controllability import (
        FIG2D_GOALS,
        move_behind,
        repeat_primitive,
        solve_primitive,
    )

    plt = harness.pyplot()
    # Fig. 1: minimum-effort trajectories and inputs for k = 40 and 60.
    fig, axes = plt.subplots(2, 2, figsize=(9, 7.5))
    for col, k in enumerate((40, 60)):
        res = store.get(f"paper_best_{k}") or solve_paper(k, 0)
        _plot_plan(axes[0, col], res.positions, PAPER_GOALS, f"Fig. 1: k = {k}, travel {res.travel:.2f}")
        axes[1, col].step(np.arange(k), res.u, where="post")
        axes[1, col].set_ylim(-0.1, 3.6)
        axes[1, col].set_xlabel("step")
        axes[1, col].set_ylabel("u")
        axes[1, col].set_title(f"inputs, k = {k}", fontsize=9)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    harness.save_figure(fig, out / "fig1_trajectories_inputs.png", dpi=130)

    # Fig. 2b / 2c: a primitive moves robot 3 only; repeated, all robots sweep closed loops.
    G4 = group_matrix(4)
    starts4 = np.array([[0.0, float(j)] for j in range(4)])
    rows = []
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.4))
    for ax, (p, times) in zip(axes[:2], ((3, 200), (4, 150)), strict=True):
        prim = solve_primitive(starts4, np.zeros(4), G4, mover=2, displacement=(0.3, 0.0), repeats=p, seed=0)
        P, _ = repeat_primitive(starts4, np.zeros(4), G4, prim.sequence, prim.u, times)
        _plot_plan(ax, P, None, f"Fig. 2{'b' if p == 3 else 'c'}: [g1,g2,g3]^{p} x {times}")
        ends = P[:: 3 * p, 2]  # robot 3 after every repetition (the others are back at their starts)
        ax.plot(ends[:, 0], ends[:, 1], ".", color="k", ms=2)
        back = np.max(np.linalg.norm(prim.positions[-1] - starts4, axis=1)[[0, 1, 3]])
        rows.append(
            {
                "figure": f"2{'b' if p == 3 else 'c'}",
                "primitive": f"[g1,g2,g3]^{p}",
                "solved": int(prim.success),
                "others_return_err": back,
                "robot3_moved": float(np.linalg.norm(prim.positions[-1, 2] - starts4[2])),
                "repeats": times,
            }
        )
    move = move_behind(n_steps=60, seed=0)
    _plot_plan(axes[2], move.positions, FIG2D_GOALS, f"Fig. 2d: 6 robots, travel {move.travel:.1f}")
    rows.append(
        {
            "figure": "2d",
            "primitive": "k=60 random sequence",
            "solved": int(move.success),
            "others_return_err": move.violation,
            "robot3_moved": float("nan"),
            "repeats": 1,
        }
    )
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    harness.save_figure(fig, out / "fig2bcd_controllability.png", dpi=130)
    write_table(out / "fig2bcd.csv", rows)
    print_table("Fig. 2b-2d: controllability primitives and the move behind the robots", rows)


# ---------------------------------------------------------------------------------- main
def main(argv: Sequence[str] | None = None) -> int:
    ap = harness.parser(__doc__, out="results/nc", quick="small counts for a smoke run")
    ap.add_argument("--sections", default="paper,fig2a,table2,scale,solvers,baseline,figures")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cases", type=int, default=None, help="Table II cases (default 200)")
    ap.add_argument("--table2-sequences", type=int, default=1, help="sequences per Table II case")
    ap.add_argument("--scale-n", default="14,30,62,126", help="swarm sizes of the scale section")
    ap.add_argument("--scale-r", default=f"1,{TURNING_RADIUS:g}", help="turning radii of the scale section")
    ap.add_argument("--scale-cases", type=int, default=None, help="cases per size (default by size)")
    ap.add_argument("--scale-time-limit", type=float, default=300.0, help="per-solve budget [s]")
    ap.add_argument("--threads", default="1", help="BLAS threads (set before numpy loads)")
    harness.add_backend_arguments(ap, "processes for the paper, fig2a, table2 and scale solves")
    args = ap.parse_args(argv)
    out = harness.out_dir(args.out)
    sections = [s.strip() for s in args.sections.split(",") if s.strip()]
    unknown = set(sections) - {"paper", "fig2a", "table2", "scale", "solvers", "baseline", "figures"}
    if unknown:
        ap.error(f"unknown section(s) {sorted(unknown)}")
    backend = harness.backend_or_exit(ap, args)
    with backend:
        return _run_sections(args, out, sections, backend)


def _run_sections(args: argparse.Namespace, out: pathlib.Path, sections: list[str], backend: Backend) -> int:
    quick = args.quick
    n_seq = 5 if quick else 20
    store: dict[str, Any] = {}
    t0 = time.perf_counter()
    print(
        f"NC benchmark: out={out} quick={quick} sections={sections} "
        f"BLAS threads={os.environ['OPENBLAS_NUM_THREADS']}"
    )
    if "paper" in sections:
        section_paper(out, n_seq, store, backend)
    if "fig2a" in sections:
        ks = (20, 40, 60, 100) if quick else tuple(range(20, 101, 10))
        section_fig2a(out, ks, n_seq, backend)
    if "table2" in sections:
        n_cases = args.cases or (20 if quick else 200)
        section_table2(out, n_cases, args.seed, args.table2_sequences, backend)
    if "scale" in sections:
        ns = [int(x) for x in args.scale_n.split(",") if x]
        if quick:
            ns = [n for n in ns if n <= 30]
        radii = [float(x) for x in args.scale_r.split(",") if x]

        def cases_for(n: int) -> int:
            if args.scale_cases:
                return args.scale_cases
            if quick:
                return 2
            return 20 if n <= 30 else (10 if n <= 62 else 3)

        section_scale(out, ns, radii, cases_for, args.seed, args.scale_time_limit, backend)
    if "solvers" in sections:
        section_solvers(out, quick, args.seed)
    if "baseline" in sections:
        section_baseline(out, n_seq)
    if "figures" in sections:
        section_figures(out, store)
    print(f"\nwrote {out}/ in {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
