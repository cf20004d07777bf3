"""PFSM size and waveform length: group-based control vs individual addressing (paper Sec. I, III-A).

    .venv/bin/python -m benchmarks.pfsm_scaling                  # n = 6, 14, 30, 62, 126, 254 (~5-8 min)
    .venv/bin/python -m benchmarks.pfsm_scaling --quick          # n = 6, 14 (seconds)
    .venv/bin/python -m benchmarks.pfsm_scaling --n 6 14         # a subset
    .venv/bin/python -m benchmarks.pfsm_scaling -r 1             # the same tasks with r = 1
    .venv/bin/python -m benchmarks.pfsm_scaling --plans DIR      # group-based plans solved elsewhere

Prints a table and a group-vs-individual summary and writes ``results/pfsm/scaling.csv``
(``scaling_r{r}.csv`` for another ``-r``), the solved group plans ``plan_n{n}.npz`` (reusable
with ``--plans``) and the task instances ``task_n{n}.npz``.

Task, the same for both schemes: ``n`` robots with headings 0 (as in the
paper) start and goal uniformly at random in a square of side ``sqrt(80 n)``
(the paper's density of 5 robots in 20 x 20), ``r = 0.05``, fixed seed; every
robot must reach its goal (checked to 1e-6 with ``dynamics.rollout``).

Schemes
    group-based: the Table I allocation, ``m = ceil(log2(n + 2))`` groups, one
    PFSM module per group a robot belongs to, ``k = ceil(log2 m)`` bits per
    selection.  Its plan is the paper's minimum-effort NC solution (eq. 8),
    ``stressbot_gym.planning.nc.solve_min_effort`` with its defaults (``k = 8 n`` steps, one
    seeded random activation sequence, ``u <= 3.5``) and a per-solve
    ``--time-limit`` (default 300 s, a safety cap that does not bind on the
    default tasks: n = 254 takes about 2-3 minutes on a loaded 2-core machine),
    or ``--plans DIR`` (files ``plan_n{n}.npz`` with arrays ``sequence`` and
    ``u`` for the saved task).  A plan that does not reach the goals is
    reported as failed (``plan`` column) with its solve time, and the
    plan-dependent columns are left empty.
    individual: each robot has its own code of ``ceil(log2 n)`` bits, one
    module (the PFSMs of Paprotny & Zefran 2017).  The selected robot drives,
    *all others turn*: the drive pulses power every robot's USDA and a PFSM
    only chooses arm up (straight) or down (pivot), so "the others stay
    still" is not available to MicroStressBots with either scheme; both
    schemes therefore run on the same eq. (2), i.e. individual addressing is
    group-based control with singleton groups.  Its plan is constructive and
    near-minimal: robots are taken in order; robot ``j`` is turned to face its
    goal by selecting the next, not yet placed robot for ``u = r * dtheta``
    (that robot moves by at most ``2 pi r``, which does not matter yet), then
    ``j`` drives straight to its goal.  Placed robots are only ever turned
    afterwards, which does not move them.  The last two robots ``b, c`` have
    no spare helper, so they are placed together by four selections
    ``(c, u1) (b, u2) (c, u3) (b, u4)``: for a given ``u2``, ``u1, u3`` put
    ``c`` on its goal along two legs, and ``u2`` is found by root finding so
    that ``b``'s last leg points at its goal (the shortest solution is kept).
    Drives longer than the paper's bound ``u <= 3.5`` are split into equal
    consecutive selections of the same robot (which compose to one straight
    drive).  Drive time about ``sum_j (|g_j - p_j| + r dtheta_j)``, within a
    fraction of a percent of the straight-line lower bound ``sum_j |g_j - p_j|``.

Columns: scheme, ``n``, turning radius ``r``, plan status (``solved`` / ``failed`` / ``none``),
planning time [s] and whether NC's time limit cut the solve short (``capped``), distinct
module designs to fabricate (one per group, or per robot), bits per selection ``k``, symbols
per selection (``RESET`` + bits), modules per robot (mean / max), states per robot with
separate modules (mean / max) and with modules merged into one minimal automaton (max),
selections, selection symbols, drive pulses (quantum ``2**-10``), total symbols, drive time
``sum u`` and travel ``sum |group| u`` (eq. 8's objective), and the
largest final distance of a robot from its goal.

BLAS threads are pinned to 1 before numpy loads (the problems are small; on a shared machine
spinning OpenBLAS threads only slow the solver down).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmarks import harness

harness.pin_blas_threads()

import numpy as np  # noqa: E402
from scipy.optimize import brentq  # noqa: E402

from stressbot_gym.sim import dynamics, pfsm  # noqa: E402
from stressbot_gym.sim.constants import TURNING_RADIUS, U_MAX  # noqa: E402
from stressbot_gym.sim.groups import group_matrix  # noqa: E402
from stressbot_gym.types import FloatArray, GroupMatrix, IntArray  # noqa: E402

NS = (6, 14, 30, 62, 126, 254)
QUICK_NS = (6, 14)
R = TURNING_RADIUS
SEED = 2024
GOAL_TOL = 1e-6
OUT = Path("results/pfsm")
NC_SEED = 0
NC_TIME_LIMIT = 300.0
WAVEFORM_CHECK_MAX_N = 30


@dataclass(frozen=True)
class Task:
    """Start poses and goals of one scaling instance."""

    start: FloatArray
    heading: FloatArray
    goal: FloatArray
    turning_radius: float


def make_task(n: int, seed: int = SEED, turning_radius: float = R) -> Task:
    """The benchmark's instance for ``n`` robots (see the module docstring).

    The positions depend on ``n`` and ``seed`` only, so tasks with another ``turning_radius`` have
    the same starts and goals.
    """
    rng = np.random.default_rng([seed, n])
    side = math.sqrt(80.0 * n)
    return Task(rng.uniform(0, side, (n, 2)), np.zeros(n), rng.uniform(0, side, (n, 2)), turning_radius)


def _unit(a: float) -> FloatArray:
    return np.array([math.cos(a), math.sin(a)])


def _cross(u2: float, legs: Callable[[float], tuple[float, float, float, float] | None]) -> float:
    sol = legs(u2)
    return math.nan if sol is None else sol[2]


def _pair_plan(
    pb: FloatArray, tb: float, gb: FloatArray, pc: FloatArray, tc: float, gc: FloatArray, r: float
) -> tuple[float, float, float, float] | None:
    # Place b and c with (c, u1) (b, u2) (c, u3) (b, u4); see the module docstring.
    dc = gc - pc

    def legs(u2: float) -> tuple[float, float, float, float] | None:
        a, b = _unit(tc), _unit(tc + u2 / r)
        det = a[0] * b[1] - a[1] * b[0]
        if abs(det) < 1e-9:
            return None
        u1 = (dc[0] * b[1] - dc[1] * b[0]) / det
        u3 = (a[0] * dc[1] - a[1] * dc[0]) / det
        if u1 < 0 or u3 < 0:
            return None
        v = gb - pb - u2 * _unit(tb + u1 / r)
        e = _unit(tb + (u1 + u3) / r)
        return u1, u3, e[0] * v[1] - e[1] * v[0], e[0] * v[0] + e[1] * v[1]

    # c's two legs exist iff dc lies in the cone of e(tc) and e(tc + u2 / r): u2 / r - delta in
    # [0, pi - delta) (mod 2 pi).  The legs are shortest at delta and grow without bound towards pi, so
    # march from delta towards pi, with steps small enough for b's last heading to move < 0.3 rad.
    delta = (math.atan2(dc[1], dc[0]) - tc) % (2 * math.pi)
    best: tuple[float, float, float, float] | None = None
    for turns in range(2):
        start, end = r * (delta + 2 * math.pi * turns), r * (math.pi + 2 * math.pi * turns)
        sign = 1.0 if end > start else -1.0
        x, prev, step, roots = start + sign * 1e-12, None, abs(end - start) / 200, 0
        for _ in range(100_000):
            if sign * (end - x) <= 0 or roots >= 4:
                break
            cur = legs(x)
            if cur is not None and prev is not None:
                growth = abs(cur[0] + cur[1] - prev[1][0] - prev[1][1])
                if growth > 0.3 * r and abs(x - prev[0]) > 1e-13:
                    x, step = prev[0] + 0.5 * (x - prev[0]), 0.5 * step
                    continue
                if prev[1][2] * cur[2] <= 0 and prev[1][3] > 0 and cur[3] > 0:
                    lo, hi = sorted((prev[0], x))
                    try:
                        u2 = brentq(_cross, lo, hi, args=(legs,), xtol=1e-15, rtol=4 * np.finfo(float).eps)
                    except (ValueError, RuntimeError):
                        u2 = math.nan
                    sol = legs(u2) if math.isfinite(u2) else None
                    if sol is not None and sol[3] > 0:
                        roots += 1
                        cand = (sol[0], u2, sol[1], sol[3])
                        if best is None or sum(cand) < sum(best):
                            best = cand
                if growth < 0.05 * r:
                    step *= 2
            prev = (x, cur) if cur is not None else None
            x += sign * step
    return best


def individual_plan(task: Task) -> tuple[IntArray, FloatArray]:
    """Constructive individual-addressing plan; ``sequence[t]`` is the selected robot."""
    n, r = task.start.shape[0], task.turning_radius
    P, H = task.start.copy(), task.heading.copy()
    seq: list[int] = []
    us: list[float] = []
    eye = np.eye(n, dtype=bool)
    radii = dynamics.as_radii(r, n)
    rng = np.random.default_rng(0)

    def do(j: int, u: float) -> None:
        # Consecutive selections of one robot compose to one straight drive, so long drives are split
        # to respect the paper's bound u <= U_MAX at the price of a few selections.
        nonlocal P, H
        parts = math.ceil(u / U_MAX)
        for _ in range(parts):
            P, H = dynamics.step(P, H, eye[j], u / parts, radii)
            seq.append(j)
            us.append(u / parts)

    for j in range(n - 2):
        d = task.goal[j] - P[j]
        turn = (math.atan2(d[1], d[0]) - H[j]) % (2 * math.pi)
        if turn > 0:
            do(j + 1, r * turn)
        do(j, float(np.hypot(*(task.goal[j] - P[j]))))
    b, c = n - 2, n - 1
    for _ in range(50):
        sol = _pair_plan(P[b], H[b], task.goal[b], P[c], H[c], task.goal[c], r)
        if sol is not None:
            break
        do(c, float(rng.uniform(0.1, 1.0)))  # reposition c and turn b, then try again
    else:
        raise RuntimeError("could not place the last two robots")
    for j, u in zip((c, b, c, b), sol, strict=True):
        do(j, float(u))
    return np.array(seq, dtype=np.int64), np.array(us)


@dataclass(frozen=True)
class Plan:
    """One scheme's plan for one task, solved or not.

    Attributes:
        sequence: ``(k,)`` 0-based selected group (or robot) of every step.
        u: ``(k,)`` drive input of every step.
        status: ``"solved"`` (reaches every goal within ``GOAL_TOL``) or ``"failed"``.
        time: planning wall-clock time [s]; NaN for plans loaded with ``--plans``.
        note: why a plan failed, or where it came from.
        capped: the solver's ``time_limit`` ran out (the plan may be less optimal than without it).
    """

    sequence: IntArray
    u: FloatArray
    status: str
    time: float
    note: str = ""
    capped: bool = False


def reaches_goal(task: Task, groups: GroupMatrix, sequence: np.ndarray, u: np.ndarray) -> float:
    """Largest distance of a robot from its goal at the end of the plan."""
    P, _ = dynamics.rollout(task.start, task.heading, groups, sequence, u, task.turning_radius)
    return float(np.max(np.linalg.norm(P[-1] - task.goal, axis=1)))


PLAN_KEYS = ("selections", "sel_symbols", "drive_symbols", "symbols", "drive_time", "travel", "goal_err")


def scheme_row(scheme: str, n: int, groups: GroupMatrix, plan: Plan | None, task: Task) -> dict[str, object]:
    """One table row for any allocation and any plan.

    Without a plan (``None``) or with a failed one only the PFSM columns are filled (and, for a
    failed plan, its status and planning time).

    Raises:
        ValueError: a plan marked ``"solved"`` leaves a robot more than ``GOAL_TOL`` from its goal.
    """
    size = pfsm.robot_pfsm_size(groups)
    m = groups.shape[0]
    row: dict[str, object] = {
        "scheme": scheme,
        "n": n,
        "r": task.turning_radius,
        "plan": "none" if plan is None else plan.status,
        "plan_time": "" if plan is None or not math.isfinite(plan.time) else round(plan.time, 2),
        "capped": "" if plan is None else int(plan.capped),
        # distinct module designs to fabricate: one per group, or one per robot
        "designs": m,
        "bits": size.bits,
        "sym_per_sel": 1 + size.bits,
        "modules_mean": round(float(size.modules.mean()), 2),
        "modules_max": int(size.modules.max()),
        "states_mean": round(float(size.states.mean()), 2),
        "states_max": int(size.states.max()),
        "merged_states_max": int(size.minimal_states.max()),
    }
    if plan is None or plan.status != "solved":
        row.update(dict.fromkeys(PLAN_KEYS, ""))
        return row
    seq, u = np.asarray(plan.sequence, dtype=np.int64), np.asarray(plan.u, dtype=np.float64)
    err = reaches_goal(task, groups, seq, u)
    if not err <= GOAL_TOL:
        raise ValueError(
            f"{scheme} plan for n={n} misses a goal by {err:.3g} > {GOAL_TOL}: not a solved plan"
        )
    cost = pfsm.waveform_cost(seq, u, m)
    row.update(
        selections=cost.selections,
        sel_symbols=cost.selection_symbols,
        drive_symbols=cost.drive_symbols,
        symbols=cost.symbols,
        drive_time=round(cost.drive_time, 2),
        travel=round(dynamics.travel(groups, seq, u), 2),
        goal_err=f"{err:.1e}",
    )
    return row


def _nc_solver() -> Callable[..., Any] | None:
    try:
        from stressbot_gym.planning.nc import solve_min_effort
    except ImportError:
        return None
    return solve_min_effort


def _suffix(turning_radius: float) -> str:
    """File-name suffix of a task's radius: none for the default ``R``."""
    return "" if turning_radius == R else f"_r{turning_radius:g}"


