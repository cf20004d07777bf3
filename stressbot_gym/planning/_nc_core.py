"""Numerical core of the NC solver (paper eq. 8): models, exact Jacobians, local solvers.

Nothing here validates input or talks to the user; :mod:`stressbot_gym.planning.nc` does that.

Two models of the same swarm are used.

*True model*, variables ``u`` (k,).  Robot j's final position is
``p_j + sum_k A[k,j] u_k e(theta_j(k))`` with ``theta_j(k) = theta_j + sum_{l<k} B[l,j] u_l``,
``A`` the 0/1 membership of the active group and ``B = (1 - A) / r``.  Its exact
Jacobian has a closed form: ``dP_j/du_l = A[l,j] e(theta_j(l)) + B[l,j] * rot90(P_j(K) - P_j(l+1))``
(a member drives along its heading; a non-member turns, which rotates the rest of its path).

*Lattice relaxation*, variables ``x = (phi, w)`` (2k,), only for a uniform turning radius.
Adding ``L = 2*pi*r`` to ``u_k`` turns every non-member by exactly one full turn, so it changes
nothing but the members' drive: it moves them by exactly ``L e(theta)``.  Writing
``u_k = r*phi_k + L*N_k`` with ``phi_k`` in ``[0, 2pi]`` (the heading change) and ``N_k`` a
non-negative integer (whole turns), and relaxing ``N_k`` to a real ``w_k``, gives a smooth
problem whose heading sensitivity is 1 rad per unit instead of ``1/r``.  Its solutions are
rounded back to the lattice (error diffusion, then an exact integer search, since lattice moves
are linear) and polished with a bounded Gauss-Newton on the true model.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import NonlinearConstraint, fmin_l_bfgs_b, minimize

from stressbot_gym.types import FloatArray, GroupMatrix, IntArray

TWO_PI = 2.0 * np.pi

FunJac = Callable[[FloatArray], tuple[FloatArray, FloatArray]]
Penalty = Callable[[FloatArray], tuple[float, FloatArray]]


@dataclass(frozen=True)
class Clearance:
    """A soft collision term for the effort phase of the lattice relaxation (docs/scale.md).

    ``weight * sum (distance - |p_i - p_j|)^2`` over the pairs of pivots closer than ``distance``,
    at ``samples`` evenly spaced points of every step (pairs with at least one member of the step:
    the others stand still), plus ``weight`` times the squared violation of every moving pivot
    outside ``box`` (a robot that starts or ends outside it may go as far out as it is there) or
    within ``circles[c, 2]`` of a circle's centre.  It shapes the paths of the relaxation, and
    again those of the rounded whole turns (``nc._clearance_headings``); nothing here certifies a
    plan collision-free (the callers sweep it).
    """

    distance: float  # [length units] pivot to pivot
    weight: float  # [1 / length units]: travel per squared length unit of overlap
    samples: int = 4  # points per step
    box: tuple[float, float, float, float] | None = None  # (x_lo, x_hi, y_lo, y_hi) [length units]
    circles: tuple[tuple[float, float, float], ...] = ()  # (x, y, least pivot distance) [length units]
    hard: float = 0.0  # [length units] pivot to pivot: the limit clearance_violation tests
    hard_box: tuple[float, float, float, float] | None = None  # None: box grown by (distance - hard) / 2


class SwarmModel:
    """One NC instance with a fixed activation sequence: the true model and its lattice relaxation.

    ``residual_jacobian(u)`` returns ``F = (P_K - goals).ravel()`` (2n,) and ``dF/du`` (2n, k);
    the last evaluation is cached because scipy asks for value and Jacobian separately.
    """

    def __init__(
        self,
        starts: FloatArray,
        headings: FloatArray,
        goals: FloatArray,
        groups: GroupMatrix,
        sequence: IntArray,
        u_max: float,
        radii: FloatArray,
        clearance: Clearance | None = None,
        lead_room: FloatArray | None = None,
    ) -> None:
        self.clearance = clearance
        self.starts = starts
        self.headings = headings
        self.goals = goals
        self.n = starts.shape[0]
        self.k = int(sequence.shape[0])
        self.u_max = float(u_max)
        self.radii = radii
        self.groups = np.asarray(groups)
        self.sequence = np.asarray(sequence)
        member = np.asarray(groups, dtype=np.float64)[sequence]
        self.A = member
        self.turn = 1.0 - member
        self.B = self.turn / radii[None, :]
        self.cost = np.asarray(groups, dtype=np.float64).sum(axis=1)[sequence]
        self.uniform_radius = bool(np.all(radii == radii[0]))
        self.r = float(radii[0])
        self.lattice = TWO_PI * self.r
        self.lead_room = None if lead_room is None else np.asarray(lead_room, dtype=np.float64)
        self.u_hi = self._step_caps()
        self._key: FloatArray | None = None
        self._F: FloatArray | None = None
        self._J: FloatArray | None = None
        self._rkey: FloatArray | None = None
        self._rF: FloatArray | None = None
        self._rJ: FloatArray | None = None
        self.n_evals = 0
        self._buffers: tuple[FloatArray, ...] | None = None
        self._buffer_x: FloatArray | None = None  # the x whose forward pass the buffers hold
        self._generation = 0
        self._clearance_arrays: tuple[FloatArray, ...] | None = None

    def _step_caps(self) -> FloatArray:
        """``(k,)`` upper bound of every step's ``u``: ``u_max``, less where ``lead_room`` caps a drive.

        Robot ``i`` is a member of steps ``0 .. f_i - 1`` and first turns at step ``f_i``: those
        drives all go along its start heading, so each is capped at ``lead_room[i] / f_i``.
        """
        caps = np.full(self.k, self.u_max)
        if self.lead_room is None:
            return caps
        turns = self.A == 0.0
        first = np.where(turns.any(axis=0), np.argmax(turns, axis=0), self.k)
        for i in np.flatnonzero(np.isfinite(self.lead_room) & (first > 0)).tolist():
            f = int(first[i])
            caps[:f] = np.minimum(caps[:f], max(float(self.lead_room[i]), 0.0) / f)
        return caps

    # -- true model ---------------------------------------------------------------------------
    def _step_headings(self, dtheta: FloatArray) -> FloatArray:
        """``(k, n)`` heading of every robot at the start of every step, for per-step turns ``dtheta``."""
        H = np.empty_like(dtheta)
        H[0] = self.headings
        # Whole turns are dropped before summing so the angles stay small (float64 keeps ~1e-13 rad).
        np.cumsum(np.mod(dtheta[:-1], TWO_PI), axis=0, out=H[1:])
        H[1:] += self.headings
        return H

    def _path(self, drive: FloatArray, H: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Unit headings ``(k,n,2)`` (masked to members), final residual and remaining paths ``(k,n,2)``."""
        ecs = np.stack((np.cos(H), np.sin(H)), axis=-1)
        ecs *= self.A[..., None]
        disp = ecs * drive[:, None, None]
        cum = np.cumsum(disp, axis=0)
        total = cum[-1]
        F = (self.starts + total - self.goals).ravel()
        remaining = total[None] - cum
        return ecs, F, remaining

    def residual_jacobian(self, u: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Final-position error and its exact Jacobian with respect to ``u``."""
        if self._key is not None and np.array_equal(u, self._key):
            return self._F, self._J  # type: ignore[return-value]
        u = np.array(u, dtype=np.float64)
        self.n_evals += 1
        H = self._step_headings(self.B * u[:, None])
        ecs, F, rem = self._path(u, H)
        # rot90(remaining) = (-y, x): turning a robot before step l rotates the rest of its path.
        jac = ecs
        jac[..., 0] -= self.B * rem[..., 1]
        jac[..., 1] += self.B * rem[..., 0]
        J = jac.reshape(self.k, 2 * self.n).T.copy()
        self._key, self._F, self._J = u, F, J
        return F, J

    def residual(self, u: FloatArray) -> FloatArray:
        return self.residual_jacobian(u)[0]

    def jacobian(self, u: FloatArray) -> FloatArray:
        return self.residual_jacobian(u)[1]

    def travel(self, u: FloatArray) -> float:
        return float(self.cost @ u)

    # -- lattice relaxation -------------------------------------------------------------------
    @property
    def w_max(self) -> float:
        """Upper bound of the relaxed whole-turn count, chosen so ``r*phi + L*w <= u_max`` always."""
        return max(0.0, self.u_max / self.lattice - 1.0)

    def relaxed_bounds(self) -> tuple[FloatArray, FloatArray]:
        lo = np.zeros(2 * self.k)
        phi_hi = np.full(self.k, min(TWO_PI, self.u_max / self.r))
        w_hi = np.full(self.k, self.w_max)
        capped = self.u_hi < self.u_max
        # A capped step splits its cap between the two parts, so r phi + L w <= u_hi in the box.
        phi_hi[capped] = np.minimum(phi_hi[capped], 0.5 * self.u_hi[capped] / self.r)
        w_hi[capped] = np.minimum(w_hi[capped], 0.5 * self.u_hi[capped] / self.lattice)
        return lo, np.concatenate((phi_hi, w_hi))

    def relaxed_cost(self) -> FloatArray:
        return np.concatenate((self.r * self.cost, self.lattice * self.cost))

    def _relaxed_path(self, x: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """:meth:`_path` of the relaxation at ``x = (phi, w)`` (one counted evaluation)."""
        self.n_evals += 1
        phi, w = x[: self.k], x[self.k :]
        H = self._step_headings(self.turn * phi[:, None])
        return self._path(self.r * phi + self.lattice * w, H)

    def relaxed_residual_jacobian(self, x: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Residual and Jacobian of the lattice relaxation at ``x = (phi, w)``."""
        if self._rkey is not None and np.array_equal(x, self._rkey):
            return self._rF, self._rJ  # type: ignore[return-value]
        x = np.array(x, dtype=np.float64)
        k = self.k
        ecs, F, rem = self._relaxed_path(x)
        jd = ecs.reshape(k, 2 * self.n).T
        rot = np.empty_like(rem)
        rot[..., 0] = -self.turn * rem[..., 1]
        rot[..., 1] = self.turn * rem[..., 0]
        jphi = rot.reshape(k, 2 * self.n).T + self.r * jd
        J = np.hstack((jphi, self.lattice * jd))
        self._rkey, self._rF, self._rJ = x, F, J
        return F, J

    def relaxed_residual_vjp(self, x: FloatArray) -> tuple[FloatArray, Callable[[FloatArray], FloatArray]]:
        """Residual of the lattice relaxation at ``x`` and ``v -> J(x)^T v``, without forming ``J``.

        The augmented Lagrangian only needs ``J^T (lam + mu F)``: the compiled kernels
        (:mod:`stressbot_gym.planning._nc_kernels`) make one pass forward and one back instead of
        building the ``(2n, 2k)`` Jacobian.  The kernels reuse one set of buffers per model, so a
        ``vjp`` called after a later evaluation re-runs its own forward pass first.
        """
        from stressbot_gym.planning._nc_kernels import relaxed_forward, relaxed_vjp

        x = np.array(x, dtype=np.float64)
        k = self.k
        if self._buffers is None:
            self._buffers = tuple(np.empty((k, self.n)) for _ in range(4))
        C, S, cx, cy = self._buffers
        args = (self.A, self.headings, self.starts, self.goals, self.r, self.lattice, C, S, cx, cy)

        def forward() -> FloatArray:
            self.n_evals += 1
            self._generation += 1
            self._buffer_x = x
            F = np.empty(2 * self.n)
            relaxed_forward(x[:k], x[k:], *args, F)
            return F

        F = forward()
        generation = self._generation

        def vjp(v: FloatArray) -> FloatArray:
            if self._generation != generation:
                forward()
            out = np.empty(2 * k)
            relaxed_vjp(
                np.ascontiguousarray(v, dtype=np.float64), self.A, self.r, self.lattice, C, S, cx, cy, out
            )
            return out

        return F, vjp

    def clearance_penalty(self, x: FloatArray) -> tuple[float, FloatArray]:
        """The :class:`Clearance` term of the relaxation at ``x`` and its gradient (2k,)."""
        from stressbot_gym.planning._nc_kernels import clearance_penalty, path_vjp

        c = self.clearance
        if c is None:
            return 0.0, np.zeros(2 * self.k)
        k = self.k
        C, S, cx, cy = self._paths_at(x)
        if self._clearance_arrays is None:
            box = self._widened_box(c.box)
            circles = np.array(c.circles, dtype=np.float64).reshape(-1, 3)
            self._clearance_arrays = (box, circles, np.empty((k, self.n)), np.empty((k, self.n)))
        box, circles, gx, gy = self._clearance_arrays
        pen = clearance_penalty(
            self.starts, self.A, cx, cy, float(c.distance), int(c.samples), box, circles, gx, gy
        )
        out = np.empty(2 * k)
        path_vjp(gx, gy, self.A, C, S, cx, cy, self.r, self.lattice, out)
        return c.weight * pen, c.weight * out

    def _paths_at(self, x: FloatArray) -> tuple[FloatArray, ...]:
        """The kernel buffers ``(C, S, cx, cy)`` holding the relaxation's forward pass at ``x``."""
        from stressbot_gym.planning._nc_kernels import relaxed_forward

        k = self.k
        if self._buffers is None:
            self._buffers = tuple(np.empty((k, self.n)) for _ in range(4))
        C, S, cx, cy = self._buffers
        # The effort phase asks for the residual's product first, at the same x: reuse its pass.
        if self._buffer_x is None or not np.array_equal(self._buffer_x, x):
            x = np.array(x, dtype=np.float64)
            self._generation += 1  # the buffers now hold this x: a pending vjp must re-run its pass
            self._buffer_x = x
            relaxed_forward(
                x[:k], x[k:], self.A, self.headings, self.starts, self.goals, self.r, self.lattice,
                C, S, cx, cy, np.empty(2 * self.n),
            )  # fmt: skip
        return self._buffers

    def _widened_box(self, box: tuple[float, float, float, float] | None) -> FloatArray:
        """``(n, 4)``: ``box`` grown per robot to hold its start and goal (``(0, 4)``: no box)."""
        if box is None:
            return np.zeros((0, 4))
        # A robot that starts or ends outside the box may stay as far out as it is there.
        lo = np.minimum(np.minimum(self.starts, self.goals), [box[0], box[2]])
        hi = np.maximum(np.maximum(self.starts, self.goals), [box[1], box[3]])
        return np.stack((lo[:, 0], hi[:, 0], lo[:, 1], hi[:, 1]), axis=1)

    def clearance_violation(self, x: FloatArray) -> float:
        """How far the relaxation at ``x`` breaks the :class:`Clearance` term's hard limit (0: not at all).

        The term's own sum at the distance ``hard`` over 4 points of every step, with ``hard_box``
        and the circles shrunk by ``(distance - hard) / 2``: a positive value means some pair came
        closer than ``hard`` or some pivot crossed a hard wall.
        """
        from stressbot_gym.planning._nc_kernels import clearance_penalty

        c = self.clearance
        if c is None:
            return 0.0
        k = self.k
        _, _, cx, cy = self._paths_at(x)
        slack = 0.5 * (c.distance - c.hard)
        box = c.hard_box
        if box is None and c.box is not None:
            box = (c.box[0] - slack, c.box[1] + slack, c.box[2] - slack, c.box[3] + slack)
        circles = np.array(c.circles, dtype=np.float64).reshape(-1, 3)
        circles[:, 2] = np.maximum(circles[:, 2] - slack, 0.0)
        gx, gy = np.empty((k, self.n)), np.empty((k, self.n))
        return float(
            clearance_penalty(self.starts, self.A, cx, cy, c.hard, 4, self._widened_box(box), circles, gx, gy)
        )

    def relaxed_residual(self, x: FloatArray) -> FloatArray:
        return self.relaxed_residual_jacobian(x)[0]

    def relaxed_jacobian(self, x: FloatArray) -> FloatArray:
        return self.relaxed_residual_jacobian(x)[1]

    def step_headings(self, phi: FloatArray) -> FloatArray:
        """``(k, n)`` headings before every step of the relaxation with heading changes ``phi``."""
        return self._step_headings(self.turn * phi[:, None])

    def lattice_columns(self, phi: FloatArray) -> FloatArray:
        """``(2n, k)``: exact displacement of one extra whole turn at each step, ``L * A_k e(theta_k)``."""
        H = self.step_headings(phi)
        ecs = np.stack((np.cos(H), np.sin(H)), axis=-1) * self.A[..., None]
        return self.lattice * ecs.reshape(self.k, 2 * self.n).T

    def lattice_max(self, phi: FloatArray) -> FloatArray:
        """Largest whole-turn count per step that keeps ``u_k = r*phi_k + L*N_k <= u_hi_k``."""
        return np.maximum(np.floor((self.u_hi - self.r * phi) / self.lattice + 1e-12), 0.0)


# ----------------------------------------------------------------------------------------------
# Bounded Gauss-Newton / Levenberg-Marquardt for the (under-determined) equations F(u) = 0
# ----------------------------------------------------------------------------------------------
def _free_step(
    J: FloatArray, F: FloatArray, u: FloatArray, lo: FloatArray, hi: FloatArray, lam: float
) -> FloatArray:
    """Damped minimum-norm step ``-J^T (J J^T + lam I)^-1 F`` over the variables not blocked by a bound."""
    free = np.ones(u.shape[0], dtype=bool)
    at_lo = u <= lo + 1e-13
    at_hi = u >= hi - 1e-13
    du = np.zeros_like(u)
    for _ in range(4):
        Jf = J[:, free]
        M = Jf @ Jf.T
        if lam > 0.0:
            M[np.diag_indices_from(M)] += lam
        try:
            y = np.linalg.solve(M, F)
        except np.linalg.LinAlgError:
            y = np.linalg.lstsq(M, F, rcond=None)[0]
        du[:] = 0.0
        du[free] = -(Jf.T @ y)
        blocked = free & ((at_lo & (du < 0)) | (at_hi & (du > 0)))
        if not blocked.any():
            break
        free &= ~blocked
    return du


def bounded_newton(
    fun_jac: FunJac,
    u: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    *,
    tol: float,
    max_iter: int = 40,
) -> tuple[FloatArray, bool]:
    """Polish ``F(u) = 0`` inside ``[lo, hi]``: min-norm Gauss-Newton steps with backtracking.

    Returns ``(u, converged)`` with ``converged`` meaning ``max|F| <= tol``.
    """
    u = np.clip(u, lo, hi)
    F, J = fun_jac(u)
    for _ in range(max_iter):
        if np.max(np.abs(F)) <= tol:
            return u, True
        du = _free_step(J, F, u, lo, hi, 0.0)
        nf = float(F @ F)
        t = 1.0
        while True:
            un = np.clip(u + t * du, lo, hi)
            Fn, Jn = fun_jac(un)
            if float(Fn @ Fn) < (1.0 - 1e-4 * t) * nf:
                break
            t *= 0.5
            if t < 1e-3:
                return u, False
        u, F, J = un, Fn, Jn
    return u, bool(np.max(np.abs(F)) <= tol)


def levenberg_marquardt(
    fun_jac: FunJac,
    u: FloatArray,
    lo: FloatArray,
    hi: FloatArray,
    *,
    tol: float,
    max_iter: int = 300,
) -> tuple[FloatArray, bool]:
    """Feasibility from far away: bounded Levenberg-Marquardt with the damping adapted per step."""
    u = np.clip(u, lo, hi)
    F, J = fun_jac(u)
    nf = float(F @ F)
    lam = 1e-6
    for _ in range(max_iter):
        if np.max(np.abs(F)) <= tol:
            return u, True
        du = _free_step(J, F, u, lo, hi, lam)
        un = np.clip(u + du, lo, hi)
        Fn, Jn = fun_jac(un)
        nfn = float(Fn @ Fn)
        if nfn < nf:
            u, F, J, nf = un, Fn, Jn, nfn
            lam = max(lam / 5.0, 1e-12)
        else:
            lam *= 8.0
            if lam > 1e8:
                break
    return u, bool(np.max(np.abs(F)) <= tol)


# ----------------------------------------------------------------------------------------------
# Effort minimisers: min c.x  s.t.  F(x) = 0,  lo <= x <= hi
# ----------------------------------------------------------------------------------------------
@dataclass
class EffortProblem:
    """``min cost @ x`` subject to ``fun_jac(x)[0] == 0`` and box bounds."""

    cost: FloatArray
    fun_jac: FunJac
    lo: FloatArray
    hi: FloatArray
    fun_vjp: Callable[[FloatArray], tuple[FloatArray, Callable[[FloatArray], FloatArray]]] | None = None
    """Optional ``x -> (F, v -> J^T v)``: lets :func:`effort_alm` skip forming the Jacobian."""
    penalty: Penalty | None = None
    """Optional ``x -> (value, gradient)`` added to the cost (:func:`effort_alm` only)."""

    def fun(self, x: FloatArray) -> FloatArray:
        return self.fun_jac(x)[0]

    def jac(self, x: FloatArray) -> FloatArray:
        return self.fun_jac(x)[1]


def effort_slsqp(
    p: EffortProblem, x0: FloatArray, *, max_iter: int, deadline: float | None = None
) -> FloatArray:
    """SciPy SLSQP with the exact constraint Jacobian (dense BFGS: best for a few hundred variables)."""
    cost = p.cost

    def stop(_: FloatArray) -> None:
        if deadline is not None and time.perf_counter() > deadline:
            raise StopIteration

    res = minimize(
        lambda x: float(cost @ x),
        np.clip(x0, p.lo, p.hi),
        jac=lambda x: cost,
        bounds=list(zip(p.lo, p.hi, strict=True)),
        constraints=[{"type": "eq", "fun": p.fun, "jac": p.jac}],
        method="SLSQP",
        callback=stop,
        options={"maxiter": max_iter, "ftol": 1e-10},
    )
    return np.clip(res.x, p.lo, p.hi)


def effort_trust_constr(
    p: EffortProblem, x0: FloatArray, *, max_iter: int, deadline: float | None = None
) -> FloatArray:
    """SciPy trust-constr (interior point, BFGS Hessian of the constraints)."""
    from scipy.optimize import BFGS

    cost = p.cost

    def stop(*_: object) -> bool:
        return deadline is not None and time.perf_counter() > deadline

    res = minimize(
        lambda x: float(cost @ x),
        np.clip(x0, p.lo, p.hi),
        jac=lambda x: cost,
        hess=lambda x: np.zeros((x.size, x.size)),
        bounds=list(zip(p.lo, p.hi, strict=True)),
        constraints=[NonlinearConstraint(p.fun, 0.0, 0.0, jac=p.jac, hess=BFGS())],
        method="trust-constr",
        callback=stop,
        options={"maxiter": max_iter, "gtol": 1e-8, "xtol": 1e-10},
    )
    return np.clip(res.x, p.lo, p.hi)


def effort_alm(
    p: EffortProblem,
    x0: FloatArray,
    *,
    max_iter: int,
    feas_tol: float,
    deadline: float | None = None,
    mu: float = 1.0,
    extra_rounds: int = 0,
    lam0: FloatArray | None = None,
    max_rounds: int = 40,
) -> FloatArray:
    """Augmented Lagrangian with L-BFGS-B inner solves: O(n k) per iteration, so it scales.

    ``max_iter`` bounds the inner L-BFGS-B iterations of each outer round (at most ``max_rounds``
    rounds); stops once ``max|F| <= feas_tol``, or, with ``extra_rounds``, that many rounds later
    (the multipliers go on moving the point towards the least-effort one); it returns the feasible
    point of least cost it met, else the last point.  ``lam0``: initial multipliers (e.g. an LP's
    duals at a feasible ``x0``), zero by default.
    """
    # The residual the rounds test and the multipliers follow is the one the inner solves see: with
    # the kernels that is one forward pass (p.fun would form the numpy Jacobian for it, 8 % of an
    # NC-CA episode at n = 30, and differ from the kernels' residual by round-off).
    resid = p.fun if p.fun_vjp is None else (lambda x: p.fun_vjp(x)[0])
    x = np.clip(x0, p.lo, p.hi)
    F = resid(x)
    lam = np.zeros_like(F) if lam0 is None else np.array(lam0, dtype=np.float64)
    worst = float(np.max(np.abs(F)))
    bounds = list(zip(p.lo, p.hi, strict=True))
    cost = p.cost
    best: tuple[float, FloatArray] | None = None
    left = extra_rounds
    for _ in range(max_rounds):
        y0 = lam.copy()
        m = mu

        def fg(x: FloatArray, y0: FloatArray = y0, m: float = m) -> tuple[float, FloatArray]:
            if p.fun_vjp is not None:
                F, vjp = p.fun_vjp(x)
                val, grad = float(cost @ x + y0 @ F + 0.5 * m * (F @ F)), cost + vjp(y0 + m * F)
            else:
                F, J = p.fun_jac(x)
                val, grad = float(cost @ x + y0 @ F + 0.5 * m * (F @ F)), cost + J.T @ (y0 + m * F)
            if p.penalty is not None:
                pv, pg = p.penalty(x)
                val, grad = val + pv, grad + pg
            return val, grad

        x, _, _ = fmin_l_bfgs_b(fg, x, bounds=bounds, maxiter=max_iter, m=20, factr=10.0, pgtol=1e-10)
        F = resid(x)
        now = float(np.max(np.abs(F)))
        lam = lam + mu * F
        if now <= feas_tol:
            total = float(cost @ x) + (p.penalty(x)[0] if p.penalty is not None else 0.0)
            if best is None or total < best[0]:
                best = (total, x)
            if left <= 0:
                break
            left -= 1
        if deadline is not None and time.perf_counter() > deadline:
            break
        if now > 0.25 * worst and best is None:
            mu *= 10.0
        worst = now
    return x if best is None else best[1]


# ----------------------------------------------------------------------------------------------
# Lattice rounding
# ----------------------------------------------------------------------------------------------
def diffuse_round(model: SwarmModel, phi: FloatArray, w: FloatArray, order: IntArray | None) -> FloatArray:
    """Round the whole-turn counts ``w`` one step at a time, each choice cancelling the error so far."""
    G = model.lattice_columns(phi)
    floor = np.floor(w)
    frac = w - floor
    N = floor.copy()
    acc = np.zeros(G.shape[0])
    idx = np.argsort(-np.abs(frac - 0.5)) if order is None else order
    for i in idx:
        if frac[i] < 1e-12:
            continue
        down = acc - frac[i] * G[:, i]
        up = acc + (1.0 - frac[i]) * G[:, i]
        if down @ down <= up @ up:
            acc = down
        else:
            acc = up
            N[i] += 1.0
    return np.clip(N, 0.0, model.lattice_max(phi))


def refine_lattice(model: SwarmModel, phi: FloatArray, N: FloatArray, max_moves: int = 400) -> FloatArray:
    """Exact integer search on the whole-turn counts, in the metric of the Gauss-Newton step.

    A whole turn more or less at step k moves its members by exactly ``±L e(theta)`` and changes
    nothing else, so the residual of every move is known without re-simulating.  The metric
    ``(J J^T)^-1`` weighs the residual by how far the polish would have to move ``u`` to remove it:
    what the turns (large singular values) cannot fix cheaply must be fixed here.
    """
    N = N.copy()
    u = model.r * phi + model.lattice * N
    F, J = model.residual_jacobian(u)
    F = F.copy()
    M = J @ J.T
    M[np.diag_indices_from(M)] += 1e-9 * np.trace(M) / M.shape[0]
    W = np.linalg.inv(M)
    G = model.lattice_columns(phi)
    WG = W @ G
    gwg = np.einsum("ij,ij->j", G, WG)
    n_max = model.lattice_max(phi)
    for _ in range(max_moves):
        fg = F @ WG
        d_up = 2.0 * fg + gwg
        d_dn = -2.0 * fg + gwg
        d_up[N >= n_max] = np.inf
        d_dn[N <= 0] = np.inf
        i_up = int(np.argmin(d_up))
        i_dn = int(np.argmin(d_dn))
        if min(d_up[i_up], d_dn[i_dn]) >= -1e-14:
            break
        if d_up[i_up] <= d_dn[i_dn]:
            N[i_up] += 1.0
            F += G[:, i_up]
        else:
            N[i_dn] -= 1.0
            F -= G[:, i_dn]
    return N


def relaxed_to_lattice(model: SwarmModel, u: FloatArray) -> FloatArray:
    """Express a true ``u`` in relaxed coordinates ``(phi, w)`` (integer ``w``): a warm start."""
    phi = np.mod(u / model.r, TWO_PI)
    w = np.round((u - model.r * phi) / model.lattice)
    return np.concatenate((phi, np.clip(w, 0.0, model.w_max)))
