"""What counts as a number in stressbot-gym's inputs, and the one clear error when something is not.

Owns the checks shared by the scenario builder (:func:`stressbot_gym.scenarios.build_scenario`),
the env's action check (:meth:`stressbot_gym.envs.stressbot.StressBotEnv.check_action`), the
action adapters (:mod:`stressbot_gym.envs.adapters`) and the options of the planners and policies
(:func:`check_positive`).  No gymnasium here, so the simulator and planning layers may use it.

The rules, everywhere:

* a *real number* is a Python ``int`` or ``float`` or a numpy integer or floating scalar;
  ``bool`` / ``numpy.bool_`` are not numbers here (``True`` is a flag, not 1), and neither are
  strings, bytes, complex numbers, ``None`` or object arrays;
* an *integer* is a Python ``int`` or numpy integer (configuration options also take an
  integral float such as ``6.0``, which YAML and JSON produce; actions do not);
* arrays are read only from real numbers (a list holding a bool or a string is refused, although
  numpy would silently convert it).

Every failure is a ``ValueError`` whose message names the option or argument, says what was
expected and shows (a shortened repr of) what was given.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from stressbot_gym.types import FloatArray

MAX_LENGTH = 1e6
"""Largest magnitude of any length or coordinate [length units]: float64 resolution there
(~1e-10) stays three orders below the collision world's contact tolerance ``SKIN = 1e-7``."""

_REAL_KINDS = "iuf"  # numpy dtype kinds of real numbers: signed, unsigned, floating
_INT_KINDS = "iu"


def show(value: Any, limit: int = 80) -> str:
    """``repr(value)``, shortened to about ``limit`` characters for error messages."""
    try:
        text = repr(value)
    except Exception:  # a hostile __repr__ must not replace the real error
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 5] + " ...>"


def is_real(x: object) -> bool:
    """True for a Python int/float or numpy integer/floating scalar (never a bool)."""
    return isinstance(x, int | float | np.integer | np.floating) and not isinstance(x, bool)


def _has_non_real(value: Any) -> bool:
    """True if a (nested) list/tuple holds anything but real numbers or real arrays."""
    if isinstance(value, list | tuple):
        return any(_has_non_real(v) for v in value)
    if isinstance(value, np.ndarray):
        return value.dtype.kind not in _REAL_KINDS
    return not is_real(value)


def real(
    value: Any,
    name: str,
    *,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    expected: str | None = None,
) -> float:
    """``value`` as a finite float in ``[lo, hi]`` (``(lo, hi]`` with ``lo_open``), else ``ValueError``."""
    if expected is None:
        lo_text = "" if lo is None else (f" > {lo:g}" if lo_open else f" >= {lo:g}")
        hi_text = "" if hi is None else f" and <= {hi:g}"
        expected = f"a finite number{lo_text}{hi_text}"
    ok = is_real(value)
    if ok:
        try:
            f = float(value)
        except OverflowError:  # a Python int beyond float range
            ok = False
        else:
            ok = math.isfinite(f)
            ok = ok and (lo is None or (f > lo if lo_open else f >= lo)) and (hi is None or f <= hi)
    if not ok:
        raise ValueError(f"{name} must be {expected}, got {show(value)}")
    return f


def integer(value: Any, name: str, *, lo: int | None = None, hi: int | None = None) -> int:
    """``value`` as an int in ``[lo, hi]``; an integral float (``6.0``) is accepted, a bool is not."""
    bounds = ("" if lo is None else f" >= {lo}") + ("" if hi is None else f" and <= {hi}")
    ok = is_real(value)
    if ok and isinstance(value, float | np.floating):
        ok = math.isfinite(value) and float(value).is_integer()
    if ok:
        i = int(value)
        ok = (lo is None or i >= lo) and (hi is None or i <= hi)
    if not ok:
        raise ValueError(f"{name} must be an integer{bounds}, got {show(value)}")
    return i


