"""benchmarks/scale.py on the smallest size: outputs, replay-verified rows, resuming."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from benchmarks import scale


def _rows(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_small_run_writes_csv_table_and_plot_and_resumes(tmp_path, capsys):
    out = tmp_path / "scale"
    argv = ["--n", "5", "--methods", "nc,nc-scale", "--cases", "1", "--out", str(out), "--no-progress"]
    assert scale.main(argv) == 0
    rows = _rows(out / "scale_runs.csv")
    assert [(r["n"], r["method"], r["case"]) for r in rows] == [("5", "nc", "0"), ("5", "nc-scale", "0")]
    for r in rows:
        assert r["success"] == "1" and r["nc_success"] == "1"
        assert float(r["travel_ratio"]) >= 1.0
        assert float(r["travel_ratio"]) == pytest.approx(float(r["travel"]) / float(r["lower_bound"]))
    table = _rows(out / "scale.csv")
    assert {t["method"] for t in table} == {"nc", "nc-scale"}
    assert all(float(t["median_travel_ratio"]) >= float(t["group_bound_ratio"]) - 1e-9 for t in table)
    assert (out / "scale.png").stat().st_size > 0 and "| n | method |" in (out / "scale.md").read_text()
    capsys.readouterr()
    assert scale.main(argv) == 0  # everything is there: nothing runs again
    assert "0 to run" in capsys.readouterr().out
    assert len(_rows(out / "scale_runs.csv")) == 2


def test_bad_sizes_and_methods_are_refused(tmp_path):
    with pytest.raises(SystemExit, match="sizes"):
        scale.main(["--n", "7", "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="methods"):
        scale.main(["--methods", "nc,magic", "--out", str(tmp_path)])


def test_variant_adds_an_nc_method_from_literals_only(tmp_path):
    out = tmp_path / "v"
    argv = ["--n", "5", "--methods", "nc-k5", "--variant", "nc-k5:steps_per_robot=5,adjoint=True"]
    assert scale.main([*argv, "--cases", "1", "--out", str(out), "--no-progress", "--no-plots"]) == 0
    (row,) = _rows(out / "scale_runs.csv")
    assert row["method"] == "nc-k5" and row["steps"] == "25" and row["success"] == "1"
    with pytest.raises(SystemExit, match="literal"):
        scale.main(["--variant", "bad:tol=__import__('os')", "--out", str(tmp_path)])
    _, boxed = scale.parse_variant("nc-box:clearance=1.2,clearance_box=(0.6, 9.0, 0.6, 9.0),tol=1e-6")
    assert boxed.options() == {"clearance": 1.2, "clearance_box": (0.6, 9.0, 0.6, 9.0), "tol": 1e-6}


def test_ncca_variant_changes_ncca_scale_options(tmp_path):
    from stressbot_gym.agents.ncca import NCCA_SCALE, NCCA_SUBGOAL

    SCALE_OPTIONS = NCCA_SCALE.changes()

    name, method = scale.parse_variant("ncca-c8:n_candidates=8", "ncca")
    assert name == "ncca-c8" and method.kind == "ncca"
    assert method.options() == {**SCALE_OPTIONS, "n_candidates": 8}
    out = tmp_path / "v"
    argv = ["--n", "5", "--methods", "ncca-c2", "--ncca-variant", "ncca-c2:n_candidates=2"]
    assert scale.main([*argv, "--cases", "1", "--out", str(out), "--no-progress", "--no-plots"]) == 0
    (row,) = _rows(out / "scale_runs.csv")
    assert row["method"] == "ncca-c2" and row["success"] == "1" and row["collisions"] == "0"
    with pytest.raises(SystemExit, match="unknown NCCAPolicy option"):
        scale.parse_variant("ncca-x:warp=9", "ncca")
    with pytest.raises(SystemExit, match=r"nc\.warp"):
        scale.parse_variant("ncca-x:nc.warp=9", "ncca")
    _, nested = scale.parse_variant("ncca-w:nc.clearance_weight=10.0,plan_clearance=None", "ncca")
    opts = nested.options()
    assert opts["plan_clearance"] is None
    assert opts["nc_options"] == {**SCALE_OPTIONS["nc_options"], "clearance_weight": 10.0}
    _, old = scale.parse_variant("ncca-c8:base='ncca-subgoal',n_candidates=8", "ncca")
    assert old.options() == {**NCCA_SUBGOAL.changes(), "n_candidates": 8}
    with pytest.raises(SystemExit, match="base must be"):
        scale.parse_variant("ncca-x:base='nc'", "ncca")
    with pytest.raises(SystemExit, match="literal"):
        scale.parse_variant("ncca-x:d=__import__('os')", "ncca")


def test_nc_clearance_benchmark_compares_the_first_plans(capsys):
    from benchmarks import nc_clearance

    argv = ["--n", "14", "--cases", "1", "--no-progress", "--nc", "max_iter=60", "--set", "lead_margin=0.5"]
    assert nc_clearance.main(argv) == 0
    out = capsys.readouterr().out
    assert "| 14 | off | 1/1 |" in out and "| 14 | on | 1/1 |" in out and "max_iter" in out
    assert "lead_margin" in out and "collision-free" in out
    with pytest.raises(SystemExit, match="KEY=<literal>"):
        nc_clearance.main(["--nc", "max_iter=__import__('os')"])
    with pytest.raises(SystemExit, match="KEY=<literal>"):
        nc_clearance.main(["--set", "lead_margin"])
    with pytest.raises(SystemExit, match="--nc and --subgoal"):
        nc_clearance.main(["--set", "subgoal=2"])
    with pytest.raises(SystemExit, match="sizes"):
        nc_clearance.main(["--n", "5"])
