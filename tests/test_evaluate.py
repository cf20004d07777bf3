"""evaluate.py: every policy kind on 2 episodes -> table, CSV, JSON, plots; resume; output folders; bad input.

The library underneath is tested in tests/evaluation/ (runner, statistics, model files, sweep).
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from stable_baselines3 import PPO

import evaluate
from stressbot_gym.agents import registry
from stressbot_gym.evaluation.stats import SUMMARY_FIELDS
from stressbot_gym.io import MARKER, DirLock, claim_output_dir
from stressbot_gym.model_files import save_model

ROOT = Path(__file__).resolve().parent.parent

ENV = "StressBot-OneRobot-v0"
SCRIPTED = list(registry.SCRIPTED)


@pytest.fixture(scope="module")
def model_file(tmp_path_factory) -> Path:
    model = PPO("MlpPolicy", gym.make("StressBot-OneRobot-Discrete-v0"), n_steps=64, batch_size=32, seed=0)
    model.learn(64)
    path = tmp_path_factory.mktemp("m") / "tiny_ppo.zip"
    meta = {"algo": "ppo", "env_id": ENV, "adapter": "discrete", "n_bins": 7, "env_kwargs": {}}
    save_model(model, path, meta)
    return path


def _run(args: list[str]) -> subprocess.CompletedProcess:
    """``python evaluate.py ARGS`` in a subprocess, as a user runs it."""
    cmd = [sys.executable, str(ROOT / "evaluate.py"), *args]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)


def _main(capsys, args: list[str]) -> subprocess.CompletedProcess:
    """``evaluate.main(ARGS)`` in this process (no interpreter start-up); returns what :func:`_run` does."""
    rc = evaluate.main(args)
    out = capsys.readouterr()
    return subprocess.CompletedProcess(args, rc, out.out, out.err)


def _rows(out: Path) -> list[dict]:
    with open(out / "episodes.csv", newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def sweep(tmp_path_factory, model_file) -> tuple[Path, list[str], str]:
    """One evaluate.py run on 2 episodes with every policy kind available here."""
    out = tmp_path_factory.mktemp("eval") / "run"
    policies = [*SCRIPTED, str(model_file)]
    result = _run(
        ["--env", ENV, "--episodes", "2", "--policies", *policies, "--out", str(out), "--no-progress"]
    )
    assert result.returncode == 0, result.stderr
    return out, [registry.label(p) for p in policies], result.stdout


@pytest.mark.slow
def test_every_policy_kind_gives_table_csv_json_and_plots(sweep):
    out, labels, stdout = sweep
    for label in labels:
        assert label in stdout  # the printed table
        assert (out / f"trajectory_{label}.png").stat().st_size > 1000
        assert (out / "trajectories" / f"{label}.npz").is_file()
    assert "success" in stdout and "travel mean" in stdout
    assert (out / "metrics.png").stat().st_size > 1000
    with open(out / "summary.csv", newline="") as f:
        summary = list(csv.DictReader(f))
    assert [s["policy"] for s in summary] == labels
    assert set(SUMMARY_FIELDS) <= set(summary[0])
    data = json.loads((out / "summary.json").read_text())
    assert [s["policy"] for s in data["summary"]] == labels and data["config"]["episodes"] == 2
    rows = _rows(out)
    assert len(rows) == 2 * len(labels)
    assert len((out / "episodes.jsonl").read_text().splitlines()) == len(rows)


@pytest.mark.slow
def test_all_policies_see_the_same_episodes(sweep):
    out, labels, _ = sweep
    starts = [np.load(out / "trajectories" / f"{lab}.npz")["positions"][0] for lab in labels]
    goals = [np.load(out / "trajectories" / f"{lab}.npz")["goals"] for lab in labels]
    for s, g in zip(starts[1:], goals[1:], strict=True):
        np.testing.assert_array_equal(s, starts[0])
        np.testing.assert_array_equal(g, goals[0])
    env = gym.make(ENV)
    _, info = env.reset(seed=0)  # --seed 0, --plot-episode 0
    np.testing.assert_array_equal(info["positions"], starts[0])


@pytest.mark.slow
def test_workers_give_the_same_rows(sweep, model_file, tmp_path):
    out, _, _ = sweep
    out2 = tmp_path / "par"
    # spawn-started workers import torch afresh, so keep this to the cheap policies
    policies = [p for p in [*SCRIPTED, str(model_file)] if p in ("random", str(model_file))]
    r = _run(["--env", ENV, "--episodes", "2", "--workers", "2", "--policies", *policies, "--out", str(out2)])
    assert r.returncode == 0, r.stderr
    keys = ("policy", "episode", "success", "steps", "travel", "collisions", "timed_out")
    serial = {(x["policy"], x["episode"]): [x[k] for k in keys] for x in _rows(out)}
    for x in _rows(out2):
        assert serial[(x["policy"], x["episode"])] == [x[k] for k in keys]


@pytest.mark.slow
def test_resume_runs_only_the_missing_episodes(model_file, tmp_path, capsys):
    out = tmp_path / "run"
    args = ["--env", ENV, "--episodes", "3", "--policies", str(model_file), "--no-plots", "--no-progress"]
    assert _main(capsys, [*args, "--out", str(out)]).returncode == 0
    lines = (out / "episodes.jsonl").read_text().splitlines()
    # as after a Ctrl-C during episode 2, with a torn last line
    (out / "episodes.jsonl").write_text("\n".join(lines[:2]) + '\n{"policy": "tiny_p')
    r = _main(capsys, ["--resume", str(out), "--no-progress"])
    assert r.returncode == 0, r.stderr
    assert "dropped 1 unreadable" in r.stdout
    rows = _rows(out)
    assert [int(x["episode"]) for x in rows] == [0, 1, 2]
    assert r.stdout.count("episodes in") == 1 and "3 episodes in" in r.stdout
    # the torn fragment was cut off before the append: every line is a whole row
    lines = (out / "episodes.jsonl").read_text().splitlines()
    assert [json.loads(x)["episode"] for x in lines] == [0, 1, 2]
    # a second resume has nothing left to run
    r = _main(capsys, ["--resume", str(out), "--no-progress"])
    assert r.returncode == 0 and "dropped" not in r.stdout and "3 episodes in" in r.stdout


def test_duplicate_rows_count_once(model_file, tmp_path, capsys):
    """Two runs that once shared a folder wrote the same episodes twice: summaries count them once."""
    out = tmp_path / "run"
    args = ["--env", ENV, "--episodes", "2", "--policies", str(model_file), "--no-plots", "--no-progress"]
    assert _main(capsys, [*args, "--out", str(out)]).returncode == 0
    log = out / "episodes.jsonl"
    log.write_text(log.read_text() * 2)
    r = _main(capsys, ["--resume", str(out), "--no-progress"])
    assert r.returncode == 0 and "dropped 2" in r.stdout
    assert len(_rows(out)) == 2
    assert json.loads((out / "summary.json").read_text())["summary"][0]["episodes"] == 2


# --------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "args, match",
    [
        (["--policies", "nccca"], "did you mean 'ncca'"),
        (["--policies", "missing/model.zip"], "does not exist"),
        (["--env", "StressBot-Nope-v0", "--policies", "x.zip"], "unknown env id"),
        (["--env", "StressBot-OneRobot-Box-v0"], "adapter id"),
        (["--env-kwargs", "n_robot:2"], "did you mean 'n_robots'"),
        (["--episodes", "0"], "--episodes"),
        (["--workers", "0"], "--workers"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, match, tmp_path, capsys):
    out = tmp_path / "out"
    r = _main(capsys, [*args, "--out", str(out)])
    assert r.returncode == 2 and r.stderr.startswith("evaluate.py: error:") and match in r.stderr, r.stderr
    assert not out.exists()


def test_corrupt_and_mismatched_model_files(tmp_path, model_file, capsys):
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"\x00garbage" * 100)
    r = _main(capsys, ["--env", ENV, "--policies", str(junk), "--out", str(tmp_path / "a")])
    assert r.returncode == 2 and "not an SB3 model file" in r.stderr
    r = _main(
        capsys,
        ["--env", "StressBot-TwoRobots-v0", "--policies", str(model_file), "--out", str(tmp_path / "b")],
    )
    assert r.returncode == 2 and "trained for another env" in r.stderr
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


def test_a_model_of_another_id_with_the_same_spaces_needs_allow_env_mismatch(tmp_path, model_file, capsys):
    """StressBot-v0 with one robot and two groups has OneRobot's spaces: it plays only when asked to."""
    args = ["--env", "StressBot-v0", "--env-kwargs", "n_robots:1", "n_groups:2", "--episodes", "2"]
    args += ["--policies", str(model_file), "--no-plots", "--no-progress"]
    r = _main(capsys, [*args, "--out", str(tmp_path / "a")])
    assert r.returncode == 2 and "trained on StressBot-OneRobot-v0" in r.stderr, r.stderr
    assert "--allow-env-mismatch" in r.stderr and not (tmp_path / "a").exists()
    r = _main(capsys, [*args, "--out", str(tmp_path / "b"), "--allow-env-mismatch"])
    assert r.returncode == 0, r.stderr
    assert "evaluate.py: warning:" in r.stderr and "trained on StressBot-OneRobot-v0" in r.stderr
    assert len(_rows(tmp_path / "b")) == 2
    saved = json.loads((tmp_path / "b" / "config.json").read_text())
    assert "allow_env_mismatch" not in saved  # a choice of this invocation, given again on --resume


