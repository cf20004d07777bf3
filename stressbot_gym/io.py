"""Files the command-line tools write and read: atomic writes, owned output folders, locks, JSONL logs.

Owns the rules that make the tools safe to point at a folder someone else made:

- every file is written atomically (:func:`atomic_write_bytes`), so an interruption leaves the old file;
- a folder a tool creates carries a marker file (:data:`MARKER`) naming that tool; ``--overwrite`` only
  ever empties a folder whose marker names the same tool, and only removes the entries that tool makes
  (:func:`claim_output_dir`), so a training run is never deleted by ``evaluate.py --overwrite`` and a
  user's own files beside a run are never deleted by anyone;
- a folder in use is locked (:class:`DirLock`, an advisory ``flock`` held for the whole run), so a
  second run on the same folder refuses instead of mixing its rows with the first one's;
- an append-only JSONL log survives a torn last line (full disk, power loss): :func:`read_jsonl` drops
  it and :func:`repair_jsonl` cuts it off before the next append, and rows are de-duplicated by key.

Nothing here imports gymnasium, torch or the policies; the training and evaluation libraries build on it.
"""

from __future__ import annotations

import fcntl
import fnmatch
import json
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Hashable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

MARKER = ".stressbot-output.json"
"""The marker file in every output folder a stressbot-gym tool made: ``{"tool": ..., "format": 1}``."""

LOCK = ".stressbot.lock"
"""The lock file of an output folder (its ``flock`` is held while a tool writes there)."""

MARKER_FORMAT = 1


class OutputDirError(Exception):
    """An output folder that cannot be used as asked: the message says why and what to do instead."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` so that ``path`` is never seen half-written.

    The bytes go to a temporary file in the same folder, are flushed to disk, and replace ``path`` in
    one ``os.replace``; an interruption leaves the old file (and no temporary one).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600 files; give the usual permissions
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def jsonable(value: Any) -> Any:
    """``value`` with tuples as lists, numpy values as Python ones and non-finite floats as ``None``."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        return jsonable(value.item())
    if isinstance(value, float) and not np.isfinite(value):
        return None  # strict JSON has no NaN / Infinity
    if isinstance(value, Path):
        return str(value)
    return value


def write_json_atomic(path: str | os.PathLike[str], data: Any) -> None:
    """Write ``data`` as indented, strict JSON, atomically (see :func:`atomic_write_bytes`)."""
    text = json.dumps(jsonable(data), indent=2, allow_nan=False) + "\n"
    atomic_write_bytes(path, text.encode())


def read_json(path: str | os.PathLike[str], what: str, expect: type = dict) -> Any:
    """Read a JSON file a user may have handed in; any problem is an :class:`OutputDirError` naming it.

    ``expect`` is the type the top-level value must have (a dict unless told otherwise).
    """
    path = Path(path)
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise OutputDirError(f"{what} {str(path)!r} does not exist") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise OutputDirError(f"{what} {str(path)!r} is not readable JSON ({exc})") from None
    if not isinstance(data, expect):
        raise OutputDirError(
            f"{what} {str(path)!r} holds a {type(data).__name__}, expected a JSON {expect.__name__}"
        )
    return data


