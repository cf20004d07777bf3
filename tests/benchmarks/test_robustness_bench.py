"""benchmarks/robustness.py and benchmarks/pfsm_scaling.py in quick mode: outputs, level 0, group columns."""

from __future__ import annotations

import csv
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from benchmarks import pfsm_scaling, robustness
from stressbot_gym.sim.uncertainty import Actuation


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    # One case, levels 0 and 1: open-loop NC and NC-CA (the tolerant variant costs another time-out).
    out = tmp_path_factory.mktemp("robustness")
    argv = ["--quick", "--cases", "1", "--policies", "nc,ncca", "--time-budget", "8"]
    assert robustness.main([*argv, "--out", str(out)]) == 0
    return out


def test_quick_run_writes_csv_and_png(quick_run: Path) -> None:
    episodes = _rows(quick_run / "episodes.csv")
    assert len(episodes) == 4  # 2 levels x 2 policies x 1 case
    assert set(episodes[0]) == set(robustness.EPISODE_FIELDS)
    assert {(e["policy"], float(e["level"])) for e in episodes} == {
        (p, lv) for p in ("nc", "ncca") for lv in (0.0, 1.0)
    }
    summary = _rows(quick_run / "summary.csv")
    assert len(summary) == 4
    png = (quick_run / "robustness.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


def test_level_zero_reaches_the_goals(quick_run: Path) -> None:
    rows = {(e["policy"], float(e["level"])): e for e in _rows(quick_run / "episodes.csv")}
    for policy in ("nc", "ncca"):
        e = rows[(policy, 0.0)]
        assert e["success"] == "1" and e["end"] == "goals", e
        assert float(e["final_error"]) <= 0.1 and e["timed_out"] == "0" and e["misfires"] == "0"
    noisy = rows[("nc", 1.0)]
    assert float(noisy["pfsm_error_rate"]) == 0.02 and float(noisy["turn_noise"]) == 0.05


def test_level_zero_is_the_exact_environment() -> None:
    # Same case, same policy: the env with every option at 0 must replay the exact env bit for bit.
    job = robustness.make_jobs(["ncca"], ["combined"], [0.0], 1, "abstract")[0]
    spec = robustness.SPECS["ncca"]
    finals = []
    for kwargs in (robustness.env_kwargs(job.act, spec.collision), {"collision": spec.collision}):
        env = gym.make(robustness.ENV_ID, **kwargs)
        obs, _ = env.reset(seed=job.case)
        policy = spec.build(env, job.case, 30.0, robustness.REPLAN_TOLERANCE)
        policy.reset(seed=job.case)
        for _ in range(15):
            action, _ = policy.predict(obs)
            obs, *_ = env.step(action)
        finals.append(np.array(env.unwrapped.positions))
    assert np.array_equal(finals[0], finals[1])


def test_resume_skips_finished_episodes(quick_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "r"
    out.mkdir()
    # Only the cheap open-loop episodes, copied from the quick run: --resume must not rerun them.
    src = [e for e in _rows(quick_run / "episodes.csv") if e["policy"] == "nc"]
    with open(out / "episodes.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(robustness.EPISODE_FIELDS))
        w.writeheader()
        w.writerows(src)
    before = (out / "episodes.csv").read_text()
    argv = ["--quick", "--cases", "1", "--policies", "nc", "--resume", "--no-plot", "--out", str(out)]
    assert robustness.main(argv) == 0
    assert (out / "episodes.csv").read_text() == before
    assert len(_rows(out / "summary.csv")) == 2
    # An episode recorded with other sources is rerun (appended), not mixed into the table.
    src[0]["code"] = "0123456789"
    with open(out / "episodes.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(robustness.EPISODE_FIELDS))
        w.writeheader()
        w.writerows(src)
    assert robustness.main(argv) == 0
    rows = _rows(out / "episodes.csv")
    assert len(rows) == 3 and rows[-1]["code"] == robustness.code_version()
    assert (rows[-1]["level"], rows[-1]["final_error"]) == (src[0]["level"], src[0]["final_error"])


def test_actuation_of_sweeps() -> None:
    assert robustness.actuation("combined", 0.5) == robustness.BASE.scaled(0.5)
    assert robustness.actuation("turn", 2.0) == Actuation(turn_noise=0.1)
    assert robustness.actuation("misfire", 0.0).exact
    with pytest.raises(ValueError, match="unknown sweep"):
        robustness.actuation("wind", 1.0)
    # Level 0 is shared by every sweep: one episode per policy and case, not one per sweep.
    jobs = robustness.make_jobs(["nc"], ["combined", "turn"], [0.0, 1.0], 2, "abstract")
    assert len(jobs) == 2 * (1 + 2)


def test_scaling_quick_fills_group_columns(tmp_path: Path) -> None:
    assert pfsm_scaling.main(["--quick", "--out", str(tmp_path)]) == 0
    rows = _rows(tmp_path / "scaling.csv")
    assert [(r["scheme"], int(r["n"])) for r in rows] == [
        (s, n) for n in pfsm_scaling.QUICK_NS for s in ("group", "individual")
    ]
    for r in rows:
        assert r["plan"] == "solved" and float(r["r"]) == pfsm_scaling.R
        for key in pfsm_scaling.PLAN_KEYS:
            assert r[key] != "", (r["scheme"], r["n"], key)
        assert float(r["goal_err"]) <= pfsm_scaling.GOAL_TOL
    group = [r for r in rows if r["scheme"] == "group"]
    # Table I: m = ceil(log2(n + 2)) module designs; NC's default plan has 8 n steps.
    assert [int(r["designs"]) for r in group] == [3, 4]
    assert [int(r["selections"]) for r in group] == [8 * n for n in pfsm_scaling.QUICK_NS]
    assert (tmp_path / "plan_n6.npz").exists() and (tmp_path / "summary.csv").exists()
    # The saved plans are reusable: --plans gives the same plan columns without solving.
    again = tmp_path / "again"
    assert pfsm_scaling.main(["--quick", "--plans", str(tmp_path), "--out", str(again)]) == 0
    for a, b in zip(rows, _rows(again / "scaling.csv"), strict=True):
        assert all(a[k] == b[k] for k in pfsm_scaling.PLAN_KEYS)