def test_existing_output_folder_is_refused_and_untouched(tmp_path, model_file, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    args = ["--env", ENV, "--episodes", "1", "--policies", str(model_file), "--no-plots", "--no-progress"]
    r = _main(capsys, [*args, "--out", str(out)])
    assert r.returncode == 2 and "already exists" in r.stderr
    r = _main(capsys, [*args, "--out", str(out), "--overwrite"])
    assert r.returncode == 2 and "--overwrite refused" in r.stderr and "nothing was deleted" in r.stderr
    assert (out / "keep.txt").read_text() == "mine"
    r = _main(capsys, ["--resume", str(out)])
    assert r.returncode == 2 and "cannot resume" in r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


def test_overwrite_never_deletes_a_training_run(tmp_path, model_file, capsys):
    run = claim_output_dir(tmp_path / "run", "train.py", overwrite=False, owned=["model.zip"])
    (run / "model.zip").write_bytes(model_file.read_bytes())
    (run / "config.json").write_text("{}")
    before = sorted(p.name for p in run.iterdir())
    args = ["--env", ENV, "--episodes", "1", "--policies", "random", "--out", str(run), "--overwrite"]
    r = _main(capsys, args)
    assert r.returncode == 2 and "made by train.py, not evaluate.py" in r.stderr
    assert sorted(p.name for p in run.iterdir()) == before


def test_overwrite_replaces_only_its_own_folder(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["--env", ENV, "--episodes", "1", "--policies", "random", "--no-progress", "--out", str(out)]
    assert _main(capsys, args).returncode == 0
    assert (out / MARKER).is_file() and (out / "metrics.png").is_file()
    assert _main(capsys, [*args, "--overwrite", "--no-plots"]).returncode == 0
    assert not (out / "metrics.png").exists() and len(_rows(out)) == 1
    (out / "notes.txt").write_text("mine")  # a user's file: --overwrite must now refuse
    r = _main(capsys, [*args, "--overwrite"])
    assert r.returncode == 2 and "notes.txt" in r.stderr and (out / "notes.txt").read_text() == "mine"


def test_a_running_folder_is_locked(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["--env", ENV, "--episodes", "2", "--policies", "random", "--no-plots", "--no-progress"]
    assert _main(capsys, [*args, "--out", str(out)]).returncode == 0
    before = (out / "episodes.jsonl").read_bytes()
    with DirLock(out):  # as a sweep running in another process holds it
        r = _main(capsys, [*args, "--out", str(out), "--overwrite"])
        assert r.returncode == 2 and "in use by another run" in r.stderr
        r = _main(capsys, ["--resume", str(out), "--no-progress"])
        assert r.returncode == 2 and "in use by another run" in r.stderr
    assert (out / "episodes.jsonl").read_bytes() == before


def test_shipped_default_model_on_the_default_rung(tmp_path, capsys):
    out = tmp_path / "d"
    r = _main(capsys, ["--episodes", "2", "--policies", "default-model", "--out", str(out), "--no-progress"])
    assert r.returncode == 0, r.stderr
    assert (out / f"trajectory_{registry.default_model(evaluate.DEFAULT_ENV).stem}.png").is_file()
    assert json.loads((out / "config.json").read_text())["env_id"] == evaluate.DEFAULT_ENV


def test_defaults_resolve():
    assert evaluate.DEFAULT_ENV in gym.registry and evaluate.DEFAULT_EPISODES == 100
    for spec in evaluate.DEFAULT_POLICIES:
        assert registry.resolve(spec)


@pytest.mark.parametrize("name", list(registry.SCRIPTED))
def test_scripted_policy_is_available(name):
    # No skip: the dev install brings every optional dependency, so a policy that does not import is a
    # broken import (policy_class raises it here, where available() would only say False).
    registry.policy_class(name)
    assert registry.available(name)
    env = gym.make(ENV)
    policy = registry.make_policy(name, env, seed=0)
    obs, _ = env.reset(seed=0)
    policy.reset(seed=0)
    action, _ = policy.predict(obs)
    env.unwrapped.check_action(action)


# --------------------------------------------------------------------------- issue 10 (13): one line, exit 2
def _one_line_error(r: subprocess.CompletedProcess) -> None:
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert r.stderr.startswith("evaluate.py: error:") and r.stderr.count("\n") == 1, r.stderr
    assert "Traceback" not in r.stderr


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (["n_robots:1e400"], "n_robots"),
        (["obstacles:[[5, 5, 100]]"], "covers the whole arena"),  # refused at make(), named
        (["n_robots:abc"], "--env-kwargs"),
        (["bogus"], "key:value"),
    ],
)
def test_env_kwargs_that_build_no_env(kwargs, match, tmp_path, capsys):
    out = tmp_path / "out"
    r = _main(capsys, ["--policies", "random", "--episodes", "1", "--env-kwargs", *kwargs, "--out", str(out)])
    _one_line_error(r)
    assert match in r.stderr and not out.exists()


def test_unusable_output_folders(tmp_path, capsys):
    args = ["--env", ENV, "--policies", "random", "--episodes", "1", "--no-progress"]
    (tmp_path / "file").write_text("x")
    r = _main(capsys, [*args, "--out", str(tmp_path / "file" / "sub")])
    _one_line_error(r)
    assert "is a file, not a folder" in r.stderr
    if os.geteuid() == 0:
        return  # root writes anywhere: permission refusals cannot be provoked
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        r = _main(capsys, [*args, "--out", str(ro / "sub")])
        _one_line_error(r)
        assert "not writable" in r.stderr and not (ro / "sub").exists()
    finally:
        ro.chmod(0o700)


@pytest.mark.parametrize(
    "text, match",
    [
        ('{"tool": "evaluate.py", "env_id": "StressBot-One', "not readable JSON"),  # truncated
        ('{"tool": "evaluate.py", "env_id": "StressBot-OneRobot-v0"}', "incomplete"),
        ('["evaluate.py"]', "expected a JSON object"),
        ('{"tool": "evaluate.py", "env_id": "StressBot-OneRobot-v0", "env_kwargs": {}, "episodes": "x", '
         '"seed": 0, "policies": [["random", "random"]]}', "episodes must be an integer"),
    ],
)  # fmt: skip
def test_resume_with_a_broken_config(text, match, tmp_path, capsys):
    out = tmp_path / "run"
    args = ["--env", ENV, "--episodes", "1", "--policies", "random", "--no-plots", "--no-progress"]
    assert _main(capsys, [*args, "--out", str(out)]).returncode == 0
    (out / "config.json").write_text(text)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    r = _main(capsys, ["--resume", str(out), "--no-progress"])
    _one_line_error(r)
    assert match in r.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before


def test_model_whose_metadata_is_a_list(model_file, tmp_path, capsys):
    import zipfile

    bad = tmp_path / "bad.zip"
    with zipfile.ZipFile(model_file) as src, zipfile.ZipFile(bad, "w") as dst:
        for name in src.namelist():
            dst.writestr(name, b"[]" if name == "stressbot.json" else src.read(name))
    r = _main(capsys, ["--env", ENV, "--policies", str(bad), "--out", str(tmp_path / "out")])
    _one_line_error(r)
    assert "holds a list" in r.stderr and not (tmp_path / "out").exists()


_VALUES = st.one_of(
    st.integers(-3, 3).map(str),
    st.sampled_from(
        ["1e400", "nan", "-inf", "abc", "", "[1,2]", "{a: 1}", "0.5", "True", "null", "[[5,5,100]]"]
    ),
)
_KEYS = st.sampled_from(["n_robots", "n_groups", "arena_size", "u_max", "obstacles", "seed", "nope"])


@settings(max_examples=15, deadline=None, suppress_health_check=list(HealthCheck))
@given(
    episodes=st.sampled_from(["1", "0", "-1", "x", "1.5"]),
    seed=st.sampled_from(["0", "-5", "7", "q"]),
    max_steps=st.sampled_from([None, "1", "0", "3", "z"]),
    workers=st.sampled_from(["1", "0", "-2"]),
    env=st.sampled_from(["StressBot-OneRobot-v0", "StressBot-Nope-v0", "StressBot-OneRobot-Box-v0"]),
    kwargs=st.lists(st.tuples(_KEYS, _VALUES).map(":".join), max_size=2),
    plot_episode=st.sampled_from(["0", "-1", "5"]),
)
def test_fuzzed_arguments_give_a_clear_error_or_a_whole_folder(
    tmp_path_factory, episodes, seed, max_steps, workers, env, kwargs, plot_episode
):
    out = tmp_path_factory.mktemp("fuzz") / "out"
    argv = ["--env", env, "--policies", "random", "--episodes", episodes, "--seed", seed]
    argv += [
        "--workers",
        workers,
        "--plot-episode",
        plot_episode,
        "--out",
        str(out),
        "--no-plots",
        "--no-progress",
    ]
    if max_steps is not None:
        argv += ["--max-steps", max_steps]
    if kwargs:
        argv += ["--env-kwargs", *kwargs]
    err, sink = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(sink):
        try:
            rc = evaluate.main(argv)
        except SystemExit as e:  # argparse's own refusals (a non-integer --episodes)
            rc = e.code
    text = err.getvalue()
    assert "Traceback" not in text, text
    if rc == 0:
        made = {p.name for p in out.iterdir()}
        assert {"config.json", "episodes.jsonl", "episodes.csv", "summary.csv", "summary.json"} <= made
        return
    assert rc == 2, text
    lines = [x for x in text.splitlines() if x.strip() and ": warning:" not in x]
    assert lines[-1].startswith("evaluate.py: error:"), text
    if not lines[0].startswith("usage:"):  # ours: exactly one line
        assert len(lines) == 1, text
    assert not out.exists(), sorted(p.name for p in out.iterdir())


def test_folders_from_before_markers_resume_but_are_never_overwritten(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["--env", ENV, "--episodes", "2", "--policies", "random", "--no-plots", "--no-progress"]
    assert _main(capsys, [*args, "--out", str(out)]).returncode == 0
    (out / MARKER).unlink()  # as evaluate.py wrote folders before this version
    r = _main(capsys, [*args, "--out", str(out), "--overwrite"])
    assert r.returncode == 2 and "--overwrite refused" in r.stderr and len(_rows(out)) == 2
    r = _main(capsys, ["--resume", str(out), "--no-progress"])  # its config.json says evaluate.py made it
    assert r.returncode == 0 and (out / MARKER).is_file() and "2 episodes in" in r.stdout


# --------------------------------------------------------------------------- issue 28: links, files, rows
def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in root.rglob("*") if p.is_file()}


FAST_EVAL = ["--env", ENV, "--episodes", "2", "--policies", "random", "--no-progress"]


def test_the_lock_file_never_follows_a_link(tmp_path, capsys):
    """Item 1: a folder holding only a linked .stressbot.lock counted as empty; the target got a pid."""
    target = tmp_path / "precious.txt"
    target.write_text("keep me")
    out = tmp_path / "out"
    out.mkdir()
    (out / ".stressbot.lock").symlink_to(target)
    for extra in ([], ["--overwrite"]):
        r = _main(capsys, [*FAST_EVAL, "--out", str(out), *extra])
        _one_line_error(r)
        assert "symbolic link" in r.stderr
    assert target.read_text() == "keep me"


@pytest.mark.parametrize("inside", ["trajectories/my_notes.txt", "trajectories/mydata/f.txt"])
def test_overwrite_keeps_a_users_file_inside_the_folder(inside, tmp_path, capsys):
    """Item 2: only top-level names were checked, then trajectories/ went whole (exit 0)."""
    out = tmp_path / "out"
    assert _main(capsys, [*FAST_EVAL, "--out", str(out), "--no-plots"]).returncode == 0
    (out / inside).parent.mkdir(parents=True, exist_ok=True)
    (out / inside).write_text("mine")
    before = _tree(out)
    r = _main(capsys, [*FAST_EVAL, "--out", str(out), "--overwrite"])
    _one_line_error(r)
    assert inside in r.stderr and "nothing was deleted" in r.stderr
    assert _tree(out) == before
    (out / inside).unlink()  # without the user's entries the overwrite goes through
    if (out / inside).parent.name == "mydata":
        (out / inside).parent.rmdir()
    assert _main(capsys, [*FAST_EVAL, "--out", str(out), "--overwrite", "--no-plots"]).returncode == 0


@pytest.mark.parametrize("linked", ["episodes.jsonl", "trajectories"])
def test_resume_never_writes_through_a_link(linked, tmp_path, capsys):
    """Item 3: --resume cut and appended to a linked episodes.jsonl and overwrote a linked folder's npz."""
    import shutil

    out = tmp_path / "out"
    args = ["--env", ENV, "--episodes", "4", "--policies", "random", "--no-progress", "--no-plots"]
    assert _main(capsys, [*args, "--out", str(out)]).returncode == 0
    lines = (out / "episodes.jsonl").read_text().splitlines(keepends=True)
    (out / "episodes.jsonl").write_text("".join(lines[:2]))  # as if interrupted after two episodes
    users = tmp_path / "users"
    if linked == "trajectories":
        shutil.copytree(out / "trajectories", users)
        shutil.rmtree(out / "trajectories")
    else:
        users.write_text('{"a user": "row"}\n{"torn')
        (out / linked).unlink()
    (out / linked).symlink_to(users)
    theirs = _tree(users) if users.is_dir() else users.read_bytes()
    r = _main(capsys, ["--resume", str(out), "--no-progress"])
    _one_line_error(r)
    assert "symbolic link" in r.stderr
    assert (_tree(users) if users.is_dir() else users.read_bytes()) == theirs


def test_resume_refuses_rows_of_another_sweep(tmp_path, capsys):
    """Item 4: a OneRobot episodes.jsonl in a TwoRobots folder gave a 'complete' TwoRobots summary."""
    one, two = tmp_path / "one", tmp_path / "two"
    base = ["--episodes", "3", "--policies", "random", "--no-progress", "--no-plots"]
    assert _main(capsys, ["--env", "StressBot-OneRobot-v0", *base, "--out", str(one)]).returncode == 0
    assert _main(capsys, ["--env", "StressBot-TwoRobots-v0", *base, "--out", str(two)]).returncode == 0
    (two / "episodes.jsonl").write_bytes((one / "episodes.jsonl").read_bytes())
    before = _tree(two)
    r = _main(capsys, ["--resume", str(two), "--no-progress"])
    _one_line_error(r)
    assert "does not belong here" in r.stderr and "StressBot-OneRobot-v0" in r.stderr
    assert _tree(two) == before


@pytest.mark.parametrize("episode", [99, -1, "0", True])
def test_resume_refuses_rows_outside_the_sweep(episode, tmp_path, capsys):
    """Item 4: rows for episodes 99 and -1 in a 6-episode sweep reported 8 episodes and 25 % success."""
    out = tmp_path / "out"
    args = ["--env", ENV, "--episodes", "6", "--policies", "random", "--no-progress", "--no-plots"]
    assert _main(capsys, [*args, "--out", str(out)]).returncode == 0
    rows = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    forged = {**rows[0], "episode": episode, "success": True}
    with open(out / "episodes.jsonl", "a") as f:
        f.write(json.dumps(forged) + "\n")
    r = _main(capsys, ["--resume", str(out), "--no-progress"])
    _one_line_error(r)
    assert "does not belong here" in r.stderr


def test_rows_name_their_sweep(tmp_path, capsys):
    out = tmp_path / "out"
    assert _main(capsys, [*FAST_EVAL, "--out", str(out), "--no-plots"]).returncode == 0
    rows = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    from stressbot_gym.evaluation.comparison import run_key

    config = json.loads((out / "config.json").read_text())
    assert {r["env_id"] for r in rows} == {ENV} and {r["run"] for r in rows} == {run_key(config)}


# --------------------------------------------------------------------------- --policy-options
@pytest.mark.parametrize(
    "items, match",
    [
        (["ncca:subgol=2"], "policy ncca has no option 'subgol' (did you mean 'subgoal'?)"),
        (
            ["ncca:preset=scal"],
            "policy ncca has no preset 'scal' (did you mean 'scale'?); its presets: scale",
        ),
        (["nc:d=1"], "--policy-options names 'nc', which is not among the policies (ncca, random)"),
        (["ncca"], "--policy-options must be given as POLICY:KEY=VALUE"),
        (["ncca:time_budget=.nan"], "the value must be numbers, strings"),
        (["ncca:solver=scipy"], "has no option 'solver'"),  # an option that takes code is no option here
        (["ncca:d=-1"], "evaluate.py: error:"),  # the policy's own check of the value
        (["random:u_low=[1, 2]"], "evaluate.py: error:"),
    ],
)
def test_bad_policy_options_are_one_line_and_exit_2(items, match, tmp_path, capsys):
    out = tmp_path / "out"
    args = ["--env", ENV, "--episodes", "1", "--policies", "ncca", "random", "--policy-options", *items]
    r = _main(capsys, [*args, "--out", str(out), "--no-progress"])
    _one_line_error(r)
    assert match in r.stderr, r.stderr
    assert not out.exists()


def test_policy_options_reach_the_policy_are_saved_and_label_the_rows(tmp_path, capsys):
    out = tmp_path / "out"
    args = ["--env", ENV, "--episodes", "2", "--policies", "random", "RANDOM", "--no-plots", "--no-progress"]
    args += ["--policy-options", "RANDOM:u_high=0.0", "--out", str(out)]
    r = _main(capsys, args)
    assert r.returncode == 0, r.stderr
    config = json.loads((out / "config.json").read_text())
    assert config["policy_options"] == {"random": {"u_high": 0.0}}  # by the resolved name
    # the options apply to every occurrence of the policy: its rows are labelled with them
    assert [p[1] for p in config["policies"]] == ["random[u_high=0.0]", "random[u_high=0.0]#2"]
    rows = _rows(out)
    assert len(rows) == 4 and all(float(row["travel"]) == 0.0 for row in rows)  # u in [0, 0]: no drive
    r = _main(capsys, ["--resume", str(out), "--policy-options", "random:u_high=1.0"])
    assert r.returncode == 2 and "drop --policy-options" in r.stderr
    (out / "episodes.jsonl").write_text((out / "episodes.jsonl").read_text().splitlines(keepends=True)[0])
    r = _main(capsys, ["--resume", str(out), "--no-progress"])  # the saved options, the same labels
    assert r.returncode == 0, r.stderr
    assert len(_rows(out)) == 4 and all(float(row["travel"]) == 0.0 for row in _rows(out))
