"""Uncertainty in the robots' operation: PFSM misfires, actuation noise, heterogeneous turning radii.

The paper's conclusion leaves "uncertainty in the operation of the robots" to
future work; this module supplies the models the environment and the
robustness benchmarks use.  Everything is off by default, every draw comes from
a ``numpy.random.Generator`` passed in (no global random state), and with
everything off :class:`Actuation` returns exactly
:func:`stressbot_gym.sim.dynamics.actuation` and draws nothing, so an exact
environment's random stream is unchanged.

Models (all per robot, independent across robots and steps)

``pfsm_error_rate`` ``p``
    Each step, each robot misfires with probability ``p``: its PFSM misreads
    the selection, so it drives when it should turn or turns when it should
    drive.  One uniform draw per robot per step (``rng.random(n)``).  With
    ``control="pfsm"`` the same draws pick the misfiring robots, and the fault
    is injected *inside* the PFSM: the robot perceives the broadcast bits with
    the fewest bits flipped that invert its decision
    (:func:`stressbot_gym.sim.pfsm.inversion_masks`, usually one bit), and its
    modules then run on what it perceived.  For every allocation in which each
    robot belongs to at least one group and not to all of them (Table I
    always), both paths give the same result for the same seed.  A robot in
    no group (or in every group when ``m`` is a power of two) cannot be
    inverted by any misread; the PFSM path then reports no misfire for it.

``drive_noise`` ``s_d``, ``turn_noise`` ``s_t``
    Relative noise on the distance each robot drives and the angle each robot
    turns: both are multiplied by independent mean-one lognormal factors with
    standard deviation exactly ``s`` (log-scale ``sigma**2 = log(1 + s**2)``).
    A lognormal keeps drives and turns non-negative, as the robots cannot
    reverse or counter-turn.  When enabled, ``n`` factors are drawn each step
    for every robot, driving or not, so the number of draws never depends on
    the selected group.

``turning_radius_spread`` ``s_r``
    Heterogeneous robots: :meth:`Actuation.sample_radii` draws, once per
    episode, ``r_j = r_nominal * f_j`` with the same mean-one lognormal law,
    hence positive.  The policy is meant to see only the nominal radius.

Draw order within a step: misfire uniforms, then drive factors, then turn
factors, each only if its model is on.

Intended use (also by the robustness benchmark, via :func:`rollout`)::

    act = Actuation(pfsm_error_rate=0.05, drive_noise=0.1, turn_noise=0.1, turning_radius_spread=0.05)
    r_true = act.sample_radii(rng, 0.05, n)                    # once per episode
    res = act(rng, members, u, r_true)                         # each step
    positions, headings = dynamics.apply(positions, headings, res.drive, res.dtheta)

With a :class:`~stressbot_gym.sim.robot.RobotModel` ``robot`` (e.g. ``scenario.robot``) the same
reads ``r_true = act.sample_radii(rng, robot)``, ``act(rng, members, u, r_true, group=g, robot=robot)``
and ``rollout(positions, headings, robot, sequence, u, rng=rng)``: the robot supplies the allocation,
the nominal radii and (in :func:`rollout`) the actuation.  A ``turning_radius`` passed beside a robot
is the robots' *true* radius (drawn by :meth:`Actuation.sample_radii`, so it may differ from the
nominal one); a loose ``groups``, ``n_robots`` or ``actuation`` that disagrees with the robot raises
``ValueError``.

A sweep over noise levels is ``dataclasses.replace(act, drive_noise=level)``
or :meth:`Actuation.scaled`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import lru_cache
from typing import Any, Literal, Protocol, TypeAlias, runtime_checkable

import numpy as np

from stressbot_gym.sim import dynamics, pfsm
from stressbot_gym.sim.groups import validate_groups
from stressbot_gym.types import BoolArray, FloatArray, GroupMatrix

__all__ = [
    "Actuation",
    "ActuationResult",
    "Control",
    "NoisyRollout",
    "RobotLike",
    "lognormal_factors",
    "rollout",
]

Control: TypeAlias = Literal["abstract", "pfsm"]
"""How a step reaches the robots: the abstract ``(group, u)`` model of eq. (2), or
the compiled waveform run through every robot's PFSMs."""


