"""Run folders of train.py: claiming and locking them, config.json, checkpoints, evaluations.csv.

A run folder (``runs/train/<algo>_<adapter id>_s<seed>`` by default) holds::

    .stressbot-output.json  marker: train.py made this folder (only then may --overwrite empty it)
    .stressbot.lock         held (flock) by the process training in it
    config.json             every resolved setting (:class:`~.config.TrainConfig`; what --resume reuses)
    model.zip, best_model.zip, evaluations.csv, checkpoints/step_N/, tb/

Every write goes through :mod:`stressbot_gym.io` (atomic files listed in the folder's manifest, no link
followed; a checkpoint appears as a whole folder), so an interruption never leaves a half-written file.
``--overwrite`` removes exactly what train.py wrote, at any depth, and only in a folder whose marker
names train.py: a user's ``thesis.tex`` beside a run, or ``checkpoints/my_notes.txt`` and
``tb/keep.txt`` inside it, make ``--overwrite`` refuse instead of deleting them.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from stressbot_gym.io import (
    DirLock,
    OutputDirError,
    atomic_write_bytes,
    check_own_dir,
    check_writable_dir,
    claim_locked_output_dir,
    make_dirs,
    read_csv_rows,
    read_json,
    read_marker,
    remove_tree,
    replace_path,
    write_json_atomic,
)
from stressbot_gym.training.config import DEFAULT_RUNS, TrainConfig
from stressbot_gym.usage import UsageError, folder_errors

TOOL = "train.py"
OWNED = (
    "config.json",
    "model.zip",
    "best_model.zip",
    "evaluations.csv",
    "pretrain.json",
    ".*.tmp",
    "checkpoints/",
    "checkpoints/step_*/",
    "checkpoints/step_*/*",
    "checkpoints/.*_step_*/",
    "checkpoints/.*_step_*/*",
)
"""What train.py writes in a run folder, as path patterns (``/`` at the end: a folder; ``.*.tmp``: an
atomic write cut short). A folder's manifest says what ``--overwrite`` may remove; these patterns
judge run folders made before manifests."""
TENSORBOARD = ("tb/", "tb/*_*/", "tb/*_*/events.out.tfevents.*")
"""What SB3's TensorBoard writer makes in ``tb/`` (``PPO_1/events.out.tfevents...``): written by a
library, not through the file layer, so it is recognised by name; anything else in ``tb/`` is a
user's."""
EVAL_FIELDS = ("step", "success_rate", "mean_reward", "mean_length", "train_time_s")
KEEP_CHECKPOINTS = 2


def default_run_dir(config: TrainConfig) -> Path:
    """``runs/train/<algo>_<adapter id>_s<seed>``: where a run goes without ``--out``."""
    return DEFAULT_RUNS / f"{config.algo}_{config.train_env_id}_s{config.seed}"


def check_run_dir_writable(run_dir: Path) -> None:
    """``UsageError`` unless ``run_dir`` is (or can be made) a writable folder; writes nothing."""
    with folder_errors(f"write to run folder {str(run_dir)!r}"):
        check_writable_dir(run_dir, "run folder")


def claim_run_dir(run_dir: Path, overwrite: bool) -> DirLock:
    """Make ``run_dir`` an empty, marked run folder and return its held lock.

    See :func:`stressbot_gym.io.claim_locked_output_dir`: the folder is locked before anything in it
    is deleted, and stays locked, so no other run slips in between the claim and the training.
    """
    with folder_errors(f"create run folder {str(run_dir)!r}"):
        return claim_locked_output_dir(run_dir, TOOL, overwrite, OWNED, TENSORBOARD)


def is_legacy_run(path: Path) -> bool:
    """Whether ``path`` looks like a run folder made before markers existed."""
    return (path / "config.json").is_file() and (path / "checkpoints").is_dir()


def lock_run_dir(run_dir: Path) -> DirLock:
    """Lock ``run_dir`` for this process (released by ``DirLock.release`` or at exit)."""
    with folder_errors(f"lock run folder {str(run_dir)!r}"):
        return DirLock(run_dir).acquire()


