"""Lie brackets of the embedded swarm system and position accessibility (paper Sec. III-B).

The embedded system (eq. 5) is ``q' = sum_i f_i(q) mu_i`` on ``q = (x1, y1, ..., xn, yn, th1, ..., thn)``.
Field ``f_i`` drives the members of group i forward and turns the others in place:

* robot j in group i:      ``X_j = (cos th_j, sin th_j, 0)`` (drive),
* robot j not in group i:  ``T_j = (0, 0, 1/r_j)`` (turn).

Robot j's components depend on ``th_j`` only, so a bracket acts robot by robot, and with
``[f, g] = Dg f - Df g`` everything is closed form.  Writing ``e = (cos th, sin th)`` and ``R`` for the
rotation by +90 degrees (``R e = de/dth = (-sin, cos)``), every bracket of degree >= 2 is, on each
robot, a pure position field ``c * R^q e``, and

* ``[T, X] = (1/r) R e``,  ``[X, T] = (1/r) R^3 e``,  ``[T, T] = [X, X] = 0``,
* ``[T, c R^q e] = (c/r) R^(q+1) e``,  ``[X, c R^q e] = 0``.

:class:`BracketField` stores exactly that per robot (kind, phase q, coefficient c), so nested
brackets of any depth are exact; :func:`accessibility_rank` uses it to compute the rank of the
position part of the whole Lie algebra (Theorem 1 says 2n for a Table I allocation).

Every function taking ``groups`` also takes a :class:`~stressbot_gym.sim.robot.RobotModel` in its
place (e.g. ``accessibility_rank(env.unwrapped.scenario.robot, headings)``): the robot supplies the
allocation and the radii, and a ``turning_radius`` passed beside it must agree with it
(``ValueError`` otherwise).  Without a robot, ``turning_radius`` defaults to 1.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Literal, TypeAlias

import numpy as np

from stressbot_gym.sim.dynamics import as_radii
from stressbot_gym.sim.groups import validate_groups
from stressbot_gym.sim.robot import RobotModel
from stressbot_gym.types import FloatArray, GroupMatrix, IntArray

__all__ = [
    "BracketField",
    "Word",
    "accessibility_rank",
    "bracket",
    "bracket_vectors",
    "lie_bracket",
    "table_iv",
    "vector_field",
]

ZERO, TURN, POSITION = 0, 1, 2
Word: TypeAlias = int | tuple["Word", "Word"]
"""A bracket word over 0-based group indices: ``0`` is f1, ``(0, 1)`` is [f1, f2],
``(0, (0, 1))`` is [f1, [f1, f2]] = (ad^2 f1, f2)."""

_DEFAULT_RADIUS = 1.0
"""Radius of the loose form when none is given: the brackets' structure does not depend on it."""


def _robot_args(
    groups: GroupMatrix | RobotModel, turning_radius: float | FloatArray | None, where: str
) -> tuple[GroupMatrix, float | FloatArray]:
    """``(groups, turning_radius)`` from a robot or from the loose pair (refusing a conflict)."""
    if isinstance(groups, RobotModel):
        groups.check_loose(where, turning_radius=turning_radius)
        return groups.groups, groups.turning_radius
    return groups, _DEFAULT_RADIUS if turning_radius is None else turning_radius


_PHASE_SYMBOL = {0: ("c", "s", 1, 1), 1: ("s", "c", -1, 1), 2: ("c", "s", -1, -1), 3: ("s", "c", 1, -1)}


