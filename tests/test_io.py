"""The output-folder rules of ``stressbot_gym.io``: owned folders, locks, torn JSONL lines."""

from __future__ import annotations

import json
import multiprocessing as mp
from pathlib import Path

import pytest

from stressbot_gym.io import (
    LOCK,
    MARKER,
    DirLock,
    JsonlWriter,
    OutputDirError,
    atomic_write_bytes,
    check_own_dir,
    claim_locked_output_dir,
    claim_output_dir,
    read_json,
    read_jsonl,
    repair_jsonl,
    write_json_atomic,
)


def test_claim_creates_marked_folder(tmp_path: Path) -> None:
    out = claim_output_dir(tmp_path / "a" / "b", "evaluate.py", overwrite=False, owned=["*.csv"])
    assert json.loads((out / MARKER).read_text())["tool"] == "evaluate.py"


def test_existing_folder_needs_overwrite(tmp_path: Path) -> None:
    out = claim_output_dir(tmp_path / "run", "train.py", overwrite=False, owned=["model.zip"])
    atomic_write_bytes(out / "model.zip", b"x")
    with pytest.raises(OutputDirError, match="already exists"):
        claim_output_dir(out, "train.py", overwrite=False, owned=["model.zip"])
    claim_output_dir(out, "train.py", overwrite=True, owned=["model.zip"])
    assert not (out / "model.zip").exists()


def test_overwrite_never_deletes_foreign_folders_or_files(tmp_path: Path) -> None:
    run = claim_output_dir(tmp_path / "run", "train.py", overwrite=False, owned=["model.zip"])
    atomic_write_bytes(run / "model.zip", b"weights")
    with pytest.raises(OutputDirError, match=r"made by train\.py, not evaluate\.py"):
        claim_output_dir(run, "evaluate.py", overwrite=True, owned=["*"])
    (run / "thesis.tex").write_text("years of work")
    with pytest.raises(OutputDirError, match=r"did not make \(thesis.tex\)"):
        claim_output_dir(run, "train.py", overwrite=True, owned=["model.zip"])
    assert (run / "thesis.tex").read_text() == "years of work" and (run / "model.zip").exists()
    unmarked = tmp_path / "mine"
    unmarked.mkdir()
    (unmarked / "config.json").write_text("{}")
    with pytest.raises(OutputDirError, match="not made by"):
        claim_output_dir(unmarked, "train.py", overwrite=True, owned=["*"])
    assert (unmarked / "config.json").exists()


def test_bad_out_paths(tmp_path: Path) -> None:
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputDirError, match="is a file"):
        claim_output_dir(tmp_path / "file" / "sub", "evaluate.py", overwrite=False, owned=[])
    assert (tmp_path / "file").read_text() == "x"


def _try_lock(path: str, q: mp.Queue) -> None:
    try:
        with DirLock(path):
            q.put("locked")
    except OutputDirError as exc:
        q.put(str(exc))


def test_lock_refuses_second_process(tmp_path: Path) -> None:
    with DirLock(tmp_path):
        q: mp.Queue = mp.get_context("spawn").Queue()
        p = mp.get_context("spawn").Process(target=_try_lock, args=(str(tmp_path), q))
        p.start()
        p.join(60)
        assert "in use by another run" in q.get(timeout=5)
    with DirLock(tmp_path):  # released: usable again
        pass


def test_overwrite_refused_while_locked(tmp_path: Path) -> None:
    out = claim_output_dir(tmp_path / "o", "evaluate.py", overwrite=False, owned=["*.csv"])
    atomic_write_bytes(out / "a.csv", b"rows")
    q: mp.Queue = mp.get_context("spawn").Queue()
    with DirLock(out):
        p = mp.get_context("spawn").Process(target=_try_lock, args=(str(out), q))
        p.start()
        p.join(60)
        assert "in use" in q.get(timeout=5)
    assert (out / "a.csv").exists()


def test_torn_jsonl_line_is_dropped_and_repaired(tmp_path: Path) -> None:
    log = tmp_path / "episodes.jsonl"
    log.write_text('{"policy": "a", "episode": 0}\n{"policy": "a", "epis')
    rows, dropped = read_jsonl(log)
    assert rows == [{"policy": "a", "episode": 0}] and dropped == 1
    with JsonlWriter(log) as w:
        w.write({"policy": "a", "episode": 1})
    rows, dropped = read_jsonl(log)
    assert [r["episode"] for r in rows] == [0, 1] and dropped == 0
    assert not repair_jsonl(log)


def test_jsonl_dedupes_by_key(tmp_path: Path) -> None:
    log = tmp_path / "e.jsonl"
    with JsonlWriter(log) as w:
        w.write_many([{"p": "a", "e": 0, "v": 1}, {"p": "a", "e": 0, "v": 2}, {"p": "a", "e": 1, "v": 3}])
    rows, dropped = read_jsonl(log, key=lambda r: (r["p"], r["e"]))
    assert [r["v"] for r in rows] == [1, 3] and dropped == 1


def test_read_json_errors_name_the_file(tmp_path: Path) -> None:
    p = tmp_path / "stressbot.json"
    p.write_text("[1, 2]")
    with pytest.raises(OutputDirError, match="holds a list, expected a JSON dict"):
        read_json(p, "model metadata")
    p.write_bytes(b"\xff\xfe")
    with pytest.raises(OutputDirError, match="not UTF-8 text"):
        read_json(p, "model metadata")
    p.write_text("{1: 2}")
    with pytest.raises(OutputDirError, match="not readable JSON"):
        read_json(p, "model metadata")
    write_json_atomic(p, {"x": float("nan")})
    assert read_json(p, "x") == {"x": None}


def test_check_own_dir_accepts_legacy(tmp_path: Path) -> None:
    d = tmp_path / "old"
    d.mkdir()
    (d / "config.json").write_text("{}")
    with pytest.raises(OutputDirError):
        check_own_dir(d, "train.py")
    check_own_dir(d, "train.py", legacy=lambda p: (p / "config.json").is_file())
    assert check_own_dir(d, "train.py") == d


def test_claim_locked_keeps_the_lock(tmp_path: Path) -> None:
    """No window between claiming a folder and locking it: a second process is refused at once."""
    lock = claim_locked_output_dir(tmp_path / "o", "evaluate.py", overwrite=False, owned=["*.csv"])
    try:
        q: mp.Queue = mp.get_context("spawn").Queue()
        p = mp.get_context("spawn").Process(target=_try_lock, args=(str(tmp_path / "o"), q))
        p.start()
        p.join(60)
        assert "in use" in q.get(timeout=5)
    finally:
        lock.release()


def test_foreign_folder_gets_no_lock_file(tmp_path: Path) -> None:
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("x")
    with pytest.raises(OutputDirError):
        claim_locked_output_dir(mine, "evaluate.py", overwrite=True, owned=["*"])
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]
