"""Micro-benchmark of one evaluation of NC's lattice relaxation: numpy Jacobian against the compiled adjoint.

The augmented Lagrangian of NC asks, thousands of times per solve, for the relaxed residual ``F``
and the gradient term ``J^T v``.  Today's solver (``solve_min_effort`` defaults) forms the
``(2n, 2k)`` Jacobian with numpy (:meth:`SwarmModel.relaxed_residual_jacobian`) and multiplies;
``NC_SCALE_OPTIONS`` (``adjoint=True``) calls the compiled kernels of
``stressbot_gym/planning/_nc_kernels.py`` (:meth:`SwarmModel.relaxed_residual_vjp`).  Both are timed
side by side, in one process, on the same random relaxed points of a density case (5 robots per
20 x 20, k = 6n steps), and the table gives the median milliseconds per evaluation and their ratio.

Run: ``.venv/bin/python -m benchmarks.nc_kernels [--n 14,62,126,254] [--repeats 7] [--calls 20]``
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from benchmarks import harness
from benchmarks.harness import Column

harness.pin_blas_threads()

import numpy as np  # noqa: E402

from stressbot_gym.planning._nc_core import SwarmModel  # noqa: E402
from stressbot_gym.planning.nc import random_sequence  # noqa: E402
from stressbot_gym.sim.groups import group_matrix  # noqa: E402
from stressbot_gym.types import FloatArray  # noqa: E402


def make_case(n: int, seed: int = 0) -> tuple[SwarmModel, list[FloatArray], FloatArray]:
    """A ``6n``-step model at the 5-robot density, a few relaxed points and a multiplier vector."""
    rng = np.random.default_rng(seed)
    side = float(np.sqrt(80.0 * n))
    G = group_matrix(n)
    k = 6 * n
    model = SwarmModel(
        rng.uniform(0, side, (n, 2)),
        rng.uniform(0, 2 * np.pi, n),
        rng.uniform(0, side, (n, 2)),
        G,
        random_sequence(G.shape[0], k, rng),
        3.5,
        np.full(n, 0.05),
    )
    points = [np.concatenate((rng.uniform(0, 2 * np.pi, k), rng.uniform(0, 3, k))) for _ in range(4)]
    return model, points, rng.normal(size=2 * n)


def numpy_eval(model: SwarmModel, x: FloatArray, v: FloatArray) -> FloatArray:
    """``J^T (v + F)`` the way today's solver gets it: the numpy Jacobian, formed, then multiplied."""
    model._rkey = None  # the model caches its last point; every call here is a fresh one
    F, J = model.relaxed_residual_jacobian(x)
    return J.T @ (v + F)


def kernel_eval(model: SwarmModel, x: FloatArray, v: FloatArray) -> FloatArray:
    """The same through the compiled kernels (``adjoint=True``)."""
    F, vjp = model.relaxed_residual_vjp(x)
    return vjp(v + F)


def time_ms(
    fn: Callable[[SwarmModel, FloatArray, FloatArray], FloatArray],
    model: SwarmModel,
    points: Sequence[FloatArray],
    v: FloatArray,
    calls: int,
) -> float:
    """Milliseconds per call of ``fn`` over ``calls`` calls, cycling through ``points``."""
    t = time.perf_counter()
    for i in range(calls):
        fn(model, points[i % len(points)], v)
    return 1e3 * (time.perf_counter() - t) / calls


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (see the module docstring); returns the exit status."""
    ap = harness.parser(__doc__, repeats=7)
    ap.add_argument("--n", default="14,30,62,126,254", help="swarm sizes, comma separated")
    ap.add_argument("--calls", type=int, default=20, help="evaluations per repeat")
    args = ap.parse_args(argv)
    try:
        sizes = [int(s) for s in args.n.split(",")]
    except ValueError:
        ap.error(f"--n takes comma-separated integers, got {args.n!r}")
    if min(sizes) < 2 or args.repeats < 1 or args.calls < 1:
        ap.error("--n must be >= 2, --repeats and --calls >= 1")
    table = harness.Columns(
        Column("n", 5),
        Column("k", 6),
        Column("numpy ms", 10, ".3f"),
        Column("kernel ms", 10, ".3f"),
        Column("ratio", 7),
        Column("max |diff|", 11, ".2e"),
    )
    table.print_header()
    for n in sizes:
        model, points, v = make_case(n)
        # Compile and warm both paths, and check they agree before timing them.
        diff = max(float(np.abs(numpy_eval(model, x, v) - kernel_eval(model, x, v)).max()) for x in points)
        numpy_calls = max(1, args.calls // (1 + n // 64))
        ms = harness.alternate(
            {
                "numpy": lambda _r: time_ms(numpy_eval, model, points, v, numpy_calls),  # noqa: B023
                "kernel": lambda _r: time_ms(kernel_eval, model, points, v, args.calls),  # noqa: B023
            },
            args.repeats,
        )
        ma, mb = harness.median(ms["numpy"]), harness.median(ms["kernel"])
        table.print_row(n, model.k, ma, mb, f"{ma / mb:.1f}x", diff)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
