"""PFSM size and waveform length: group-based control vs individual addressing (paper Sec. I, III-A).

    .venv/bin/python benchmarks/pfsm_scaling.py                  # n = 6, 14, 30, 62, 126, 254
    .venv/bin/python benchmarks/pfsm_scaling.py --n 6 14         # a subset
    .venv/bin/python benchmarks/pfsm_scaling.py --plans DIR      # group-based plans solved elsewhere

Prints a table and writes ``results/pfsm/scaling.csv`` (and the task instances,
``results/pfsm/task_n{n}.npz``).

Task, the same for both schemes: ``n`` robots with headings 0 (as in the
paper) start and goal uniformly at random in a square of side ``sqrt(80 n)``
(the paper's density of 5 robots in 20 x 20), ``r = 0.05``, fixed seed; every
robot must reach its goal (checked to 1e-6 with ``dynamics.rollout``).

Schemes
    group-based: the Table I allocation, ``m = ceil(log2(n + 2))`` groups, one
    PFSM module per group a robot belongs to, ``k = ceil(log2 m)`` bits per
    selection.  Its plan is the paper's minimum-effort NC solution (eq. 8),
    taken from ``agents.nc.solve_min_effort`` when that exists, or from
    ``--plans DIR`` (files ``plan_n{n}.npz`` with arrays ``sequence`` and
    ``u`` for the saved task).  A plan that does not reach the goals is
    refused; without a plan the plan-dependent columns are left empty.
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

Columns: distinct module designs to fabricate (one per group, or per robot),
bits per selection ``k``, symbols per selection (``RESET`` + bits),
modules per robot (mean / max), states per robot with separate modules
(mean / max) and with modules merged into one minimal automaton (max),
selections, selection symbols, drive pulses (quantum ``2**-10``), total
symbols, drive time ``sum u`` and travel ``sum |group| u`` (eq. 8's objective).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from stressbot_gym.sim import dynamics, pfsm
from stressbot_gym.sim.groups import group_matrix
from stressbot_gym.types import FloatArray, GroupMatrix, IntArray

NS = (6, 14, 30, 62, 126, 254)
R = 0.05
U_MAX = 3.5
SEED = 2024
GOAL_TOL = 1e-6
OUT = Path("results/pfsm")


@dataclass(frozen=True)
class Task:
    """Start poses and goals of one scaling instance."""

    start: FloatArray
    heading: FloatArray
    goal: FloatArray
    turning_radius: float


def make_task(n: int, seed: int = SEED) -> Task:
    """The benchmark's instance for ``n`` robots (see the module docstring)."""
    rng = np.random.default_rng([seed, n])
    side = math.sqrt(80.0 * n)
    return Task(rng.uniform(0, side, (n, 2)), np.zeros(n), rng.uniform(0, side, (n, 2)), R)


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


def reaches_goal(task: Task, groups: GroupMatrix, sequence: np.ndarray, u: np.ndarray) -> float:
    """Largest distance of a robot from its goal at the end of the plan."""
    P, _ = dynamics.rollout(task.start, task.heading, groups, sequence, u, task.turning_radius)
    return float(np.max(np.linalg.norm(P[-1] - task.goal, axis=1)))


def scheme_row(
    scheme: str, n: int, groups: GroupMatrix, plan: tuple[np.ndarray, np.ndarray] | None, task: Task
) -> dict[str, object]:
    """One table row for any allocation and any solved plan (``None``: PFSM columns only).

    A plan that leaves a robot more than ``GOAL_TOL`` from its goal is refused.
    """
    size = pfsm.robot_pfsm_size(groups)
    m = groups.shape[0]
    row: dict[str, object] = {
        "scheme": scheme,
        "n": n,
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
    keys = ("selections", "sel_symbols", "drive_symbols", "symbols", "drive_time", "travel", "goal_err")
    if plan is None:
        row.update(dict.fromkeys(keys, ""))
        return row
    seq, u = np.asarray(plan[0], dtype=np.int64), np.asarray(plan[1], dtype=np.float64)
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


def _nc_solver() -> Callable[..., tuple[np.ndarray, np.ndarray]] | None:
    try:
        from agents.nc import solve_min_effort  # type: ignore[import-not-found]
    except ImportError:
        return None
    return solve_min_effort


def group_plan(
    task: Task, groups: GroupMatrix, plans_dir: Path | None
) -> tuple[np.ndarray, np.ndarray] | None:
    """The group-based NC plan for ``task``: from ``plans_dir`` if given, else ``agents.nc``, else None."""
    n = task.start.shape[0]
    if plans_dir is not None:
        path = plans_dir / f"plan_n{n}.npz"
        if not path.exists():
            return None
        with np.load(path) as f:
            return f["sequence"], f["u"]
    solve = _nc_solver()
    if solve is None:
        return None
    # Written before agents.nc existed: adapt this call to its signature; it must return (sequence, u).
    try:
        return solve(task.start, task.heading, task.goal, groups, turning_radius=task.turning_radius)
    except TypeError as exc:
        raise RuntimeError(
            "adapt benchmarks/pfsm_scaling.py:group_plan to agents.nc.solve_min_effort"
        ) from exc


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n", type=int, nargs="+", default=list(NS))
    parser.add_argument("--plans", type=Path, default=None, help="directory of plan_n{n}.npz group plans")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for n in args.n:
        task = make_task(n)
        np.savez(args.out / f"task_n{n}.npz", start=task.start, heading=task.heading, goal=task.goal, r=R)
        groups = group_matrix(n)
        rows.append(scheme_row("group", n, groups, group_plan(task, groups, args.plans), task))
        seq, u = individual_plan(task)
        eye = np.eye(n, dtype=np.int8)
        if n <= 30:  # the waveform itself, through every robot's PFSM, lands on the same positions
            P, H = pfsm.simulate_waveform(pfsm.compile_waveform(seq, u, n), eye, task.start, task.heading, R)
            P0, H0 = dynamics.rollout(task.start, task.heading, eye, seq, u, R)
            assert np.array_equal(P, P0) and np.array_equal(H, H0)
        rows.append(scheme_row("individual", n, eye, (seq, u), task))
    header = list(rows[0])
    with open(args.out / "scaling.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=header)
        writer.writeheader()
        writer.writerows(rows)
    widths = [max(len(h), *(len(str(r[h])) for r in rows)) for h in header]
    print("  ".join(h.rjust(w) for h, w in zip(header, widths, strict=True)))
    for r in rows:
        print("  ".join(str(r[h]).rjust(w) for h, w in zip(header, widths, strict=True)))
    if all(r["selections"] == "" for r in rows if r["scheme"] == "group"):
        print(
            "\ngroup-based plan columns are empty: no agents.nc.solve_min_effort and no --plans; "
            f"tasks saved as {args.out}/task_n{{n}}.npz",
            file=sys.stderr,
        )
    print(f"wrote {args.out / 'scaling.csv'}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