def lognormal_factors(rng: np.random.Generator, relative_std: float, size: int) -> FloatArray:
    """``size`` positive factors with mean 1 and standard deviation ``relative_std`` (lognormal)."""
    sigma2 = math.log1p(relative_std**2)
    return np.exp(math.sqrt(sigma2) * rng.standard_normal(size) - 0.5 * sigma2)


@dataclass(frozen=True, eq=False)
class ActuationResult:
    """What each robot actually does in one step."""

    drive: FloatArray
    """``(n,)`` distance driven along the current heading, ``>= 0``."""
    dtheta: FloatArray
    """``(n,)`` counter-clockwise turn, ``>= 0``."""
    misfire: BoolArray
    """``(n,)`` the robot did the opposite of what the selection asked (drove instead of turning or
    the reverse)."""


@lru_cache(maxsize=16)
def _swarm(groups_bytes: bytes, shape: tuple[int, int]) -> tuple[pfsm.SwarmPFSM, np.ndarray]:
    # The env calls the PFSM path every step with the same allocation: build its automata once.
    groups = np.frombuffer(groups_bytes, dtype=np.int8).reshape(shape)
    return pfsm.SwarmPFSM(groups), pfsm.inversion_masks(groups)


@dataclass(frozen=True)
class Actuation:
    """Configuration of the robots' imperfections, and the per-step actuation model.

    All scales default to 0 (exact robots).  ``pfsm_error_rate`` must lie in
    ``[0, 1]``; ``drive_noise``, ``turn_noise`` and ``turning_radius_spread``
    are relative standard deviations ``>= 0``; ``control`` is ``"abstract"``
    or ``"pfsm"``.  Invalid values raise ``ValueError``.  See the module
    docstring for the models.
    """

    pfsm_error_rate: float = 0.0
    drive_noise: float = 0.0
    turn_noise: float = 0.0
    turning_radius_spread: float = 0.0
    control: Control = "abstract"

    def __post_init__(self) -> None:
        p = self.pfsm_error_rate
        if not _is_real(p) or not 0.0 <= p <= 1.0:
            raise ValueError(f"pfsm_error_rate must be a probability in [0, 1], got {p!r}")
        for name in ("drive_noise", "turn_noise", "turning_radius_spread"):
            v = getattr(self, name)
            if not _is_real(v) or not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be a finite relative standard deviation >= 0, got {v!r}")
        if self.control not in ("abstract", "pfsm"):
            raise ValueError(f"control must be 'abstract' or 'pfsm', got {self.control!r}")
        for f in fields(self):
            if f.name != "control":
                object.__setattr__(self, f.name, float(getattr(self, f.name)))

    @property
    def exact(self) -> bool:
        """True when every model is off: steps equal :func:`dynamics.actuation`, nothing is drawn."""
        return (
            self.pfsm_error_rate == 0.0
            and self.drive_noise == 0.0
            and self.turn_noise == 0.0
            and self.turning_radius_spread == 0.0
        )

    def scaled(self, level: float) -> Actuation:
        """This configuration with every scale multiplied by ``level`` (the error rate clipped to 1)."""
        if not _is_real(level) or not (math.isfinite(level) and level >= 0):
            raise ValueError(f"level must be finite and >= 0, got {level!r}")
        return Actuation(
            pfsm_error_rate=min(1.0, self.pfsm_error_rate * level),
            drive_noise=self.drive_noise * level,
            turn_noise=self.turn_noise * level,
            turning_radius_spread=self.turning_radius_spread * level,
            control=self.control,
        )

    def sample_radii(
        self,
        rng: np.random.Generator,
        nominal_r: float | FloatArray | RobotLike,
        n_robots: int | None = None,
    ) -> FloatArray:
        """Per-episode ``(n,)`` turning radii: ``nominal_r`` times mean-one lognormal factors.

        ``nominal_r`` may be a :class:`~stressbot_gym.sim.robot.RobotModel` (its radii and robot count;
        a ``n_robots`` given beside it must match).  With ``turning_radius_spread == 0`` returns the
        nominal radii and draws nothing.
        """
        if _is_robot(nominal_r):
            robot = nominal_r
            if n_robots is not None and n_robots != robot.n_robots:
                raise ValueError(f"sample_radii: n_robots={n_robots!r} but the robot has {robot.n_robots}")
            nominal_r, n_robots = robot.turning_radius, robot.n_robots
        elif n_robots is None:
            raise ValueError("sample_radii needs n_robots beside a scalar or array nominal_r (or a robot)")
        r = dynamics.as_radii(nominal_r, n_robots)
        if self.turning_radius_spread == 0.0:
            return r
        return r * lognormal_factors(rng, self.turning_radius_spread, n_robots)

    def __call__(
        self,
        rng: np.random.Generator,
        members: BoolArray,
        u: float,
        turning_radius: float | FloatArray | None = None,
        *,
        group: int | None = None,
        groups: GroupMatrix | None = None,
        robot: RobotLike | None = None,
    ) -> ActuationResult:
        """One step: per-robot drive and turn when the selection asks ``members`` to drive ``u``.

        ``turning_radius`` is the robots' true radius (scalar or ``(n,)``, e.g.
        from :meth:`sample_radii`).  With ``control="pfsm"`` the selected
        ``group`` index and the allocation ``groups`` are required (the
        waveform encodes the index), and ``members`` must equal
        ``groups[group]``.  ``robot`` supplies ``groups`` (a ``groups`` given beside it must agree)
        and, when ``turning_radius`` is omitted, the radii (its nominal ones).  Apply the result with
        :func:`dynamics.apply`.
        """
        if robot is not None:
            robot.check_loose("Actuation.__call__", groups=groups)
            groups = robot.groups
            if turning_radius is None:
                turning_radius = robot.turning_radius
        elif turning_radius is None:
            raise ValueError("Actuation.__call__ needs turning_radius (or robot=)")
        members = np.asarray(members, dtype=bool)
        if members.ndim != 1:
            raise ValueError(f"members must be a 1-D boolean mask, got shape {members.shape}")
        n = members.size
        r = dynamics.as_radii(turning_radius, n)
        u = float(u)
        if not (math.isfinite(u) and u >= 0.0):
            raise ValueError(f"u must be finite and >= 0 (MicroStressBots cannot reverse), got {u!r}")
        if self.pfsm_error_rate > 0.0:
            flips = rng.random(n) < self.pfsm_error_rate
        else:
            flips = np.zeros(n, dtype=bool)
        if self.control == "pfsm":
            drive, dtheta, arm = self._pfsm_step(members, u, r, group, groups, flips)
            misfire = arm != members
        elif flips.any():
            drive, dtheta = dynamics.actuation(members ^ flips, u, r)
            misfire = flips
        else:
            drive, dtheta = dynamics.actuation(members, u, r)
            misfire = flips
        if self.drive_noise > 0.0:
            drive = drive * lognormal_factors(rng, self.drive_noise, n)
        if self.turn_noise > 0.0:
            dtheta = dtheta * lognormal_factors(rng, self.turn_noise, n)
        return ActuationResult(drive=drive, dtheta=dtheta, misfire=misfire)

    @staticmethod
    def _pfsm_step(
        members: BoolArray,
        u: float,
        r: FloatArray,
        group: int | None,
        groups: GroupMatrix | None,
        flips: BoolArray,
    ) -> tuple[FloatArray, FloatArray, BoolArray]:
        if group is None or groups is None:
            raise ValueError(
                "control='pfsm' needs the selected group index and the allocation: pass group=, groups="
            )
        g = validate_groups(groups)
        if g.shape[1] != members.size:
            raise ValueError(f"groups has {g.shape[1]} robots but members has {members.size}")
        if int(group) != group or not 0 <= group < g.shape[0]:
            raise ValueError(f"group must be an integer in [0, {g.shape[0]}), got {group!r}")
        group = int(group)
        if not np.array_equal(g[group].astype(bool), members):
            raise ValueError(f"members must equal groups[{group}] with control='pfsm'")
        swarm, masks = _swarm(np.ascontiguousarray(g).tobytes(), (int(g.shape[0]), int(g.shape[1])))
        waveform = pfsm.compile_waveform([group], [u], swarm.n_groups)
        misread = np.where(flips & (masks[group] >= 0), masks[group], 0)[None, :]
        behaviour = swarm.decode(waveform, misread)
        arm = behaviour.drives[0]
        drive, dtheta = dynamics.actuation(arm, float(behaviour.u[0]), r)
        return drive, dtheta, arm