def read_config(run_dir: Path) -> TrainConfig:
    """The :class:`TrainConfig` of a run folder; ``UsageError`` if it is not one (or is damaged)."""
    marker = read_marker(run_dir)
    if marker is not None and marker["tool"] != TOOL:
        raise UsageError(f"cannot resume: {str(run_dir)!r} was made by {marker['tool']}, not {TOOL}")
    if not (run_dir / "config.json").is_file():
        raise UsageError(f"cannot resume: {str(run_dir)!r} is not a train.py run folder (no config.json)")
    try:
        data = read_json(run_dir / "config.json", "run config")
        return TrainConfig.from_dict(data, str(run_dir / "config.json"))
    except OutputDirError as e:
        raise UsageError(f"cannot resume: {e}") from None
    except UsageError as e:
        raise UsageError(f"cannot resume: {e}") from None


def check_resumable(run_dir: Path) -> None:
    """``UsageError`` unless train.py made ``run_dir`` (a legacy run folder counts; it gets a marker)."""
    try:
        check_own_dir(run_dir, TOOL, legacy=is_legacy_run, owned=OWNED, others=TENSORBOARD)
    except OutputDirError as e:
        raise UsageError(f"cannot resume: {e}") from None


def write_config(run_dir: Path, config: TrainConfig) -> None:
    write_json_atomic(run_dir / "config.json", config.to_dict())


# --------------------------------------------------------------------------- checkpoints
def checkpoint_dirs(run_dir: Path) -> list[tuple[int, Path]]:
    """``(step, folder)`` of every complete checkpoint (one with ``state.json``), oldest first."""
    out = []
    for d in (run_dir / "checkpoints").glob("step_*"):
        if (d / "state.json").is_file() and d.name[5:].isdigit():
            out.append((int(d.name[5:]), d))
    return sorted(out)


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The newest complete checkpoint folder of a run (complete = it has ``state.json``)."""
    dirs = checkpoint_dirs(run_dir)
    return dirs[-1][1] if dirs else None


def read_checkpoint_state(checkpoint: Path) -> dict[str, Any]:
    """The ``state.json`` of a checkpoint (step count, best score, resumes, train time)."""
    try:
        state = read_json(checkpoint / "state.json", "checkpoint state")
    except OutputDirError as e:
        raise UsageError(f"cannot resume: {e}") from None
    if not isinstance(state.get("num_timesteps"), int):
        raise UsageError(f"cannot resume: {str(checkpoint / 'state.json')!r} has no step count")
    return state


def remove_stale_checkpoints(run_dir: Path) -> None:
    """Remove the temporary checkpoint folders a kill mid-save left (call with the run locked)."""
    for stale in (run_dir / "checkpoints").glob(".*_step_*"):
        remove_tree(stale)


def write_checkpoint(
    run_dir: Path, step: int, write_files: Callable[[Path], None], state: Mapping[str, Any]
) -> Path:
    """Write ``checkpoints/step_N`` as a whole (temporary folder + rename) and prune older ones.

    ``write_files(folder)`` writes the model files into the temporary folder; ``state.json`` goes
    last, marking the folder complete.
    """
    root = run_dir / "checkpoints"
    final = root / f"step_{step:012d}"
    tmp = root / f".tmp_step_{step:012d}_{os.getpid()}"
    remove_tree(tmp)
    make_dirs(tmp)
    write_files(tmp)
    write_json_atomic(tmp / "state.json", dict(state))
    if final.exists():  # same step saved before (e.g. the end of a segment): replace it whole
        trash = root / f".old_step_{step:012d}_{os.getpid()}"
        replace_path(final, trash)
        replace_path(tmp, final)
        remove_tree(trash)
    else:
        replace_path(tmp, final)
    for old_step, d in checkpoint_dirs(run_dir)[:-KEEP_CHECKPOINTS]:
        if old_step != step:
            remove_tree(d)
    return final


# --------------------------------------------------------------------------- evaluations.csv
def read_evaluations(run_dir: Path) -> list[dict[str, str]]:
    return read_csv_rows(run_dir / "evaluations.csv")


def write_evaluations(run_dir: Path, rows: list[Mapping[str, Any]]) -> None:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(EVAL_FIELDS), extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    atomic_write_bytes(run_dir / "evaluations.csv", buf.getvalue().encode())


def append_evaluation(run_dir: Path, row: Mapping[str, Any]) -> None:
    write_evaluations(run_dir, [*read_evaluations(run_dir), row])


def trim_evaluations(run_dir: Path, step: int) -> None:
    """Drop the rows after ``step`` (evaluations of a segment whose checkpoint was lost)."""
    rows = read_evaluations(run_dir)
    kept = [r for r in rows if int(r["step"]) <= step]
    if len(kept) != len(rows):
        write_evaluations(run_dir, kept)
