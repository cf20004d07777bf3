"""Summaries of evaluation rows: means, medians, 95 % intervals, the printed table, CSV / JSONL helpers.

Intervals are the honest ones for small samples: Wilson's score interval for success rates (right at
0 % and 100 %, unlike the normal approximation) and a seeded percentile bootstrap for means, so the
same rows always give the same interval. Across training seeds (a handful of runs, :func:`across_seeds`):
the mean with Student's t interval, and the interquartile mean (IQM) with a stratified-bootstrap
percentile interval, the aggregate Agarwal et al. (2021, "Deep RL at the edge of the statistical
precipice") recommend and ``rliable`` computes (here numpy only and seeded). The CSV writer and the
row loader go through :mod:`stressbot_gym.io` (atomic writes; torn / duplicate JSONL lines dropped).
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Callable, Hashable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stressbot_gym.io import atomic_write_bytes, read_jsonl

Z95 = 1.959963984540054
"""The two-sided 95 % quantile of the standard normal."""
BOOTSTRAP_SAMPLES = 2000
BOOTSTRAP_SEED = 0


def mean(values: Sequence[float]) -> float:
    """The mean, NaN for no values."""
    return float(np.mean(values)) if len(values) else float("nan")


def median(values: Sequence[float]) -> float:
    """The median, NaN for no values."""
    return float(np.median(values)) if len(values) else float("nan")


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson's score interval of a success rate ``successes / n`` (NaNs for ``n == 0``)."""
    if n <= 0:
        return float("nan"), float("nan")
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    lo = 0.0 if successes <= 0 else max(0.0, centre - half)  # exact at the ends (rounding aside)
    hi = 1.0 if successes >= n else min(1.0, centre + half)
    return lo, hi


def bootstrap_interval(
    values: Sequence[float],
    level: float = 0.95,
    samples: int = BOOTSTRAP_SAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float]:
    """A percentile-bootstrap interval of the mean, seeded (same values, same interval)."""
    x = np.asarray(values, dtype=float)
    if x.size == 0:
        return float("nan"), float("nan")
    if x.size == 1:
        return float(x[0]), float(x[0])
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, size=(samples, x.size))].mean(axis=1)
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def t_interval(values: Sequence[float], level: float = 0.95) -> tuple[float, float]:
    """Student's t interval of the mean (NaNs for fewer than 2 values: no spread to go on)."""
    from scipy.stats import t

    x = np.asarray(values, dtype=float)
    if x.size < 2:
        return float("nan"), float("nan")
    half = float(t.ppf((1 + level) / 2, x.size - 1)) * float(x.std(ddof=1)) / math.sqrt(x.size)
    m = float(x.mean())
    return m - half, m + half


def t_mean_half_width(values: Sequence[float], level: float = 0.95) -> tuple[float, float]:
    """``(mean, half-width)`` of :func:`t_interval` (over training seeds, say); half-width NaN for
    fewer than two values."""
    lo, hi = t_interval(values, level)
    return mean(values), (hi - lo) / 2


def iqm(scores: Any) -> float:
    """The interquartile mean of every value of ``scores`` (runs, or runs x tasks): the mean of the
    middle 50 %, cutting ``floor(n / 4)`` values at each end (as ``scipy.stats.trim_mean(x, 0.25,
    axis=None)`` and rliable's ``aggregate_iqm``); NaN for no values."""
    x = np.sort(np.asarray(scores, dtype=float), axis=None)
    if x.size == 0:
        return float("nan")
    cut = int(0.25 * x.size)
    return float(x[cut : x.size - cut].mean())