def group_plan(
    task: Task,
    groups: GroupMatrix,
    plans_dir: Path | None,
    *,
    seed: int = NC_SEED,
    time_limit: float | None = NC_TIME_LIMIT,
) -> Plan | None:
    """The group-based NC plan for ``task``: from ``plans_dir`` if given, else the NC solver.

    ``plans_dir`` holds ``plan_n{n}.npz`` (``plan_n{n}_r{r}.npz`` for a radius other than 0.05) with
    arrays ``sequence`` and ``u``; a missing file gives ``None``.  Otherwise the minimum-effort solver
    runs with its defaults, the given ``seed`` and the per-solve ``time_limit`` [s]; a solve that
    does not reach every goal within ``GOAL_TOL`` comes back with status ``"failed"``.
    """
    n = task.start.shape[0]
    if plans_dir is not None:
        path = plans_dir / f"plan_n{n}{_suffix(task.turning_radius)}.npz"
        if not path.exists():
            return None
        with np.load(path) as f:
            return Plan(f["sequence"], f["u"], "solved", math.nan, f"loaded from {path}")
    solve = _nc_solver()
    if solve is None:
        return None
    options: dict[str, Any] = {} if time_limit is None else {"time_limit": time_limit}
    t0 = time.perf_counter()
    res = solve(
        task.start,
        task.heading,
        task.goal,
        groups,
        u_max=U_MAX,
        turning_radius=task.turning_radius,
        seed=seed,
        **options,
    )
    elapsed = time.perf_counter() - t0
    seq, u = np.asarray(res.sequence, dtype=np.int64), np.asarray(res.u, dtype=np.float64)
    # The solver judges success by the largest coordinate error; the table by the Euclidean one.
    ok = bool(res.success) and reaches_goal(task, groups, seq, u) <= GOAL_TOL
    capped = time_limit is not None and res.solve_time >= time_limit
    return Plan(seq, u, "solved" if ok else "failed", elapsed, str(res.message), capped)