@dataclass(frozen=True)
class BracketField:
    """An iterated Lie bracket of the fields ``f_i``, exact and per robot.

    Attributes:
        kind: ``(n,)`` 0 = zero, 1 = turn ``(0, 0, coeff)``, 2 = position ``coeff * R^phase e(th_j)``.
        phase: ``(n,)`` quarter turns ``q`` in 0..3 of a position entry.
        coeff: ``(n,)`` real coefficient (a power of ``1/r_j`` with a sign folded into ``phase``).
        label: the bracket in the paper's notation, e.g. ``"[f1, f2]"``.
    """

    kind: IntArray
    phase: IntArray
    coeff: FloatArray
    label: str

    @property
    def n_robots(self) -> int:
        return int(self.kind.shape[0])

    def position(self, headings: FloatArray) -> FloatArray:
        """``(n, 2)`` position components at the given headings (zero where ``kind != 2``)."""
        th = np.asarray(headings, dtype=np.float64) + self.phase * (np.pi / 2.0)
        vec = np.stack((np.cos(th), np.sin(th)), axis=1) * self.coeff[:, None]
        return np.where((self.kind == POSITION)[:, None], vec, 0.0)

    def evaluate(self, q: FloatArray) -> FloatArray:
        """The full ``(3n,)`` vector at state ``q = (x1, y1, ..., xn, yn, th1, ..., thn)``."""
        q = np.asarray(q, dtype=np.float64)
        n = self.n_robots
        out = np.zeros(3 * n)
        out[: 2 * n] = self.position(q[2 * n :]).ravel()
        out[2 * n :] = np.where(self.kind == TURN, self.coeff, 0.0)
        return out

    def entry(self, robot: int) -> str:
        """Robot ``robot``'s (0-based) position entry in the paper's notation, e.g. ``"-s2, c2"``."""
        if self.kind[robot] != POSITION:
            return "0"
        a, b, sa, sb = _PHASE_SYMBOL[int(self.phase[robot])]
        c = float(self.coeff[robot])
        if c < 0:
            sa, sb = -sa, -sb
        mag = abs(c)
        scale = "" if np.isclose(mag, 1.0) else f"{mag:g}*"
        j = robot + 1
        return f"{'-' if sa < 0 else ''}{scale}{a}{j}, {'-' if sb < 0 else ''}{scale}{b}{j}"


def vector_field(
    groups: GroupMatrix | RobotModel, i: int, turning_radius: float | FloatArray | None = None
) -> BracketField:
    """The control field ``f_{i+1}`` of group ``i`` (0-based): members drive, the others turn at ``1/r``."""
    groups, turning_radius = _robot_args(groups, turning_radius, "vector_field")
    grp = validate_groups(groups)
    n = grp.shape[1]
    if not 0 <= i < grp.shape[0]:
        raise ValueError(f"group index {i} outside [0, {grp.shape[0]})")
    r = as_radii(turning_radius, n)
    member = grp[i].astype(bool)
    kind = np.where(member, POSITION, TURN).astype(np.int64)
    coeff = np.where(member, 1.0, 1.0 / r)
    return BracketField(kind, np.zeros(n, dtype=np.int64), coeff, f"f{i + 1}")


def lie_bracket(f: BracketField, g: BracketField) -> BracketField:
    """``[f, g] = Dg f - Df g``, robot by robot (module docstring gives the rules)."""
    if f.n_robots != g.n_robots:
        raise ValueError(f"fields of {f.n_robots} and {g.n_robots} robots cannot be bracketed")
    kind = np.zeros(f.n_robots, dtype=np.int64)
    phase = np.zeros(f.n_robots, dtype=np.int64)
    coeff = np.zeros(f.n_robots)
    for j in range(f.n_robots):
        fk, gk = f.kind[j], g.kind[j]
        if fk == TURN and gk == POSITION:
            # [T, P] = (dP/dth) * rate: one more quarter turn.
            kind[j], phase[j], coeff[j] = POSITION, (g.phase[j] + 1) % 4, g.coeff[j] * f.coeff[j]
        elif fk == POSITION and gk == TURN:
            # [P, T] = -[T, P] = -(dP/dth) * rate: three more quarter turns (sign folded into phase).
            kind[j], phase[j], coeff[j] = POSITION, (f.phase[j] + 3) % 4, f.coeff[j] * g.coeff[j]
        # [T, T] = 0 (constant fields) and [P, P'] = 0 (neither moves the other's heading).
    return BracketField(kind, phase, coeff, f"[{f.label}, {g.label}]")