def real_array(value: Any, name: str, expected: str, *, max_abs: float | None = MAX_LENGTH) -> FloatArray:
    """``value`` as a finite float64 array (any shape; the caller checks it), else ``ValueError``.

    ``expected`` describes the wanted form (e.g. ``"(n, 2) positions"``) for the message.
    """
    if value is None or isinstance(value, str | bytes) or _has_non_real(value):
        raise ValueError(f"{name} must be {expected} (real numbers only), got {show(value)}")
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (ValueError, TypeError, OverflowError):  # ragged nesting, huge ints
        raise ValueError(f"{name} must be {expected} (real numbers only), got {show(value)}") from None
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be {expected} (finite numbers only), got {show(value)}")
    if max_abs is not None and arr.size and np.abs(arr).max() > max_abs:
        raise ValueError(
            f"{name} must be {expected} with every entry within +-{max_abs:g}, got {show(value)}"
        )
    return arr


def choice(value: Any, name: str, options: Sequence[str]) -> str:
    """``value`` if it is one of the strings ``options``, else ``ValueError`` listing them."""
    if not isinstance(value, str) or value not in options:
        raise ValueError(f"{name} must be one of {tuple(options)}, got {show(value)}")
    return str(value)


# --------------------------------------------------------------------------- actions
def action_group(g: Any, m: int) -> int:
    """A native action's group: an integer (or integer array of shape () or (1,)) in ``[0, m)``."""
    if isinstance(g, np.ndarray) and g.shape in ((), (1,)) and g.dtype.kind in _INT_KINDS:
        g = g.reshape(())[()]
    if not isinstance(g, int | np.integer) or isinstance(g, bool):
        raise ValueError(f"action group must be an integer in [0, {m}) (not a bool or float), got {show(g)}")
    if not 0 <= g < m:
        raise ValueError(f"action group must be in [0, {m}), got {g}")
    return int(g)


def action_u(u: Any, u_max: float) -> float:
    """A native action's input: a real number, or a real array of shape () or (1,), in ``[0, u_max]``."""
    if isinstance(u, np.ndarray):
        if u.shape not in ((), (1,)) or u.dtype.kind not in _REAL_KINDS:
            raise ValueError(
                f"action u must be a real number or a real array of shape (1,) in [0, {u_max}] "
                f"(not a string, bool, complex or object array), got {show(u)} "
                f"(dtype {u.dtype}, shape {u.shape})"
            )
        u = u.reshape(())[()]
    return real(
        u,
        "action u",
        expected=f"a finite real number in [0, {u_max}] (not a string, bool or complex)",
        lo=0.0,
        hi=u_max,
    )


def integer_array(action: Any, name: str, shape: tuple[int, ...]) -> np.ndarray:
    """An adapter action as an int64 array of ``shape`` (or ``()`` / ``(1,)`` for a scalar shape ``()``).

    Refuses bools, floats (even integral ones, as gymnasium's ``Discrete.contains`` does), strings
    and object arrays, also inside lists.
    """
    a = None if _has_non_real(action) else np.asarray(action)
    shapes = ((), (1,)) if shape == () else (shape,)
    if a is None or a.dtype.kind not in _INT_KINDS or a.shape not in shapes:
        raise ValueError(
            f"{name} must be an integer array of shape {shape} (not bools or floats), got {show(action)}"
        )
    return a.astype(np.int64).reshape(shape)


def float_array(action: Any, name: str, shape: tuple[int, ...]) -> FloatArray:
    """An adapter action as a finite float64 array of ``shape`` (no bools, complex or strings)."""
    a = None if _has_non_real(action) else np.asarray(action)
    if a is None or a.dtype.kind not in _REAL_KINDS or a.shape != shape:
        raise ValueError(
            f"{name} must be a real array of shape {shape} (not complex, bool or strings), got {show(action)}"
        )
    a = a.astype(np.float64)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite, got {show(action)}")
    return a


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