def timed_individual_plan(task: Task) -> Plan:
    """:func:`individual_plan` with its wall-clock time, as a :class:`Plan`."""
    t0 = time.perf_counter()
    seq, u = individual_plan(task)
    return Plan(seq, u, "solved", time.perf_counter() - t0, "constructive")


def check_waveform(task: Task, groups: GroupMatrix, plan: Plan) -> None:
    """Assert that the compiled waveform, run through every robot's PFSMs, lands where eq. (2) does."""
    w = pfsm.compile_waveform(plan.sequence, plan.u, groups.shape[0])
    P, H = pfsm.simulate_waveform(w, groups, task.start, task.heading, task.turning_radius)
    P0, H0 = dynamics.rollout(task.start, task.heading, groups, plan.sequence, plan.u, task.turning_radius)
    assert np.array_equal(P, P0) and np.array_equal(H, H0), "waveform and eq. (2) disagree"


def _ratio(num: object, den: object) -> str:
    """``num / den`` to two decimals, or "" when either is not a positive number."""
    try:
        a, b = float(num), float(den)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return ""
    return f"{a / b:.2f}" if a > 0 and b > 0 else ""


def summary_rows(rows: list[dict[str, object]]) -> list[dict[str, object]]:
    """Group vs individual per ``n``: PFSM size and waveform length side by side (``group / individual``).

    The ratios are individual over group, so a ratio above 1 is what group-based control saves.
    """
    out: list[dict[str, object]] = []
    by = {(str(r["scheme"]), str(r["n"])): r for r in rows}
    for key in dict.fromkeys(str(r["n"]) for r in rows):
        g, i = by.get(("group", key)), by.get(("individual", key))
        if g is None or i is None:
            continue

        def pair(col: str, g: dict[str, object] = g, i: dict[str, object] = i) -> str:
            return f"{g[col] if g[col] != '' else '-'} / {i[col]}"

        out.append(
            {
                "n": g["n"],
                "r": g["r"],
                "group_plan": g["plan"],
                "group_plan_time": g["plan_time"],
                "capped": g["capped"],
                "designs": pair("designs"),
                "modules_max": pair("modules_max"),
                "states_max": pair("states_max"),
                "merged_max": pair("merged_states_max"),
                "sym_per_sel": pair("sym_per_sel"),
                "selections": pair("selections"),
                "symbols": pair("symbols"),
                "symbols_ratio": _ratio(i["symbols"], g["symbols"]),
                "drive_time": pair("drive_time"),
                "drive_time_ratio": _ratio(i["drive_time"], g["drive_time"]),
            }
        )
    return out