def bracket(
    groups: GroupMatrix | RobotModel, word: Word, turning_radius: float | FloatArray | None = None
) -> BracketField:
    """The bracket named by ``word`` (see :data:`Word`), e.g. ``bracket(G, (0, (0, 1)))`` = [f1, [f1, f2]]."""
    groups, turning_radius = _robot_args(groups, turning_radius, "bracket")
    if isinstance(word, (int, np.integer)):
        return vector_field(groups, int(word), turning_radius)
    if not (isinstance(word, tuple) and len(word) == 2):
        raise ValueError(f"a bracket word is a group index or a pair of words, got {word!r}")
    return lie_bracket(bracket(groups, word[0], turning_radius), bracket(groups, word[1], turning_radius))


def _ad(i: int, times: int, inner: Word) -> Word:
    for _ in range(times):
        inner = (i, inner)
    return inner


def table_iv(
    turning_radius: float | None = None, *, robot: RobotModel | None = None
) -> list[tuple[str, list[str]]]:
    """Table IV (m = 3, n = 6): the brackets' position entries for robots 2..5, computed.

    Returns ``[(label, [p2, p3, p4, p5]), ...]`` for the table's five rows.  Rows 1-3 match the
    paper.  In rows 4-5 the nonzero entry is robot 2's, not robot 3's as printed: under Table I robot
    3 (pattern 011) belongs to G3 and drives under f3, and ``[X, P] = 0``, while robot 2 (010) turns
    under f3.  The paper's rows 4-5 have the labels of robots 2 and 3 swapped.

    ``robot`` (optional) must hold the Table I allocation of 6 robots; it supplies the radii.
    """
    from stressbot_gym.sim.groups import group_matrix

    G = group_matrix(6)
    if robot is not None:
        if not np.array_equal(robot.groups, G):
            raise ValueError(f"table_iv: robot must hold group_matrix(6) (Table I), got {robot.groups!r}")
        G, turning_radius = _robot_args(robot, turning_radius, "table_iv")
    elif turning_radius is None:
        turning_radius = _DEFAULT_RADIUS
    f12 = (0, 1)
    ad3 = _ad(0, 2, f12)
    rows: list[tuple[str, Word]] = [
        ("[f1, f2]", f12),
        ("(ad^2 f1, f2)", _ad(0, 1, f12)),
        ("(ad^3 f1, f2)", ad3),
        ("[f3, (ad^3 f1, f2)]", (2, ad3)),
        ("(ad^2 f3, (ad^3 f1, f2))", (2, (2, ad3))),
    ]
    out = []
    for label, word in rows:
        b = bracket(G, word, turning_radius)
        out.append((label, [b.entry(j) for j in range(1, 5)]))
    return out


# ----------------------------------------------------------------------------------------------
# accessibility
# ----------------------------------------------------------------------------------------------
def _nested_position(
    grp: np.ndarray, radii: FloatArray, outer_counts: np.ndarray, b: int, c: int, headings: FloatArray
) -> FloatArray:
    """Position part ``(2n,)`` of ``[f_a1, [f_a2, ... [f_b, f_c]]]`` with letter counts ``outer_counts``.

    Closed form of the rules above: robot j survives iff it turns under every outer letter and is in
    exactly one of G_b, G_c; each outer letter adds a quarter turn and a factor ``1/r_j``.
    """
    member = grp.astype(bool)
    used = outer_counts > 0
    survives = ~member[used].any(axis=0) & (member[b] != member[c])
    s = int(outer_counts.sum())
    q0 = np.where(member[c], 1, 3)  # [T, X] -> R e ; [X, T] -> R^3 e
    th = headings + (q0 + s) * (np.pi / 2.0)
    # Rows are normalised before the rank anyway; keep the relative per-robot weights only.
    w = (radii.min() / radii) ** (s + 1)
    vec = np.stack((np.cos(th), np.sin(th)), axis=1) * (w * survives)[:, None]
    return vec.ravel()


