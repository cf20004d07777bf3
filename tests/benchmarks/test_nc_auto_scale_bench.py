"""benchmarks/nc_auto_scale.py: the table it prints from the recorded rows (docs/presets.md)."""

from __future__ import annotations

from pathlib import Path

from benchmarks import nc_auto_scale
from stressbot_gym.io import read_csv_rows

ROOT = Path(__file__).resolve().parents[2]


def test_table_counts_a_case_won_only_when_shorter_and_faster():
    rows = [
        {"n": 14, "case": 0, "scale": 0, "success": 1, "travel": 10.0, "time_s": 1.0},
        {"n": 14, "case": 0, "scale": 1, "success": 1, "travel": 9.0, "time_s": 2.0},  # shorter, slower
        {"n": 14, "case": 1, "scale": 0, "success": 1, "travel": 10.0, "time_s": 3.0},
        {"n": 14, "case": 1, "scale": 1, "success": 1, "travel": 8.0, "time_s": 2.0},  # both: won
        {"n": 30, "case": 0, "scale": 0, "success": 0, "travel": 5.0, "time_s": 1.0},  # failed: lost
        {"n": 30, "case": 0, "scale": 1, "success": 1, "travel": 50.0, "time_s": 9.0},
    ]
    lines = nc_auto_scale.table(rows)
    assert lines[2:] == [
        "| 14 | False | 2 / 2 | 10 | 2.00 | 0 / 2 |",
        "| 14 | True | 2 / 2 | 8 | 2.00 | 1 / 2 |",
        "| 30 | False | 0 / 1 | 5 | 1.00 | 0 / 1 |",
        "| 30 | True | 1 / 1 | 50 | 9.00 | 1 / 1 |",
    ]


def test_the_recorded_rows_give_the_threshold_of_the_solver():
    # SCALE_FROM_N is the smallest measured size from which scale won most cases at every size.
    from stressbot_gym.planning.nc import SCALE_FROM_N

    rows = read_csv_rows(ROOT / "docs" / "nc_auto_scale.csv")
    wins: dict[int, bool] = {}  # size -> scale won the majority of its cases
    for line in nc_auto_scale.table(rows)[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        if cells[1] == "True":
            won, cases = (int(x) for x in cells[5].split(" / "))
            wins[int(cells[0])] = 2 * won > cases
    sizes = sorted(wins)
    assert min(n for n in sizes if all(wins[m] for m in sizes if m >= n)) == SCALE_FROM_N
