"""train.py's bad input (issue 10, item 13): one line ``train.py: error: ...``, exit 2, nothing written.

Includes a hypothesis fuzz over command-line values: a clear error or success, never a traceback,
never a half-written folder.
"""

from __future__ import annotations

import os
import string
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import train
from stressbot_gym.training import runs

ENV = "StressBot-OneRobot-v0"


def _tree(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


def _one_line_error(capsys, argv: list[str], match: str = "") -> str:
    assert train.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("train.py: error: ") and "Traceback" not in err, err
    assert match in err, err
    return err


def _yaml(tmp_path: Path, body: str | bytes) -> str:
    conf = tmp_path / "conf.yml"
    conf.write_bytes(body if isinstance(body, bytes) else body.encode())
    return str(conf)


@pytest.mark.parametrize(
    "body, match",
    [
        ("default:\n  learning_rate: abc\n", "learning_rate must be a positive number"),
        ("default:\n  n_envs: abc\n", "n_envs must be an integer >= 1"),
        ("default:\n  n_timesteps: abc\n", "n_timesteps must be an integer >= 1"),
        ("default:\n  gamma: [1, 2]\n", "gamma"),
        ("default:\n  batch_size: 2020-01-01\n", "batch_size"),
        ("default:\n  policy_kwargs: {net_arch: [64], activation_fn: os.system}\n", "activation_fn"),
        (b"default:\n  gamma: 0.9 # \xff\xfe\n", "is not UTF-8"),
        ("default: [1, 2\n", "cannot parse"),
        ("- 1\n- 2\n", "must map env ids"),
        ("default:\n  !!python/object/apply:os.system ['true']: 1\n", "cannot parse"),
    ],
)
def test_bad_yaml_files(body, match, tmp_path, capsys):
    conf = _yaml(tmp_path, body)
    before = _tree(tmp_path)
    _one_line_error(capsys, ["--env", ENV, "--conf-file", conf, "--out", str(tmp_path / "run")], match)
    assert _tree(tmp_path) == before


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--hyperparams", "learning_rate:abc"], "learning_rate"),
        (["--hyperparams", "gamma:[1,2]"], "gamma"),
        (["--hyperparams", "n_steps:[1,"], "cannot parse"),
        (["--hyperparams", "n_epochs:1e400"], "n_epochs"),
        (["--device", "nonsense"], "--device 'nonsense'"),
        (["--device", "meta"], "not a training device"),
        (["--n-envs", "abc"], "argument --n-envs: invalid int value"),
        (["--n-envs", "0"], "--n-envs must be >= 1"),
        (["--seed", "-1"], "--seed must be in"),
        (["--vec-env", "threads"], "argument --vec-env"),
        (["--env-kwargs", "n_robots:1e400"], "--env-kwargs"),
        (["--env-kwargs", "seed_of:2020-01-01"], "--env-kwargs"),
        (["--conf-file", "."], "is a folder"),
        (["--eval-episodes", "-1"], "--eval-episodes must be >= 0"),
        (["--threads", "0"], "--threads must be >= 1"),
    ],
)
def test_bad_options(argv, match, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    safe = ["--env", ENV, "-n", "64", "--n-envs", "1", "--eval-episodes", "0"]  # tiny, should it ever run
    _one_line_error(capsys, [*safe, *argv, "--out", str(tmp_path / "run"), "--no-progress"], match)
    assert _tree(tmp_path) == set(), "nothing is written on bad input (no config.json, no tb/)"


def test_out_under_a_regular_file(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    _one_line_error(
        capsys, ["--env", ENV, "--out", str(tmp_path / "file" / "run")], "is a file, not a folder"
    )
    _one_line_error(capsys, ["--env", ENV, "--out", str(tmp_path / "file")], "is a file")
    assert _tree(tmp_path) == {"file"}


def test_out_without_write_permission(tmp_path, capsys, monkeypatch):
    locked = tmp_path / "locked"
    locked.mkdir()
    if os.geteuid() == 0:  # root writes anywhere: stand in for a read-only folder / file system
        real = os.access
        monkeypatch.setattr(os, "access", lambda p, mode: False if Path(p) == locked else real(p, mode))
    else:
        locked.chmod(0o500)
    try:
        _one_line_error(capsys, ["--env", ENV, "--out", str(locked / "run")], "not writable")
        _one_line_error(capsys, ["--env", ENV, "--out", str(locked)], "not writable")
    finally:
        locked.chmod(0o700)
    assert _tree(tmp_path) == {"locked"}


@pytest.mark.parametrize(
    "content, match",
    [
        ('{"algo": "ppo", "env_id": "StressBot-OneRobot-v0"', "not readable JSON"),
        ("[1, 2]", "expected a JSON dict"),
        ('{"algo": "ppo"}', "is incomplete"),
        (b"\xff\xfe", "not readable JSON"),
    ],
)
def test_resume_with_a_damaged_config(content, match, tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_bytes(content if isinstance(content, bytes) else content.encode())
    before = {p: p.read_bytes() for p in run.rglob("*")}
    _one_line_error(capsys, ["--resume", str(run)], match)
    assert {p: p.read_bytes() for p in run.rglob("*")} == before


# --------------------------------------------------------------------------- fuzz
TEXT = st.text(alphabet=string.printable + "é∞\x00", max_size=12)
NUMBER = st.one_of(st.integers(-(10**5), 10**5).map(str), st.floats(allow_nan=True).map(repr), TEXT)
HP_KEYS = ["learning_rate", "gamma", "n_steps", "batch_size", "n_epochs", "ent_coef", "clip_range", "policy"]
HP_KEYS += ["policy_kwargs", "normalize", "n_envs", "n_timesteps", "gae_lambda", "vf_coef", "target_kl"]
ENV_KEYS = ["n_robots", "goal_tolerance", "arena_size", "max_steps", "u_max", "collision_mode", "unknown"]


@st.composite
def argvs(draw: st.DrawFn) -> list[str]:
    argv = ["--env", ENV]
    for key in draw(st.lists(st.sampled_from(HP_KEYS), max_size=3, unique=True)):
        argv += ["--hyperparams", f"{key}:{draw(NUMBER)}"]
    for key in draw(st.lists(st.sampled_from(ENV_KEYS), max_size=2, unique=True)):
        argv += ["--env-kwargs", f"{key}:{draw(NUMBER)}"]
    for flag in draw(
        st.lists(st.sampled_from(["-n", "--n-envs", "--seed", "--device", "--n-bins"]), max_size=3)
    ):
        value = draw(st.one_of(st.integers(-3, 3).map(str), st.sampled_from(["cpu", "auto", "cuda:0"]), TEXT))
        argv += [flag, value]
    return argv


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(argv=argvs())
def test_fuzz_cli_values_clear_error_or_success(argv, tmp_path_factory, capsys):
    """Dry runs (everything checked, the model built, nothing written): exit 0, or 2 with one line."""
    root = tmp_path_factory.mktemp("fuzz")
    out = root / "run"
    # nargs="*" options swallow later flags; a value starting with "-" may read as a flag: both are bad input
    code = train.main([*argv, "--out", str(out), "--dry-run", "--no-progress"])
    err = capsys.readouterr().err
    assert code in (0, 2), err
    if code == 2:
        assert err.count("\n") == 1 and err.startswith("train.py: error: ") and "Traceback" not in err, err
    assert not out.exists() and _tree(root) == set(), "a dry run or bad input writes nothing"
    assert runs.latest_checkpoint(out) is None


def test_n_envs_beyond_the_kind_limit_is_refused(tmp_path, capsys):
    """100,000 dummy envs would be 100,000 env objects: refused in one line before anything is built."""
    out = tmp_path / "run"
    code = train.main(
        ["--env", ENV, "--n-envs", "100000", "--vec-env", "dummy", "--out", str(out), "--dry-run"]
    )
    err = capsys.readouterr().err
    assert code == 2 and "--n-envs must be <= 4,096 with --vec-env dummy" in err and not out.exists()