def bracket_vectors(
    groups: GroupMatrix | RobotModel,
    headings: FloatArray,
    turning_radius: float | FloatArray | None = None,
    *,
    family: Literal["complete", "paper"] = "complete",
) -> FloatArray:
    """Position parts ``(N, 2n)`` of the fields ``f_i`` and of a spanning family of their brackets.

    ``"complete"``: every right-nested bracket ``[f_a1, [..., [f_b, f_c]]]``.  Right-nested brackets
    span the free Lie algebra, and here their value depends only on the set of outer letters, their
    total count (mod 4 for the direction) and ``(b, c)``, so a finite enumeration gives the position
    part of the whole Lie algebra (exactly for a uniform radius; per-robot radii add degrees up to 8
    more, which covers generic radii).  ``"paper"``: only the paper's family ``S^(1,3,2,...)``: some
    field appears exactly once, another at most 3 times, every other at most twice.
    """
    groups, turning_radius = _robot_args(groups, turning_radius, "bracket_vectors")
    grp = validate_groups(groups)
    m, n = grp.shape
    th = np.asarray(headings, dtype=np.float64)
    if th.shape != (n,) or not np.all(np.isfinite(th)):
        raise ValueError(f"headings must be {n} finite angles, got shape {th.shape}")
    radii = as_radii(turning_radius, n)
    uniform = bool(np.all(radii == radii[0]))
    rows = [
        np.where(grp[i].astype(bool)[:, None], np.stack((np.cos(th), np.sin(th)), 1), 0.0).ravel()
        for i in range(m)
    ]
    seen: set[tuple] = set()
    extra = 4 if uniform else 12
    for b, c in itertools.permutations(range(m), 2):
        if b > c:
            continue  # [f_c, f_b] = -[f_b, f_c]: same span
        if family == "complete":
            for support in itertools.product((0, 1), repeat=m):
                base = np.array(support)
                for s_extra in range(extra):
                    counts = base.copy()
                    if base.any():
                        counts[int(np.flatnonzero(base)[0])] += s_extra
                    elif s_extra:
                        continue
                    key = (tuple(base), int(counts.sum()), b, c)
                    if key not in seen:
                        seen.add(key)
                        rows.append(_nested_position(grp, radii, counts, b, c, th))
        elif family == "paper":
            for counts_t in itertools.product(range(4), repeat=m):
                key = (tuple(x > 0 for x in counts_t), sum(counts_t), b, c)
                if key in seen:
                    continue  # same support and degree: the same vector
                total = list(counts_t)
                total[b] += 1
                total[c] += 1
                if _paper_counts(total):
                    seen.add(key)
                    rows.append(_nested_position(grp, radii, np.array(counts_t), b, c, th))
        else:
            raise ValueError(f"family must be 'complete' or 'paper', got {family!r}")
    return np.array(rows)


def _paper_counts(total: list[int]) -> bool:
    """Letter counts allowed in ``S^(1,3,2,...)``: one letter once, another <= 3, the rest <= 2."""
    if 1 not in total or max(total) > 3:
        return False
    # With a single letter counted once, the others may hold one 3 and otherwise <= 2.
    return total.count(3) <= 1


def accessibility_rank(
    groups: GroupMatrix | RobotModel,
    headings: FloatArray,
    turning_radius: float | FloatArray | None = None,
    *,
    family: Literal["complete", "paper"] = "complete",
    rtol: float = 1e-9,
) -> int:
    """Rank of the position components of ``L(f_1, ..., f_m)`` at the given headings.

    Theorem 1: ``2 n`` at every state for a Table I allocation.  The rank drops for allocations that
    are not accessible, e.g. two robots with the same pattern (they move identically: -2) or a robot
    in every group (it never turns, only ``f_i`` itself moves it: -1).  Positions do not enter (the
    fields depend on headings only).  Each bracket is normalised before the SVD, so the powers of
    ``1/r`` cannot hide directions.
    """
    groups, turning_radius = _robot_args(groups, turning_radius, "accessibility_rank")
    V = bracket_vectors(groups, headings, turning_radius, family=family)
    norms = np.linalg.norm(V, axis=1)
    V = V[norms > 0] / norms[norms > 0, None]
    if V.size == 0:
        return 0
    sv = np.linalg.svd(V, compute_uv=False)
    return int(np.sum(sv > rtol * sv[0]))
