"""Online estimation of imperfect robots from the motion they are seen to make (pure numpy).

:class:`RobotEstimator` owns two estimates that a closed-loop planner
(:class:`stressbot_gym.agents.mpc.MPCPolicy`)
updates after every step from the observed states before and after it:

*Turning radii.*  A robot that turned in place by ``dtheta`` on a step of input ``u`` has curvature
``dtheta / u = f / r_j`` with ``f`` the mean-one turn-noise factor
(:mod:`stressbot_gym.sim.uncertainty`).  Each robot's ``log(1 / r_j)`` gets a scalar Kalman filter:
prior the nominal radius with the radius spread as its log-variance, one measurement
``log(dtheta / u)`` per observed turn with the turn noise as its log-variance.  Observed headings are
known only modulo ``2 pi`` and a step of ``u = 3.5`` turns a robot with ``r = 0.05`` by 70 rad, so the
turn is unwrapped around its prediction ``u / r_hat``; a step is used only while the predicted
spread of the turn is small enough that the unwrapping is unambiguous (``gate_sigmas`` standard
deviations inside ``pi``).  Small steps pass the gate first, and each accepted step narrows the
estimate so larger ones pass later.

*Misfires.*  A robot commanded to turn whose position changed drove instead (a PFSM misread); a
robot commanded to drive whose heading changed turned instead.  A misfired robot that turned in
place still measures its radius.

Collisions in ``"stop"`` mode shorten drives but never turns, so they bias neither estimate.

Planning maths like the rest of :mod:`stressbot_gym.planning`: numpy only, no gymnasium, no policies.
"""

from __future__ import annotations

import math

import numpy as np

from stressbot_gym.types import BoolArray, FloatArray

__all__ = ["RobotEstimator"]

_TWO_PI = 2.0 * math.pi
_MOVE_EPS = 1e-9  # [length units] a position change below this is round-off, not a drive
_TURN_EPS = 1e-9  # [rad] a heading change below this is round-off, not a turn


class RobotEstimator:
    """Per-robot turning-radius filter and misfire detector.

    Args:
        nominal_radius: ``(n,)`` or scalar nominal turning radius [length units], the prior mean.
        radius_spread: relative standard deviation of the true radius around the nominal one (the
            prior), ``>= 0``.
        turn_noise: relative standard deviation of one turn (the measurement noise), ``>= 0``.
        gate_sigmas: a turn is used only if ``gate_sigmas`` predicted standard deviations of it fit
            inside ``pi`` (unambiguous unwrapping); ``> 0``.

    With ``radius_spread == 0`` the radii are known exactly and the estimates stay at the nominal
    radius (misfires are still detected).

    Raises:
        ValueError: a non-positive radius, a negative noise level or a non-positive ``gate_sigmas``.
    """

    def __init__(
        self,
        nominal_radius: float | FloatArray,
        n_robots: int,
        *,
        radius_spread: float,
        turn_noise: float,
        gate_sigmas: float = 4.0,
    ) -> None:
        r = np.broadcast_to(np.asarray(nominal_radius, dtype=np.float64), (int(n_robots),)).copy()
        if not (np.isfinite(r).all() and (r > 0).all()):
            raise ValueError(f"nominal_radius must be finite and > 0, got {nominal_radius!r}")
        for name, v in (("radius_spread", radius_spread), ("turn_noise", turn_noise)):
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be a finite relative standard deviation >= 0, got {v!r}")
        if not (math.isfinite(gate_sigmas) and gate_sigmas > 0):
            raise ValueError(f"gate_sigmas must be a finite number > 0, got {gate_sigmas!r}")
        self.nominal = r
        self.radius_spread = float(radius_spread)
        self.turn_noise = float(turn_noise)
        self.gate_sigmas = float(gate_sigmas)
        # Log-variances of the lognormal laws of uncertainty.py: sigma^2 = log(1 + s^2).
        self._prior_var = math.log1p(self.radius_spread**2)
        self._meas_var = math.log1p(self.turn_noise**2)
        self.reset()

    def reset(self) -> None:
        """Back to the prior (start of an episode)."""
        n = self.nominal.size
        self._log_k = np.log(1.0 / self.nominal)
        self._var = np.full(n, self._prior_var)
        self.n_turns = np.zeros(n, dtype=np.int64)
        self.n_gated = 0
        self.n_misfires = np.zeros(n, dtype=np.int64)

    @property
    def active(self) -> bool:
        """Whether the radii are uncertain at all (else the estimates are the nominal radii)."""
        return self._prior_var > 0.0

    @property
    def radii(self) -> FloatArray:
        """``(n,)`` current radius estimates [length units] (posterior median of the log filter)."""
        if not self.active:
            return self.nominal.copy()
        return 1.0 / np.exp(self._log_k)

    @property
    def relative_std(self) -> FloatArray:
        """``(n,)`` relative standard deviation of each estimate (the filter's log-scale std)."""
        return np.sqrt(self._var)

    def update(
        self,
        positions: FloatArray,
        headings: FloatArray,
        next_positions: FloatArray,
        next_headings: FloatArray,
        members: BoolArray,
        u: float,
    ) -> BoolArray:
        """Take in one observed step ``(members drive u)``; return the ``(n,)`` misfires seen in it."""
        moved = np.hypot(*(next_positions - positions).T) > _MOVE_EPS
        turn_obs = np.mod(next_headings - headings, _TWO_PI)
        turned = np.minimum(turn_obs, _TWO_PI - turn_obs) > _TURN_EPS
        members = np.asarray(members, dtype=bool)
        misfire = (~members & moved) | (members & turned)
        self.n_misfires += misfire
        if not self.active or u <= 0.0:
            return misfire
        # Robots that turned in place this step, whether as commanded or by a misfire.
        turners = turned & ~moved
        if not turners.any():
            return misfire
        k = np.exp(self._log_k[turners])
        pred = u * k
        spread = pred * np.sqrt(self._var[turners] + self._meas_var)
        ok = self.gate_sigmas * spread < math.pi
        self.n_gated += int((~ok).sum())
        dtheta = pred + (np.mod(turn_obs[turners] - pred + math.pi, _TWO_PI) - math.pi)
        ok &= dtheta > 0.0
        idx = np.flatnonzero(turners)[ok]
        if idx.size == 0:
            return misfire
        y = np.log(dtheta[ok] / u) - self._log_k[idx]
        gain = self._var[idx] / (self._var[idx] + self._meas_var) if self._meas_var > 0 else np.ones(idx.size)
        self._log_k[idx] += gain * y
        self._var[idx] *= 1.0 - gain
        self.n_turns[idx] += 1
        return misfire
