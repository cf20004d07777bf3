"""Optional CasADi + IPOPT effort solver for the NC problem (``solver="ipopt"``).

CasADi is an optional dependency (``pip install stressbot-gym[casadi]``); it is imported here only.
One NLP is built per problem shape and cached: the membership matrix, start state, goals and step
costs are NLP parameters, so every sequence of the same length reuses it.  Derivatives (and IPOPT's
exact Hessian of the Lagrangian) come from CasADi's automatic differentiation.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np

from stressbot_gym.planning._nc_core import SwarmModel
from stressbot_gym.types import FloatArray


def _casadi() -> Any:
    try:
        import casadi
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "solver='ipopt' needs CasADi: pip install 'stressbot-gym[casadi]' (or casadi>=3.6); "
            "the default solvers need only SciPy"
        ) from exc
    return casadi


@lru_cache(maxsize=16)
def _build(n: int, k: int, relaxed: bool, r: float, lattice: float, max_iter: int) -> Any:
    """IPOPT solver for ``min c.d(x)`` s.t. final positions = goals, for ``n`` robots and ``k`` steps.

    ``relaxed``: ``x = (phi, w)`` of the lattice relaxation, drive ``r*phi + L*w``, turn ``phi`` on
    non-members.  Otherwise ``x = u`` with per-robot rates ``1/r_j`` passed as the ``B`` parameter.
    """
    ca = _casadi()
    A = ca.MX.sym("A", k, n)
    B = ca.MX.sym("B", k, n)
    th0 = ca.MX.sym("th0", 1, n)
    p0 = ca.MX.sym("p0", n, 2)
    goal = ca.MX.sym("goal", n, 2)
    c = ca.MX.sym("c", k)
    strict_lower = ca.DM(np.tril(np.ones((k, k)), -1))
    if relaxed:
        x = ca.MX.sym("x", 2 * k)
        phi, w = x[:k], x[k:]
        drive = r * phi + lattice * w
        turns = (1 - A) * ca.repmat(phi, 1, n)
    else:
        x = ca.MX.sym("x", k)
        drive = x
        turns = B * ca.repmat(x, 1, n)
    H = ca.repmat(th0, k, 1) + ca.mtimes(strict_lower, turns)
    D = A * ca.repmat(drive, 1, n)
    fx = p0[:, 0] + ca.sum1(D * ca.cos(H)).T - goal[:, 0]
    fy = p0[:, 1] + ca.sum1(D * ca.sin(H)).T - goal[:, 1]
    params = ca.vertcat(ca.vec(A), ca.vec(B), ca.vec(th0), ca.vec(p0), ca.vec(goal), c)
    nlp = {"x": x, "p": params, "f": ca.dot(c, drive), "g": ca.vertcat(fx, fy)}
    opts = {
        "ipopt.print_level": 0,
        "print_time": 0,
        "ipopt.sb": "yes",
        "ipopt.tol": 1e-9,
        "ipopt.max_iter": max_iter,
    }
    return ca.nlpsol("nc_min_effort", "ipopt", nlp, opts)


def _params(model: SwarmModel) -> FloatArray:
    return np.concatenate(
        (
            model.A.ravel(order="F"),
            model.B.ravel(order="F"),
            model.headings,
            model.starts.ravel(order="F"),
            model.goals.ravel(order="F"),
            model.cost,
        )
    )


def _solve(
    model: SwarmModel, relaxed: bool, x0: FloatArray, lo: FloatArray, hi: FloatArray, max_iter: int
) -> FloatArray:
    solver = _build(model.n, model.k, relaxed, model.r, model.lattice, int(max_iter))
    sol = solver(x0=np.clip(x0, lo, hi), p=_params(model), lbx=lo, ubx=hi, lbg=0.0, ubg=0.0)
    return np.clip(np.asarray(sol["x"]).ravel(), lo, hi)


def solve_relaxed_ipopt(model: SwarmModel, x0: FloatArray, *, max_iter: int = 500) -> FloatArray:
    """IPOPT on the lattice relaxation, from ``x0 = (phi, w)``."""
    lo, hi = model.relaxed_bounds()
    return _solve(model, True, x0, lo, hi, max_iter)


def solve_true_ipopt(model: SwarmModel, u0: FloatArray, *, max_iter: int = 500) -> FloatArray:
    """IPOPT on the true dynamics, from ``u0``."""
    return _solve(model, False, u0, np.zeros(model.k), np.full(model.k, model.u_max), max_iter)