# --------------------------------------------------------------------------- owned output folders
def read_marker(path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The marker of output folder ``path``, or ``None`` if it has none (or an unreadable one)."""
    try:
        data = json.loads((Path(path) / MARKER).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("tool"), str) else None


def _write_marker(path: Path, tool: str) -> None:
    write_json_atomic(path / MARKER, {"tool": tool, "format": MARKER_FORMAT, "created": time.time()})


def _owned(name: str, owned: Sequence[str]) -> bool:
    return name in (MARKER, LOCK) or any(fnmatch.fnmatchcase(name, pat) for pat in owned)


def check_writable_dir(path: str | os.PathLike[str], what: str = "output folder") -> None:
    """Raise :class:`OutputDirError` unless ``path`` could be created (or is) a writable folder.

    Called before anything is written, so that a bad ``--out`` costs nothing: it walks up to the
    nearest existing ancestor and checks that it is a folder this process may write into.
    """
    path = Path(path)
    probe = path
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        raise OutputDirError(
            f"{what} {str(path)!r} cannot be created: {str(probe)!r} is a file, not a folder"
        )
    target = path if path.exists() else probe
    if not os.access(target, os.W_OK | os.X_OK):
        raise OutputDirError(f"{what} {str(path)!r} is not writable (no write permission on {str(target)!r})")


def claim_output_dir(path: str | os.PathLike[str], tool: str, overwrite: bool, owned: Sequence[str]) -> Path:
    """Make ``path`` an empty output folder of ``tool`` (marked as such) and return it.

    - a missing folder is created, an existing empty one is adopted;
    - an existing non-empty folder is refused unless ``overwrite``;
    - with ``overwrite`` the folder must carry ``tool``'s marker, hold nothing but entries matching
      the glob patterns ``owned`` (what ``tool`` writes), and not be locked by a running process;
      only then are those entries removed. Anything else is refused, and nothing is deleted.

    Every refusal is an :class:`OutputDirError` whose message says what to do instead. A caller that
    goes on writing there should use :func:`claim_locked_output_dir`, which keeps the lock.
    """
    claim_locked_output_dir(path, tool, overwrite, owned).release()
    return Path(path)


def _check_claim(path: Path, tool: str, overwrite: bool, owned: Sequence[str]) -> list[str]:
    """The entries an overwrite would remove; raises if ``path`` may not be claimed by ``tool``."""
    if not path.exists():
        return []
    if not path.is_dir():
        raise OutputDirError(f"output folder {str(path)!r} is a file, not a folder")
    entries = sorted(p.name for p in path.iterdir() if p.name not in (MARKER, LOCK))
    if not entries:
        marker = read_marker(path)
        if marker is not None and marker["tool"] != tool:
            raise OutputDirError(f"output folder {str(path)!r} was made by {marker['tool']}, not {tool}")
        return []
    if not overwrite:
        raise OutputDirError(
            f"output folder {str(path)!r} already exists; pass --overwrite to replace it, "
            f"--resume {path} to continue it, or --out for another folder"
        )
    marker = read_marker(path)
    if marker is None:
        raise OutputDirError(
            f"--overwrite refused: {str(path)!r} was not made by {tool} (it has no {MARKER}); "
            "nothing was deleted"
        )
    if marker["tool"] != tool:
        raise OutputDirError(
            f"--overwrite refused: {str(path)!r} was made by {marker['tool']}, not {tool}; "
            "nothing was deleted"
        )
    foreign = [name for name in entries if not _owned(name, owned)]
    if foreign:
        shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
        raise OutputDirError(
            f"--overwrite refused: {str(path)!r} holds files {tool} did not make ({shown}); "
            "move them away first; nothing was deleted"
        )
    return entries


def claim_locked_output_dir(
    path: str | os.PathLike[str], tool: str, overwrite: bool, owned: Sequence[str]
) -> DirLock:
    """:func:`claim_output_dir`, returning the folder's held :class:`DirLock` (no window between).

    The checks run before anything is touched (a foreign folder gets no lock file); the folder is
    then locked, checked again under the lock, emptied of ``tool``'s entries and marked.
    """
    path = Path(path)
    check_writable_dir(path)
    _check_claim(path, tool, overwrite, owned)
    path.mkdir(parents=True, exist_ok=True)
    lock = DirLock(path).acquire()  # refuses while another process is using the folder
    try:
        for name in _check_claim(path, tool, overwrite, owned):  # again: it may have changed meanwhile
            p = path / name
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()
        _write_marker(path, tool)
    except BaseException:
        lock.release()
        raise
    return lock


def check_own_dir(
    path: str | os.PathLike[str], tool: str, legacy: Callable[[Path], bool] | None = None
) -> Path:
    """Check that ``path`` is an output folder of ``tool`` before resuming it.

    Folders made before markers existed are accepted when ``legacy(path)`` says they look like
    ``tool``'s (they get a marker now). Refusals are :class:`OutputDirError`.
    """
    path = Path(path)
    if not path.is_dir():
        raise OutputDirError(f"{str(path)!r} is not a folder")
    marker = read_marker(path)
    if marker is None:
        if legacy is not None and legacy(path):
            _write_marker(path, tool)
            return path
        raise OutputDirError(f"{str(path)!r} was not made by {tool} (it has no {MARKER})")
    if marker["tool"] != tool:
        raise OutputDirError(f"{str(path)!r} was made by {marker['tool']}, not {tool}")
    return path


class DirLock:
    """An exclusive advisory lock on an output folder, held from ``__enter__`` to ``__exit__``.

    A second process that tries to lock the same folder gets an :class:`OutputDirError` at once
    (no waiting). The lock dies with its process, so a crashed run never leaves the folder locked.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self._fd: int | None = None

    def acquire(self) -> DirLock:
        fd = os.open(self.path / LOCK, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = os.read(fd, 64).decode(errors="replace").strip() or "?"
            finally:
                os.close(fd)
            raise OutputDirError(
                f"{str(self.path)!r} is in use by another run (pid {holder}); wait for it to finish"
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return self

    def release(self) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> DirLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


# --------------------------------------------------------------------------- append-only JSONL logs
def read_jsonl(
    path: str | os.PathLike[str], key: Callable[[dict[str, Any]], Hashable] | None = None
) -> tuple[list[dict[str, Any]], int]:
    """The rows of a JSONL log and the number of lines dropped.

    Lines that are not a JSON object (a torn last line, garbage) are dropped; with ``key``, only the
    first row of each key is kept (a duplicate counts as dropped).
    """
    path = Path(path)
    rows: list[dict[str, Any]] = []
    dropped = 0
    seen: set[Hashable] = set()
    if not path.is_file():
        return rows, 0
    for line in path.read_bytes().decode("utf-8", errors="replace").splitlines():
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            dropped += 1
            continue
        if not isinstance(row, dict):
            dropped += 1
            continue
        if key is not None:
            try:
                k = key(row)
            except (KeyError, TypeError):
                dropped += 1
                continue
            if k in seen:
                dropped += 1
                continue
            seen.add(k)
        rows.append(row)
    return rows, dropped


def repair_jsonl(path: str | os.PathLike[str]) -> bool:
    """Cut a torn last line off a JSONL log so that the next append starts on a fresh line.

    Returns whether anything was cut. A log that ends in a complete line is left as it is.
    """
    path = Path(path)
    if not path.is_file():
        return False
    data = path.read_bytes()
    if not data or data.endswith(b"\n"):
        return False
    cut = data.rfind(b"\n") + 1  # 0 when the only line is torn
    with open(path, "r+b") as f:
        f.truncate(cut)
        f.flush()
        os.fsync(f.fileno())
    return True


class JsonlWriter:
    """Append rows to a JSONL log, one flushed line per row (repairing a torn tail first)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        repair_jsonl(self.path)
        self._f = open(self.path, "a", encoding="utf-8")

    def write(self, row: dict[str, Any]) -> None:
        self._f.write(json.dumps(jsonable(row), allow_nan=False) + "\n")
        self._f.flush()

    def write_many(self, rows: Iterable[dict[str, Any]]) -> None:
        for row in rows:
            self.write(row)

    def close(self) -> None:
        self._f.close()

    def __enter__(self) -> JsonlWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_csv_rows(path: str | os.PathLike[str]) -> list[dict[str, str]]:
    """Every row of a CSV file with a header, as strings (``[]`` when the file does not exist yet)."""
    import csv

    p = Path(path)
    if not p.exists():
        return []
    with p.open(newline="") as f:
        return list(csv.DictReader(f))


def append_csv_row(path: str | os.PathLike[str], row: dict[str, Any], fields: Sequence[str]) -> None:
    """Append one row (``fields`` only, missing ones empty), writing the header first into a new file.

    The row is flushed to disk before returning, so a benchmark interrupted later keeps it and can
    resume from the rows already there.
    """
    import csv

    p = Path(path)
    new = not p.exists()
    with p.open("a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(fields))
        if new:
            w.writeheader()
        w.writerow({k: row.get(k, "") for k in fields})
        f.flush()
        os.fsync(f.fileno())
