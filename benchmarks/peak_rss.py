"""Run a Python script as ``python SCRIPT ARGS...`` would, then write its own peak resident memory.

    python -m benchmarks.peak_rss REPORT SCRIPT [ARGS...]

On exit (normal, ``sys.exit``, an uncaught exception) the ``VmHWM`` line of ``/proc/self/status`` is
written to ``REPORT`` in kB. That is the high-water mark of this process's own memory since it
started: unlike ``ru_maxrss`` (``os.wait4``, ``getrusage``), which Linux carries over from the parent
at ``fork`` / ``exec``, so every child of a 1 GB test runner reports at least 1 GB.
"""

from __future__ import annotations

import runpy
import sys
from pathlib import Path


def peak_kb() -> int | None:
    """This process's peak resident memory [kB], or None where ``/proc`` does not say."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    except OSError:
        pass
    return None


def main() -> None:
    if len(sys.argv) < 3:
        sys.exit("usage: python -m benchmarks.peak_rss REPORT SCRIPT [ARGS...]")
    report, script = sys.argv[1], sys.argv[2]
    sys.argv = sys.argv[2:]
    sys.path[0] = str(Path(script).resolve().parent)  # as `python SCRIPT` sets it
    try:
        runpy.run_path(script, run_name="__main__")
    finally:
        kb = peak_kb()
        Path(report).write_text("" if kb is None else str(kb))


if __name__ == "__main__":
    main()