def stratified_bootstrap_interval(
    scores: Any,
    statistic: Callable[[Any], float] = iqm,
    level: float = 0.95,
    samples: int = BOOTSTRAP_SAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float]:
    """A percentile interval of ``statistic`` under the stratified bootstrap, seeded.

    ``scores`` is ``(runs,)`` or ``(runs, tasks)``: each resample draws runs with replacement within
    every task (column) independently, rliable's ``StratifiedBootstrap``, so every task keeps its
    weight. One run gives its own value (no spread to resample).
    """
    x = np.asarray(scores, dtype=float)
    x = x[:, None] if x.ndim == 1 else x
    if x.ndim != 2:
        raise ValueError(f"scores must be (runs,) or (runs, tasks), got shape {x.shape}")
    if x.size == 0:
        return float("nan"), float("nan")
    if x.shape[0] == 1:
        v = statistic(x)
        return v, v
    rng = np.random.default_rng(seed)
    runs, tasks = x.shape
    idx = rng.integers(0, runs, size=(samples, runs, tasks))
    stats = np.array([statistic(np.take_along_axis(x, i, axis=0)) for i in idx])
    lo, hi = np.quantile(stats, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def across_seeds(values: Sequence[float], level: float = 0.95) -> dict[str, float]:
    """One metric over training seeds: ``n``, ``mean`` with its t interval, ``iqm`` with its
    stratified-bootstrap interval, ``min``, ``max`` (keys ``mean_ci_low`` ... ``iqm_ci_high``)."""
    x = np.asarray(values, dtype=float)
    t_lo, t_hi = t_interval(x, level)
    i_lo, i_hi = stratified_bootstrap_interval(x, iqm, level)
    nan = float("nan")
    return {
        "n": int(x.size),
        "mean": float(x.mean()) if x.size else nan,
        "mean_ci_low": t_lo,
        "mean_ci_high": t_hi,
        "iqm": iqm(x),
        "iqm_ci_low": i_lo,
        "iqm_ci_high": i_hi,
        "min": float(x.min()) if x.size else nan,
        "max": float(x.max()) if x.size else nan,
    }


def format_across(what: str, stats: dict[str, Any], percent: bool) -> str:
    """One line of :func:`across_seeds` statistics: ``what: mean m 95% t-CI [..]; IQM q 95% ... CI [..]``."""
    fmt = "{:.1%}" if percent else "{:.2f}"

    def ci(lo: float, hi: float) -> str:
        return "-" if math.isnan(lo) else f"[{fmt.format(lo)}, {fmt.format(hi)}]"

    t_ci, iqm_ci = (
        ci(stats["mean_ci_low"], stats["mean_ci_high"]),
        ci(stats["iqm_ci_low"], stats["iqm_ci_high"]),
    )
    return (
        f"{what}: mean {fmt.format(stats['mean'])} 95% t-CI {t_ci}; "
        f"IQM {fmt.format(stats['iqm'])} 95% stratified-bootstrap CI {iqm_ci}"
    )


SUMMARY_FIELDS = (
    "policy",
    "episodes",
    "success_rate",
    "success_ci_low",
    "success_ci_high",
    "travel_mean",
    "travel_ci_low",
    "travel_ci_high",
    "travel_median",
    "travel_success_mean",
    "travel_success_median",
    "steps_mean",
    "steps_median",
    "collisions_mean",
    "collision_episode_rate",
    "timeouts",
    "timeout_rate",
    "policy_time_mean_s",
    "planning_time_mean_s",
    "errors",
)


def summarize(rows: Sequence[dict[str, Any]], labels: Sequence[str]) -> list[dict[str, Any]]:
    """One summary dict per policy (in ``labels`` order) over its finished episodes."""
    out = []
    for label in labels:
        rs = [r for r in rows if r["policy"] == label]
        ok = [r for r in rs if r["success"]]
        n = len(rs)
        travel = [float(r["travel"]) for r in rs]
        s_lo, s_hi = wilson_interval(len(ok), n)
        t_lo, t_hi = bootstrap_interval(travel)
        out.append(
            {
                "policy": label,
                "episodes": n,
                "success_rate": len(ok) / n if n else float("nan"),
                "success_ci_low": s_lo,
                "success_ci_high": s_hi,
                "travel_mean": mean(travel),
                "travel_ci_low": t_lo,
                "travel_ci_high": t_hi,
                "travel_median": median(travel),
                "travel_success_mean": mean([r["travel"] for r in ok]),
                "travel_success_median": median([r["travel"] for r in ok]),
                "steps_mean": mean([r["steps"] for r in rs]),
                "steps_median": median([r["steps"] for r in rs]),
                "collisions_mean": mean([r["collisions"] for r in rs]),
                "collision_episode_rate": sum(r["collisions"] > 0 for r in rs) / n if n else float("nan"),
                "timeouts": sum(bool(r["timed_out"]) for r in rs),
                "timeout_rate": sum(bool(r["timed_out"]) for r in rs) / n if n else float("nan"),
                "policy_time_mean_s": mean([r["policy_time_s"] for r in rs]),
                "planning_time_mean_s": mean([r["planning_time_s"] for r in rs]),
                "errors": sum(bool(r["error"]) for r in rs),
            }
        )
    return out


def format_table(summary: Sequence[dict[str, Any]]) -> str:
    """The summary as a fixed-width text table (what ``evaluate.py`` prints)."""
    cols = [
        ("policy", "policy", "{}"),
        ("episodes", "eps", "{:d}"),
        ("success_rate", "success", "{:.1%}"),
        ("success_ci", "success 95% CI", "{}"),
        ("travel_mean", "travel mean", "{:.2f}"),
        ("travel_median", "travel med", "{:.2f}"),
        ("steps_mean", "steps", "{:.1f}"),
        ("collisions_mean", "collisions", "{:.2f}"),
        ("timeouts", "time-outs", "{:d}"),
        ("policy_time_mean_s", "time/ep [s]", "{:.4f}"),
        ("errors", "errors", "{:d}"),
    ]

    def cell(key: str, fmt: str, s: dict[str, Any]) -> str:
        if key == "success_ci":
            lo, hi = s["success_ci_low"], s["success_ci_high"]
            return "-" if math.isnan(lo) else f"{lo:.0%}-{hi:.0%}"
        v = s[key]
        if isinstance(v, float) and math.isnan(v):
            return "-"
        return fmt.format(v)

    body = [[cell(key, fmt, s) for key, _, fmt in cols] for s in summary]
    head = [title for _, title, _ in cols]
    widths = [max(len(h), *(len(r[k]) for r in body)) if body else len(h) for k, h in enumerate(head)]

    def line(cells: Sequence[str]) -> str:
        return "  ".join(
            c.ljust(w) if k == 0 else c.rjust(w) for k, (c, w) in enumerate(zip(cells, widths, strict=True))
        )

    return "\n".join([line(head), "  ".join("-" * w for w in widths), *(line(r) for r in body)])


def write_csv(path: str | Path, rows: Sequence[dict[str, Any]], fields: Sequence[str]) -> None:
    """``rows`` as a CSV table with columns ``fields`` (extra keys ignored), written atomically."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(fields), extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow(r)
    atomic_write_bytes(path, buf.getvalue().encode())


def episode_key(row: dict[str, Any]) -> Hashable:
    """The identity of an evaluation row: ``(policy, episode)``."""
    return (str(row["policy"]), int(row["episode"]))


def load_rows(
    path: str | Path, key: Callable[[dict[str, Any]], Hashable] = episode_key
) -> tuple[list[dict[str, Any]], int]:
    """The rows of a JSONL log, first row per ``key`` kept; returns ``(rows, dropped lines)``.

    Dropped are torn lines (an interrupted write) and duplicates (two runs that once shared a folder).
    """
    return read_jsonl(path, key=key)
