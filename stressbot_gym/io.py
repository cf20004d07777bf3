"""Files the command-line tools write and read: the one safe file layer of every output folder.

Owns the rules that make the tools safe to point at a folder someone else made, or sent:

- every file is written atomically (:func:`atomic_write_bytes`), so an interruption leaves the old file;
- a folder a tool creates carries a marker file (:data:`MARKER`) naming that tool and listing, as its
  *manifest*, every file and folder the tool wrote there, at any depth (the entry is recorded before
  the file is created, so an interrupted write leaves nothing unlisted). ``--overwrite`` removes exactly
  the listed entries, and only when the folder holds nothing else (:func:`claim_output_dir`): a user's
  ``trajectories/my_notes.txt`` makes it refuse, and nothing is deleted;
- no symbolic link inside an output folder is ever followed, the lock and the marker included: paths
  below the folder are opened one component at a time from the folder's own descriptor with
  ``O_NOFOLLOW`` (``openat``), so a link planted there, before the run or during it, is an
  :class:`OutputDirError` and never a write into the file it points to;
- a folder in use is locked (:class:`DirLock`, an advisory ``flock`` held for the whole run), so a
  second run on the same folder refuses instead of mixing its rows with the first one's;
- an append-only JSONL log survives a torn last line (full disk, power loss): :func:`read_jsonl` drops
  it and :func:`repair_jsonl` cuts it off before the next append, and rows are de-duplicated by key;
- what is read back is bounded (:mod:`stressbot_gym.limits`): JSON files by size and depth, JSONL
  lines by length, folders by the number of entries walked.

Paths outside any marked folder (a benchmark's CSV, ``stressbot_gym/models/scores.json``) are written
atomically as
before; the folder rules apply below the nearest folder that carries a marker.

Nothing here imports gymnasium, torch or the policies; the training and evaluation libraries build on it.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import fnmatch
import json
import os
import secrets
import stat
import time
from collections.abc import Callable, Hashable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stressbot_gym import limits

MARKER = ".stressbot-output.json"
"""The marker of every output folder a tool made: ``{"tool", "format", "created", "files", "dirs"}``."""

LOCK = ".stressbot.lock"
"""The lock file of an output folder (its ``flock`` is held while a tool writes there)."""

MARKER_FORMAT = 2
"""Format 2 lists the tool's files and folders (the manifest); format 1 named the tool only."""

_DIR_FLAGS = os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW | os.O_CLOEXEC


