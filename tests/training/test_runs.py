"""Run folders: --overwrite deletes only what train.py made (issue 10, item 6); a run holds its folder's
lock, so a second train.py on it refuses (item 7); legacy run folders still resume."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import train
from stressbot_gym.io import LOCK, MARKER, DirLock
from stressbot_gym.training.config import build_config
from stressbot_gym.training.runs import OWNED, TENSORBOARD, latest_checkpoint

ROOT = Path(__file__).resolve().parents[2]
ENV = "StressBot-OneRobot-v0"
FAST = ["--env", ENV, "--n-envs", "1", "--eval-freq", "64", "--eval-episodes", "1", "--checkpoint-freq", "64"]
FAST += ["--no-progress", "--hyperparams", "n_steps:32", "batch_size:32", "n_epochs:1"]


def _snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


def _refused(capsys, argv: list[str], match: str) -> None:
    assert train.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("train.py: error:") and match in err, err


@pytest.fixture(scope="module")
def made_run(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("made") / "run"
    assert train.main([*FAST, "-n", "64", "--out", str(run)]) == 0
    return run


def _copy(run: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(run, dst)
    return dst


def test_a_run_folder_holds_only_owned_entries(made_run):
    """Every file and folder of a run, at any depth, is in the marker's manifest or is TensorBoard's,
    and matches the patterns that judge folders made before manifests."""
    from stressbot_gym.io import _matches, walk

    marker = json.loads((made_run / MARKER).read_text())
    assert marker["tool"] == "train.py" and marker["format"] == 2
    files, dirs, links = walk(made_run)
    assert not links and "model.zip" in files and "checkpoints" in dirs
    pats = (*OWNED, *TENSORBOARD)
    for rel in files:
        if rel not in (MARKER, LOCK):
            assert rel in marker["files"] or any(_matches(rel, False, p) for p in TENSORBOARD), rel
            assert any(_matches(rel, False, p) for p in pats), rel
    for rel in dirs:
        assert rel in marker["dirs"] or any(_matches(rel, True, p) for p in TENSORBOARD), rel
        assert any(_matches(rel, True, p) for p in pats), rel


def test_overwrite_keeps_a_users_file_beside_a_run(made_run, tmp_path, capsys):
    run = _copy(made_run, tmp_path / "run")
    (run / "thesis.tex").write_text("do not delete")
    before = _snapshot(run)
    _refused(capsys, [*FAST, "-n", "64", "--out", str(run), "--overwrite"], "thesis.tex")
    assert _snapshot(run) == before
    (run / "thesis.tex").unlink()
    assert train.main([*FAST, "-n", "64", "--out", str(run), "--overwrite"]) == 0  # a clean run: replaced


@pytest.mark.parametrize("marker", [None, {"tool": "evaluate.py", "format": 1}])
def test_overwrite_refuses_folders_train_py_did_not_make(marker, tmp_path, capsys):
    other = tmp_path / "other"
    other.mkdir()
    (other / "config.json").write_text("{}")  # looks like a run folder, but nothing says train.py made it
    if marker is not None:
        (other / MARKER).write_text(json.dumps(marker))
    before = _snapshot(other)
    _refused(capsys, [*FAST, "-n", "64", "--out", str(other), "--overwrite"], "nothing was deleted")
    _refused(capsys, ["--resume", str(other)], "cannot resume")
    assert _snapshot(other) == before


def test_a_locked_run_folder_is_refused(made_run, tmp_path, capsys):
    run = _copy(made_run, tmp_path / "run")
    before = _snapshot(run)
    with DirLock(run):  # as a running train.py / evaluate.py holds it
        _refused(capsys, ["--resume", str(run), "-n", "128"], "in use by another run")
        _refused(capsys, [*FAST, "-n", "64", "--out", str(run), "--overwrite"], "in use by another run")
    assert _snapshot(run).keys() == before.keys()
    assert {k: v for k, v in _snapshot(run).items() if k != LOCK} == {
        k: v for k, v in before.items() if k != LOCK
    }
    assert train.main(["--resume", str(run), "-n", "128", "--no-progress"]) == 0  # free again


@pytest.mark.slow
def test_a_second_train_py_on_a_running_folder_refuses(tmp_path, capsys):
    run = tmp_path / "run"
    cmd = [sys.executable, str(ROOT / "train.py"), *FAST, "-n", "1000000", "--out", str(run)]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 90
        while latest_checkpoint(run) is None and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.2)
        assert latest_checkpoint(run) is not None, proc.communicate()
        _refused(capsys, ["--resume", str(run), "--no-progress"], "in use by another run")
        _refused(capsys, [*FAST, "--out", str(run), "--overwrite"], "in use by another run")
        _refused(capsys, [*FAST, "--out", str(run)], "already exists")
    finally:
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert (run / "config.json").is_file() and latest_checkpoint(run) is not None


def test_a_legacy_run_folder_without_marker_resumes(made_run, tmp_path):
    run = _copy(made_run, tmp_path / "run")
    (run / MARKER).unlink()
    assert train.main(["--resume", str(run), "-n", "128", "--no-progress"]) == 0
    assert json.loads((run / MARKER).read_text())["tool"] == "train.py"


def test_config_round_trip(made_run):
    from stressbot_gym.training.runs import read_config

    config = read_config(made_run)
    hp = ["n_steps:32", "batch_size:32", "n_epochs:1"]
    options = {"n_envs": 1, "eval_freq": 64, "eval_episodes": 1, "checkpoint_freq": 64, "total_steps": 64}
    assert config == build_config(env=ENV, hyperparams=hp, **options)
    assert type(config).from_dict(config.to_dict()) == config
    assert config.replace(total_steps=5).total_steps == 5 and config.total_steps == 64


def test_resume_from_a_damaged_checkpoint_is_one_line(made_run, tmp_path, capsys):
    run = _copy(made_run, tmp_path / "run")
    (latest_checkpoint(run) / "model.zip").write_bytes(b"not a zip")
    config_before = (run / "config.json").read_bytes()
    _refused(capsys, ["--resume", str(run), "-n", "128", "--no-progress"], "cannot resume from")
    assert (run / "config.json").read_bytes() == config_before


# --------------------------------------------------------------------------- issue 28: links, files inside
@pytest.mark.parametrize("inside", ["checkpoints/my_notes.txt", "tb/keep.txt", "checkpoints/mine/f.txt"])
def test_overwrite_keeps_a_users_file_inside_a_run(made_run, tmp_path, capsys, inside):
    """Item 2: only top-level names were checked, then whole subtrees went (exit 0)."""
    run = _copy(made_run, tmp_path / "run")
    (run / inside).parent.mkdir(parents=True, exist_ok=True)
    (run / inside).write_text("mine")
    before = _snapshot(run)
    _refused(capsys, [*FAST, "-n", "64", "--out", str(run), "--overwrite"], inside)
    assert _snapshot(run) == before


def test_the_lock_file_never_follows_a_link(tmp_path, capsys):
    """Item 1: a folder holding only a linked .stressbot.lock counted as empty; the target was truncated."""
    target = tmp_path / "precious.txt"
    target.write_text("keep me")
    run = tmp_path / "run"
    run.mkdir()
    (run / LOCK).symlink_to(target)
    _refused(capsys, [*FAST, "-n", "64", "--out", str(run)], "symbolic link")
    _refused(capsys, [*FAST, "-n", "64", "--out", str(run), "--overwrite"], "symbolic link")
    assert target.read_text() == "keep me" and (run / LOCK).is_symlink()


@pytest.mark.parametrize("linked", ["evaluations.csv", "checkpoints", "tb"])
def test_resume_never_writes_through_a_link(made_run, tmp_path, capsys, linked):
    """Item 3: --resume wrote through links to a user's files and folders."""
    import shutil

    run = _copy(made_run, tmp_path / "run")
    elsewhere = tmp_path / "users"
    if (run / linked).is_dir():
        shutil.copytree(run / linked, elsewhere)
        shutil.rmtree(run / linked)
    else:
        elsewhere.write_bytes((run / linked).read_bytes())
        (run / linked).unlink()
    (run / linked).symlink_to(elsewhere)
    theirs = _snapshot(elsewhere) if elsewhere.is_dir() else elsewhere.read_bytes()
    _refused(capsys, ["--resume", str(run), "-n", "128", "--no-progress"], "symbolic link")
    assert (_snapshot(elsewhere) if elsewhere.is_dir() else elsewhere.read_bytes()) == theirs
