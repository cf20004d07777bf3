"""A compiled insertion sort shared by the sweep-and-prune loops (batched contacts, NC's clearance term)."""

from __future__ import annotations

import numba as nb
import numpy as np

__all__ = ["insertion_sort_by"]


@nb.njit(cache=True, nogil=True, inline="always", error_model="numpy")
def insertion_sort_by(order: np.ndarray, key: np.ndarray) -> None:
    """Sort the index array ``order`` in place so that ``key[order]`` ascends.

    Sweep and prune re-sorts the same objects at every step and their order changes little, so
    insertion sort on the last order is nearly linear where a fresh sort would be ``n log n``.
    """
    for q in range(1, order.shape[0]):
        x = order[q]
        v = key[x]
        p = q - 1
        while p >= 0 and key[order[p]] > v:
            order[p + 1] = order[p]
            p -= 1
        order[p + 1] = x