def print_table(rows: list[dict[str, object]], file: Any = None) -> None:
    """Print ``rows`` (dicts with equal keys) as right-aligned columns."""
    if rows:
        print("\n".join(harness.text_table(rows, list(rows[0]), fmt=str)), file=file)


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (see the module docstring); returns the exit status."""
    parser = harness.parser(__doc__, quick=f"n = {QUICK_NS} only (seconds)", out=OUT)
    parser.add_argument("--n", type=int, nargs="+", default=None, help=f"swarm sizes (default {NS})")
    parser.add_argument("-r", "--turning-radius", type=float, default=R, help=f"turning radius (default {R})")
    parser.add_argument("--plans", type=Path, default=None, help="directory of plan_n{n}.npz group plans")
    parser.add_argument("--seed", type=int, default=NC_SEED, help="seed of the NC solver")
    parser.add_argument(
        "--time-limit", type=float, default=NC_TIME_LIMIT, help="per-solve NC budget [s]; 0 = none"
    )
    args = parser.parse_args(argv)
    if not (math.isfinite(args.turning_radius) and args.turning_radius > 0):
        parser.error(f"--turning-radius must be > 0, got {args.turning_radius}")
    ns = args.n if args.n is not None else list(QUICK_NS if args.quick else NS)
    if any(n < 2 for n in ns):
        parser.error("every --n must be >= 2 (the individual baseline places robots in pairs)")
    r = float(args.turning_radius)
    time_limit = args.time_limit if args.time_limit > 0 else None
    harness.out_dir(args.out)
    suffix = _suffix(r)
    csv_path = args.out / f"scaling{suffix}.csv"
    rows: list[dict[str, object]] = []
    for n in ns:
        task = make_task(n, turning_radius=r)
        task_path = args.out / f"task_n{n}{suffix}.npz"
        np.savez(task_path, start=task.start, heading=task.heading, goal=task.goal, r=r)
        groups = group_matrix(n)
        gp = group_plan(task, groups, args.plans, seed=args.seed, time_limit=time_limit)
        if gp is not None and gp.status == "solved" and args.plans is None:
            np.savez(args.out / f"plan_n{n}{suffix}.npz", sequence=gp.sequence, u=gp.u)
        eye = np.eye(n, dtype=np.int8)
        ip = timed_individual_plan(task)
        # The compiled waveform itself, through every robot's PFSMs, lands on the same positions.
        if n <= WAVEFORM_CHECK_MAX_N:
            check_waveform(task, eye, ip)
            if gp is not None and gp.status == "solved":
                check_waveform(task, groups, gp)
        rows.append(scheme_row("group", n, groups, gp, task))
        rows.append(scheme_row("individual", n, eye, ip, task))
        status = "no plan" if gp is None else f"{gp.status} in {gp.time:.1f} s"
        if gp is not None and gp.capped:
            status += f" (time limit {time_limit:g} s reached)"
        print(f"n={n} r={r:g}: group plan {status}; individual plan in {ip.time:.2f} s", file=sys.stderr)
        if gp is not None and gp.status == "failed":
            print(f"  NC: {gp.note}", file=sys.stderr)
        harness.write_csv(csv_path, rows)  # after every n, so that an interrupted run keeps what it finished
    print_table(rows)
    summary = summary_rows(rows)
    if summary:
        print("\ngroup / individual (ratios: individual over group)")
        print_table(summary)
        harness.write_csv(args.out / f"summary{suffix}.csv", summary)
    if any(row["plan"] == "none" for row in rows if row["scheme"] == "group"):
        print(
            "\ngroup-based plan columns are empty where no plan was found: no NC solution "
            f"and no --plans file; tasks saved as {args.out}/task_n{{n}}{suffix}.npz",
            file=sys.stderr,
        )
    print(f"wrote {csv_path}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
