"""Where ``solve_min_effort`` should switch to its large-swarm settings (issue 30): both, side by side.

    python -m benchmarks.nc_auto_scale --n 14,30,46,62,126 --cases 3 --first-case 1000

For every size ``n`` and case ``i`` (``reset(seed=i)`` of ``StressBot-Random<n>-v0``, or of
``StressBot-v0`` with :func:`stressbot_gym.registration.scale_kwargs` where no id has that size: the
same arena, density, radius and tolerance), NC is solved twice from the same start with the same seed:
``scale=False`` (the solver's defaults before issue 30) and ``scale=True``
(:data:`stressbot_gym.planning.nc.NC_SCALE_OPTIONS`).  The two alternate which goes first, so both see
the same machine load.  Held-out cases: :mod:`benchmarks.scale` tuned the settings on cases 0-2, so
the default ``--first-case`` is 1000.

One row per case and setting goes to ``--out`` (default ``results/nc_auto_scale/runs.csv``, appended
as it finishes; a re-run skips the rows already there); the table printed at the end has, per size
and setting, the solved cases, the median travel, the median solve time and, per size, how many
cases each setting won on both travel and time.  Timings are wall-clock: run it under ``nice`` and
quote the load.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

from benchmarks import harness

harness.pin_blas_threads()

import gymnasium as gym  # noqa: E402

import stressbot_gym  # noqa: E402, F401  (registers the ids)
from stressbot_gym.planning.nc import solve_min_effort  # noqa: E402
from stressbot_gym.registration import SCALE_SIZES, scale_kwargs  # noqa: E402

FIELDS = ("n", "case", "scale", "success", "travel", "time_s", "steps", "load")
SETTINGS = (False, True)


def make_env(n: int) -> gym.Env:
    """The registered id of size ``n`` if there is one, else ``StressBot-v0`` with its options."""
    if n == 5:
        return gym.make("StressBot-Random5-v0")
    if n in SCALE_SIZES:
        return gym.make(f"StressBot-Random{n}-v0")
    return gym.make("StressBot-v0", **scale_kwargs(n))


def solve(n: int, case: int, scale: bool) -> dict[str, Any]:
    """One NC plan of case ``case`` of size ``n`` with ``scale`` set; the row of :data:`FIELDS`."""
    env = make_env(n)
    _, info = env.reset(seed=case)
    sc = env.unwrapped.scenario
    res = solve_min_effort(
        info["positions"],
        info["headings"],
        info["goals"],
        sc.groups,
        u_max=sc.u_max,
        turning_radius=sc.turning_radius,
        seed=case,
        scale=scale,
    )
    return {
        "n": n,
        "case": case,
        "scale": int(scale),
        "success": int(res.success),
        "travel": res.travel,
        "time_s": res.solve_time,
        "steps": len(res.u),
        "load": os.getloadavg()[0],
    }


def table(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Markdown lines: per size and setting, solved / cases, median travel and time, cases won."""
    by: dict[tuple[int, int, int], dict[str, Any]] = {
        (int(r["n"]), int(r["case"]), int(r["scale"])): r for r in rows
    }
    lines = [
        "| n | scale | solved | travel median | time median [s] | cases won (travel and time) |",
        "|---|---|---|---|---|---|",
    ]
    for n in sorted({k[0] for k in by}):
        cases = sorted({k[1] for k in by if k[0] == n and (n, k[1], 0) in by and (n, k[1], 1) in by})
        for s in (0, 1):
            sel = [by[(n, c, s)] for c in cases]
            won = sum(
                int(by[(n, c, 1 - s)]["success"]) == 0
                or (
                    int(by[(n, c, s)]["success"]) == 1
                    and float(by[(n, c, s)]["travel"]) < float(by[(n, c, 1 - s)]["travel"])
                    and float(by[(n, c, s)]["time_s"]) < float(by[(n, c, 1 - s)]["time_s"])
                )
                for c in cases
            )
            solved = sum(int(r["success"]) for r in sel)
            travel = harness.median(float(r["travel"]) for r in sel)
            time_s = harness.median(float(r["time_s"]) for r in sel)
            k = len(sel)
            lines.append(f"| {n} | {bool(s)} | {solved} / {k} | {travel:,.0f} | {time_s:.2f} | {won} / {k} |")
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (see the module docstring); returns the exit status."""
    p = harness.parser(__doc__)
    p.add_argument("--n", default="14,30,46,62", help="swarm sizes, comma separated")
    p.add_argument("--cases", type=int, default=3, help="cases per size")
    p.add_argument("--first-case", type=int, default=1000, help="first reset seed (held out: 1000)")
    p.add_argument("--out", default="results/nc_auto_scale/runs.csv", help="rows, appended (resumes)")
    args = p.parse_args(argv)
    sizes = [int(x) for x in args.n.split(",") if x.strip()]
    rows = harness.ResultRows(args.out, lambda r: (int(r["n"]), int(r["case"]), int(r["scale"])), FIELDS)
    for n in sizes:
        for i in range(args.cases):
            case = args.first_case + i
            order = SETTINGS if i % 2 == 0 else SETTINGS[::-1]  # alternate: both see the same load
            for scale in order:
                if (n, case, int(scale)) in rows:
                    continue
                row = solve(n, case, scale)
                rows.add(row)
                print(
                    f"n={n} case={case} scale={scale}: success={row['success']} travel={row['travel']:.1f} "
                    f"time={row['time_s']:.2f}s load={row['load']:.1f}",
                    flush=True,
                )
    print("\n".join(table(rows.rows)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
