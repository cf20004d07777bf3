"""Group allocation (paper Sec. III-A, Table I).

Robot j (1-based) gets the binary pattern of j, with G1 as the most significant
bit.  With m groups the patterns 1 .. 2**m - 2 are usable: pattern 0 (a robot in
no group never drives) and pattern 2**m - 1 (a robot in every group never turns)
are excluded, hence ``n <= 2**m - 2``.
"""

from __future__ import annotations

import numpy as np

from stressbot_gym.types import GroupMatrix


def min_groups(n_robots: int) -> int:
    """Smallest m with ``n_robots <= 2**m - 2`` (at least 2)."""
    if int(n_robots) != n_robots or n_robots < 1:
        raise ValueError(f"n_robots must be a positive integer, got {n_robots!r}")
    m = 2
    while n_robots > 2**m - 2:
        m += 1
    return m


def group_matrix(n_robots: int, n_groups: int | None = None) -> GroupMatrix:
    """The ``(n_groups, n_robots)`` 0/1 allocation matrix of Table I.

    Row 0 is G1, column 0 is R1; column j-1 holds the m-bit pattern of j,
    most significant bit in row 0.

    >>> group_matrix(6).tolist()
    [[0, 0, 0, 1, 1, 1], [0, 1, 1, 0, 0, 1], [1, 0, 1, 0, 1, 0]]
    """
    m_min = min_groups(n_robots)
    if n_groups is None:
        n_groups = m_min
    if int(n_groups) != n_groups or n_groups < 1:
        raise ValueError(f"n_groups must be a positive integer, got {n_groups!r}")
    if n_robots > 2**n_groups - 2:
        raise ValueError(
            f"{n_robots} robots cannot get distinct group patterns with {n_groups} groups "
            f"(at most 2**{n_groups} - 2 = {2**n_groups - 2}); use n_groups >= {m_min}"
        )
    j = np.arange(1, n_robots + 1)
    shifts = np.arange(n_groups - 1, -1, -1)[:, None]
    return ((j[None, :] >> shifts) & 1).astype(np.int8)


def validate_groups(groups: np.ndarray) -> GroupMatrix:
    """Check a user-supplied allocation: 2-D, 0/1 entries. Returns it as int8.

    Distinctness is not required here (the analysis module studies degenerate
    allocations); the env checks it separately.
    """
    g = np.asarray(groups)
    if g.ndim != 2 or g.shape[0] < 1 or g.shape[1] < 1:
        raise ValueError(f"groups must be a 2-D (n_groups, n_robots) matrix, got shape {g.shape}")
    if not np.isin(g, (0, 1)).all():
        raise ValueError("groups must contain only 0 and 1")
    return g.astype(np.int8)