class OutputDirError(Exception):
    """An output folder that cannot be used as asked: the message says why and what to do instead."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# --------------------------------------------------------------------------- paths below a marked folder
def _is_marker_file(folder: Path) -> bool:
    try:
        return stat.S_ISREG(os.lstat(folder / MARKER).st_mode)
    except OSError:
        return False


def output_root(path: str | os.PathLike[str]) -> Path | None:
    """The nearest folder above ``path`` that carries a marker (a real file, not a link), or ``None``."""
    folder = Path(os.path.abspath(path)).parent  # abspath, not resolve: links above the folder are fine
    while True:
        if _is_marker_file(folder):
            return folder
        if folder.parent == folder:
            return None
        folder = folder.parent


def _split(root: Path, path: str | os.PathLike[str]) -> list[str]:
    rel = Path(os.path.abspath(path)).relative_to(root)
    parts = list(rel.parts)
    if not parts or any(p in ("", ".", "..") for p in parts):
        raise OutputDirError(f"{str(path)!r} is not a file path inside {str(root)!r}")
    return parts


def _link_error(root: Path, parts: Sequence[str]) -> OutputDirError:
    where = root.joinpath(*parts)
    return OutputDirError(
        f"{str(where)!r} is a symbolic link (or not a folder) inside the output folder {str(root)!r}; "
        "the tools never follow links there: remove it, or use another folder"
    )


@contextlib.contextmanager
def _open_parent(root: Path, parts: Sequence[str], create: bool) -> Iterator[int]:
    """A descriptor of ``root/parts[:-1]``, walked from ``root`` one component at a time, no links.

    Missing folders are made when ``create``, each listed in the manifest before it exists.
    """
    fd = os.open(root, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    try:
        for k, name in enumerate(parts[:-1]):
            try:
                nfd = os.open(name, _DIR_FLAGS, dir_fd=fd)
            except FileNotFoundError:
                if not create:
                    raise
                _update_manifest(root, add_dirs=["/".join(parts[: k + 1])])
                with contextlib.suppress(FileExistsError):
                    os.mkdir(name, 0o777, dir_fd=fd)
                try:
                    nfd = os.open(name, _DIR_FLAGS, dir_fd=fd)
                except OSError as e:
                    if e.errno in (errno.ELOOP, errno.ENOTDIR):
                        raise _link_error(root, parts[: k + 1]) from None
                    raise
            except OSError as e:
                if e.errno in (errno.ELOOP, errno.ENOTDIR):
                    raise _link_error(root, parts[: k + 1]) from None
                raise
            os.close(fd)
            fd = nfd
        yield fd
    finally:
        os.close(fd)


def _check_not_link(dir_fd: int, name: str, root: Path, parts: Sequence[str]) -> None:
    try:
        st = os.lstat(name, dir_fd=dir_fd)
    except FileNotFoundError:
        return
    if stat.S_ISLNK(st.st_mode):
        raise _link_error(root, parts)


def _write_in(dir_fd: int, name: str, data: bytes, mode: int = 0o666) -> None:
    """Write ``name`` in the open folder ``dir_fd`` atomically (temporary file + rename, no links)."""
    tmp = f".{name}.{secrets.token_hex(4)}.tmp"
    fd = os.open(
        tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, mode, dir_fd=dir_fd
    )
    try:
        try:
            os.fchmod(fd, mode & ~_umask())
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view) :]
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(
            tmp, name, src_dir_fd=dir_fd, dst_dir_fd=dir_fd
        )  # replaces a link itself, never its target
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp, dir_fd=dir_fd)
        raise


# --------------------------------------------------------------------------- the manifest
def read_marker(path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The marker of output folder ``path``, or ``None`` if it has none (or a link, or an unreadable one)."""
    folder = Path(path)
    try:
        fd = os.open(folder / MARKER, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        with os.fdopen(fd, "rb") as f:
            data = limits.parse_json(f.read(limits.JSON_BYTES + 1), MARKER)
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("tool"), str) else None


def _manifest(marker: dict[str, Any]) -> tuple[set[str], set[str]] | None:
    """``(files, folders)`` of a format-2 marker, or ``None`` for a marker with no manifest."""
    files, dirs = marker.get("files"), marker.get("dirs")
    if not isinstance(files, list) or not isinstance(dirs, list):
        return None
    if not all(isinstance(x, str) for x in (*files, *dirs)):
        return None
    return set(files), set(dirs)


