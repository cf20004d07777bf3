"""benchmarks/robustness_mpc.py (the extended robustness sweep) on tiny case counts: its pieces and a run."""

from __future__ import annotations

import argparse
import csv
import math
from pathlib import Path

import pytest

from benchmarks import robustness_mpc as bench
from stressbot_gym.agents.registry import DEFAULT_MODEL


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_shipped_models_match_native_and_adapter_ids(tmp_path: Path) -> None:
    for name in (
        "ppo_StressBot-Random5-v0.zip",
        "maskable_ppo_StressBot-Random5-Discrete-v0.zip",
        "sac_StressBot-ObstaclesA-Box-v0.zip",
        "ppo_StressBot-Random5Easy-v0.zip",  # another scenario, whose name only starts alike
        "notes.zip",
    ):
        (tmp_path / name).write_bytes(b"")
    assert [p.name for p in bench.shipped_models("StressBot-Random5-v0", tmp_path)] == [
        "maskable_ppo_StressBot-Random5-Discrete-v0.zip",
        "ppo_StressBot-Random5-v0.zip",
    ]
    assert [p.name for p in bench.shipped_models("StressBot-ObstaclesA-v0", tmp_path)] == [
        "sac_StressBot-ObstaclesA-Box-v0.zip"
    ]
    assert bench.shipped_models("StressBot-ObstaclesB-v0", tmp_path) == []
    assert bench.shipped_models("StressBot-Random5-v0", tmp_path / "missing") == []


def test_model_option_and_policy_specs(tmp_path: Path) -> None:
    model = tmp_path / "ppo_StressBot-Random5-v0.zip"
    model.write_bytes(b"")
    assert bench.parse_model(f"Random5={model}") == ("StressBot-Random5-v0", model)
    assert bench.parse_model(f"StressBot-ObstaclesB-v0={model}")[0] == "StressBot-ObstaclesB-v0"
    for bad in (f"Paper6={model}", str(model), "Random5=", f"Random5={tmp_path / 'none.zip'}"):
        with pytest.raises(argparse.ArgumentTypeError, match="--model"):
            bench.parse_model(bad)
    empty = tmp_path / "empty"
    empty.mkdir()
    specs = bench.policy_specs(["mpc", "models"], [("StressBot-ObstaclesA-v0", model)], empty)
    assert specs["StressBot-Random5-v0"] == [("mpc", "mpc")]  # nothing applies: only the scripted ones
    assert specs["StressBot-ObstaclesA-v0"] == [("mpc", "mpc"), (model.stem, str(model))]
    # Shipped models are found in the models folder; without "models" none is run.
    assert bench.policy_specs(["models"], (), tmp_path)["StressBot-Random5-v0"] == [(model.stem, str(model))]
    assert bench.policy_specs(["ncca"], (), tmp_path)["StressBot-Random5-v0"] == [("ncca", "ncca")]


def test_priority_runs_the_targets_first() -> None:
    r5, a, b = bench.SCENARIOS
    assert bench.priority(r5, "mpc", 0.05) == bench.priority(a, "mpc", 0.25) == 0
    assert bench.priority(b, "mpc", 0.05) == 2
    assert bench.priority(r5, "ncca", 0.0) == bench.priority(r5, "mpc", 0.0) == 1
    assert bench.priority(r5, "ppo_StressBot-Random5-v0", 0.25) == 3
    assert bench.priority(a, "nc", 1.0) == bench.priority(r5, "ncca", 0.05) == 4


def test_tiny_run_orders_summarises_and_resumes(tmp_path: Path) -> None:
    # One Random5 case at levels 0 and 0.05: mpc and NC-CA (NC-CA's noisy episode runs out of its 2 s).
    argv = ["--cases", "1,0,0", "--levels", "0", "0.05", "--policies", "mpc,ncca", "--time-budget", "2"]
    assert bench.main([*argv, "--out", str(tmp_path)]) == 0
    rows = _rows(tmp_path / "episodes.csv")
    assert [(r["policy"], float(r["level"])) for r in rows] == [
        ("mpc", 0.05),  # the target cell first
        ("mpc", 0.0),
        ("ncca", 0.0),
        ("ncca", 0.05),
    ]
    by = {(r["policy"], float(r["level"])): r for r in rows}
    for policy in ("mpc", "ncca"):
        exact = by[(policy, 0.0)]
        assert exact["success"] == "1" and exact["collisions"] == "0" and exact["misfires"] == "0"
        assert float(exact["final_error"]) <= 0.1 and float(exact["travel"]) > 0
    noisy = by[("mpc", 0.05)]  # the 2 s budget is too short for success here: only the options are checked
    assert math.isclose(float(noisy["turn_noise"]), 0.0025) and math.isclose(
        float(noisy["pfsm_error_rate"]), 0.001
    )
    summary = {(r["sweep"], float(r["level"]), r["policy"]): r for r in _rows(tmp_path / "summary.csv")}
    assert float(summary[("Random5, combined", 0.0, "ncca")]["travel_vs_ncca"]) == 1.0
    ratio = float(by[("mpc", 0.0)]["travel"]) / float(by[("ncca", 0.0)]["travel"])
    mpc0 = float(summary[("Random5, combined", 0.0, "mpc")]["travel_vs_ncca"])
    assert math.isclose(mpc0, ratio, rel_tol=1e-3)
    assert (tmp_path / "robustness_mpc.png").read_bytes()[:4] == b"\x89PNG"
    # --resume runs nothing that is recorded; --time-limit 0 only summarises what has run.
    before = (tmp_path / "episodes.csv").read_text()
    assert bench.main([*argv, "--resume", "--no-plot", "--out", str(tmp_path)]) == 0
    more = ["--cases", "2,0,0", "--resume", "--time-limit", "0"]
    assert bench.main([*argv, *more, "--out", str(tmp_path)]) == 0
    assert (tmp_path / "episodes.csv").read_text() == before
    assert len(_rows(tmp_path / "summary.csv")) == 4


def test_a_model_that_does_not_fit_fails_its_episodes_not_the_sweep(tmp_path: Path) -> None:
    # The shipped TwoRobots model sees 2 robots: on Random5 it is refused, and the episode says why.
    argv = ["--cases", "1,0,0", "--levels", "0", "--policies", "models", "--models-dir", str(tmp_path)]
    argv += ["--model", f"Random5={DEFAULT_MODEL}", "--no-plot", "--out", str(tmp_path)]
    assert bench.main(argv) == 0
    (row,) = _rows(tmp_path / "episodes.csv")
    assert row["policy"] == DEFAULT_MODEL.stem and row["success"] == "0"
    assert row["end"].startswith("error")
