"""The output-folder rules of ``stressbot_gym.io``: owned folders, locks, torn JSONL lines."""

from __future__ import annotations

import json
import multiprocessing as mp
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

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


def _try_overwrite(path: str, q: mp.Queue) -> None:
    try:
        claim_output_dir(path, "evaluate.py", overwrite=True, owned=["*.csv"])
        q.put("claimed")
    except OutputDirError as e:
        q.put(str(e))


def test_a_running_run_is_in_use_even_while_it_writes(tmp_path: Path) -> None:
    """CI once saw a run's marker temp file, mid-write, reported as a file the tool did not make."""
    out = claim_output_dir(tmp_path / "o", "evaluate.py", overwrite=False, owned=["*.csv"])
    atomic_write_bytes(out / "a.csv", b"rows")
    (out / f".{MARKER}.0123abcd.tmp").write_bytes(b"{")  # the running run's write, not renamed yet
    (out / "user.txt").write_bytes(b"mine")
    q: mp.Queue = mp.get_context("spawn").Queue()
    with DirLock(out):
        p = mp.get_context("spawn").Process(target=_try_overwrite, args=(str(out), q))
        p.start()
        p.join(60)
        msg = q.get(timeout=5)
        assert "in use by another run" in msg, msg
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [MARKER, LOCK, "a.csv", f".{MARKER}.0123abcd.tmp", "user.txt"]
    )
    DirLock(out).probe()  # released: nobody holds it, and the probe made nothing
    (out / "user.txt").unlink()
    claim_output_dir(out, "evaluate.py", overwrite=True, owned=["*.csv"])  # the marker's temp is the tool's
    assert sorted(p.name for p in out.iterdir()) == [MARKER, LOCK]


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


# --------------------------------------------------------------------------- the manifest and links (#28)
def _marker(root: Path) -> dict:
    return json.loads((root / MARKER).read_text())


def test_every_write_is_listed_before_it_lands(tmp_path: Path) -> None:
    from stressbot_gym.io import JsonlWriter, make_dirs

    out = claim_output_dir(tmp_path / "o", "evaluate.py", overwrite=False, owned=[])
    atomic_write_bytes(out / "a" / "b" / "c.npz", b"x")
    make_dirs(out / "d" / "e")
    with JsonlWriter(out / "log.jsonl") as w:
        w.write({"k": 1})
    m = _marker(out)
    assert m["format"] == 2 and m["files"] == ["a/b/c.npz", "log.jsonl"]
    assert m["dirs"] == ["a", "a/b", "d", "d/e"]
    claim_output_dir(out, "evaluate.py", overwrite=True, owned=[])  # removes exactly those
    assert sorted(p.name for p in out.iterdir()) == [MARKER, LOCK]
    assert _marker(out)["files"] == [] and _marker(out)["dirs"] == []


def test_remove_tree_keeps_what_the_tool_did_not_write(tmp_path: Path) -> None:
    from stressbot_gym.io import remove_tree

    out = claim_output_dir(tmp_path / "o", "train.py", overwrite=False, owned=[])
    atomic_write_bytes(out / "ck" / "model.zip", b"m")
    atomic_write_bytes(out / "ck" / "deep" / "state.json", b"{}")
    (out / "ck" / "deep" / "notes.txt").write_text("mine")
    remove_tree(out / "ck")
    assert sorted(str(p.relative_to(out / "ck")) for p in (out / "ck").rglob("*")) == [
        "deep",
        "deep/notes.txt",
    ]
    assert _marker(out)["files"] == []
    remove_tree(tmp_path / "not-marked")  # outside any output folder: nothing, and no error