def _write_marker(
    root: Path, tool: str, files: Iterable[str] = (), dirs: Iterable[str] = (), created: float | None = None
) -> None:
    data = {"tool": tool, "format": MARKER_FORMAT, "created": time.time() if created is None else created,
            "files": sorted(files), "dirs": sorted(dirs)}  # fmt: skip
    text = json.dumps(data, indent=1, allow_nan=False) + "\n"
    fd = os.open(root, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    try:
        _write_in(fd, MARKER, text.encode())
    finally:
        os.close(fd)


def _update_manifest(
    root: Path,
    add_files: Iterable[str] = (),
    add_dirs: Iterable[str] = (),
    drop: Callable[[str], bool] | None = None,
    rename: tuple[str, str] | None = None,
) -> None:
    """Add entries to (and drop or rename entries of) the manifest of ``root``'s marker."""
    marker = read_marker(root)
    if marker is None:
        raise OutputDirError(
            f"the marker of {str(root)!r} is missing or damaged; nothing more is written there"
        )
    files, dirs = _manifest(marker) or (set(), set())
    before = (set(files), set(dirs))
    files.update(add_files)
    dirs.update(add_dirs)
    if rename is not None:
        old, new = rename

        def moved(p: str) -> str:
            return new + p[len(old) :] if p == old or p.startswith(old + "/") else p

        files, dirs = {moved(p) for p in files}, {moved(p) for p in dirs}
    if drop is not None:
        files = {p for p in files if not drop(p)}
        dirs = {p for p in dirs if not drop(p)}
    if (files, dirs) != before or _manifest(marker) is None:
        created = marker.get("created")
        _write_marker(
            root, marker["tool"], files, dirs, created if isinstance(created, float | int) else None
        )


def _under(prefix: str) -> Callable[[str], bool]:
    return lambda p: p == prefix or p.startswith(prefix + "/")


# --------------------------------------------------------------------------- writing
def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` so that ``path`` is never seen half-written.

    The bytes go to a temporary file in the same folder, are flushed to disk, and replace ``path`` in
    one ``os.replace``; an interruption leaves the old file (and no temporary one). Inside a marked
    output folder, ``path`` is listed in its manifest first and no link on the way is followed.
    """
    path = Path(path)
    root = output_root(path)
    if root is None:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(path.parent, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
        try:
            _write_in(fd, path.name, data)
        finally:
            os.close(fd)
        return
    parts = _split(root, path)
    rel = "/".join(parts)
    if rel in (MARKER, LOCK):
        raise OutputDirError(f"{rel} is the file layer's own; it is never written as a plain file")
    with _open_parent(root, parts, create=True) as fd:
        _check_not_link(fd, parts[-1], root, parts)
        _update_manifest(root, add_files=[rel])
        _write_in(fd, parts[-1], data)


def make_dirs(path: str | os.PathLike[str]) -> Path:
    """``mkdir -p path``; inside a marked output folder the new folders are listed, and no link followed."""
    path = Path(path)
    root = output_root(path / "_")
    if root is None or Path(os.path.abspath(path)) == root:
        path.mkdir(parents=True, exist_ok=True)
        return path
    parts = [*_split(root, path), "_"]
    with _open_parent(root, parts, create=True):
        pass
    return path


def reserve(path: str | os.PathLike[str]) -> Path:
    """List ``path`` in its output folder's manifest for a writer outside this layer (ffmpeg, Pillow).

    Checks that no link stands on the way or at ``path`` and makes its folder; the caller writes the
    file right after (a link planted in between is the only case this cannot rule out, so callers
    write to a fresh temporary name and :func:`replace_path` it into place).
    """
    path = Path(path)
    root = output_root(path)
    if root is None:
        path.parent.mkdir(parents=True, exist_ok=True)
        return path
    parts = _split(root, path)
    with _open_parent(root, parts, create=True) as fd:
        _check_not_link(fd, parts[-1], root, parts)
        _update_manifest(root, add_files=["/".join(parts)])
    return path


def replace_path(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> None:
    """``os.replace(src, dst)`` of a file or folder inside one output folder, its manifest entries moved."""
    src, dst = Path(src), Path(dst)
    root = output_root(src)
    if root is None:
        os.replace(src, dst)
        return
    sp, dp = _split(root, src), _split(root, dst)
    with _open_parent(root, sp, create=False) as sfd, _open_parent(root, dp, create=True) as dfd:
        _check_not_link(sfd, sp[-1], root, sp)
        _check_not_link(dfd, dp[-1], root, dp)
        os.replace(sp[-1], dp[-1], src_dir_fd=sfd, dst_dir_fd=dfd)
    _update_manifest(root, rename=("/".join(sp), "/".join(dp)))


def remove_tree(path: str | os.PathLike[str]) -> None:
    """Remove what a tool wrote at and below ``path`` inside a marked output folder, and nothing else.

    Listed files are unlinked (links are never followed), then listed folders that are empty; a file
    someone else put there stays, and so does its folder. Outside a marked folder this does nothing:
    the tools delete only what their manifest lists. A missing ``path`` is fine.
    """
    path = Path(path)
    root = output_root(path)
    if root is None:
        return
    prefix = "/".join(_split(root, path))
    marker = read_marker(root)
    files, dirs = (_manifest(marker) if marker else None) or (set(), set())
    inside = _under(prefix)
    _remove_entries(root, sorted(p for p in files if inside(p)), sorted(p for p in dirs if inside(p)))
    _update_manifest(root, drop=inside)


def _remove_entries(root: Path, files: Sequence[str], dirs: Sequence[str]) -> None:
    for rel in files:
        parts = rel.split("/")
        try:
            with _open_parent(root, parts, create=False) as fd:
                st = os.lstat(parts[-1], dir_fd=fd)
                if not stat.S_ISDIR(st.st_mode):
                    os.unlink(parts[-1], dir_fd=fd)
        except (FileNotFoundError, OutputDirError):
            pass
    for rel in sorted(dirs, key=lambda d: d.count("/"), reverse=True):  # deepest first
        parts = rel.split("/")
        try:
            with _open_parent(root, parts, create=False) as fd:
                os.rmdir(parts[-1], dir_fd=fd)
        except (FileNotFoundError, NotADirectoryError, OutputDirError):
            pass
        except OSError as e:
            if e.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                raise


# --------------------------------------------------------------------------- reading
def read_bytes(path: str | os.PathLike[str], what: str, max_bytes: int) -> bytes:
    """The bytes of a file someone may have handed in, at most ``max_bytes`` (:class:`OutputDirError`).

    Inside a marked output folder no link is followed.
    """
    path = Path(path)
    root = output_root(path)
    try:
        if root is None:
            fd = os.open(path, os.O_RDONLY | os.O_CLOEXEC)
        else:
            parts = _split(root, path)
            with _open_parent(root, parts, create=False) as dfd:
                fd = os.open(parts[-1], os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC, dir_fd=dfd)
        with os.fdopen(fd, "rb") as f:
            data = f.read(max_bytes + 1)
    except FileNotFoundError:
        raise OutputDirError(f"{what} {str(path)!r} does not exist") from None
    except IsADirectoryError:
        raise OutputDirError(f"{what} {str(path)!r} is a folder, not a file") from None
    except OSError as e:
        if e.errno == errno.ELOOP:
            raise _link_error(root or path.parent, [path.name]) from None
        raise OutputDirError(f"{what} {str(path)!r} is not readable ({e.strerror or e})") from None
    if len(data) > max_bytes:
        raise OutputDirError(f"{what} {str(path)!r} is larger than {max_bytes:,} bytes; refusing to read it")
    return data


def walk(root: str | os.PathLike[str]) -> tuple[list[str], list[str], list[str]]:
    """``(files, folders, links)`` below ``root``, relative, never following a link.

    Stops with :class:`OutputDirError` past :data:`~stressbot_gym.limits.FOLDER_ENTRIES` entries.
    """
    root = Path(root)
    files: list[str] = []
    dirs: list[str] = []
    links: list[str] = []
    todo = [""]
    n = 0
    while todo:
        rel = todo.pop()
        with os.scandir(root / rel if rel else root) as it:
            for entry in it:
                n += 1
                if n > limits.FOLDER_ENTRIES:
                    raise OutputDirError(
                        f"{str(root)!r} holds more than {limits.FOLDER_ENTRIES:,} entries (FOLDER_ENTRIES); "
                        "it is not an output folder of these tools"
                    )
                sub = f"{rel}/{entry.name}" if rel else entry.name
                if entry.is_symlink():
                    links.append(sub)
                elif entry.is_dir(follow_symlinks=False):
                    dirs.append(sub)
                    todo.append(sub)
                else:
                    files.append(sub)
    return sorted(files), sorted(dirs), sorted(links)


def check_no_links(path: str | os.PathLike[str]) -> None:
    """:class:`OutputDirError` naming the links below ``path`` (a folder about to be resumed) if any."""
    _, _, links = walk(path)
    if links:
        shown = ", ".join(links[:5]) + (", ..." if len(links) > 5 else "")
        raise OutputDirError(
            f"{str(path)!r} holds symbolic links ({shown}); the tools never write through links in an "
            "output folder: remove them, or start a new folder"
        )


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


def read_json(
    path: str | os.PathLike[str], what: str, expect: type = dict, max_bytes: int = limits.JSON_BYTES
) -> Any:
    """Read a JSON file a user may have handed in; any problem is an :class:`OutputDirError` naming it.

    ``expect`` is the type the top-level value must have (a dict unless told otherwise). The file is
    bounded in size and depth (:func:`stressbot_gym.limits.parse_json`); inside an output folder it
    is read without following a link.
    """
    path = Path(path)
    data = read_bytes(path, what, max_bytes)
    try:
        value = limits.parse_json(data, f"{what} {str(path)!r}", max_bytes)
    except ValueError as exc:
        raise OutputDirError(" ".join(str(exc).split())) from None
    if not isinstance(value, expect):
        raise OutputDirError(
            f"{what} {str(path)!r} holds a {type(value).__name__}, expected a JSON {expect.__name__}"
        )
    return value


# --------------------------------------------------------------------------- owned output folders
def _matches(rel: str, is_dir: bool, pattern: str) -> bool:
    """Whether ``rel`` matches ``pattern`` component by component (``*`` never crosses a ``/``);
    a pattern ending in ``/`` matches folders only, any other pattern files only."""
    want_dir = pattern.endswith("/")
    if want_dir != is_dir:
        return False
    pat = pattern.rstrip("/").split("/")
    parts = rel.split("/")
    return len(pat) == len(parts) and all(fnmatch.fnmatchcase(x, p) for x, p in zip(parts, pat, strict=True))


def _temp_of(rel: str, files: set[str]) -> bool:
    """Whether ``rel`` is an atomic write's temporary file of a listed file, left by a kill."""
    head, _, name = rel.rpartition("/")
    if not (name.startswith(".") and name.endswith(".tmp")):
        return False
    target, _, token = name[1:-4].rpartition(".")
    if len(token) != 8 or any(c not in "0123456789abcdef" for c in token):
        return False
    return (f"{head}/{target}" if head else target) in files


def _classify(
    path: Path, tool: str, owned: Sequence[str], others: Sequence[str]
) -> tuple[list[str], list[str], list[str]]:
    """``(files, folders, foreign)`` below ``path``: what ``tool`` wrote there and what it did not.

    With a manifest (format 2) an entry is the tool's when the manifest lists it, when it is an
    interrupted atomic write of a listed file, or when it matches ``others`` (files that libraries
    write for the tool, such as TensorBoard's event files). A folder of format 1 (no manifest) is
    judged by the patterns ``owned``. A link is always foreign, as is everything else.
    """
    files, dirs, links = walk(path)
    marker = read_marker(path)
    listed = _manifest(marker) if marker else None
    mine_f: list[str] = []
    mine_d: list[str] = []
    foreign = list(links)
    temps_of = {*listed[0], MARKER} if listed is not None else set()  # the marker is written atomically too
    for entries, is_dir, mine in ((files, False, mine_f), (dirs, True, mine_d)):
        for rel in entries:
            if rel in (MARKER, LOCK):
                continue
            if listed is not None:
                ok = rel in listed[is_dir] or (not is_dir and _temp_of(rel, temps_of))
            else:
                ok = any(_matches(rel, is_dir, p) for p in owned)
            ok = ok or any(_matches(rel, is_dir, p) for p in others)
            (mine if ok else foreign).append(rel)
    return mine_f, mine_d, foreign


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


def claim_output_dir(
    path: str | os.PathLike[str], tool: str, overwrite: bool, owned: Sequence[str], others: Sequence[str] = ()
) -> Path:
    """Make ``path`` an empty output folder of ``tool`` (marked as such) and return it.

    - a missing folder is created, an existing empty one is adopted;
    - an existing non-empty folder is refused unless ``overwrite``;
    - with ``overwrite`` the folder must carry ``tool``'s marker, hold nothing at any depth but what
      ``tool`` wrote there (its manifest; see :func:`_classify` for ``owned`` and ``others``), no
      link, and not be locked by a running process; only then are those entries removed. Anything
      else is refused, and nothing is deleted.

    Every refusal is an :class:`OutputDirError` whose message says what to do instead. A caller that
    goes on writing there should use :func:`claim_locked_output_dir`, which keeps the lock.
    """
    claim_locked_output_dir(path, tool, overwrite, owned, others).release()
    return Path(path)


def _check_claim(
    path: Path, tool: str, overwrite: bool, owned: Sequence[str], others: Sequence[str], locked: bool = False
) -> tuple[list[str], list[str]]:
    """``(files, folders)`` an overwrite would remove; raises if ``path`` may not be claimed by ``tool``.

    ``locked``: this process holds the folder's lock already (so it does not probe it).
    """
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return [], []
    if stat.S_ISLNK(st.st_mode):
        raise OutputDirError(
            f"output folder {str(path)!r} is a symbolic link; give the folder it points to, or another one"
        )
    if not stat.S_ISDIR(st.st_mode):
        raise OutputDirError(f"output folder {str(path)!r} is a file, not a folder")
    files, dirs, links = walk(path)
    for special in (MARKER, LOCK):
        if special in links:
            raise OutputDirError(
                f"{str(path / special)!r} is a symbolic link; the tools never write through links in an "
                "output folder: remove it, or use another folder"
            )
    entries = [e for e in (*files, *dirs) if e not in (MARKER, LOCK)] + links
    if not entries:
        marker = read_marker(path)
        if marker is not None and marker["tool"] != tool:
            raise OutputDirError(f"output folder {str(path)!r} was made by {marker['tool']}, not {tool}")
        return [], []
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
    # A running run writes into the folder while we look (its marker's atomic temporary file, its
    # logs): say that it is in use, not that it holds files that are not the tool's.
    if not locked:
        DirLock(path).probe()
    mine_f, mine_d, foreign = _classify(path, tool, owned, others)
    if foreign:
        shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
        raise OutputDirError(
            f"--overwrite refused: {str(path)!r} holds files {tool} did not make ({shown}); "
            "move them away first; nothing was deleted"
        )
    return mine_f, mine_d


def claim_locked_output_dir(
    path: str | os.PathLike[str], tool: str, overwrite: bool, owned: Sequence[str], others: Sequence[str] = ()
) -> DirLock:
    """:func:`claim_output_dir`, returning the folder's held :class:`DirLock` (no window between).

    The checks run before anything is touched (a foreign folder gets no lock file); the folder is
    then locked, checked again under the lock, emptied of ``tool``'s entries and marked.
    """
    path = Path(path)
    check_writable_dir(path)
    _check_claim(path, tool, overwrite, owned, others)
    path.mkdir(parents=True, exist_ok=True)
    lock = DirLock(path).acquire()  # refuses while another process is using the folder
    try:
        files, dirs = _check_claim(path, tool, overwrite, owned, others, locked=True)  # it may have changed
        _remove_entries(path, files, dirs)
        _write_marker(path, tool)
    except BaseException:
        lock.release()
        raise
    return lock


def check_own_dir(
    path: str | os.PathLike[str],
    tool: str,
    legacy: Callable[[Path], bool] | None = None,
    owned: Sequence[str] = (),
    others: Sequence[str] = (),
) -> Path:
    """Check that ``path`` is an output folder of ``tool``, with no link inside, before resuming it.

    Folders made before markers existed are accepted when ``legacy(path)`` says they look like
    ``tool``'s; a folder without a manifest (made before manifests, or by ``legacy``) gets one now,
    listing the entries that match ``owned``. Refusals are :class:`OutputDirError`.
    """
    path = Path(path)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        raise OutputDirError(f"{str(path)!r} does not exist") from None
    if not stat.S_ISDIR(st.st_mode):
        what = "a symbolic link" if stat.S_ISLNK(st.st_mode) else "not a folder"
        raise OutputDirError(f"{str(path)!r} is {what}; give the output folder itself")
    check_no_links(path)
    marker = read_marker(path)
    if marker is None:
        if legacy is None or not legacy(path):
            raise OutputDirError(f"{str(path)!r} was not made by {tool} (it has no {MARKER})")
        _write_marker(path, tool)
        marker = {"tool": tool}
    elif marker["tool"] != tool:
        raise OutputDirError(f"{str(path)!r} was made by {marker['tool']}, not {tool}")
    if _manifest(marker) is None:
        files, dirs, _ = _classify_legacy(path, owned, others)
        _write_marker(path, tool, files, dirs)
    return path


def _classify_legacy(
    path: Path, owned: Sequence[str], others: Sequence[str]
) -> tuple[list[str], list[str], list[str]]:
    files, dirs, links = walk(path)
    pats = (*owned, *others)
    mine_f = [f for f in files if f not in (MARKER, LOCK) and any(_matches(f, False, p) for p in pats)]
    mine_d = [d for d in dirs if any(_matches(d, True, p) for p in pats)]
    return mine_f, mine_d, links


class DirLock:
    """An exclusive advisory lock on an output folder, held from ``__enter__`` to ``__exit__``.

    A second process that tries to lock the same folder gets an :class:`OutputDirError` at once
    (no waiting). The lock dies with its process, so a crashed run never leaves the folder locked.
    The lock file is opened without following a link: a link planted in its place is refused.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self._fd: int | None = None

    def acquire(self) -> DirLock:
        flags = os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC
        try:
            fd = os.open(self.path / LOCK, flags, 0o666 & ~_umask())
        except OSError as e:
            if e.errno == errno.ELOOP:
                raise OutputDirError(
                    f"{str(self.path / LOCK)!r} is a symbolic link; the tools never write through links "
                    "in an output folder: remove it, or use another folder"
                ) from None
            raise
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise OutputDirError(f"{str(self.path / LOCK)!r} is not a regular file; remove it")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                raise self._in_use(fd) from None
            finally:
                os.close(fd)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        self._fd = fd
        return self

    def probe(self) -> None:
        """Raise the :meth:`acquire` refusal if another process holds the lock; create nothing."""
        try:
            fd = os.open(self.path / LOCK, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
        except OSError:
            return  # no lock file (or a link, which acquire reports): nobody holds it
        try:
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                return
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise self._in_use(fd) from None
            fcntl.flock(fd, fcntl.LOCK_UN)
        finally:
            os.close(fd)

    def _in_use(self, fd: int) -> OutputDirError:
        holder = os.read(fd, 64).decode(errors="replace").strip() or "?"
        return OutputDirError(
            f"{str(self.path)!r} is in use by another run (pid {limits.short_repr(holder)}); "
            "wait for it to finish"
        )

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

    Lines that are not a JSON object (a torn last line, garbage, a line longer than
    :data:`~stressbot_gym.limits.JSONL_LINE_BYTES` or nested deeper than ``JSON_DEPTH``) are dropped;
    with ``key``, only the first row of each key is kept (a duplicate counts as dropped). A log larger
    than ``JSONL_BYTES``, or a link inside an output folder, is an :class:`OutputDirError`.
    """
    path = Path(path)
    rows: list[dict[str, Any]] = []
    dropped = 0
    seen: set[Hashable] = set()
    try:
        data = read_bytes(path, "log", limits.JSONL_BYTES)
    except OutputDirError:
        if not os.path.lexists(path):
            return rows, 0
        raise
    for line in data.split(b"\n"):
        if not line.strip():
            continue
        try:
            row = limits.parse_json(line, "a log line", limits.JSONL_LINE_BYTES)
        except ValueError:
            dropped += 1
            continue
        if not isinstance(row, dict):
            dropped += 1
            continue
        if key is not None:
            try:
                k = key(row)
                hash(k)
            except (KeyError, TypeError):
                dropped += 1
                continue
            if k in seen:
                dropped += 1
                continue
            seen.add(k)
        rows.append(row)
    return rows, dropped


@contextlib.contextmanager
def _open_log(path: Path, flags: int) -> Iterator[int]:
    """A descriptor of ``path`` opened with ``flags``, listed and link-free inside an output folder."""
    root = output_root(path)
    if root is None:
        fd = os.open(path, flags | os.O_CLOEXEC, 0o666)
    else:
        parts = _split(root, path)
        with _open_parent(root, parts, create=True) as d:
            _check_not_link(d, parts[-1], root, parts)
            if flags & os.O_CREAT:
                _update_manifest(root, add_files=["/".join(parts)])
            try:
                fd = os.open(parts[-1], flags | os.O_NOFOLLOW | os.O_CLOEXEC, 0o666, dir_fd=d)
            except OSError as e:
                if e.errno == errno.ELOOP:
                    raise _link_error(root, parts) from None
                raise
    try:
        yield fd
    finally:
        os.close(fd)


def repair_jsonl(path: str | os.PathLike[str]) -> bool:
    """Cut a torn last line off a JSONL log so that the next append starts on a fresh line.

    Returns whether anything was cut. A log that ends in a complete line is left as it is; inside an
    output folder a link is refused, never cut through.
    """
    path = Path(path)
    if not os.path.lexists(path):
        return False
    with _open_log(path, os.O_RDWR) as fd:
        size = os.fstat(fd).st_size
        if size == 0:
            return False
        os.lseek(fd, size - 1, os.SEEK_SET)
        if os.read(fd, 1) == b"\n":
            return False
        # Look back for the last newline in bounded chunks: the log may be large.
        pos, cut = size, 0
        while pos > 0:
            start = max(0, pos - 65536)
            os.lseek(fd, start, os.SEEK_SET)
            chunk = os.read(fd, pos - start)
            k = chunk.rfind(b"\n")
            if k >= 0:
                cut = start + k + 1
                break
            pos = start
        os.ftruncate(fd, cut)
        os.fsync(fd)
    return True


class JsonlWriter:
    """Append rows to a JSONL log, one flushed line per row (repairing a torn tail first).

    Inside an output folder the log is listed in the manifest and opened without following a link.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        repair_jsonl(self.path)
        self._ctx = _open_log(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT)
        self._fd = self._ctx.__enter__()

    def write(self, row: dict[str, Any]) -> None:
        line = (json.dumps(jsonable(row), allow_nan=False) + "\n").encode()
        view = memoryview(line)
        while view:
            view = view[os.write(self._fd, view) :]

    def write_many(self, rows: Iterable[dict[str, Any]]) -> None:
        for row in rows:
            self.write(row)

    def close(self) -> None:
        if self._ctx is not None:
            self._ctx.__exit__(None, None, None)
            self._ctx = None

    def __enter__(self) -> JsonlWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_csv_rows(path: str | os.PathLike[str]) -> list[dict[str, str]]:
    """Every row of a CSV file with a header, as strings (``[]`` when the file does not exist yet)."""
    import csv

    p = Path(path)
    if not os.path.lexists(p):
        return []
    text = read_bytes(p, "CSV file", limits.JSONL_BYTES).decode("utf-8", errors="replace")
    return list(csv.DictReader(text.splitlines()))


def append_csv_row(path: str | os.PathLike[str], row: dict[str, Any], fields: Sequence[str]) -> None:
    """Append one row (``fields`` only, missing ones empty), writing the header first into a new file.

    The row is flushed to disk before returning, so a benchmark interrupted later keeps it and can
    resume from the rows already there.
    """
    import csv
    import io as _io

    p = Path(path)
    buf = _io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(fields))
    if not os.path.lexists(p):
        w.writeheader()
    w.writerow({k: row.get(k, "") for k in fields})
    with _open_log(p, os.O_WRONLY | os.O_APPEND | os.O_CREAT) as fd:
        view = memoryview(buf.getvalue().encode())
        while view:
            view = view[os.write(fd, view) :]
        os.fsync(fd)
