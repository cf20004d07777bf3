"""Run a Python script as ``python SCRIPT ARGS...`` would, then write its own peak resident memory.

    python -m benchmarks.peak_rss REPORT SCRIPT [ARGS...]

On exit (normal, ``sys.exit``, an uncaught exception) the ``VmHWM`` line of ``/proc/self/status`` is
written to ``REPORT`` in kB. That is the high-water mark of this process's own memory since it
started: unlike ``ru_maxrss`` (``os.wait4``, ``getrusage``), which Linux carries over from the parent
at ``fork`` / ``exec``, so every child of a 1 GB test runner reports at least 1 GB.
"""

from __future__ import annotations

import argparse
import runpy
import sys
from collections.abc import Sequence
from pathlib import Path

from benchmarks import harness


def peak_kb() -> int | None:
    """This process's peak resident memory [kB], or None where ``/proc`` does not say."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1])
    except OSError:
        pass
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (see the module docstring); returns the exit status (SCRIPT's own
    ``sys.exit`` passes through)."""
    p = harness.parser(
        "Run SCRIPT as `python SCRIPT ARGS...` would, then write its peak RSS [kB] to REPORT.",
        prog="python -m benchmarks.peak_rss",
    )
    p.add_argument("report", metavar="REPORT", help="file to write the peak resident memory [kB] to")
    p.add_argument("script", metavar="SCRIPT", help="the Python script to run")
    p.add_argument("args", nargs=argparse.REMAINDER, metavar="ARGS", help="the script's own arguments")
    ns = p.parse_args(argv)
    sys.argv = [ns.script, *ns.args]
    sys.path[0] = str(Path(ns.script).resolve().parent)  # as `python SCRIPT` sets it
    try:
        runpy.run_path(ns.script, run_name="__main__")
    finally:
        kb = peak_kb()
        Path(ns.report).write_text("" if kb is None else str(kb))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