def test_a_link_planted_during_a_run_is_never_written_through(tmp_path: Path) -> None:
    """The layer walks each path from the folder with O_NOFOLLOW, so a link that appears after the
    checks (a folder swapped for a link mid-run) is refused, not followed."""
    import shutil

    from stressbot_gym.io import make_dirs, read_bytes

    out = claim_output_dir(tmp_path / "o", "evaluate.py", overwrite=False, owned=[])
    make_dirs(out / "trajectories")
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "random.npz").write_bytes(b"user data")
    shutil.rmtree(out / "trajectories")
    (out / "trajectories").symlink_to(victim)
    with pytest.raises(OutputDirError, match="symbolic link"):
        atomic_write_bytes(out / "trajectories" / "random.npz", b"overwritten")
    with pytest.raises(OutputDirError, match="symbolic link"):
        read_bytes(out / "trajectories" / "random.npz", "trajectory", 100)
    (tmp_path / "user.jsonl").write_text('{"a": 1}\n{"torn')
    (out / "episodes.jsonl").symlink_to(tmp_path / "user.jsonl")
    for act in (lambda: JsonlWriter(out / "episodes.jsonl"), lambda: repair_jsonl(out / "episodes.jsonl")):
        with pytest.raises(OutputDirError, match="symbolic link"):
            act()
    (out / "config.json").symlink_to(tmp_path / "user.jsonl")
    with pytest.raises(OutputDirError, match="symbolic link"):
        atomic_write_bytes(out / "config.json", b"{}")
    assert (victim / "random.npz").read_bytes() == b"user data"
    assert (tmp_path / "user.jsonl").read_text() == '{"a": 1}\n{"torn'


def test_links_inside_a_folder_block_resume_and_overwrite(tmp_path: Path) -> None:
    out = claim_output_dir(tmp_path / "o", "evaluate.py", overwrite=False, owned=[])
    atomic_write_bytes(out / "summary.json", b"{}")
    (tmp_path / "elsewhere").write_text("x")
    (out / "sub").mkdir()
    (out / "sub" / "link").symlink_to(tmp_path / "elsewhere")
    with pytest.raises(OutputDirError, match="symbolic links"):
        check_own_dir(out, "evaluate.py")
    with pytest.raises(OutputDirError, match="did not make"):
        claim_output_dir(out, "evaluate.py", overwrite=True, owned=["*"])
    assert (tmp_path / "elsewhere").read_text() == "x" and (out / "summary.json").exists()
    (tmp_path / "linked").symlink_to(out)
    with pytest.raises(OutputDirError, match="symbolic link"):
        claim_output_dir(tmp_path / "linked", "evaluate.py", overwrite=True, owned=["*"])


def test_a_folder_without_manifest_is_judged_by_its_patterns(tmp_path: Path) -> None:
    """Folders made before manifests (marker format 1): the tool's path patterns, at any depth."""
    out = tmp_path / "old"
    (out / "trajectories" / "mine").mkdir(parents=True)
    (out / MARKER).write_text(json.dumps({"tool": "evaluate.py", "format": 1}))
    (out / "summary.json").write_text("{}")
    (out / "trajectories" / "random.npz").write_bytes(b"x")
    (out / "trajectories" / "mine" / "notes.txt").write_text("mine")
    owned = ["summary.json", "trajectories/", "trajectories/*.npz"]
    with pytest.raises(OutputDirError, match="trajectories/mine"):
        claim_output_dir(out, "evaluate.py", overwrite=True, owned=owned)
    check_own_dir(out, "evaluate.py", owned=owned)  # a resume lists what matches, nothing else
    m = _marker(out)
    assert m["format"] == 2 and m["files"] == ["summary.json", "trajectories/random.npz"]
    assert m["dirs"] == ["trajectories"]
    (out / "trajectories" / "mine" / "notes.txt").unlink()
    (out / "trajectories" / "mine").rmdir()
    claim_output_dir(out, "evaluate.py", overwrite=True, owned=owned)
    assert sorted(p.name for p in out.iterdir()) == [MARKER, LOCK]


