"""evaluate.py: every policy kind on 2 episodes -> table, CSV, JSON, plots; honest counting; bad input."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import evaluate  # noqa: E402
from agents import registry  # noqa: E402
from agents.base import Policy  # noqa: E402
from agents.sb3_policy import save_model  # noqa: E402

ENV = "StressBot-OneRobot-v0"
SCRIPTED = [name for name in registry.SCRIPTED if registry.available(name)]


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
    assert set(evaluate.SUMMARY_FIELDS) <= set(summary[0])
    data = json.loads((out / "summary.json").read_text())
    assert [s["policy"] for s in data["summary"]] == labels and data["config"]["episodes"] == 2
    rows = _rows(out)
    assert len(rows) == 2 * len(labels)
    assert len((out / "episodes.jsonl").read_text().splitlines()) == len(rows)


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


def test_resume_runs_only_the_missing_episodes(model_file, tmp_path, capsys):
    out = tmp_path / "run"
    args = ["--env", ENV, "--episodes", "3", "--policies", str(model_file), "--no-plots", "--no-progress"]
    assert _main(capsys, [*args, "--out", str(out)]).returncode == 0
    lines = (out / "episodes.jsonl").read_text().splitlines()
    # as after a Ctrl-C during episode 2, with a torn last line
    (out / "episodes.jsonl").write_text("\n".join(lines[:2]) + '\n{"policy": "tiny_p')
    r = _main(capsys, ["--resume", str(out), "--no-progress"])
    assert r.returncode == 0, r.stderr
    assert "dropped 1 unreadable line" in r.stdout
    rows = _rows(out)
    assert [int(x["episode"]) for x in rows] == [0, 1, 2]
    assert r.stdout.count("episodes in") == 1 and "3 episodes in" in r.stdout


# --------------------------------------------------------------------------- honest counting
class _Idle(Policy):
    """Turns everyone in place forever: never succeeds, always hits the step limit."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return (0, np.array([0.1])), state


class _GivesUp(_Idle):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        self.info["timed_out"] = True
        self.info["planning_time"] = 0.25
        return super().predict(observation, state, episode_start, deterministic)


class _Crashes(_Idle):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        raise RuntimeError("solver exploded")


def test_time_outs_and_failures_are_counted_from_the_env():
    env = gym.make(ENV)
    row, _ = evaluate.run_episode(_Idle(env), env, seed=0)
    assert not row["success"] and row["truncated"] and row["timed_out"] and not row["policy_timed_out"]
    assert row["steps"] == env.spec.max_episode_steps
    row, _ = evaluate.run_episode(_GivesUp(env), env, seed=0)
    assert row["policy_timed_out"] and row["timed_out"] and row["planning_time_s"] == 0.25
    row, _ = evaluate.run_episode(_Crashes(env), env, seed=0)
    assert not row["success"] and "solver exploded" in row["error"] and row["steps"] == 0


def test_success_needs_terminated_and_is_success():
    class Oracle(Policy):
        """Drives straight at the goal: turn (G1) until facing it, then drive (G2)."""

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            u = self.env.unwrapped
            d = u.goals[0] - u.positions[0]
            err = (np.arctan2(d[1], d[0]) - u.headings[0]) % (2 * np.pi)
            if err > 1e-9 and abs(err - 2 * np.pi) > 1e-9:
                return (0, np.array([err * u.scenario.turning_radius[0]])), state
            return (1, np.array([min(np.hypot(*d), u.scenario.u_max)])), state

    env = gym.make(ENV)
    row, traj = evaluate.run_episode(Oracle(env), env, seed=0, record=True)
    assert row["success"] and row["terminated"] and not row["timed_out"] and row["collisions"] == 0
    assert traj["positions"].shape == (row["steps"] + 1, 1, 2)
    s = evaluate.summarize([{"policy": "o", "episode": 0, **row}], ["o"])[0]
    assert s["success_rate"] == 1.0 and s["travel_mean"] == pytest.approx(row["travel"])


def test_summary_of_known_rows():
    common = {"policy": "p", "policy_time_s": 0.5, "planning_time_s": 0.1, "error": ""}
    rows = [
        {**common, "episode": i, "success": i < 3, "travel": float(i), "steps": 10 * i, "collisions": i % 2,
         "timed_out": i == 3}
        for i in range(4)
    ]  # fmt: skip
    s = evaluate.summarize(rows, ["p"])[0]
    assert s["success_rate"] == 0.75 and s["travel_mean"] == 1.5 and s["travel_median"] == 1.5
    assert s["travel_success_mean"] == 1.0 and s["steps_mean"] == 15 and s["timeouts"] == 1
    assert s["collisions_mean"] == 0.5 and s["collision_episode_rate"] == 0.5
    assert "75.0%" in evaluate.format_table([s])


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


def test_existing_output_folder_is_refused_and_untouched(tmp_path, model_file, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    args = ["--env", ENV, "--episodes", "1", "--policies", str(model_file), "--no-plots", "--no-progress"]
    r = _main(capsys, [*args, "--out", str(out)])
    assert r.returncode == 2 and "already exists" in r.stderr
    r = _main(capsys, [*args, "--out", str(out), "--overwrite"])
    assert r.returncode == 2 and "not an evaluate.py folder" in r.stderr
    assert (out / "keep.txt").read_text() == "mine"
    r = _main(capsys, ["--resume", str(out)])
    assert r.returncode == 2 and "cannot resume" in r.stderr


def test_shipped_default_model_on_the_default_rung(tmp_path, capsys):
    out = tmp_path / "d"
    r = _main(capsys, ["--episodes", "2", "--policies", "default-model", "--out", str(out), "--no-progress"])
    assert r.returncode == 0, r.stderr
    assert (out / f"trajectory_{registry.DEFAULT_MODEL.stem}.png").is_file()
    assert json.loads((out / "config.json").read_text())["env_id"] == evaluate.DEFAULT_ENV


def test_defaults_resolve():
    assert evaluate.DEFAULT_ENV in gym.registry and evaluate.DEFAULT_EPISODES == 100
    for spec in evaluate.DEFAULT_POLICIES:
        assert registry.resolve(spec)


@pytest.mark.parametrize("name", list(registry.SCRIPTED))
def test_scripted_policy_is_available(name):
    if not registry.available(name):
        pytest.skip(f"{registry.SCRIPTED[name][0]} is not in the tree yet")
    env = gym.make(ENV)
    policy = registry.make_policy(name, env, seed=0)
    obs, _ = env.reset(seed=0)
    policy.reset(seed=0)
    action, _ = policy.predict(obs)
    env.unwrapped.check_action(action)
