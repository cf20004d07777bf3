"""Minimum-effort numerical control (NC), paper Sec. IV-A, eq. (8): the solver's public entry point.

This module owns the NC solver's interface (options, validation, the multi-sequence search and the
verdict); the numerics live in :mod:`stressbot_gym.planning._nc_core`.  ``stressbot_gym.planning.nc``
re-exports it.

Given the swarm's start positions and headings, the goals, the group allocation and an activation
sequence ``nu`` of length k, :func:`solve_min_effort` finds ``u`` in ``[0, u_max]^k`` that brings
every robot exactly onto its goal with minimum total travel ``sum_k |G_nu_k| * u_k``.  Without a
sequence it draws seeded random ones and keeps the best plan.

>>> import numpy as np
>>> from stressbot_gym.sim.groups import group_matrix
>>> starts = np.array([[0.0, j] for j in range(6)])
>>> goals = np.array([[7, 4], [7, 17], [7, 13], [7, 12], [7, 7], [7, 15]], dtype=float)
>>> res = solve_min_effort(starts, np.zeros(6), goals, group_matrix(6), n_steps=40, seed=0)
>>> bool(res.success), res.violation < 1e-6
(True, True)

How it works (details in :mod:`stressbot_gym.planning._nc_core`):

* ``method="lattice"`` (chosen automatically when the turning radius is uniform and a whole turn
  ``2*pi*r`` fits into ``u_max`` with room, as the paper's ``r = 0.05``; at the edge ``2*pi*r = u_max``
  only for the clearance term, :func:`whole_turn_fits`): one extra whole turn ``2*pi*r`` of
  ``u_k`` leaves every heading unchanged and only moves the step's members, exactly and linearly.
  Splitting ``u_k`` into a heading change and a (relaxed, real) number of whole turns gives a smooth
  problem that a local solver handles well; its solution is rounded back to whole turns by an exact
  integer search and polished with a bounded Gauss-Newton on the true dynamics.
* ``method="direct"`` (large radii such as ``r = 1``, or per-robot radii): a feasibility phase
  (bounded Levenberg-Marquardt from a random large ``u``, which keeps every robot moving and is
  feasible almost always) followed by an effort phase on the true dynamics, then the same polish.

Every candidate plan is replayed through :func:`stressbot_gym.sim.dynamics.rollout`; the result's
``violation`` is the largest final-position error of that replay, and ``success`` means
``violation <= tol`` with ``u`` inside its bounds.  A failed solve is returned with
``success=False`` and its violation, never as a plan.

Plans are exact for the exact dynamics only.  With ``r = 0.05`` the final positions move up to
~1800 times faster than ``u`` (largest singular value of ``dP/du`` at a paper-scenario plan), so
executing every step with an error of 1e-6 already shifts the goals by ~3e-3 and 1e-3 by ~0.5;
under actuation noise, re-plan from the observed state (NC-CA does).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import time
import warnings
from dataclasses import dataclass, field, fields
from typing import Any, Literal

import numpy as np

from stressbot_gym.planning._nc_core import (
    TWO_PI,
    Clearance,
    EffortProblem,
    SwarmModel,
    bounded_newton,
    diffuse_round,
    effort_alm,
    effort_slsqp,
    effort_trust_constr,
    levenberg_marquardt,
    refine_lattice,
    relaxed_to_lattice,
)
from stressbot_gym.planning._nc_threads import blas_threads
from stressbot_gym.sim.constants import TURNING_RADIUS, U_MAX
from stressbot_gym.sim.dynamics import as_radii, rollout
from stressbot_gym.sim.groups import validate_groups
from stressbot_gym.types import FloatArray, GroupMatrix, IntArray

__all__ = [
    "LATTICE_SLACK",
    "NC_SCALE_OPTIONS",
    "SCALE_FROM_N",
    "NCOptions",
    "NCResult",
    "SwarmModel",
    "bounded_newton",
    "default_n_steps",
    "group_drive_bound",
    "random_sequence",
    "solve_min_effort",
    "whole_turn_fits",
]
# SwarmModel (the fixed-sequence model and its Jacobian) and bounded_newton (the solver's polish) are
# public here because closed-loop planners (stressbot_gym.agents.mpc) correct a remaining plan with the
# solver's own
# Newton step; _nc_core stays private so its other numerics can change freely.

Method = Literal["auto", "lattice", "direct"]
Solver = Literal["auto", "slsqp", "alm", "trust-constr", "ipopt"]

# SLSQP's dense quasi-Newton QP costs O(N^3) per iteration; past this many variables the O(N k)
# augmented Lagrangian is faster (the figures: docs/planners.md, "Solver").
_SLSQP_MAX_VARS = 160
_POLISH_TOL = 1e-10
_ALM_REFINE_ROUNDS = 3
LATTICE_SLACK = 1e-12
"""Relative slack of :func:`whole_turn_fits` (as ``_TURN_SLACK`` in
:mod:`stressbot_gym.options.arithmetic` when it counts whole turns): far above float64's round-off of
``2 pi r`` (~1e-16), far below any radius a scenario means to put beyond the edge."""


@dataclass(frozen=True)
class NCOptions:
    """Tuning knobs of :func:`solve_min_effort` (pass them as keyword arguments).

    Attributes:
        method: ``"lattice"``, ``"direct"`` or ``"auto"`` (lattice when the turning radius is uniform
            and a whole turn ``2*pi*r`` fits in ``u_max`` with room, e.g. the paper's r = 0.05; direct for
            r = 1 and, unless ``clearance`` asks for the lattice, at the edge ``2*pi*r = u_max``).
        solver: effort-phase NLP solver: ``"slsqp"`` (SciPy), ``"alm"`` (augmented Lagrangian over
            SciPy's L-BFGS-B), ``"trust-constr"`` (SciPy), ``"ipopt"`` (CasADi, optional dependency)
            or ``"auto"`` (direct: SLSQP; lattice: SLSQP up to 160 variables, ALM beyond).
        tol: largest accepted final-position error of the replayed plan [length units].
        n_sequences: sequences solved when none is given; the plan of least travel is kept.
        max_sequences: when no sequence reached the goals, new ones are drawn until this many
            (or ``n_sequences``, if larger) have been tried.
        n_restarts: attempts per sequence (fresh random starting points) before giving up on it.
        n_roundings: lattice roundings tried per relaxed solution.
        max_iter: iteration cap of the effort solver (inner iterations for ALM); ``None`` = default.
        time_limit: soft wall-clock budget in seconds for the whole call (``None``: no limit).
            Results then depend on machine speed, so a seed no longer makes them reproducible.
        warm_start: ``(k,)`` controls tried as the first starting point (e.g. the tail of an earlier
            plan when re-planning); only with an explicit ``sequence``.
        blas_threads: OpenBLAS threads while solving (``None``: leave NumPy/SciPy's setting).  The
            matrices are small; with one thread per core, SLSQP ran 55x slower on a loaded 2-core
            machine, so the default is 1 (restored afterwards).
        init: lattice starting point.  ``"random"``: heading changes uniform in ``[0, init_turn]``
            and whole-turn counts uniform in ``[0, 1]``.  ``"group-lp"``: the same heading changes,
            and whole turns that give each group its share of the travel lower bound
            :func:`group_drive_bound` (its total drive spread evenly over its steps).
        init_turn: largest initial heading change per step [rad] (default ``2 pi``).
        steps_per_robot: sequence length ``k = steps_per_robot * n`` when neither ``sequence`` nor
            ``n_steps`` is given (default 8, :func:`default_n_steps`; at least 2).
        lp_rounds: lattice only: after the effort phase, re-allocate the whole turns by a linear
            programme (``lp_rounds`` >= 1) and, for every further round, run the effort phase again
            from there (``max_iter`` 50) and re-allocate again.  With the heading changes fixed, the
            whole turns move the members linearly, so the LP finds the least-travel turns that put
            every robot exactly on its goal for those headings; the effort phase stops as soon as it
            is feasible and leaves 10-15 % of travel there at n >= 30.  0 (default): off.
        adjoint: the augmented Lagrangian gets ``F`` and ``J^T v`` from compiled kernels
            (:mod:`stressbot_gym.planning._nc_kernels`, one pass each way) instead of forming the
            numpy Jacobian: the same problem to round-off, about 20x less time per evaluation
            (``benchmarks/nc_kernels.py``).
        alm_extra_rounds: solver ``"alm"``: outer rounds run after the first feasible one (the
            multipliers keep moving the point towards the least-effort one; the feasible point of
            least cost is kept).  0 (default): stop at the first feasible point.
        lp_insert: with ``lp_rounds``: the whole-turn LP may also insert, before any step, steps of
            any group that change no heading (whole turns only).  At that moment's headings such a
            step moves only its members, linearly, so every round's LP chooses among ``m`` drive
            directions per position instead of one, at no turning cost (column generation on the
            LP's duals keeps it small).  The sequence then grows, by at most ``2 n`` steps a round
            (plus splits of drives above ``u_max``), and the result's ``sequence`` is the one to
            execute, also when a ``sequence`` was given.  Each round's effort phase then starts
            from the LP's duals as multipliers (3 outer rounds of at most 50 iterations), and each
            round's LP from the last one's optimal basis (HiGHS).  False (default): the sequence is
            kept.
        clearance: lattice only: the effort phase also keeps every pair of pivots this far apart
            [length units], as a soft term ``clearance_weight * overlap^2`` sampled at
            ``clearance_samples`` points of every step (:class:`~stressbot_gym.planning._nc_core.Clearance`),
            so that plans cross fewer paths.  NC-CA uses it (``stressbot_gym.agents.ncca``,
            docs/scale.md).  The effort solver is then the augmented Lagrangian, and after rounding the
            heading changes are optimised once more with the term for the rounded whole turns (rounding
            moves a path by about a length unit at n = 30); the polish and the direct last resort ignore
            it, so nothing here makes a plan collision-free.  0 (default): off, NC ignores
            collisions (the paper's).
        clearance_weight: weight of the clearance term [1 / length units]: travel per squared
            length unit of overlap.
        clearance_samples: points per step at which the clearance term is evaluated.
        clearance_box: ``(x_lo, x_hi, y_lo, y_hi)`` [length units]: with ``clearance``, moving
            pivots outside this box are penalised too (the arena shrunk by a robot's radius and a
            margin; a robot that starts or ends outside it may go as far out as it is there).
            ``None`` (default): no walls.
        clearance_circles: ``((x, y, rho), ...)`` [length units]: with ``clearance``, moving pivots
            closer than ``rho`` to ``(x, y)`` are penalised too (circular obstacles, ``rho`` their
            radius plus a robot's and a margin).  Default ``()``.
        clearance_repairs: with ``clearance``, how many times a polished plan that breaks the hard
            limits below is re-shaped: the term's weight times ten, the heading changes
            re-optimised for its whole turns, polished again (default 0: never).  The soft term
            trades overlap against travel; at n = 62 this took NC-CA's first plans from 3 of 8
            collision-free to 6 of 8 (``docs/scale.md``).
        clearance_hard: the hard limit [length units]: a pair of pivots closer than this at any of
            4 points of a step, a moving pivot outside ``clearance_hard_box`` or closer to a
            circle's centre than its ``rho`` less ``(clearance - clearance_hard) / 2``, breaks it
            (a robot that starts or ends outside the box may go as far out as it is there).
            Default 0 (no pair limit).
        clearance_hard_box: ``(x_lo, x_hi, y_lo, y_hi)`` of the hard limit [length units];
            ``None`` (default): ``clearance_box`` grown by ``(clearance - clearance_hard) / 2``.
        lead_room: ``(n,)`` [length units]: robot ``i`` may drive at most ``lead_room[i]`` before its
            first turn (``inf``: no limit).  Those drives all go along its start heading, so a robot
            that starts facing a wall or a neighbour close by can only get away by turning first;
            the soft clearance term cannot make the drives small enough once they are rounded to
            whole turns.  Each of robot ``i``'s ``f_i`` leading steps is capped at
            ``lead_room[i] / f_i``, in the relaxation, the rounding and the polish.  NC-CA sets it
            from the free length along each robot's heading (``stressbot_gym.agents.ncca``,
            docs/scale.md).  Not with ``lp_insert`` (inserted steps would drive the capped robots).  ``None``
            (default): no caps.
        scale: which settings the options not given take.  ``None`` (default): by swarm size, the
            large-swarm settings :data:`NC_SCALE_OPTIONS` from :data:`SCALE_FROM_N` robots on when the
            solver draws its own sequences (no ``sequence`` given), else the defaults above.
            ``True``: :data:`NC_SCALE_OPTIONS` at any size; ``False``: the defaults above at any size
            (the first solver).  Options given explicitly always win over either set; with
            ``lead_room`` the set's ``lp_insert`` is left out (the two cannot be combined).
    """

    method: Method = "auto"
    solver: Solver = "auto"
    tol: float = 1e-6
    n_sequences: int = 1
    max_sequences: int = 6
    n_restarts: int = 3
    n_roundings: int = 4
    max_iter: int | None = None
    time_limit: float | None = None
    warm_start: FloatArray | None = field(default=None, repr=False)
    blas_threads: int | None = 1
    init: Literal["random", "group-lp"] = "random"
    init_turn: float = 2.0 * np.pi
    steps_per_robot: int = 8
    lp_rounds: int = 0
    adjoint: bool = False
    alm_extra_rounds: int = 0
    lp_insert: bool = False
    clearance: float = 0.0
    clearance_weight: float = 10.0
    clearance_samples: int = 4
    clearance_box: tuple[float, float, float, float] | None = None
    clearance_circles: tuple[tuple[float, float, float], ...] = ()
    clearance_repairs: int = 0
    clearance_hard: float = 0.0
    clearance_hard_box: tuple[float, float, float, float] | None = None
    lead_room: tuple[float, ...] | None = None
    scale: bool | None = None


NC_SCALE_OPTIONS: dict[str, Any] = {"adjoint": True, "steps_per_robot": 6, "lp_rounds": 20, "lp_insert": True}
"""``solve_min_effort(..., **NC_SCALE_OPTIONS)``: the solver's large-swarm settings (``docs/scale.md``).
With ``lp_insert`` the plan's sequence grows (9 to 20 steps per robot instead of 6 on the benchmark):
execute ``result.sequence``.  The solver takes them by itself from :data:`SCALE_FROM_N` robots on
(``scale=None``, :class:`NCOptions`); ``scale=False`` keeps the defaults, the baseline of
``benchmarks/scale.py``.  Not NC-CA's preset :data:`stressbot_gym.agents.ncca.NCCA_SCALE`."""


def __getattr__(name: str) -> Any:
    # The preset's first name, shared with NC-CA's policy preset until the two were told apart.
    if name != "SCALE_OPTIONS":
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    warnings.warn(
        "stressbot_gym.planning.nc.SCALE_OPTIONS is deprecated: use NC_SCALE_OPTIONS (the same dict)",
        DeprecationWarning,
        stacklevel=2,
    )
    return NC_SCALE_OPTIONS


SCALE_FROM_N: int = 38
"""Swarm size from which :func:`solve_min_effort` takes :data:`NC_SCALE_OPTIONS` unless told otherwise
(``scale``).  On held-out cases (``benchmarks/nc_auto_scale.py``, docs/presets.md) they always travelled
less (4 % at n = 14, 20 % at 30, 26-34 % from 38 to 126), but were faster only from about 38 robots on:
in 13 of the 15 cases at n = 38, 46, 54, 62 and 126 (median time 0.70-1.03 times the defaults'),
against 2 of 6 at n = 31 and 34 and none at 14 and 30 (1.26-1.74 times at 14 and 30)."""


def _settings(options: dict[str, Any], n_robots: int, own_sequences: bool) -> dict[str, Any]:
    """``options`` over the settings their ``scale`` picks for ``n_robots`` robots (see :class:`NCOptions`).

    The defaults are the :class:`NCOptions` fields themselves, so below :data:`SCALE_FROM_N`, or with
    ``scale=False``, the options pass unchanged and a solve is what it was before ``scale`` existed.
    """
    scale = options.get("scale")
    if scale is not None and not isinstance(scale, (bool, np.bool_)):
        raise ValueError(f"scale must be True, False or None (by swarm size), got {scale!r}")
    if scale is None:
        scale = own_sequences and n_robots >= SCALE_FROM_N
    if not scale:
        return options
    base = dict(NC_SCALE_OPTIONS)
    if options.get("lead_room") is not None:
        base.pop("lp_insert")  # inserted steps would drive the capped robots: lead_room wins
    return {**base, **options}


def group_drive_bound(groups: GroupMatrix, distances: FloatArray) -> tuple[float, FloatArray]:
    """Least travel of any group-based plan: ``(bound, D)`` with ``D`` the drive of every group.

    A robot drives only while one of its groups is active, and each active step drives every member
    by the same ``u``; so robot j's path length is ``sum_{g owns j} D_g`` (``D_g``: the summed ``u`` of
    group g's steps) and must reach its straight-line distance ``d_j``, while the travel is
    ``sum_g |G_g| D_g``.  The linear programme ``min sum_g |G_g| D_g`` s.t. ``A^T D >= d, D >= 0``
    therefore bounds the travel of every plan from below, whatever the sequence or solver; it is
    1.5 times the straight-line bound at n = 5 and grows with the number of groups (about 3 at
    n = 30 and 4.4 at n = 254 on the registered cases, ``benchmarks/scale.py``).
    """
    from scipy.optimize import linprog

    A = np.asarray(groups, dtype=np.float64)
    d = np.asarray(distances, dtype=np.float64)
    res = linprog(A.sum(axis=1), A_ub=-A.T, b_ub=-d, bounds=(0.0, None), method="highs")
    if res.status != 0:  # cannot happen: every robot belongs to a group, so large D is feasible
        raise RuntimeError(f"group-drive LP failed: {res.message}")
    return float(res.fun), np.asarray(res.x, dtype=np.float64)


@dataclass(frozen=True)
class NCResult:
    """Outcome of :func:`solve_min_effort`.  Arrays are read-only.

    Attributes:
        success: the replayed plan reaches every goal within ``tol`` and ``0 <= u <= u_max``.
        u: ``(k,)`` control inputs (the best attempt's, also when ``success`` is False).
        sequence: ``(k,)`` 0-based group index of every step.
        travel: ``sum_k |G_nu_k| * u_k`` [length units].
        violation: largest final-position error of the replay through ``dynamics.rollout``.
        positions: ``(k+1, n, 2)`` replayed trajectory (row 0 is the start).
        headings: ``(k+1, n)`` replayed headings in ``[0, 2*pi)``.
        solve_time: wall-clock seconds of the whole call.
        n_attempts: local solves started (over all sequences).
        n_sequences: activation sequences tried.
        method: ``"lattice"``, ``"direct"`` or ``"trivial"`` (goals already reached).
        solver: effort solver used.
        tol: the tolerance ``success`` was judged with.
        message: human-readable summary.
    """

    success: bool
    u: FloatArray
    sequence: IntArray
    travel: float
    violation: float
    positions: FloatArray
    headings: FloatArray
    solve_time: float
    n_attempts: int
    n_sequences: int
    method: str
    solver: str
    tol: float
    message: str


def default_n_steps(n_robots: int) -> int:
    """Default sequence length ``8 n``: 40 steps for the paper's 5-robot cases, 4x the 2n equations."""
    return 8 * int(n_robots)


def random_sequence(n_groups: int, n_steps: int, rng: np.random.Generator) -> IntArray:
    """A uniformly random activation sequence without immediate repeats (0-based groups).

    Two consecutive steps of the same group merge into one (same members drive straight on, the
    others keep turning), so repeats only waste degrees of freedom.
    """
    if n_groups < 1 or n_steps < 1:
        raise ValueError(f"need n_groups >= 1 and n_steps >= 1, got {n_groups} and {n_steps}")
    if n_groups == 1:
        return np.zeros(n_steps, dtype=np.int64)
    seq = np.empty(n_steps, dtype=np.int64)
    seq[0] = rng.integers(n_groups)
    # A shift of 1..m-1 (mod m) picks uniformly among the other groups.
    shifts = rng.integers(1, n_groups, size=n_steps - 1)
    for i in range(1, n_steps):
        seq[i] = (seq[i - 1] + shifts[i - 1]) % n_groups
    return seq


# ----------------------------------------------------------------------------------------------
# validation
# ----------------------------------------------------------------------------------------------
def _as_float_array(name: str, value: Any, shape: tuple[int, ...]) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got non-finite entries")
    return arr


def _parse_options(options: dict[str, Any]) -> NCOptions:
    known = {f.name for f in fields(NCOptions)}
    unknown = sorted(set(options) - known)
    if unknown:
        raise TypeError(f"solve_min_effort got unknown option(s) {unknown}; known options: {sorted(known)}")
    opts = NCOptions(**options)
    if opts.method not in ("auto", "lattice", "direct"):
        raise ValueError(f"method must be 'auto', 'lattice' or 'direct', got {opts.method!r}")
    if opts.solver not in ("auto", "slsqp", "alm", "trust-constr", "ipopt"):
        raise ValueError(f"solver must be one of auto, slsqp, alm, trust-constr, ipopt; got {opts.solver!r}")
    if opts.solver == "ipopt" and importlib.util.find_spec("casadi") is None:
        raise ImportError(
            "solver='ipopt' needs CasADi, an optional dependency: pip install 'stressbot-gym[casadi]' "
            "(the default solvers need only SciPy)"
        )
    if not (np.isfinite(opts.tol) and opts.tol > 0):
        raise ValueError(f"tol must be finite and > 0, got {opts.tol!r}")
    if int(opts.steps_per_robot) != opts.steps_per_robot or opts.steps_per_robot < 2:
        raise ValueError(f"steps_per_robot must be an integer >= 2, got {opts.steps_per_robot!r}")
    if int(opts.lp_rounds) != opts.lp_rounds or opts.lp_rounds < 0:
        raise ValueError(f"lp_rounds must be an integer >= 0, got {opts.lp_rounds!r}")
    if not isinstance(opts.lp_insert, (bool, np.bool_)):
        raise ValueError(f"lp_insert must be True or False, got {opts.lp_insert!r}")
    if int(opts.alm_extra_rounds) != opts.alm_extra_rounds or opts.alm_extra_rounds < 0:
        raise ValueError(f"alm_extra_rounds must be an integer >= 0, got {opts.alm_extra_rounds!r}")
    for name in ("n_sequences", "max_sequences", "n_restarts", "n_roundings"):
        v = getattr(opts, name)
        if int(v) != v or v < 1:
            raise ValueError(f"{name} must be a positive integer, got {v!r}")
    if opts.max_iter is not None and (int(opts.max_iter) != opts.max_iter or opts.max_iter < 1):
        raise ValueError(f"max_iter must be a positive integer or None, got {opts.max_iter!r}")
    if opts.blas_threads is not None and (
        int(opts.blas_threads) != opts.blas_threads or opts.blas_threads < 1
    ):
        raise ValueError(f"blas_threads must be a positive integer or None, got {opts.blas_threads!r}")
    if opts.time_limit is not None and not (np.isfinite(opts.time_limit) and opts.time_limit > 0):
        raise ValueError(f"time_limit must be > 0 seconds or None, got {opts.time_limit!r}")
    for name in ("clearance", "clearance_weight"):
        v = getattr(opts, name)
        if not (isinstance(v, (int, float)) and np.isfinite(v) and v >= 0):
            raise ValueError(f"{name} must be a finite number >= 0 [length units], got {v!r}")
    if int(opts.clearance_samples) != opts.clearance_samples or opts.clearance_samples < 1:
        raise ValueError(f"clearance_samples must be a positive integer, got {opts.clearance_samples!r}")
    for name in ("clearance_box", "clearance_hard_box"):
        box = getattr(opts, name)
        if box is not None and not (
            len(box) == 4 and all(np.isfinite(b) for b in box) and box[0] <= box[1] and box[2] <= box[3]
        ):
            raise ValueError(f"{name} must be (x_lo, x_hi, y_lo, y_hi) with lo <= hi, got {tuple(box)!r}")
    try:
        circles = np.array(opts.clearance_circles, dtype=np.float64).reshape(-1, 3)
    except (TypeError, ValueError):
        raise ValueError(
            f"clearance_circles must be a sequence of (x, y, rho) triples, got {opts.clearance_circles!r}"
        ) from None
    if not np.isfinite(circles).all() or (circles[:, 2] < 0).any():
        raise ValueError(f"clearance_circles must be finite (x, y, rho >= 0), got {opts.clearance_circles!r}")
    if opts.clearance > 0 and opts.solver not in ("auto", "alm"):
        raise ValueError(f"clearance needs solver 'alm' (or 'auto'), got solver={opts.solver!r}")
    if int(opts.clearance_repairs) != opts.clearance_repairs or opts.clearance_repairs < 0:
        raise ValueError(f"clearance_repairs must be an integer >= 0, got {opts.clearance_repairs!r}")
    hard = opts.clearance_hard
    if not (isinstance(hard, (int, float)) and np.isfinite(hard) and 0 <= hard <= max(opts.clearance, 0)):
        raise ValueError(
            f"clearance_hard must be a number in [0, clearance = {opts.clearance!r}], got {hard!r}"
        )
    if opts.lead_room is not None:
        try:
            room = np.array(opts.lead_room, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"lead_room must be a sequence of numbers, got {opts.lead_room!r}") from None
        if room.ndim != 1 or np.isnan(room).any() or (room < 0).any():
            raise ValueError(
                f"lead_room must be a 1-d sequence of numbers >= 0 (or inf), got {opts.lead_room!r}"
            )
        if opts.lp_insert:
            raise ValueError(
                "lead_room cannot be combined with lp_insert (inserted steps would drive capped robots)"
            )
    if opts.init not in ("random", "group-lp"):
        raise ValueError(f"init must be 'random' or 'group-lp', got {opts.init!r}")
    if not (isinstance(opts.init_turn, (int, float)) and 0 < opts.init_turn <= 2.0 * np.pi):
        raise ValueError(f"init_turn must be in (0, 2 pi] [rad], got {opts.init_turn!r}")
    return opts


def _validate(
    starts: Any,
    headings: Any,
    goals: Any,
    groups: Any,
    sequence: Any,
    n_steps: int | None,
    u_max: float,
    turning_radius: Any,
    steps_per_robot: int = 8,
) -> tuple[FloatArray, FloatArray, FloatArray, GroupMatrix, IntArray | None, int, float, FloatArray]:
    p0 = np.asarray(starts, dtype=np.float64)
    if p0.ndim != 2 or p0.shape[1] != 2 or p0.shape[0] < 1:
        raise ValueError(f"starts must be an (n, 2) array of robot positions, got shape {p0.shape}")
    n = p0.shape[0]
    p0 = _as_float_array("starts", p0, (n, 2))
    g = np.asarray(goals, dtype=np.float64)
    if g.ndim != 2 or g.shape[1] != 2:
        raise ValueError(f"goals must be an (n, 2) array, got shape {g.shape}")
    if g.shape[0] != n:
        raise ValueError(f"got {g.shape[0]} goals for {n} robots; expected one goal per robot")
    g = _as_float_array("goals", g, (n, 2))
    th = _as_float_array("headings", headings, (n,))
    grp = validate_groups(groups)
    if grp.shape[1] != n:
        raise ValueError(f"groups must be (n_groups, {n}) for {n} robots, got shape {grp.shape}")
    m = grp.shape[0]
    if not (isinstance(u_max, (int, float, np.integer, np.floating)) and np.isfinite(u_max) and u_max > 0):
        raise ValueError(f"u_max must be a finite number > 0, got {u_max!r}")
    radii = as_radii(turning_radius, n)
    seq: IntArray | None = None
    if sequence is not None:
        s = np.asarray(sequence)
        if s.ndim != 1 or s.size == 0:
            raise ValueError(f"sequence must be a non-empty 1-D array of group indices, got shape {s.shape}")
        if not np.issubdtype(s.dtype, np.integer):
            if not (np.all(np.isfinite(s)) and np.all(s == np.round(s))):
                raise ValueError("sequence must hold integer group indices")
        seq = s.astype(np.int64)
        bad = (seq < 0) | (seq >= m)
        if bad.any():
            raise ValueError(
                f"sequence holds group {int(seq[bad][0])} at step {int(np.argmax(bad))}; "
                f"expected 0-based groups in [0, {m})"
            )
        if n_steps is not None and int(n_steps) != seq.size:
            raise ValueError(f"n_steps={n_steps} disagrees with the sequence length {seq.size}")
        k = seq.size
    else:
        k = steps_per_robot * n if n_steps is None else n_steps
        if int(k) != k or k < 1:
            raise ValueError(f"n_steps must be a positive integer, got {n_steps!r}")
        k = int(k)
    if k < 2 * n:
        raise ValueError(
            f"a sequence of {k} steps cannot place {n} robots: the goals are {2 * n} equations, "
            f"so at least 2n = {2 * n} steps are needed (default {default_n_steps(n)})"
        )
    return p0, th, g, grp, seq, k, float(u_max), radii


# ----------------------------------------------------------------------------------------------
# solving
# ----------------------------------------------------------------------------------------------
@dataclass
class _Candidate:
    u: FloatArray
    error: float
    travel: float
    sequence: IntArray | None = None  # set when the attempt changed the sequence (lp_insert)


def _polish_tol(opts: NCOptions) -> float:
    """Residual the polish aims for: far below ``tol`` so the replay's round-off cannot matter."""
    return min(_POLISH_TOL, opts.tol)


def _accept_tol(opts: NCOptions) -> float:
    """Residual at which a candidate counts as solved internally (1% of ``tol``).

    Large swarms cannot always reach the polish target: headings summed over thousands of steps
    carry ~1e-12 rad of round-off, which long paths turn into ~1e-10 of position error.
    """
    return max(_polish_tol(opts), 1e-2 * opts.tol)


def whole_turn_fits(r: float, u_max: float) -> bool:
    """Whether one whole turn ``2 pi r`` [length units] fits into one step's ``u_max`` [length units].

    The comparison allows a relative slack of :data:`LATTICE_SLACK`: the RL ladder's
    ``r = u_max / (2 pi)`` (one whole turn costs exactly ``u_max``) gives ``2 pi r = 3.5000000000000004``
    for ``u_max = 3.5`` in float64, and that round-off must not refuse NC's clearance term, which needs
    the lattice method.
    """
    return bool(TWO_PI * float(r) <= float(u_max) * (1.0 + LATTICE_SLACK))


def _room_for_whole_turns(r: float, u_max: float) -> bool:
    """Whether ``2 pi r`` is below ``u_max`` beyond round-off, so the lattice's whole-turn count ``w`` has
    room (``w_max > 0``); at the edge ``2 pi r = u_max`` (the RL ladder) it has none."""
    return bool(TWO_PI * float(r) < float(u_max) * (1.0 - LATTICE_SLACK))


def _choose_method(opts: NCOptions, model: SwarmModel) -> str:
    if opts.method != "auto":
        if opts.method == "lattice" and not model.uniform_radius:
            raise ValueError("method='lattice' needs one turning radius shared by all robots")
        return opts.method
    if not model.uniform_radius:
        return "direct"
    # Measured (benchmarks/nc_paper.py): the lattice relaxation beats the direct method on travel as long as
    # a whole turn 2*pi*r fits into u_max with room (r < 0.557 for u_max = 3.5).  At the edge, the RL
    # ladder's r = u_max / (2 pi), it has no whole turn to use (w_max = 0) and the direct method measured
    # better: NC-CA travelled 11-22 % more on the ladder's rungs with the lattice (docs/planners.md,
    # "Method").  The clearance term exists only in the lattice's effort phase, so a plan that asks for it
    # takes the lattice up to the edge (whole_turn_fits, whose slack absorbs 2 pi r's round-off).
    if _room_for_whole_turns(model.r, model.u_max):
        return "lattice"
    if opts.clearance > 0 and whole_turn_fits(model.r, model.u_max):
        return "lattice"
    return "direct"


def _choose_solver(opts: NCOptions, method: str, n_vars: int) -> str:
    if opts.solver != "auto":
        return opts.solver
    if opts.clearance > 0 and method == "lattice":
        return "alm"  # the only effort solver that takes the clearance term
    # From a feasible start on the true dynamics (direct), the augmented Lagrangian stalls on the
    # ill-conditioned long-path Jacobian while SLSQP keeps improving, so direct always uses SLSQP.
    if method == "direct":
        return "slsqp"
    return "slsqp" if n_vars <= _SLSQP_MAX_VARS else "alm"


def _run_effort(
    solver: str,
    problem: EffortProblem,
    x0: FloatArray,
    opts: NCOptions,
    deadline: float | None,
    feas_tol: float,
    casadi_builder: Any,
    lam0: FloatArray | None = None,
) -> FloatArray:
    if solver == "slsqp":
        return effort_slsqp(problem, x0, max_iter=opts.max_iter or 50, deadline=deadline)
    if solver == "alm":
        return effort_alm(
            problem,
            x0,
            max_iter=opts.max_iter or 200,
            feas_tol=feas_tol,
            deadline=deadline,
            extra_rounds=opts.alm_extra_rounds,
            lam0=lam0,
            # From an LP round's feasible point and duals a few rounds find the new headings; the
            # next LP restores feasibility exactly, so chasing it here would only cost time.
            max_rounds=40 if lam0 is None else _ALM_REFINE_ROUNDS,
        )
    if solver == "trust-constr":
        return effort_trust_constr(problem, x0, max_iter=opts.max_iter or 300, deadline=deadline)
    if solver == "ipopt":
        return casadi_builder(x0, opts.max_iter or 500)
    raise ValueError(f"unknown solver {solver!r}")


def _lattice_attempt(
    model: SwarmModel,
    rng: np.random.Generator,
    opts: NCOptions,
    solver: str,
    deadline: float | None,
    x0: FloatArray | None,
) -> _Candidate | None:
    given = model
    if x0 is None:
        x0 = _lattice_start(model, rng, opts)

    def effort(
        model: SwarmModel, x: FloatArray, run_opts: NCOptions, lam0: FloatArray | None = None
    ) -> FloatArray:
        lo, hi = model.relaxed_bounds()
        vjp = model.relaxed_residual_vjp if opts.adjoint else None
        penalty = model.clearance_penalty if model.clearance is not None else None
        problem = EffortProblem(model.relaxed_cost(), model.relaxed_residual_jacobian, lo, hi, vjp, penalty)

        def ipopt(x_init: FloatArray, max_iter: int) -> FloatArray:
            from stressbot_gym.planning._nc_casadi import solve_relaxed_ipopt

            return solve_relaxed_ipopt(model, x_init, max_iter=max_iter)

        # The rounding adds an error of about L/2 per step anyway, so 1e-2 is as good as exact here.
        return _run_effort(solver, problem, x, run_opts, deadline, 1e-2, ipopt, lam0)

    x = effort(model, x0, opts)
    if not np.all(np.isfinite(x)):
        return None
    lam: FloatArray | None = None
    basis: _Basis | None = None
    # At the edge 2 pi r = u_max (w_max = 0) there is no whole turn for the LP to allocate, and an inserted
    # drive could not be split into steps of at most w_max turns.
    for r in range(opts.lp_rounds if model.w_max > 0.0 else 0):
        if opts.lp_insert:
            if r > 0:
                if deadline is not None and time.perf_counter() > deadline:
                    break
                x_try = effort(model, x, dataclasses.replace(opts, max_iter=50), lam)
            else:
                x_try = x
            step = _insertion_lp(model, x_try, basis=basis)
            if step is None:  # the LP found no whole turns for these headings: keep the last plan
                if r == 0:
                    break
                continue
            model, x, lam, basis = step
            continue
        if r > 0:
            if deadline is not None and time.perf_counter() > deadline:
                break
            x = effort(model, x, dataclasses.replace(opts, max_iter=50))
        x = _whole_turn_lp(model, x)
    k = model.k
    phi = np.clip(x[:k], 0.0, 2.0 * np.pi)
    w = x[k:]
    best: _Candidate | None = None
    ulo, uhi = np.zeros(k), model.u_hi.copy()
    sequence = None if model is given else model.sequence
    for v in range(opts.n_roundings):
        order = None if v == 0 else rng.permutation(k)
        if v == 0 and model.clearance is not None:
            # In step order the carried error is every robot's position error so far, so the rounded
            # path stays near the relaxed one that the clearance term shaped.
            order = np.arange(k)
        N = refine_lattice(model, phi, diffuse_round(model, phi, w, order))
        phi_v = phi if model.clearance is None else _clearance_headings(model, phi, N, opts, deadline)
        u, ok = bounded_newton(
            model.residual_jacobian, model.r * phi_v + model.lattice * N, ulo, uhi, tol=_polish_tol(opts)
        )
        if model.clearance is not None and opts.clearance_repairs:
            u = _repair_clearance(model, u, ulo, uhi, opts, deadline)
        cand = _Candidate(u, float(np.max(np.abs(model.residual(u)))), model.travel(u), sequence)
        if best is None or cand.error < best.error:
            best = cand
        if ok or cand.error <= _accept_tol(opts):
            return cand
    return best


def _repair_clearance(
    model: SwarmModel,
    u: FloatArray,
    ulo: FloatArray,
    uhi: FloatArray,
    opts: NCOptions,
    deadline: float | None,
) -> FloatArray:
    """``u`` re-shaped towards the clearance term's hard limit (``NCOptions.clearance_repairs``).

    Each round multiplies the term's weight by ten and re-optimises the heading changes for the
    plan's whole turns (:func:`_clearance_headings`), then polishes again.  Stops at a plan within
    the limit, a failed polish or the deadline, and returns the polished plan that broke the limit
    least.  The soft term trades overlap against travel: at n = 62, 5 of 8 first plans of NC-CA
    still predicted a collision without the repairs, 2 with them (``docs/scale.md``).
    """
    soft = model.clearance
    assert soft is not None
    k = model.k
    x = relaxed_to_lattice(model, u)
    best = (model.clearance_violation(x), u)
    try:
        for _ in range(opts.clearance_repairs):
            if best[0] <= 0.0 or (deadline is not None and time.perf_counter() > deadline):
                break
            model.clearance = dataclasses.replace(model.clearance, weight=10.0 * model.clearance.weight)
            phi = _clearance_headings(model, x[:k], x[k:], opts, deadline)
            u2, ok = bounded_newton(
                model.residual_jacobian,
                model.r * phi + model.lattice * x[k:],
                ulo,
                uhi,
                tol=_polish_tol(opts),
            )
            if not ok and float(np.max(np.abs(model.residual(u2)))) > _accept_tol(opts):
                break
            x = relaxed_to_lattice(model, u2)
            v = model.clearance_violation(x)
            if v < best[0]:
                best = (v, u2)
    finally:
        model.clearance = soft
    return best[1]


def _clearance_headings(
    model: SwarmModel, phi: FloatArray, N: FloatArray, opts: NCOptions, deadline: float | None
) -> FloatArray:
    """Heading changes re-optimised with the clearance term for the rounded whole turns ``N``.

    Rounding moves every step's drive by up to ``L / 2``, and the errors random-walk along a
    member's path (about a length unit at n = 30), more than the clearance the relaxation kept.
    With integer turns the relaxation *is* the true model, so the same augmented Lagrangian over
    ``phi`` alone, ``w`` fixed at ``N``, shapes the paths that will be executed.
    """
    k = model.k
    lo, hi = model.relaxed_bounds()
    lo[k:] = hi[k:] = N
    # r phi + L N <= u_hi for every phi in the box (N came from lattice_max, so phi fits).
    hi[:k] = np.minimum(hi[:k], np.maximum((model.u_hi - model.lattice * N) / model.r, 0.0))
    x0 = np.concatenate((np.clip(phi, lo[:k], hi[:k]), N))
    problem = EffortProblem(
        model.relaxed_cost(),
        model.relaxed_residual_jacobian,
        lo,
        hi,
        model.relaxed_residual_vjp if opts.adjoint else None,
        model.clearance_penalty,
    )
    x = effort_alm(
        problem, x0, max_iter=opts.max_iter or 200, feas_tol=1e-3, deadline=deadline, max_rounds=10
    )
    return np.clip(x[:k], lo[:k], hi[:k]) if np.all(np.isfinite(x)) else phi


def _whole_turn_system(model: SwarmModel, phi: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``(A, rhs)``: with heading changes ``phi`` the relaxation ends on the goals iff ``A w = rhs``.

    ``A`` (``(2n, k)``) holds ``L e(theta)`` of every step's members, ``rhs`` the goal offsets less
    the ``r phi`` drive of the turns.
    """
    A = model.lattice_columns(phi)
    return A, (model.goals - model.starts).ravel() - A @ (model.r * phi / model.lattice)


def _whole_turn_lp(model: SwarmModel, x: FloatArray) -> FloatArray:
    """``x = (phi, w)`` with ``w`` replaced by the least-travel whole turns for the headings of ``phi``.

    For fixed heading changes the final positions are linear in ``w`` (a whole turn moves only the
    members, by ``L e(theta)``), so ``min cost @ w`` s.t. the relaxed model ends exactly on the goals,
    ``0 <= w <= w_max``, is a linear programme.  Returns ``x`` unchanged if it has no solution.
    """
    from scipy.optimize import linprog

    k = model.k
    phi = x[:k]
    G, rhs = _whole_turn_system(model, phi)
    w_hi = model.relaxed_bounds()[1][k:]
    bounds = np.stack((np.zeros(k), w_hi), axis=1)
    res = linprog(model.cost, A_eq=G, b_eq=rhs, bounds=bounds, method="highs")
    if res.status != 0:
        return x
    return np.concatenate((phi, np.clip(res.x, 0.0, w_hi)))


_Basis = tuple[IntArray, IntArray]  # HiGHS basis status codes of an LP's columns and rows


class _ColumnLP:
    """``min c @ w`` s.t. ``A w = rhs``, ``0 <= w <= upper``, grown by columns (column generation).

    HiGHS through highspy rather than :func:`scipy.optimize.linprog`, which always starts afresh:
    after new columns the simplex goes on from the last basis, and a round's LP can start from the
    previous round's basis (:meth:`set_basis`), so a pass costs a fraction of a fresh solve.
    """

    def __init__(self, rhs: FloatArray) -> None:
        import highspy

        self._highspy = highspy
        self.at_upper = int(highspy.HighsBasisStatus.kUpper)  # status code of a column at its bound
        self.h = highspy.Highs()
        self.h.setOptionValue("output_flag", False)
        self.h.setOptionValue("random_seed", 0)
        rhs = np.asarray(rhs, dtype=np.float64)
        none = np.zeros(0, np.int32)
        self.h.addRows(len(rhs), rhs, rhs, 0, np.zeros(len(rhs), np.int32), none, np.zeros(0))

    def add(self, cost: FloatArray, cols: FloatArray, upper: float | None) -> None:
        """Dense columns ``cols`` (``(rows, c)``) of cost ``cost`` and bounds ``[0, upper]`` (None: none)."""
        c = cols.shape[1]
        nz = cols.T != 0.0  # column-major order: the entries of column 0, then column 1, ...
        starts = np.concatenate(([0], np.cumsum(nz.sum(axis=1))[:-1])).astype(np.int32)
        index = np.nonzero(nz)[1].astype(np.int32)
        hi = np.full(c, self._highspy.kHighsInf if upper is None else float(upper))
        self.h.addCols(
            c, np.asarray(cost, np.float64), np.zeros(c), hi, int(index.size), starts, index, cols.T[nz]
        )

    def solve(self) -> tuple[FloatArray, FloatArray] | None:
        """``(w, y)`` at the optimum (``y`` the row duals, d cost / d rhs), None when there is none."""
        self.h.run()
        if self.h.getModelStatus() != self._highspy.HighsModelStatus.kOptimal:
            return None
        sol = self.h.getSolution()
        return np.asarray(sol.col_value, dtype=np.float64), np.asarray(sol.row_dual, dtype=np.float64)

    def basis(self) -> _Basis:
        """The last solve's basis: status codes (``HighsBasisStatus``) of the columns and the rows."""
        b = self.h.getBasis()
        return (
            np.array([int(v) for v in b.col_status], dtype=np.int64),
            np.array([int(v) for v in b.row_status], dtype=np.int64),
        )

    def set_basis(self, basis: _Basis) -> None:
        """Start the next solve from ``basis``; HiGHS repairs it (alien) if it is not a square one."""
        hs = self._highspy
        b = hs.HighsBasis()
        b.col_status = [hs.HighsBasisStatus(int(v)) for v in basis[0]]
        b.row_status = [hs.HighsBasisStatus(int(v)) for v in basis[1]]
        b.alien = True
        b.valid = True
        self.h.setBasis(b)


def _insertion_lp(
    model: SwarmModel, x: FloatArray, basis: _Basis | None = None
) -> tuple[SwarmModel, FloatArray, FloatArray, _Basis] | None:
    """:func:`_whole_turn_lp` that may also insert heading-neutral steps (``NCOptions.lp_insert``).

    Before step ``k`` every robot faces ``theta(k)``; a step of group ``g`` with ``phi = 0`` and
    ``w`` whole turns moves g's members by ``w L e(theta(k))`` and turns nobody, so it is one more
    linear column, of cost ``|G_g| w``.  All ``k m`` such columns are candidates; column generation
    adds those whose reduced cost on the LP's duals is negative (the ``2 n`` most negative a pass)
    until none is.  Inserted columns have no upper bound: a drive above ``w_max``
    becomes several steps.  Returns ``(model, x, lam, basis)`` of the new sequence (the same model
    when nothing is inserted), ``lam`` the LP's duals as multipliers of the augmented Lagrangian's
    residual and ``basis`` the optimal basis carried over to the new sequence's steps, or None when
    the LP has no solution.  ``basis``: the one a previous call returned for ``model``; the next
    round's headings differ a little, so its simplex starts near the optimum (a fraction of the
    iterations of a fresh solve).
    """
    k, n = model.k, model.n
    m = model.groups.shape[0]
    phi = x[:k]
    grp = np.asarray(model.groups, dtype=np.float64)
    sizes = grp.sum(axis=1)
    H = model.step_headings(phi)  # (k, n): headings before every step
    C, S = np.cos(H), np.sin(H)
    base, rhs = _whole_turn_system(model, phi)
    lp = _ColumnLP(rhs)
    lp.add(model.cost, base, model.w_max)
    if basis is not None and len(basis[0]) == k:
        lp.set_basis(basis)
    chosen = np.zeros((k, m), dtype=bool)
    picked: list[tuple[int, int]] = []

    def offer(cells: IntArray) -> None:
        ks, gs = cells // m, cells % m
        chosen[ks, gs] = True
        picked.extend(zip(ks.tolist(), gs.tolist(), strict=True))
        cols = np.empty((2 * n, len(cells)))
        cols[0::2] = (grp[gs] * C[ks]).T * model.lattice
        cols[1::2] = (grp[gs] * S[ks]).T * model.lattice
        lp.add(sizes[gs], cols, None)

    sol = None
    for _ in range(200):  # column generation ends long before (each pass adds <= 2 n columns)
        sol = lp.solve()
        if sol is None:
            if picked:  # columns only widen the LP, so this is HiGHS giving up, not infeasibility
                return None
            # The sequence alone cannot reach the goals with these headings: offer every column.
            offer(np.arange(k * m))
            continue
        y = sol[1]
        # Reduced cost of "g drives one whole turn before step k": |G_g| - L sum_{j in g} <y_j, e_jk>.
        gain = (C * y[0::2] + S * y[1::2]) @ grp.T * model.lattice
        reduced = sizes[None, :] - gain
        reduced[chosen] = np.inf
        flat = np.flatnonzero(reduced.ravel() < -1e-9 * max(1.0, float(sizes.max())))
        if flat.size == 0:
            break
        offer(flat[np.argsort(reduced.ravel()[flat], kind="stable")[: 2 * n]])
    assert sol is not None
    xs, y = sol
    w_base = np.clip(xs[:k], 0.0, model.w_max)
    inserted: dict[int, list[tuple[int, float, int]]] = {}
    for j, ((kk, gg), v) in enumerate(zip(picked, xs[k:], strict=True)):
        if v > 1e-12:
            inserted.setdefault(kk, []).append((gg, float(v), j))
    # d(cost)/d(rhs) of the LP, in the relaxed cost's units (L |G| per whole turn): the residual is
    # F = A w - rhs, so the augmented Lagrangian's multipliers are -L y.
    lam = -model.lattice * y
    col_status, row_status = lp.basis()
    if not inserted:
        return model, np.concatenate((phi, w_base)), lam, (col_status[:k], row_status)
    seq: list[int] = []
    new_phi: list[float] = []
    new_w: list[float] = []
    status: list[int] = []
    for kk in range(k):
        for gg, v, j in sorted(inserted.get(kk, [])):
            parts = int(np.ceil(v / model.w_max - 1e-12))
            seq.extend([gg] * parts)
            new_phi.extend([0.0] * parts)
            new_w.extend([v / parts] * parts)
            # The basis reads a split drive as full parts at the bound and the rest basic.
            status.extend([lp.at_upper] * (parts - 1) + [int(col_status[k + j])])
        seq.append(int(model.sequence[kk]))
        new_phi.append(float(phi[kk]))
        new_w.append(float(w_base[kk]))
        status.append(int(col_status[kk]))
    grown = SwarmModel(
        model.starts,
        model.headings,
        model.goals,
        model.groups,
        np.array(seq, dtype=np.int64),
        model.u_max,
        model.radii,
        model.clearance,
    )
    return grown, np.concatenate((new_phi, new_w)), lam, (np.array(status, dtype=np.int64), row_status)


def _lattice_start(model: SwarmModel, rng: np.random.Generator, opts: NCOptions) -> FloatArray:
    """Starting point ``(phi, w)`` of a lattice attempt (see ``NCOptions.init``)."""
    k = model.k
    phi = rng.uniform(0.0, opts.init_turn, k)
    if opts.init == "random":
        return np.concatenate((phi, rng.uniform(0.0, min(1.0, model.w_max), k)))
    groups = model.groups
    _, D = group_drive_bound(groups, np.hypot(*(model.goals - model.starts).T))
    steps = np.bincount(model.sequence, minlength=groups.shape[0])
    per_step = D[model.sequence] / np.maximum(steps[model.sequence], 1)
    w = np.clip((per_step - model.r * phi) / model.lattice, 0.0, model.w_max)
    return np.concatenate((phi, w))


def _direct_attempt(
    model: SwarmModel,
    rng: np.random.Generator,
    opts: NCOptions,
    solver: str,
    deadline: float | None,
    u0: FloatArray | None,
) -> _Candidate | None:
    k = model.k
    lo, hi = np.zeros(k), model.u_hi.copy()
    if u0 is None:
        # Large random inputs keep every robot driving and turning: from there the feasibility
        # problem is well conditioned, while small ones leave "dead" robots the solver cannot revive.
        u0 = rng.uniform(0.0, model.u_max, k)
    u, ok = levenberg_marquardt(model.residual_jacobian, u0, lo, hi, tol=_polish_tol(opts))
    feasible = _Candidate(u, float(np.max(np.abs(model.residual(u)))), model.travel(u))
    if not ok and feasible.error > _accept_tol(opts):
        return feasible
    problem = EffortProblem(model.cost, model.residual_jacobian, lo, hi)

    def ipopt(x_init: FloatArray, max_iter: int) -> FloatArray:
        from stressbot_gym.planning._nc_casadi import solve_true_ipopt

        return solve_true_ipopt(model, x_init, max_iter=max_iter)

    u_eff = _run_effort(solver, problem, u, opts, deadline, 1e-4, ipopt)
    if not np.all(np.isfinite(u_eff)):
        return feasible
    u2, _ = bounded_newton(model.residual_jacobian, u_eff, lo, hi, tol=_polish_tol(opts))
    polished = _Candidate(u2, float(np.max(np.abs(model.residual(u2)))), model.travel(u2))
    if polished.error <= max(_accept_tol(opts), feasible.error) and polished.travel < feasible.travel:
        return polished
    return feasible


def _better(a: _Candidate | None, b: _Candidate | None, tol: float) -> bool:
    """Whether ``a`` beats ``b``: feasible first, then less travel; among failures, less error."""
    if a is None:
        return False
    if b is None:
        return True
    fa, fb = a.error <= tol, b.error <= tol
    if fa != fb:
        return fa
    return a.travel < b.travel if fa else a.error < b.error


def _solve_sequence(
    model: SwarmModel,
    rng: np.random.Generator,
    opts: NCOptions,
    method: str,
    deadline: float | None,
    warm_start: FloatArray | None,
) -> tuple[_Candidate | None, int, str]:
    """Best candidate for one sequence, the number of attempts made and the solver used."""
    k = model.k
    best: _Candidate | None = None
    attempts = 0
    n_vars = 2 * k if method == "lattice" else k
    solver = _choose_solver(opts, method, n_vars)
    for attempt in range(opts.n_restarts):
        if deadline is not None and attempts > 0 and time.perf_counter() > deadline:
            break
        attempts += 1
        if method == "lattice":
            x0 = None
            if attempt == 0 and warm_start is not None:
                from stressbot_gym.planning._nc_core import relaxed_to_lattice

                x0 = relaxed_to_lattice(model, warm_start)
            cand = _lattice_attempt(model, rng, opts, solver, deadline, x0)
        else:
            u0 = warm_start if attempt == 0 else None
            cand = _direct_attempt(model, rng, opts, solver, deadline, u0)
        if _better(cand, best, _accept_tol(opts)):
            best = cand
        if best is not None and best.error <= _accept_tol(opts):
            return best, attempts, solver
    if method == "lattice" and (deadline is None or time.perf_counter() <= deadline):
        # Last resort: feasibility first on the true dynamics, effort phase in the direct way.
        attempts += 1
        cand = _direct_attempt(model, rng, opts, _choose_solver(opts, "direct", k), deadline, None)
        if _better(cand, best, _accept_tol(opts)):
            best = cand
    return best, attempts, solver


def solve_min_effort(
    starts: FloatArray,
    headings: FloatArray,
    goals: FloatArray,
    groups: GroupMatrix,
    *,
    sequence: IntArray | None = None,
    n_steps: int | None = None,
    u_max: float = U_MAX,
    turning_radius: float | FloatArray = TURNING_RADIUS,
    seed: int | np.random.SeedSequence | None = None,
    **options: Any,
) -> NCResult:
    """Minimum-travel controls that bring every robot exactly onto its goal (paper eq. 8).

    Args:
        starts: ``(n, 2)`` start positions.
        headings: ``(n,)`` start headings [rad], any real value.
        goals: ``(n, 2)`` goal positions, one per robot.
        groups: ``(m, n)`` 0/1 allocation (``groups[g, j] == 1``: robot j is in group g), e.g.
            :func:`stressbot_gym.sim.groups.group_matrix`.
        sequence: ``(k,)`` 0-based active group of every step.  ``None``: the solver draws
            ``n_sequences`` seeded random sequences of ``n_steps`` steps (more after failures, up to
            ``max_sequences``) and keeps the plan of least travel.
        n_steps: sequence length when ``sequence`` is None (default ``8 n``).  At least ``2 n``.
        u_max: upper bound of every ``u_k`` (lower bound 0: robots cannot reverse).
        turning_radius: scalar or ``(n,)``; a non-member turns ``u / r`` per step (eq. 2).
        seed: seeds the random sequences and starting points; equal seeds give equal results
            (unless ``time_limit`` cuts a run short).
        **options: see :class:`NCOptions` (``method``, ``solver``, ``tol``, ``n_sequences``,
            ``max_sequences``, ``n_restarts``, ``n_roundings``, ``max_iter``, ``time_limit``,
            ``warm_start``, ``blas_threads``, ``init``, ``init_turn``, ``steps_per_robot``,
            ``lp_rounds``, ``adjoint``, ``alm_extra_rounds``, ``lp_insert``, ``clearance``,
            ``clearance_weight``, ``clearance_samples``, ``clearance_box``, ``clearance_circles``,
            ``clearance_repairs``, ``clearance_hard``, ``clearance_hard_box``, ``lead_room``,
            ``scale``).  From :data:`SCALE_FROM_N` robots on, the options not given take
            :data:`NC_SCALE_OPTIONS` (``scale=False``: the defaults at any size).

    Returns:
        An :class:`NCResult`.  ``success`` is judged on the replay through
        :func:`stressbot_gym.sim.dynamics.rollout`, never on the solver's own model.

    Raises:
        ValueError: inconsistent shapes, a goal count that is not the robot count, non-finite
            values, ``u_max <= 0``, a sequence with a group outside ``[0, m)``, fewer than ``2 n``
            steps, or an invalid option value.
        TypeError: an unknown option name.
        ImportError: ``solver="ipopt"`` without CasADi installed.
    """
    t_start = time.perf_counter()
    # The robot count only picks the settings here; a malformed ``starts`` is reported by _validate.
    n_robots = int(np.shape(starts)[0]) if np.ndim(starts) == 2 else 0
    opts = _parse_options(_settings(options, n_robots, sequence is None))
    p0, th0, g, grp, seq, k, umax, radii = _validate(
        starts, headings, goals, groups, sequence, n_steps, u_max, turning_radius, int(opts.steps_per_robot)
    )
    warm = None
    if opts.warm_start is not None:
        if seq is None:
            raise ValueError("warm_start needs an explicit sequence")
        warm = np.clip(_as_float_array("warm_start", opts.warm_start, (k,)), 0.0, umax)
    with blas_threads(opts.blas_threads):
        return _solve(p0, th0, g, grp, seq, k, umax, radii, warm, opts, seed, t_start)


def _solve(
    p0: FloatArray,
    th0: FloatArray,
    g: FloatArray,
    grp: GroupMatrix,
    seq: IntArray | None,
    k: int,
    umax: float,
    radii: FloatArray,
    warm: FloatArray | None,
    opts: NCOptions,
    seed: int | np.random.SeedSequence | None,
    t_start: float,
) -> NCResult:
    m = grp.shape[0]
    deadline = None if opts.time_limit is None else t_start + opts.time_limit
    root = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    seq_rng = np.random.default_rng(root.spawn(1)[0])
    lead_room = None
    if opts.lead_room is not None:
        lead_room = np.array(opts.lead_room, dtype=np.float64)
        if lead_room.shape != (p0.shape[0],):
            raise ValueError(
                f"lead_room must have one entry per robot ({p0.shape[0]}), got {lead_room.shape[0]}"
            )
    clearance = None
    if opts.clearance > 0:
        box = None if opts.clearance_box is None else tuple(float(b) for b in opts.clearance_box)
        circles = tuple(tuple(float(v) for v in c) for c in np.reshape(opts.clearance_circles, (-1, 3)))
        hard_box = (
            None if opts.clearance_hard_box is None else tuple(float(b) for b in opts.clearance_hard_box)
        )
        clearance = Clearance(
            float(opts.clearance),
            float(opts.clearance_weight),
            int(opts.clearance_samples),
            box,
            circles,
            float(opts.clearance_hard),
            hard_box,
        )

    if np.max(np.abs(g - p0)) <= opts.tol:
        s = seq if seq is not None else random_sequence(m, k, seq_rng)
        return _finish(
            p0,
            th0,
            g,
            grp,
            s,
            np.zeros(k),
            radii,
            umax,
            opts,
            t_start,
            0,
            1,
            "trivial",
            "none",
            "goals already reached: u = 0",
        )

    sequences = (
        [seq] if seq is not None else [random_sequence(m, k, seq_rng) for _ in range(opts.n_sequences)]
    )
    best: tuple[_Candidate, IntArray] | None = None
    attempts = 0
    tried = 0
    method = solver = ""
    while sequences:
        s = sequences.pop(0)
        tried += 1
        model = SwarmModel(p0, th0, g, grp, s, umax, radii, clearance, lead_room)
        method = _choose_method(opts, model)
        if clearance is not None and method != "lattice":
            raise ValueError(
                "clearance needs the lattice method (one turning radius r with 2 pi r <= u_max, "
                f"whole_turn_fits); this problem uses {method!r}"
            )
        rng = np.random.default_rng(root.spawn(1)[0])
        cand, a, solver = _solve_sequence(model, rng, opts, method, deadline, warm)
        attempts += a
        if cand is not None and (best is None or _better(cand, best[0], _accept_tol(opts))):
            best = (cand, s if cand.sequence is None else cand.sequence)
        out_of_time = deadline is not None and time.perf_counter() > deadline
        solved = best is not None and best[0].error <= _accept_tol(opts)
        cap = max(opts.max_sequences, opts.n_sequences)
        if not sequences and seq is None and not solved and tried < cap and not out_of_time:
            sequences.append(random_sequence(m, k, seq_rng))
        if out_of_time:
            break
    assert best is not None
    cand, s = best
    return _finish(
        p0, th0, g, grp, s, cand.u, radii, umax, opts, t_start, attempts, tried, method, solver, None
    )


def _finish(
    p0: FloatArray,
    th0: FloatArray,
    goals: FloatArray,
    groups: GroupMatrix,
    sequence: IntArray,
    u: FloatArray,
    radii: FloatArray,
    u_max: float,
    opts: NCOptions,
    t_start: float,
    attempts: int,
    tried: int,
    method: str,
    solver: str,
    message: str | None,
) -> NCResult:
    """Replay ``u`` through the environment's dynamics and package the verdict."""
    # The solvers keep u inside the box already; the clip only guards the replay against round-off.
    u = np.clip(np.asarray(u, dtype=np.float64), 0.0, u_max)
    P, H = rollout(p0, th0, groups, sequence, u, radii)
    violation = float(np.max(np.abs(P[-1] - goals)))
    success = violation <= opts.tol
    travel = float(groups.astype(np.float64).sum(axis=1)[sequence] @ u)
    if message is None:
        message = (
            f"reached all goals (max error {violation:.2e} <= tol {opts.tol:.1e})"
            if success
            else f"failed: max final-position error {violation:.3g} > tol {opts.tol:.1e} "
            f"after {attempts} attempts"
        )
    arrays = [a.copy() for a in (u, sequence, P, H)]
    for a in arrays:
        a.setflags(write=False)
    return NCResult(
        success=bool(success),
        u=arrays[0],
        sequence=arrays[1],
        travel=travel,
        violation=violation,
        positions=arrays[2],
        headings=arrays[3],
        solve_time=time.perf_counter() - t_start,
        n_attempts=attempts,
        n_sequences=tried,
        method=method,
        solver=solver,
        tol=float(opts.tol),
        message=message,
    )