def test_patterns_never_cross_a_slash() -> None:
    from stressbot_gym.io import _matches

    assert _matches("tb/PPO_1", True, "tb/*_*/") and not _matches("tb/my_notes.txt", False, "tb/*_*/")
    assert _matches("tb/keep.txt", False, "tb/*") and not _matches("tb/keep.txt", False, "tb/*/")
    assert not _matches("tb/a/b", False, "tb/*") and not _matches("tb/PPO_1", False, "tb/*_*/")


def test_interrupted_atomic_writes_belong_to_the_tool(tmp_path: Path) -> None:
    out = claim_output_dir(tmp_path / "o", "evaluate.py", overwrite=False, owned=[])
    atomic_write_bytes(out / "summary.json", b"{}")
    (out / ".summary.json.0123abcd.tmp").write_bytes(b"{")  # a kill between write and rename
    (out / ".notes.txt.0123abcd.tmp").write_bytes(b"mine")  # not a listed file's: the user's
    with pytest.raises(OutputDirError, match="notes"):
        claim_output_dir(out, "evaluate.py", overwrite=True, owned=[])
    (out / ".notes.txt.0123abcd.tmp").unlink()
    claim_output_dir(out, "evaluate.py", overwrite=True, owned=[])
    assert sorted(p.name for p in out.iterdir()) == [MARKER, LOCK]


def test_jsonl_lines_are_bounded(tmp_path: Path) -> None:
    from stressbot_gym import limits

    log = tmp_path / "e.jsonl"
    deep = "[" * 100_000 + "]" * 100_000
    huge = json.dumps({"x": "y" * (limits.JSONL_LINE_BYTES + 10)})
    log.write_text("\n".join(['{"k": 1}', deep, huge, '{"k": ' + "9" * 5000 + "}", '{"k": 2}']) + "\n")
    rows, dropped = read_jsonl(log)
    assert rows == [{"k": 1}, {"k": 2}] and dropped == 3


_json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=20),
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=8), kids, max_size=4),
    max_leaves=20,
)
_lines = st.one_of(
    st.binary(max_size=200),
    st.text(max_size=200).map(str.encode),
    _json_values.map(lambda v: json.dumps(v).encode()),
    st.integers(1, 3000).map(lambda d: b"[" * d + b"]" * d),
    st.integers(4000, 6000).map(lambda d: b'{"k": ' + b"9" * d + b"}"),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(lines=st.lists(_lines, max_size=8))
@pytest.mark.slow
def test_fuzz_jsonl_lines_never_raise(tmp_path: Path, lines: list[bytes]) -> None:
    """Whatever bytes a log holds, reading it only ever keeps objects and counts the rest as dropped."""
    log = tmp_path / "fuzz.jsonl"
    log.write_bytes(b"\n".join(lines))
    rows, dropped = read_jsonl(log, key=lambda r: repr(sorted(r)))
    assert all(isinstance(r, dict) for r in rows)
    assert len(rows) + dropped <= sum(1 for chunk in b"\n".join(lines).split(b"\n") if chunk.strip())
    repair_jsonl(log)
    assert log.read_bytes() == b"" or log.read_bytes().endswith(b"\n")


@settings(max_examples=100, deadline=None)
@given(row=st.dictionaries(st.sampled_from(["policy", "episode", "seed", "success", "steps", "run",
                                             "env_id", "travel", "collisions", "terminated"]),
                           _json_values, max_size=10))  # fmt: skip
def test_fuzz_resumed_rows_are_checked_or_refused(row: dict) -> None:
    """Any parsed row is either a whole row of this sweep or a one-line refusal, never a crash."""
    from stressbot_gym.evaluation.comparison import check_rows
    from stressbot_gym.usage import UsageError

    config = {
        "env_id": "StressBot-OneRobot-v0",
        "env_kwargs": {},
        "seed": 0,
        "max_steps": None,
        "episodes": 3,
    }
    try:
        check_rows([row], config, ["random"])
    except UsageError as e:
        assert "\n" not in str(e) and "does not belong here" in str(e)