def _is_robot(x: object) -> bool:
    return isinstance(x, RobotLike)


def _is_real(x: object) -> bool:
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool)


@runtime_checkable
class RobotLike(Protocol):
    """What this module reads of a :class:`~stressbot_gym.sim.robot.RobotModel`.

    The robot model holds an :class:`Actuation`, so it builds on this module; naming the robot by the
    attributes used here keeps the dependency one way.
    """

    @property
    def n_robots(self) -> int: ...

    groups: GroupMatrix
    turning_radius: FloatArray
    actuation: Actuation

    def check_loose(self, where: str, **loose: Any) -> None: ...


@dataclass(frozen=True, eq=False)
class NoisyRollout:
    """Trajectory of an open-loop plan under :class:`Actuation` (see :func:`rollout`)."""

    positions: FloatArray
    """``(T+1, n, 2)``, row 0 the start."""
    headings: FloatArray
    """``(T+1, n)``."""
    misfire: BoolArray
    """``(T, n)`` which robots misfired at each step."""


def rollout(
    positions: FloatArray,
    headings: FloatArray,
    groups: GroupMatrix | RobotLike,
    sequence: np.ndarray,
    u: np.ndarray,
    turning_radius: float | FloatArray | None = None,
    actuation: Actuation | None = None,
    rng: np.random.Generator | None = None,
) -> NoisyRollout:
    """Execute an activation sequence open loop on imperfect robots (no collisions).

    Like :func:`dynamics.rollout`, but each step goes through ``actuation``.
    ``turning_radius`` is the robots' true radius; draw it with
    ``actuation.sample_radii`` first to model heterogeneous robots.  With an
    exact ``actuation`` the trajectory equals ``dynamics.rollout`` bit for bit.  ``groups`` may be a
    :class:`~stressbot_gym.sim.robot.RobotModel`: it supplies the allocation, the radii when
    ``turning_radius`` is omitted, and ``actuation`` when omitted (a different one raises).
    ``rng`` is required (it has a default only so that a robot call can skip the loose arguments).
    """
    if _is_robot(groups):
        robot = groups
        if actuation is not None and actuation != robot.actuation:
            raise ValueError(
                f"rollout: actuation={actuation!r} disagrees with robot.actuation={robot.actuation!r}; "
                "pass it once (the robot)"
            )
        groups, actuation = robot.groups, robot.actuation
        if turning_radius is None:
            turning_radius = robot.turning_radius
    if turning_radius is None or actuation is None or rng is None:
        raise ValueError("rollout needs turning_radius, actuation and rng (a robot gives the first two)")
    seq = np.asarray(sequence, dtype=np.int64)
    uu = np.asarray(u, dtype=np.float64)
    if seq.shape != uu.shape or seq.ndim != 1:
        raise ValueError(f"sequence and u must be 1-D of equal length, got {seq.shape} and {uu.shape}")
    g = validate_groups(groups)
    n = g.shape[1]
    r = dynamics.as_radii(turning_radius, n)
    member = g.astype(bool)
    P = np.empty((seq.size + 1, n, 2))
    H = np.empty((seq.size + 1, n))
    misfire = np.zeros((seq.size, n), dtype=bool)
    P[0], H[0] = positions, headings
    for t, (gi, ut) in enumerate(zip(seq, uu, strict=True)):
        res = actuation(rng, member[gi], float(ut), r, group=int(gi), groups=g)
        P[t + 1], H[t + 1] = dynamics.apply(P[t], H[t], res.drive, res.dtheta)
        misfire[t] = res.misfire
    return NoisyRollout(positions=P, headings=H, misfire=misfire)
