"""Summary statistics: known rows, Wilson and bootstrap intervals, duplicate-safe loading."""

from __future__ import annotations

import json

import numpy as np
import pytest

from stressbot_gym.evaluation.stats import (
    bootstrap_interval,
    format_table,
    load_rows,
    summarize,
    wilson_interval,
    write_csv,
)


def test_summary_of_known_rows():
    common = {"policy": "p", "policy_time_s": 0.5, "planning_time_s": 0.1, "error": ""}
    rows = [
        {**common, "episode": i, "success": i < 3, "travel": float(i), "steps": 10 * i, "collisions": i % 2,
         "timed_out": i == 3}
        for i in range(4)
    ]  # fmt: skip
    s = summarize(rows, ["p"])[0]
    assert s["success_rate"] == 0.75 and s["travel_mean"] == 1.5 and s["travel_median"] == 1.5
    assert s["travel_success_mean"] == 1.0 and s["steps_mean"] == 15 and s["timeouts"] == 1
    assert s["collisions_mean"] == 0.5 and s["collision_episode_rate"] == 0.5
    assert s["success_ci_low"] < 0.75 < s["success_ci_high"]
    assert s["travel_ci_low"] <= 1.5 <= s["travel_ci_high"]
    table = format_table([s])
    assert "75.0%" in table and "success 95% CI" in table


def test_wilson_interval_known_values():
    # Wilson (1927) score interval, z = 1.96: 0/10 -> [0, 0.2775], 5/10 -> [0.2366, 0.7634].
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    lo, hi = wilson_interval(5, 10)
    assert (lo, hi) == (pytest.approx(0.2366, abs=1e-4), pytest.approx(0.7634, abs=1e-4))
    assert wilson_interval(10, 10)[1] == 1.0
    assert all(np.isnan(wilson_interval(0, 0)))


def test_bootstrap_is_seeded_and_covers_the_mean():
    x = np.random.default_rng(1).normal(3.0, 1.0, size=200)
    a, b = bootstrap_interval(x), bootstrap_interval(x)
    assert a == b and a[0] < x.mean() < a[1]
    assert a[1] - a[0] == pytest.approx(2 * 1.96 / np.sqrt(200), rel=0.25)
    assert bootstrap_interval([2.0]) == (2.0, 2.0) and all(np.isnan(bootstrap_interval([])))


def test_load_rows_drops_torn_and_duplicate_lines(tmp_path):
    path = tmp_path / "episodes.jsonl"
    rows = [{"policy": "a", "episode": i} for i in range(3)]
    text = "".join(json.dumps(r) + "\n" for r in rows)
    path.write_text(text + json.dumps(rows[1]) + "\n" + '{"policy": "a", "epi')
    got, dropped = load_rows(path)
    assert got == rows and dropped == 2


def test_write_csv_ignores_extra_keys(tmp_path):
    write_csv(tmp_path / "x.csv", [{"a": 1, "b": 2, "c": 3}], ["a", "b"])
    assert (tmp_path / "x.csv").read_text() == "a,b\n1,2\n"


# --------------------------------------------------------------------------- across seeds
def test_iqm_is_the_quarter_trimmed_mean():
    from scipy.stats import trim_mean

    from stressbot_gym.evaluation.stats import iqm

    rng = np.random.default_rng(0)
    for n in (1, 3, 4, 7, 10, 33):
        x = rng.normal(size=n)
        assert iqm(x) == pytest.approx(trim_mean(x, 0.25, axis=None), abs=1e-12)
    assert iqm([0.0, 1.0, 2.0, 100.0]) == 1.5  # the outlier and the lowest value are cut
    grid = rng.normal(size=(5, 3))  # runs x tasks: the IQM of all values
    assert iqm(grid) == iqm(grid.ravel())


def test_t_interval_of_known_values():
    from stressbot_gym.evaluation.stats import t_interval

    lo, hi = t_interval([0.0, 1.0])  # mean 0.5, sd 1/sqrt(2), t(0.975, 1) = 12.7062
    assert lo == pytest.approx(0.5 - 6.35310235, rel=1e-6) and hi == pytest.approx(0.5 + 6.35310235, rel=1e-6)
    assert np.isnan(t_interval([0.3])).all()


def test_stratified_bootstrap_is_seeded_and_resamples_within_tasks():
    from stressbot_gym.evaluation.stats import iqm, stratified_bootstrap_interval

    rng = np.random.default_rng(1)
    scores = np.stack([rng.uniform(0, 1, 6), rng.uniform(10, 11, 6)], axis=1)  # 6 runs x 2 tasks
    a = stratified_bootstrap_interval(scores)
    assert a == stratified_bootstrap_interval(scores)  # same scores, same interval
    assert a[0] <= iqm(scores) <= a[1]
    # every resample keeps each task's runs in its own column: task 1's mean stays within its range
    lo, hi = stratified_bootstrap_interval(scores, statistic=lambda x: float(x[:, 1].mean()))
    assert 10 <= lo <= hi <= 11
    assert stratified_bootstrap_interval([0.7]) == (0.7, 0.7)


def test_across_seeds_reports_both_aggregates():
    from stressbot_gym.evaluation.stats import across_seeds

    s = across_seeds([0.2, 0.4, 0.6, 0.8, 1.0])
    assert s["n"] == 5 and s["mean"] == pytest.approx(0.6) and s["iqm"] == pytest.approx(0.6)
    assert s["mean_ci_low"] < 0.6 < s["mean_ci_high"] and s["iqm_ci_low"] <= 0.6 <= s["iqm_ci_high"]
    assert (s["min"], s["max"]) == (0.2, 1.0)
