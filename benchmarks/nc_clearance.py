"""NC's clearance term (issue 14): how far NC-CA could follow a plan, with and without it.

    python -m benchmarks.nc_clearance                       # n = 14, 30, 62; 3 cases each
    python -m benchmarks.nc_clearance --n 30 --cases 5 --subgoal 6
    python -m benchmarks.nc_clearance --n 62 --nc clearance_repairs=0   # NC-CA's nc_options changed
    python -m benchmarks.nc_clearance --n 62 --set lead_margin=None     # another NCCAPolicy option

NC-CA (``stressbot_gym.agents.ncca.NCCA_SCALE``) plans towards sub-goals at most ``--subgoal`` ahead of
every robot and leaves a plan at its first predicted collision.  For case ``i`` of ``StressBot-Random<n>-v0``
(``reset(seed=i)``) this solves that first plan twice on the same seed, NC with NC-CA's solver options
without and with the clearance term (``plan_clearance``, as :class:`stressbot_gym.agents.ncca.NCCAPolicy`
sets it),
and reports per method how many plans are solved and how many are collision-free (NC-CA follows
those whole), and the medians of: ``first_collision`` (the first step the policy's own sweep
predicts to collide, margin 0.01; the plan length when none), ``overlaps`` (pairs of footprints
overlapping at the ends of steps, summed over the plan), ``steps`` (plan length), ``travel`` and
``time_s``.  Side by side in one process; timings are wall-clock, so compare them within a run.
"""

from __future__ import annotations

import ast
import time
from collections.abc import Sequence
from typing import Any

from benchmarks import harness

harness.pin_blas_threads()

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import stressbot_gym  # noqa: E402, F401  (registers the ids)


def first_plan(
    n: int,
    case: int,
    subgoal: float | None,
    clearance: bool,
    nc: dict[str, Any] | None = None,
    policy_options: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """NC-CA's first NC plan on case ``case`` of size ``n`` (sub-goals), without or with the term.

    ``nc`` changes entries of NC-CA's ``nc_options`` and ``policy_options`` other options of
    :data:`stressbot_gym.agents.ncca.NCCA_SCALE`; ``subgoal=None`` keeps its sub-goal distance.
    """
    from stressbot_gym.agents.ncca import NCCA_SCALE, NCCAPolicy
    from stressbot_gym.planning.nc import solve_min_effort

    env = gym.make(f"StressBot-Random{n}-v0")
    _, info = env.reset(seed=case)
    sc = env.unwrapped.scenario
    scale = NCCA_SCALE.changes()
    options = {**scale, **(policy_options or {})}
    if subgoal is not None:
        options["subgoal"] = subgoal
    options["nc_options"] = {**scale["nc_options"], **(nc or {})}
    if not clearance:
        options["plan_clearance"] = None
    policy = NCCAPolicy(env, seed=case, **options)
    P, H, G = info["positions"], info["headings"], info["goals"]
    T = policy.hop_targets(P, G)
    nc_options = policy._solve_options(P, H)  # what NC-CA's solve from this state gets
    t0 = time.perf_counter()
    res = solve_min_effort(
        P, H, T, sc.groups, u_max=sc.u_max, turning_radius=sc.turning_radius, seed=case, **nc_options
    )
    elapsed = time.perf_counter() - t0
    c = policy.checker.first_collision(res.positions, res.headings, res.sequence, res.u)
    Q = res.positions
    d = np.linalg.norm(Q[:, :, None] - Q[:, None], axis=-1)
    iu = np.triu_indices(n, 1)
    return {
        "success": bool(res.success),
        "collision_free": c is None,
        "first_collision": len(res.u) if c is None else c,
        "overlaps": int((d[:, iu[0], iu[1]] < 2.0 * float(sc.robot_radius)).sum()),
        "steps": len(res.u),
        "travel": res.travel,
        "time_s": elapsed,
    }


def _pairs(items: list[str], flag: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key.strip():
            raise SystemExit(f"nc_clearance.py: error: {flag} {item!r} is not KEY=<literal>")
        try:
            out[key.strip()] = ast.literal_eval(value.strip())  # literals only, never code
        except (ValueError, SyntaxError):
            raise SystemExit(f"nc_clearance.py: error: {flag} {item!r} is not KEY=<literal>") from None
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (see the module docstring); returns the exit status."""
    p = harness.parser(__doc__, full_doc=True)
    p.add_argument("--n", default="14,30,62", help="sizes, comma separated, from 14, 30, 62, 126, 254")
    p.add_argument("--cases", type=int, default=3, help="cases per size (reset seeds 0 .. cases-1)")
    p.add_argument(
        "--subgoal",
        type=float,
        default=None,
        help="sub-goal distance [length units] (default NCCA_SCALE's)",
    )
    p.add_argument(
        "--nc", action="append", default=[], metavar="KEY=VALUE", help="change one of NC-CA's nc_options"
    )
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE", help="change another NCCAPolicy option"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    nc = _pairs(args.nc, "--nc")
    policy_options = _pairs(args.set, "--set")
    if "nc_options" in policy_options or "subgoal" in policy_options:
        raise SystemExit("nc_clearance.py: error: use --nc and --subgoal for those")
    sizes = [int(v) for v in args.n.split(",") if v]
    if not sizes or any(v not in (14, 30, 62, 126, 254) for v in sizes) or args.cases < 1:
        raise SystemExit("nc_clearance.py: error: sizes must be from 14, 30, 62, 126, 254 and --cases >= 1")
    if args.subgoal is not None and not args.subgoal > 0:
        raise SystemExit("nc_clearance.py: error: --subgoal must be > 0")
    jobs = [(n, i, c) for n in sizes for i in range(args.cases) for c in (False, True)]
    rows: dict[tuple[int, bool], list[dict[str, Any]]] = {}
    for n, i, c in harness.progress(jobs, disable=args.no_progress or None, desc="nc_clearance"):
        rows.setdefault((n, c), []).append(first_plan(n, i, args.subgoal, c, nc, policy_options))
    cols = ("first_collision", "overlaps", "steps", "travel", "time_s")
    from stressbot_gym.agents.ncca import NCCA_SCALE

    extra = (f", nc_options changed: {nc}" if nc else "") + (
        f", options changed: {policy_options}" if policy_options else ""
    )
    subgoal = NCCA_SCALE.subgoal if args.subgoal is None else args.subgoal
    print(f"\nNC-CA's first plan, sub-goals {subgoal} ahead, {args.cases} cases (medians){extra}\n")
    body = []
    for (n, c), rs in rows.items():
        med = [harness.median(r[k] for r in rs) for k in cols]
        solved = sum(r["success"] for r in rs)
        free = sum(r["collision_free"] for r in rs)
        body.append([n, "on" if c else "off", f"{solved}/{len(rs)}", f"{free}/{len(rs)}", *med])
    header = ["n", "clearance", "solved", "collision-free", *cols]
    print("\n".join(harness.markdown(body, header, fmt=lambda v: harness.cell(v, digits=3))))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
