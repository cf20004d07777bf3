"""The one harness of the benchmark scripts: what they share, so that each script keeps only its experiment.

- command line: :func:`parser` (the shared ``--repeats``, ``--quick``, ``--out``), the run backends
  (:func:`add_backend_arguments`, :func:`backend_or_exit`: :mod:`stressbot_gym.evaluation.backends`,
  serial, worker processes or Ray) and :func:`run_tasks`, the loop that hands results back as they
  finish, with a progress bar (:func:`progress`);
- resumable result rows (:class:`ResultRows`): one row appended and flushed as each case finishes,
  finished keys skipped on a rerun, a torn last line (a kill mid-write) cut off; CSV or JSONL through
  the file layer of :mod:`stressbot_gym.io`;
- whole-file outputs written atomically: :func:`write_csv` (the csv module), :func:`write_json`;
- numbers: :func:`median` and :func:`mean` (NaN for no values), :func:`mean_pm` (mean +- the 95 %
  t interval of :func:`stressbot_gym.evaluation.stats.t_mean_half_width`), :func:`alternate`
  (measurements side by side in one run, interleaved so that a load change hits all alike);
- printing: :func:`cell` (one number as a table cell), :class:`Columns` (a fixed-width table printed
  row by row), :func:`text_table` and :func:`markdown` (tables of dict rows), :func:`ratio_line`;
- figures: :func:`pyplot` (matplotlib, imported only when a figure is drawn) and :func:`save_figure`.

Nothing here is imported at module level but the standard library, so that a script can pin BLAS to
one thread (:func:`pin_blas_threads`) after importing the harness and before numpy loads.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
from collections.abc import Callable, Hashable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

ROOT = Path(__file__).resolve().parents[1]
"""The repository root (``results/`` and ``runs/`` go beside the package)."""
RESULTS = ROOT / "results" / "benchmarks"
"""Where the throughput benchmarks write their CSV rows."""
BLAS_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

T = TypeVar("T")


# --------------------------------------------------------------------------- process set-up
def pin_blas_threads(flag: str | None = None, default: str = "1") -> str:
    """Set the BLAS thread count (``default``, or the value of ``flag`` in ``sys.argv``) unless the
    environment sets it; call before numpy is imported. Returns the count in force.

    The planners' problems are small: on a shared machine spinning BLAS threads only slow them down
    (see docs/performance.md).
    """
    threads = default
    if flag is not None:
        for i, a in enumerate(sys.argv):
            if a == flag and i + 1 < len(sys.argv):
                threads = sys.argv[i + 1]
            elif a.startswith(flag + "="):
                threads = a.split("=", 1)[1]
    for var in BLAS_VARS:
        os.environ.setdefault(var, threads)
    return os.environ[BLAS_VARS[0]]


# --------------------------------------------------------------------------- command line
def parser(
    doc: str | None,
    *,
    full_doc: bool = False,
    repeats: int | None = None,
    quick: str | None = None,
    out: str | Path | None = None,
    out_help: str = "output folder",
    prog: str | None = None,
) -> argparse.ArgumentParser:
    """The argument parser of a benchmark: described by its docstring (the first line, or all of it
    with ``full_doc``), with the shared options asked for: ``--repeats N`` (default ``repeats``),
    ``--quick`` (help ``quick``), ``--out PATH`` (default ``out``)."""
    text = doc or ""
    if full_doc:
        p = argparse.ArgumentParser(
            prog=prog, description=text, formatter_class=argparse.RawDescriptionHelpFormatter
        )
    else:
        p = argparse.ArgumentParser(prog=prog, description=text.strip().split("\n")[0])
    if repeats is not None:
        p.add_argument("--repeats", type=int, default=repeats, help=f"timed repeats (default {repeats})")
    if quick is not None:
        p.add_argument("--quick", action="store_true", help=quick)
    if out is not None:
        p.add_argument("--out", type=Path, default=Path(out), help=f"{out_help} (default {out})")
    return p


def add_backend_arguments(
    p: argparse.ArgumentParser, workers_help: str = "parallel worker processes"
) -> None:
    """``--workers``, ``--backend``, ``--ray-address`` (:mod:`stressbot_gym.evaluation.backends`)."""
    from stressbot_gym.evaluation.backends import add_backend_arguments as add

    add(p, workers_help)


def backend_or_exit(p: argparse.ArgumentParser, args: argparse.Namespace) -> Any:
    """The backend of the parsed backend options; a bad one (or Ray missing) is ``p.error``."""
    from stressbot_gym.evaluation.backends import BackendError, backend_from_args

    try:
        return backend_from_args(args)
    except (ValueError, BackendError) as e:
        p.error(str(e))


def in_process() -> Any:
    """The serial backend (calls one after another in this process)."""
    from stressbot_gym.evaluation.backends import InProcess

    return InProcess()


def progress(
    iterable: Iterable[T] | None = None,
    *,
    total: int | None = None,
    desc: str | None = None,
    unit: str = "it",
    disable: bool | None = None,
    leave: bool = True,
    mininterval: float = 0.1,
) -> Any:
    """A progress bar on stderr (``tqdm``; ``disable=None``: only on a terminal)."""
    from tqdm import tqdm

    return tqdm(
        iterable, total=total, desc=desc, unit=unit, disable=disable, leave=leave, mininterval=mininterval
    )


def say(*parts: Any) -> None:
    """A progress or status line on stderr (the tables go to stdout)."""
    print(*parts, file=sys.stderr, flush=True)


def run_tasks(
    backend: Any,
    fn: Callable[..., T],
    tasks: Sequence[Sequence[Any]],
    desc: str | None = None,
    unit: str = "it",
    leave: bool = True,
    disable: bool | None = None,
) -> Iterator[T]:
    """``fn(*args)`` of every ``args`` of ``tasks`` on ``backend``, yielded as each finishes (in any
    order), with a progress bar: the one loop of every sweeping benchmark (save each result at once)."""
    with progress(total=len(tasks), desc=desc, unit=unit, leave=leave, disable=disable) as bar:
        for result in backend.map_unordered(fn, tasks):
            bar.update()
            yield result


# --------------------------------------------------------------------------- files
def out_dir(path: str | os.PathLike[str]) -> Path:
    """``mkdir -p`` an output folder (the file layer's rules inside a marked folder)."""
    from stressbot_gym.io import make_dirs

    return make_dirs(path)


def _union(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    fields: dict[str, None] = {}
    for r in rows:
        fields.update(dict.fromkeys(r))
    return list(fields)


def sweep_folder(
    out: Path,
    env_id: str,
    specs: Sequence[str],
    args: argparse.Namespace,
    env_kwargs: Mapping[str, Any] | None = None,
    max_steps: int | None = None,
    relabel: Callable[[str, str], str] | None = None,
) -> tuple[list[dict], dict[str, str], bool]:
    """Play the missing episodes of ``specs`` on one task in the resumable evaluate.py folder ``out``.

    ``args`` gives ``episodes``, ``seed``, ``workers`` and ``progress``; ``relabel(spec, label)`` may rename
    a policy's rows (the ladder keys a model's rows by its content).  A folder of another task or seed is
    a ``UsageError``; a second run adds only the missing (policy, episode) pairs.  Returns ``(rows,
    {spec: label}, interrupted)``, the rows of these specs' first ``args.episodes`` episodes.
    """
    from stressbot_gym.agents.registry import REGISTRY
    from stressbot_gym.evaluation import comparison as ev
    from stressbot_gym.usage import UsageError

    kwargs = dict(env_kwargs or {})
    config: dict[str, Any] = {
        "tool": ev.TOOL, "env_id": env_id, "env_kwargs": kwargs, "episodes": args.episodes, "seed": args.seed,
        "max_steps": max_steps, "workers": args.workers, "plot_episode": 0,
    }  # fmt: skip
    ev.check_env(config)
    resolved = ev.resolve_policies(specs, True, config, REGISTRY)[0]
    policies = [(s, relabel(s, lab) if relabel else lab) for s, lab in resolved]
    if (out / "config.json").is_file():
        saved, lock = ev.open_resume(out)
        if saved["seed"] != args.seed or saved["env_kwargs"] != kwargs or saved["env_id"] != env_id:
            lock.release()
            raise UsageError(
                f"{out} holds episodes of another task, env options or --seed; choose another --out"
            )
        known = {lab for _, lab in saved["policies"]}
        all_policies = [*saved["policies"], *([s, lab] for s, lab in policies if lab not in known)]
        episodes = max(int(saved["episodes"]), args.episodes)
    else:
        ev.check_out(out)
        lock = ev.claim_folder(out, overwrite=False)
        all_policies, episodes = [list(p) for p in policies], args.episodes
    try:
        ev.write_json_atomic(out / "config.json", ev.saved_config({**config, "episodes": episodes,
                                                                    "policies": all_policies}))  # fmt: skip
        rows, interrupted = ev.sweep({**config, "policies": policies}, policies, out, args.progress, REGISTRY)
        labels = [lab for _, lab in policies]
        rows = [r for r in rows if r["policy"] in labels and r["episode"] < args.episodes]
        ev.write_outputs(out, config, labels, rows, False, {"interrupted": interrupted})
    finally:
        lock.release()
    return rows, dict(policies), interrupted


def write_csv(
    path: str | os.PathLike[str], rows: Sequence[Mapping[str, Any]], fields: Sequence[str] | None = None
) -> Path:
    """``rows`` as a CSV table (columns ``fields``, default the union of the rows' keys in order),
    written atomically through the csv module."""
    from stressbot_gym.evaluation.stats import write_csv as write

    write(Path(path), list(rows), fields if fields is not None else _union(rows))  # type: ignore[arg-type]
    return Path(path)


def read_csv(path: str | os.PathLike[str]) -> list[dict[str, str]]:
    """Every row of a CSV file, as strings (``[]`` when it does not exist)."""
    from stressbot_gym.io import read_csv_rows

    return read_csv_rows(path)


def write_text(path: str | os.PathLike[str], text: str) -> Path:
    """``text`` (a markdown table, say) written atomically."""
    from stressbot_gym.io import atomic_write_bytes

    atomic_write_bytes(path, text.encode())
    return Path(path)


def write_json(path: str | os.PathLike[str], data: Any) -> Path:
    """``data`` as indented, strict JSON (numpy values as Python ones), written atomically."""
    from stressbot_gym.io import write_json_atomic

    write_json_atomic(path, data)
    return Path(path)


class ResultRows:
    """The resumable rows of one benchmark run: one row per finished case, appended as it finishes.

    ``path`` ending in ``.csv`` is a CSV table of the columns ``fields`` (values read back as
    strings, and :meth:`add` returns the row as it reads back); any other path is a JSONL log
    (values keep their JSON types). ``key(row)`` names a case; :attr:`done` maps the key of every
    kept row to it (a later row of a key replaces an earlier one), and ``keep(row)`` may refuse rows,
    such as those recorded with other sources (they are counted in :attr:`stale` and rerun).

    With ``resume`` the rows already there are read, after a torn last line (an interrupted write)
    is cut off; a CSV whose header is not ``fields`` is a ``ValueError``. Without it the file starts
    afresh (a CSV with its header only). Writes go through :mod:`stressbot_gym.io` (every row
    flushed; inside a marked output folder no link is followed).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        key: Callable[[dict[str, Any]], Hashable],
        fields: Sequence[str] | None = None,
        resume: bool = True,
        keep: Callable[[dict[str, Any]], bool] | None = None,
    ) -> None:
        from stressbot_gym import io

        self.path = Path(path)
        self.csv = self.path.suffix == ".csv"
        if self.csv and not fields:
            raise ValueError(f"{self.path}: a CSV result table needs its fields")
        self.fields = list(fields or ())
        self.key = key
        self.keep = keep
        self.rows: list[dict[str, Any]] = []
        self.done: dict[Hashable, dict[str, Any]] = {}
        self.torn = False
        io.make_dirs(self.path.parent)
        if not resume:
            self._start_afresh()
            self.stale = 0
            return
        self.torn = io.repair_jsonl(self.path) if os.path.lexists(self.path) else False
        if self.csv:
            self.rows = io.read_csv_rows(self.path)
            if self.rows and list(self.rows[0]) != self.fields:
                raise ValueError(
                    f"{self.path} has other columns than this version writes; use another --out or "
                    "start afresh"
                )
        else:
            self.rows, _ = io.read_jsonl(self.path)
        stale: set[Hashable] = set()
        for row in self.rows:
            k = key(row)
            if keep is None or keep(row):
                self.done[k] = row
            else:
                stale.add(k)
        self.stale = len(stale - set(self.done))

    def _start_afresh(self) -> None:
        from stressbot_gym import io

        if self.csv:
            import csv
            import io as text_io

            buf = text_io.StringIO()
            csv.DictWriter(buf, fieldnames=self.fields).writeheader()
            io.atomic_write_bytes(self.path, buf.getvalue().encode())
        else:
            io.atomic_write_bytes(self.path, b"")

    def __contains__(self, key: Hashable) -> bool:
        return key in self.done

    def __len__(self) -> int:
        return len(self.done)

    def add(self, row: Mapping[str, Any]) -> dict[str, Any]:
        """Append ``row`` (flushed before this returns) and return it as it reads back."""
        from stressbot_gym import io

        if self.csv:
            io.append_csv_row(self.path, dict(row), self.fields)
            stored: dict[str, Any] = {f: "" if row.get(f) is None else str(row[f]) for f in self.fields}
        else:
            with io.JsonlWriter(self.path) as w:
                w.write(dict(row))
            stored = dict(row)
        self.rows.append(stored)
        if self.keep is None or self.keep(stored):
            self.done[self.key(stored)] = stored
        return stored


# --------------------------------------------------------------------------- numbers
def median(values: Iterable[Any], finite: bool = False) -> Any:
    """The median (of the finite values only with ``finite``), NaN for none.

    ``statistics.median``: the middle value itself for an odd count (an int stays an int in a
    printed table), the mean of the two middle ones for an even count.
    """
    xs = [x for x in values if not finite or math.isfinite(x)]
    return statistics.median(xs) if xs else math.nan


def mean(values: Iterable[float], finite: bool = False) -> float:
    """The mean (``statistics.fmean``; of the finite values only with ``finite``), NaN for none."""
    xs = [x for x in values if not finite or math.isfinite(x)]
    return statistics.fmean(xs) if xs else math.nan


def finite(values: Iterable[float]) -> list[float]:
    """The finite values of ``values``."""
    return [x for x in values if math.isfinite(x)]


def mean_pm(values: Sequence[float], percent: bool = False) -> str:
    """``mean ± half-width`` of the 95 % Student t interval (over training seeds, say); the mean
    alone for one value. ``percent``: as whole percent (``83 ± 4``), else two decimals."""
    from stressbot_gym.evaluation.stats import t_mean_half_width

    scale = 100.0 if percent else 1.0
    fmt = "{:.0f}" if percent else "{:.2f}"
    m, half = t_mean_half_width(values)
    if len(values) == 1:
        return fmt.format(m * scale)
    return f"{fmt.format(m * scale)} ± {fmt.format(half * scale)}"


def alternate(fns: Mapping[str, Callable[[int], T]], repeats: int) -> dict[str, list[T]]:
    """``{name: [fn(0), fn(1), ...]}``, the calls interleaved (every repeat calls each ``fn`` once, in
    order): measurements side by side in one run, so that a change of machine load hits all alike."""
    out: dict[str, list[T]] = {name: [] for name in fns}
    for r in range(repeats):
        for name, fn in fns.items():
            out[name].append(fn(r))
    return out


# --------------------------------------------------------------------------- printing
def cell(value: Any, digits: int = 4, big: float | None = None, nan: str = "nan") -> str:
    """One value as a table cell: a float to ``digits`` significant digits (``.0f`` from ``big`` on,
    ``nan`` for NaN), anything else as ``str``."""
    if isinstance(value, float):
        if math.isnan(value):
            return nan
        if big is not None and not abs(value) < big:
            return f"{value:.0f}"
        return f"{value:.{digits}g}"
    return str(value)


@dataclass(frozen=True)
class Column:
    """One column of :class:`Columns`: ``title``, ``width``, the format ``spec`` of its values (strings
    are only aligned), ``align`` (``>`` right, ``<`` left) and the ``gap`` printed before it."""

    title: str
    width: int = 0
    spec: str = ""
    align: str = ">"
    gap: str = " "


class Columns:
    """A fixed-width table printed row by row (each row flushed as its case finishes)."""

    def __init__(self, *columns: Column) -> None:
        self.columns = columns

    def _join(self, cells: Sequence[str]) -> str:
        return "".join(
            (c.gap if i else "") + s for i, (c, s) in enumerate(zip(self.columns, cells, strict=True))
        )

    def header(self) -> str:
        return self._join([f"{c.title:{c.align}{c.width}}" for c in self.columns])

    def row(self, *values: Any) -> str:
        return self._join(
            [
                f"{v:{c.align}{c.width}}" if isinstance(v, str) else f"{v:{c.align}{c.width}{c.spec}}"
                for c, v in zip(self.columns, values, strict=True)
            ]
        )

    def print_header(self, file: Any = None) -> None:
        print(self.header(), file=file, flush=True)

    def print_row(self, *values: Any, file: Any = None) -> None:
        print(self.row(*values), file=file, flush=True)


def text_table(
    rows: Sequence[Mapping[str, Any]],
    columns: Sequence[str] | None = None,
    fmt: Callable[[Any], str] = cell,
    align: str = ">",
    titles: Sequence[str] | None = None,
    rule: bool = False,
) -> list[str]:
    """The lines of a plain table of dict rows, each column as wide as its widest cell, two spaces
    apart: columns ``columns`` (default the union of the keys, in order; a missing cell is empty),
    headed ``titles`` (default the column names), cells ``fmt(value)``, aligned right (``>``) or left
    (``<``), with a line of dashes under the header when ``rule``."""
    cols = list(columns) if columns is not None else _union(rows)
    head = list(titles) if titles is not None else cols
    body = [[fmt(r[c]) if c in r else "" for c in cols] for r in rows]
    widths = [max(len(h), *(len(b[i]) for b in body)) if body else len(h) for i, h in enumerate(head)]

    def line(cells: Sequence[str]) -> str:
        return "  ".join(
            (c.ljust(w) if align == "<" else c.rjust(w)) for c, w in zip(cells, widths, strict=True)
        )

    lines = [line(head)]
    if rule:
        lines.append("  ".join("-" * w for w in widths))
    return lines + [line(b) for b in body]


def markdown(
    rows: Iterable[Sequence[Any] | Mapping[str, Any]],
    header: Sequence[str] | None = None,
    fmt: Callable[[Any], str] = cell,
) -> list[str]:
    """The lines of a markdown table: ``header`` (default the first dict row's keys) and one line per
    row (a dict's values in header order, or a sequence of cells), every cell ``fmt(value)``."""
    rows = list(rows)
    if header is None:
        if not rows:
            return []
        header = list(rows[0])  # type: ignore[arg-type]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        cells = [r[h] for h in header] if isinstance(r, Mapping) else list(r)
        lines.append("| " + " | ".join(fmt(c) for c in cells) + " |")
    return lines


def ratio_line(
    label: str, ratio: float, spec: str = ".2f", suffix: str = "", note: str | None = None, width: int = 0
) -> str:
    """``label: ratio`` of two rates measured side by side in one run, e.g. ``batched / dummy: 2.31x
    (goal >= 2x)``: ``label:`` padded to ``width``, the ratio as ``spec`` then ``suffix``, ``(note)``."""
    return f"{label + ':':<{width}} {ratio:{spec}}{suffix}" + (f" ({note})" if note else "")


# --------------------------------------------------------------------------- figures
def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend (an ``ImportError`` saying how to install it)."""
    from stressbot_gym.render.scene import require_matplotlib

    matplotlib = require_matplotlib()
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: str | os.PathLike[str], dpi: int = 120) -> Path:
    """Save ``fig`` to ``path`` (its folder made, listed in a marked output folder) and close it."""
    from stressbot_gym.io import reserve

    path = reserve(path)
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return path
