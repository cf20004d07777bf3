"""Cap OpenBLAS threads while the NC solver runs (no third-party dependency).

NC's linear algebra is small (tens to hundreds of rows), yet SciPy's SLSQP and NumPy call into
OpenBLAS, which by default starts one busy-waiting thread per core.  On a loaded 2-core machine
that made SLSQP 55x slower (9 s instead of 0.16 s per 5-robot solve).  This module finds the
OpenBLAS libraries already loaded by NumPy and SciPy and sets their thread count for the duration
of a ``with`` block, like ``threadpoolctl`` would, restoring it afterwards.  Anything unexpected
(another BLAS, no ``/proc``, a missing symbol) turns it into a no-op.
"""

from __future__ import annotations

import ctypes
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from functools import lru_cache

_lock = threading.Lock()


class _Lib:
    def __init__(self, cdll: ctypes.CDLL, prefix: str, suffix: str) -> None:
        self.local = getattr(cdll, f"{prefix}openblas_set_num_threads_local", None)
        if self.local is None:
            self.local = getattr(cdll, "openblas_set_num_threads_local", None)
        self.set = getattr(cdll, f"{prefix}openblas_set_num_threads{suffix}", None)
        self.get = getattr(cdll, f"{prefix}openblas_get_num_threads{suffix}", None)
        for f in (self.local, self.get):
            if f is not None:
                f.restype = ctypes.c_int
        for f in (self.local, self.set):
            if f is not None:
                f.argtypes = [ctypes.c_int]


@lru_cache(maxsize=1)
def _openblas_libs() -> tuple[_Lib, ...]:
    try:
        import numpy  # noqa: F401  (make sure both BLAS copies are loaded before looking)
        import scipy.linalg  # noqa: F401

        with open("/proc/self/maps") as fh:
            paths = sorted({line.split()[-1] for line in fh if "openblas" in line.lower() and ".so" in line})
    except (OSError, ImportError):
        return ()
    libs = []
    for path in paths:
        try:
            cdll = ctypes.CDLL(path)
        except OSError:
            continue
        for prefix, suffix in (("scipy_", "64_"), ("scipy_", ""), ("", "")):
            lib = _Lib(cdll, prefix, suffix)
            if lib.local is not None or (lib.set is not None and lib.get is not None):
                libs.append(lib)
                break
    return tuple(libs)


@contextmanager
def blas_threads(n: int | None) -> Iterator[None]:
    """Run the block with at most ``n`` OpenBLAS threads (``None``: leave the setting alone)."""
    if n is None:
        yield
        return
    libs = _openblas_libs()
    restore: list[tuple[_Lib, int, bool]] = []
    with _lock:
        for lib in libs:
            try:
                if lib.local is not None:
                    restore.append((lib, int(lib.local(int(n))), True))
                else:
                    old = int(lib.get())
                    lib.set(int(n))
                    restore.append((lib, old, False))
            except Exception:  # pragma: no cover - defensive: a foreign BLAS build
                continue
    try:
        yield
    finally:
        with _lock:
            for lib, old, local in restore:
                try:
                    if local:
                        lib.local(old)
                    else:
                        lib.set(old)
                except Exception:  # pragma: no cover
                    pass
