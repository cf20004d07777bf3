"""Argument checks shared by the planning maths and the policies (one message format everywhere)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["check_positive"]


def check_positive(name: str, value: float, *, allow_zero: bool = False, integer: bool = False) -> None:
    """Raise ``ValueError`` unless ``value`` is a finite number ``> 0`` (``>= 0`` with ``allow_zero``).

    With ``integer`` it must also be integral.  Booleans are refused (``True`` is not a count).
    """
    ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool)
    if ok:
        ok = math.isfinite(float(value)) and (value >= 0 if allow_zero else value > 0)
    if ok and integer:
        ok = int(value) == value
    if not ok:
        kind = "an integer" if integer else "a finite number"
        bound = ">= 0" if allow_zero else "> 0"
        raise ValueError(f"{name} must be {kind} {bound}, got {value!r}")
