"""The benchmark protocol (``evaluate.py --protocol``): fixed seeds, one normalized score, honest intervals.

What a paper cites as "the StressBot protocol, :data:`PROTOCOL`":

- **tasks and seeds**: the registered ids of :data:`TASKS`, task ``t`` played on the episodes
  ``reset(seed=SEED_BASE + k)``, ``k < TASKS[t]`` (:func:`protocol_seeds`). These seeds lie in
  ``[SEED_BASE, SEED_BASE + SEED_SPAN)`` = ``[90000, 100000)``, disjoint from every seed training uses:
  train.py's training envs (``TRAIN_SEED_BASE + 10_000 s + 100 r + k >= 100000`` for every seed ``s``),
  its periodic evaluation that picks ``best_model.zip`` (``EVAL_SEED_BASE + k``), the imitation demos
  and DAgger rounds (``DEMO_SEED_BASE + ...``), the examples' training envs (``TRAIN_SEED + k``) and the
  held-out evaluations of ``train.py --seeds`` / ``benchmarks/ladder.py`` / evaluate.py's default
  (``0 .. 89999``; ``--heldout-episodes`` stops below :data:`SEED_BASE`).
- **the per-episode metric** (:func:`episode_score`): 1 for a *collision-free success* (the episode
  ended with every robot on its goal, within the step limit, without an error and with zero
  collisions counted by the env over the whole episode), else 0. An episode that reaches the goals
  after a collision scores 0: colliding is failing.
- **the normalized score** of a task (:func:`normalize`): ``100 * (S - S_random) / (S_ncca - S_random)``
  with ``S`` the mean episode score over the task's protocol episodes and the references ``S_random``
  (the uniformly random policy) and ``S_ncca`` (NC-CA, the paper's planner) measured on the same seeds
  and stored in :data:`REFERENCES_PATH` (``evaluate.py --write-references`` measures them). 0 is
  random, 100 is NC-CA; above 100 beats NC-CA. A task whose references do not separate
  (``S_ncca <= S_random``) is *degenerate*: its normalized score is undefined, shown as ``-`` and left
  out of every aggregate (the tables say which tasks were left out); its raw score is still reported.
- **aggregation** (Agarwal et al. 2021, rliable's method): per policy, the interquartile mean (IQM) and
  the mean of the normalized scores over runs x tasks, with 95 % percentile intervals from the
  stratified bootstrap (:data:`BOOTSTRAP_SAMPLES` resamples, seeded :data:`BOOTSTRAP_SEED`): over
  training runs within each task when a policy has two or more (model files alike but for the training
  seed, :func:`stressbot_gym.evaluation.comparison.seed_groups`), else over the episodes within each task
  (one training run, or a scripted policy: the tables say "episodes"). The references are constants of
  the protocol; their own sampling error is not in the intervals.

A run is a folder (default ``results/protocol/<time>/``) of one evaluate.py folder per task
(``<task>/``: ``config.json``, ``episodes.jsonl`` appended as episodes end, ``summary.csv``) plus
``protocol.json`` (the settings), ``scores.json`` / ``scores.csv`` (per policy and task),
``aggregate.csv`` (per policy) and ``leaderboard.md`` (the table of ``docs/protocol.md``), rewritten
after every task. Running the same command again (or ``--resume DIR``) plays only the missing
episodes; a model file's rows are keyed by its content hash, so a retrained file is played anew.
A model file plays the task its metadata names; with ``--allow-env-mismatch`` also, marked ``transfer``,
every other task whose spaces it fits (a failing Live8Safe model runs for a minute per episode on the
3000-step paper scenarios, so the leaderboard leaves transfer out).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import math
import platform
import subprocess
import sys
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stressbot_gym.evaluation import comparison as ev
from stressbot_gym.evaluation.backends import BackendError, check_backend_arguments
from stressbot_gym.evaluation.runner import make_env
from stressbot_gym.evaluation.stats import (
    BOOTSTRAP_SAMPLES,
    BOOTSTRAP_SEED,
    iqm,
    summarize,
    write_csv,
)
from stressbot_gym.io import OutputDirError, atomic_write_bytes, read_json, write_json_atomic
from stressbot_gym.types import PolicySource
from stressbot_gym.usage import (
    UsageError,
    did_you_mean,
    folder_errors,
    one_line,
    report_usage_error,
    sigterm_as_interrupt,
)

PROTOCOL = "stressbot-protocol-v1"
"""The protocol's name and version: what a paper cites, and what every file of a run records."""
SEED_BASE = 90_000
"""Protocol episode ``k`` of every task is ``reset(seed=SEED_BASE + k)``."""
SEED_SPAN = 10_000
"""The protocol's seeds are ``SEED_BASE .. SEED_BASE + SEED_SPAN - 1`` (no task has more episodes)."""
TASKS: dict[str, int] = {
    "StressBot-OneRobot-v0": 200,
    "StressBot-TwoRobots-v0": 200,
    "StressBot-ThreeRobots-v0": 100,
    "StressBot-Random5Easy-v0": 20,
    "StressBot-ObstaclesEasy-v0": 8,
    "StressBot-Paper6-v0": 16,
    "StressBot-Random5-v0": 30,
    "StressBot-ObstaclesA-v0": 5,
    "StressBot-ObstaclesB-v0": 5,
}
"""Task id -> protocol episodes: the five ladder rungs and the paper's four scenarios, sized so that the
leaderboard (NC-CA, mpc, random and the shipped models) runs in about 40 minutes on the loaded 2-core
reference machine (NC-CA and mpc plan for seconds to a minute per episode on the 5- and 6-robot tasks
there; docs/protocol.md has the measured times)."""
REFERENCE_POLICIES = ("random", "ncca")
"""The policies whose scores are 0 and 100."""
REFERENCES_PATH = Path(__file__).with_name("protocol_references.json")
"""The measured references (package data; ``evaluate.py --write-references`` writes it)."""
DEFAULT_OUT = Path("results") / "protocol"
SCRIPTED_DEFAULTS = ("ncca", "mpc", "random")
"""The default policies, before every shipped model."""
SCORE_FIELDS = (
    "policy", "task", "fit", "runs", "episodes", "planned", "cf_success", "score", "score_ci_low",
    "score_ci_high", "interval_over", "success_rate", "collision_episode_rate", "collisions_mean", "time_s",
)  # fmt: skip
AGGREGATE_FIELDS = (
    "policy", "runs", "tasks", "iqm", "iqm_ci_low", "iqm_ci_high", "mean", "mean_ci_low", "mean_ci_high",
    "interval_over", "task_ids", "left_out",
)  # fmt: skip
NOT_WITH_PROTOCOL = (
    ("seed", "--seed (the protocol fixes the seeds)"),
    ("env_kwargs", "--env-kwargs (the protocol plays the registered tasks as registered)"),
    ("max_steps", "--max-steps (the protocol keeps each task's step limit)"),
    ("policy_options", "--policy-options (the protocol plays policies with their defaults)"),
    ("video", "--video"),
    ("overwrite", "--overwrite (choose a new --out)"),
)


class DegenerateTaskError(ValueError):
    """A task whose references do not separate (NC-CA's score is not above random's)."""


# --------------------------------------------------------------------------- seeds and the metric
def protocol_seeds(task: str, episodes: int | None = None) -> range:
    """The reset seeds of ``task``'s protocol episodes (the first ``episodes`` of them, if given)."""
    if task not in TASKS:
        raise ValueError(
            f"{task!r} is not a protocol task{did_you_mean(task, TASKS)}; tasks: {', '.join(TASKS)}"
        )
    n = TASKS[task] if episodes is None else min(int(episodes), TASKS[task])
    return range(SEED_BASE, SEED_BASE + n)


def episode_score(row: dict[str, Any]) -> float:
    """1.0 for a collision-free success (``success`` and no collision all episode), else 0.0."""
    return 1.0 if bool(row["success"]) and int(row["collisions"]) == 0 and not row.get("error") else 0.0


def episode_scores(rows: Sequence[dict[str, Any]], label: str, episodes: int) -> np.ndarray:
    """The episode scores of ``label``'s episodes ``0 .. episodes - 1`` found in ``rows``, in order."""
    mine = sorted(
        (r for r in rows if r["policy"] == label and r["episode"] < episodes), key=lambda r: r["episode"]
    )
    return np.array([episode_score(r) for r in mine], dtype=float)


def is_degenerate(random_score: float, ncca_score: float) -> bool:
    """Whether the references fail to separate a task (``S_ncca <= S_random``)."""
    return not ncca_score > random_score


def normalize(raw: Any, random_score: float, ncca_score: float) -> Any:
    """``100 * (raw - S_random) / (S_ncca - S_random)`` (elementwise for arrays).

    Raises :class:`DegenerateTaskError` when the references do not separate (:func:`is_degenerate`).
    """
    if is_degenerate(random_score, ncca_score):
        raise DegenerateTaskError(
            f"NC-CA's reference ({ncca_score:.4g}) is not above random's ({random_score:.4g}): "
            "the normalized score is undefined on this task"
        )
    out = 100.0 * (np.asarray(raw, dtype=float) - random_score) / (ncca_score - random_score)
    return float(out) if np.ndim(out) == 0 else out


# --------------------------------------------------------------------------- statistics
def iqm_rows(x: Any) -> np.ndarray:
    """:func:`~stressbot_gym.evaluation.stats.iqm` of every row of a 2-D array (one per resample)."""
    a = np.sort(np.asarray(x, dtype=float), axis=1)
    cut = int(0.25 * a.shape[1])
    return a[:, cut : a.shape[1] - cut].mean(axis=1)


@dataclass
class Aggregate:
    """Normalized scores of one policy: per task (value, interval) and over tasks (IQM, mean)."""

    per_task: list[tuple[float, float, float]]
    iqm: tuple[float, float, float]
    mean: tuple[float, float, float]
    interval_over: str


def episode_bootstrap(
    episodes: Sequence[Any],
    references: Sequence[tuple[float, float]],
    samples: int = BOOTSTRAP_SAMPLES,
    seed: int = BOOTSTRAP_SEED,
    level: float = 0.95,
) -> Aggregate:
    """One run's normalized scores with intervals from the stratified bootstrap over episodes.

    ``episodes[t]`` holds the episode scores of task ``t`` and ``references[t]`` its
    ``(S_random, S_ncca)``. Every resample redraws each task's episodes with replacement, within the
    task (so every task keeps its weight), normalizes each task's mean and takes the IQM and the mean
    over the tasks; the intervals are the percentiles of those. Seeded: the same scores give the same
    intervals.
    """
    if len(episodes) != len(references) or not episodes:
        raise ValueError(f"need one reference per task, got {len(episodes)} tasks and {len(references)}")
    rng = np.random.default_rng(seed)
    point = np.array([normalize(np.mean(x), r, n) for x, (r, n) in zip(episodes, references, strict=True)])
    boot = np.empty((samples, len(episodes)))
    for t, (x, (r, n)) in enumerate(zip(episodes, references, strict=True)):
        x = np.asarray(x, dtype=float)
        if x.size == 0:
            raise ValueError(f"task {t} has no episodes")
        idx = rng.integers(0, x.size, size=(samples, x.size))
        boot[:, t] = normalize(x[idx].mean(axis=1), r, n)
    q = [(1 - level) / 2, (1 + level) / 2]

    def ci(values: np.ndarray, centre: float) -> tuple[float, float, float]:
        lo, hi = np.quantile(values, q)
        return float(centre), float(lo), float(hi)

    return Aggregate(
        per_task=[ci(boot[:, t], point[t]) for t in range(len(episodes))],
        iqm=ci(iqm_rows(boot), iqm(point)),
        mean=ci(boot.mean(axis=1), float(point.mean())),
        interval_over="episodes (1 run)",
    )


def run_bootstrap(
    scores: Any, samples: int = BOOTSTRAP_SAMPLES, seed: int = BOOTSTRAP_SEED, level: float = 0.95
) -> Aggregate:
    """Normalized scores ``(runs, tasks)`` of two or more training runs: per task the mean over runs and
    over everything the IQM and mean, each with the stratified bootstrap over runs (rliable's
    ``StratifiedBootstrap``: every resample redraws the runs within every task), vectorized; the draws
    are those of :func:`~.stats.stratified_bootstrap_interval` with the same seed."""
    x = np.asarray(scores, dtype=float)
    if x.ndim != 2 or x.shape[0] < 2 or x.shape[1] < 1:
        raise ValueError(f"scores must be (runs >= 2, tasks >= 1), got shape {x.shape}")
    runs, tasks = x.shape
    idx = np.random.default_rng(seed).integers(0, runs, size=(samples, runs, tasks))
    boot = np.take_along_axis(x[None], idx, axis=1)  # boot[s, r, t] = x[idx[s, r, t], t]
    q = [(1 - level) / 2, (1 + level) / 2]

    def ci(values: np.ndarray, centre: float) -> tuple[float, float, float]:
        lo, hi = np.quantile(values, q)
        return float(centre), float(lo), float(hi)

    return Aggregate(
        per_task=[ci(boot[:, :, t].mean(axis=1), float(x[:, t].mean())) for t in range(tasks)],
        iqm=ci(iqm_rows(boot.reshape(samples, -1)), iqm(x)),
        mean=ci(boot.mean(axis=(1, 2)), float(x.mean())),
        interval_over=f"training runs ({runs})",
    )


# --------------------------------------------------------------------------- references
def load_references(
    path: str | Path = REFERENCES_PATH, tasks: Sequence[str] | None = None
) -> dict[str, dict]:
    """The references of ``tasks`` (default: all) from ``path``, checked against this protocol.

    ``UsageError`` for a missing or unreadable file, another protocol, a task without references, or
    references measured on other seeds than the protocol's (stale: measure them again).
    """
    path = Path(path)
    hint = "measure them with: python evaluate.py --write-references"
    if not path.is_file():
        raise UsageError(f"no protocol references at {str(path)!r}; {hint}")
    try:
        data = read_json(path, "protocol references")
    except OutputDirError as e:
        raise UsageError(one_line(e)) from None
    if data.get("protocol") != PROTOCOL:
        raise UsageError(
            f"{str(path)!r} holds references of {data.get('protocol')!r}, not of {PROTOCOL}; {hint}"
        )
    known = data.get("tasks")
    if not isinstance(known, dict):
        raise UsageError(f"{str(path)!r} has no 'tasks' object; {hint}")
    out = {}
    for task in TASKS if tasks is None else tasks:
        ref = known.get(task)
        if not isinstance(ref, dict):
            raise UsageError(f"{str(path)!r} has no references for {task}; {hint} --env {task}")
        want = {"first_seed": SEED_BASE, "episodes": TASKS[task]}
        got = {k: ref.get(k) for k in want}
        if got != want:
            raise UsageError(
                f"the references of {task} in {str(path)!r} were measured on {got}, the protocol plays "
                f"{want}; {hint} --env {task}"
            )
        for k in REFERENCE_POLICIES:
            v = ref.get(k)
            if isinstance(v, bool) or not isinstance(v, int | float) or not 0.0 <= v <= 1.0:
                raise UsageError(
                    f"the {k} reference of {task} in {str(path)!r} is {v!r}, not a score in 0..1"
                )
        out[task] = ref
    return out


def _git_commit() -> str | None:
    try:
        res = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=Path(__file__).parent,
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return res.stdout.strip() or None if res.returncode == 0 else None


def reference_entry(task: str, rows: Sequence[dict[str, Any]], labels: dict[str, str]) -> dict[str, Any]:
    """The stored references of ``task`` from its protocol rows (``labels``: reference name -> row label)."""
    n = TASKS[task]
    entry: dict[str, Any] = {"first_seed": SEED_BASE, "episodes": n}
    for name in REFERENCE_POLICIES:
        x = episode_scores(rows, labels[name], n)
        if x.size != n:
            raise UsageError(
                f"{name} finished {x.size} of {task}'s {n} protocol episodes; run again to finish"
            )
        mine = [r for r in rows if r["policy"] == labels[name] and r["episode"] < n]
        entry[name] = float(x.mean())
        entry[f"{name}_cf_successes"] = int(x.sum())
        entry[f"{name}_successes"] = sum(bool(r["success"]) for r in mine)
        entry[f"{name}_wall_time_s"] = round(sum(float(r["wall_time_s"]) for r in mine), 1)
    entry["degenerate"] = is_degenerate(entry["random"], entry["ncca"])
    entry["measured"] = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    return entry


def write_references(path: Path, entries: dict[str, dict[str, Any]], command: str) -> None:
    """Merge ``entries`` (task -> :func:`reference_entry`) into the references file ``path``."""
    import stressbot_gym

    old: dict[str, Any] = {}
    if path.is_file():
        try:
            old = read_json(path, "protocol references")
        except OutputDirError:
            old = {}
    tasks = old.get("tasks") if old.get("protocol") == PROTOCOL and isinstance(old.get("tasks"), dict) else {}
    tasks = {t: e for t, e in tasks.items() if t in TASKS}
    for task, entry in entries.items():
        tasks[task] = {
            **entry,
            "command": command,
            "stressbot_gym": stressbot_gym.__version__,
            "git_commit": _git_commit(),
            "python": platform.python_version(),
            "numpy": np.__version__,
        }
    data = {
        "protocol": PROTOCOL,
        "metric": "collision-free success: 1 if the episode ended with every robot on its goal and no "
        "collision all episode, else 0; a task's score is the mean over its protocol episodes",
        "seeds": f"episode k of a task is reset(seed={SEED_BASE} + k), k < its episodes",
        "normalized": "100 * (S - random) / (ncca - random); degenerate (undefined) where ncca <= random",
        "measured_by": "python evaluate.py --write-references (see docs/protocol.md)",
        "tasks": {t: tasks[t] for t in TASKS if t in tasks},
    }
    with folder_errors(f"write {str(path)!r}"):
        write_json_atomic(path, data)


# --------------------------------------------------------------------------- scoring a run
def _label(spec: str, label: str, registry: PolicySource) -> str:
    # A model's rows are keyed by its content: a retrained file is a new policy, never stale rows.
    if not registry.is_model_path(spec):
        return label
    import hashlib

    return f"{label}@{hashlib.sha256(Path(spec).read_bytes()).hexdigest()[:8]}"


def score_run(
    rows_by_task: dict[str, list[dict[str, Any]]],
    plan: dict[str, list[tuple[str, str, str]]],
    episodes: dict[str, int],
    references: dict[str, dict[str, Any]],
    groups: dict[str, list[str]],
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """``(scores, aggregates)``: per (policy, task) and per policy, from a run's rows.

    ``plan[task]`` lists ``(spec, label, fit)`` of the policies played there (``fit``: ``own``,
    ``transfer`` or ``any`` for a scripted policy); ``groups`` (name -> labels) joins the training runs
    of one model family into one policy. A task counts for a policy when all its runs finished
    ``episodes[task]`` episodes there; degenerate tasks never count.
    """
    in_group = {lab: name for name, labs in groups.items() for lab in labs}
    order: list[str] = []
    members: dict[str, list[str]] = {}
    for task in plan:
        for _, label, _ in plan[task]:
            name = in_group.get(label, label)
            if name not in members:
                order.append(name)
                members[name] = []
            if label not in members[name]:
                members[name].append(label)
    scores, aggregates = [], []
    for name in order:
        labels = members[name]
        done, left_out = [], []
        for task in plan:
            fits = {lab: fit for _, lab, fit in plan[task] if lab in labels}
            if not fits:
                continue
            n = episodes[task]
            per_run = [episode_scores(rows_by_task.get(task, []), lab, n) for lab in labels if lab in fits]
            rows = [r for r in rows_by_task.get(task, []) if r["policy"] in fits and r["episode"] < n]
            s = summarize([{**r, "policy": "x"} for r in rows], ["x"])[0] if rows else {}
            ref = references[task]
            row: dict[str, Any] = {
                "policy": name, "task": task, "fit": "/".join(sorted(set(fits.values()))),
                "runs": len(per_run), "episodes": min(x.size for x in per_run), "planned": n,
                "cf_success": float(np.mean([x.mean() for x in per_run if x.size])) if rows else math.nan,
                "score": math.nan, "score_ci_low": math.nan, "score_ci_high": math.nan, "interval_over": "",
                "success_rate": s.get("success_rate", math.nan),
                "collision_episode_rate": s.get("collision_episode_rate", math.nan),
                "collisions_mean": s.get("collisions_mean", math.nan),
                "time_s": round(sum(float(r["wall_time_s"]) for r in rows), 1),
            }  # fmt: skip
            scores.append(row)
            complete = all(x.size == n for x in per_run) and len(per_run) == len(labels)
            if is_degenerate(ref["random"], ref["ncca"]):
                left_out.append(f"{task} (degenerate)")
            elif not complete:
                left_out.append(f"{task} (unfinished)")
            else:
                done.append((row, per_run, (float(ref["random"]), float(ref["ncca"]))))
        agg = None
        if done and len(labels) >= 2:
            matrix = np.array(  # (runs, tasks)
                [
                    [normalize(per_run[k].mean(), *refs) for _, per_run, refs in done]
                    for k in range(len(labels))
                ]
            )
            agg = run_bootstrap(matrix)
        elif done:
            agg = episode_bootstrap([p[0] for _, p, _ in done], [refs for _, _, refs in done])
        if agg is not None:
            for (row, _, _), (v, lo, hi) in zip(done, agg.per_task, strict=True):
                row.update(score=v, score_ci_low=lo, score_ci_high=hi, interval_over=agg.interval_over)
        aggregates.append({
            "policy": name, "runs": len(labels), "tasks": len(done),
            "iqm": agg.iqm[0] if agg else math.nan, "iqm_ci_low": agg.iqm[1] if agg else math.nan,
            "iqm_ci_high": agg.iqm[2] if agg else math.nan, "mean": agg.mean[0] if agg else math.nan,
            "mean_ci_low": agg.mean[1] if agg else math.nan, "mean_ci_high": agg.mean[2] if agg else math.nan,
            "interval_over": agg.interval_over if agg else "",
            "task_ids": " ".join(r["task"] for r, _, _ in done), "left_out": "; ".join(left_out),
        })  # fmt: skip
    return scores, aggregates


def _num(v: float, ci: tuple[float, float] | None = None) -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if ci is None or any(c is None or math.isnan(c) for c in ci):
        return f"{v:.1f}"
    return f"{v:.1f} [{ci[0]:.1f}, {ci[1]:.1f}]"


def format_tables(scores: Sequence[dict[str, Any]], aggregates: Sequence[dict[str, Any]]) -> str:
    """The printed tables: per task and policy, then per policy over tasks."""

    def table(head: list[str], body: list[list[str]]) -> list[str]:
        widths = [max(len(h), *(len(r[k]) for r in body)) if body else len(h) for k, h in enumerate(head)]
        fmt = [lambda c, w: c.ljust(w)] * 2 + [lambda c, w: c.rjust(w)] * (len(head) - 2)
        lines = ["  ".join(f(c, w) for f, c, w in zip(fmt, head, widths, strict=True))]
        lines.append("  ".join("-" * w for w in widths))
        lines += ["  ".join(f(c, w) for f, c, w in zip(fmt, r, widths, strict=True)) for r in body]
        return lines

    body = [
        [s["task"], s["policy"], s["fit"], f"{s['episodes']}/{s['planned']}",
         "-" if math.isnan(s["cf_success"]) else f"{s['cf_success']:.1%}",
         "-" if math.isnan(s["success_rate"]) else f"{s['success_rate']:.1%}",
         _num(s["score"], (s["score_ci_low"], s["score_ci_high"])), s["interval_over"] or "-",
         f"{s['time_s']:.0f}"]
        for s in scores
    ]  # fmt: skip
    head = [
        "task",
        "policy",
        "fit",
        "eps",
        "cf-success",
        "success",
        "score [95% CI]",
        "interval over",
        "time [s]",
    ]
    out = [f"{PROTOCOL}: normalized score, 0 = random, 100 = NC-CA (collision-free success per episode)"]
    out += table(head, body)
    body = [
        [a["policy"], str(a["runs"]), str(a["tasks"]), _num(a["iqm"], (a["iqm_ci_low"], a["iqm_ci_high"])),
         _num(a["mean"], (a["mean_ci_low"], a["mean_ci_high"])), a["interval_over"] or "-",
         a["left_out"] or "-"]
        for a in aggregates
    ]  # fmt: skip
    out += ["", "over tasks (stratified bootstrap 95 % CIs):"]
    out += table(
        ["policy", "runs", "tasks", "IQM [95% CI]", "mean [95% CI]", "interval over", "left out"], body
    )
    return "\n".join(out)


def leaderboard_markdown(
    scores: Sequence[dict[str, Any]], aggregates: Sequence[dict[str, Any]], tasks: Sequence[str]
) -> str:
    """The leaderboard as a Markdown table: a row per policy, a column per task, IQM and mean."""
    short = [t.removeprefix("StressBot-").removesuffix("-v0") for t in tasks]
    lines = ["| policy | " + " | ".join(short) + " | IQM | mean | tasks | CI over |",
             "|---" * (len(tasks) + 5) + "|"]  # fmt: skip
    by = {(s["policy"], s["task"]): s for s in scores}
    for a in aggregates:
        cells = []
        for t in tasks:
            s = by.get((a["policy"], t))
            if s is None:
                cells.append("")
                continue
            mark = " (T)" if s["fit"] == "transfer" else ""
            cells.append(
                _num(s["score"], (s["score_ci_low"], s["score_ci_high"])).replace(" [", "<br>[") + mark
            )
        iq = _num(a["iqm"], (a["iqm_ci_low"], a["iqm_ci_high"])).replace(" [", "<br>[")
        mn = _num(a["mean"], (a["mean_ci_low"], a["mean_ci_high"])).replace(" [", "<br>[")
        lines.append(f"| {a['policy']} | " + " | ".join(cells) + f" | {iq} | {mn} | {a['tasks']} | "
                     f"{a['interval_over'] or '-'} |")  # fmt: skip
    return "\n".join(lines)


# --------------------------------------------------------------------------- the command
def add_arguments(p: argparse.ArgumentParser) -> None:
    """evaluate.py's protocol flags (``--protocol``, ``--write-references``, ``--references``)."""
    p.add_argument("--protocol", action="store_true", help="the benchmark protocol (docs/protocol.md): "
                   "the policies on every protocol task's fixed seeds (or --env's), normalized scores "
                   "0 = random, 100 = NC-CA, IQM and mean with stratified-bootstrap 95%% CIs; --episodes N: "
                   "the first N of each task")  # fmt: skip
    p.add_argument("--write-references", action="store_true", help="measure random and NC-CA on the "
                   "protocol seeds of every task (or --env's) and store them in --references "
                   "(implies --protocol)")  # fmt: skip
    p.add_argument(
        "--references",
        metavar="JSON",
        help=f"the protocol references (default: the package's {REFERENCES_PATH.name})",
    )


@dataclass
class _Plan:
    tasks: list[str]
    episodes: dict[str, int]
    plan: dict[str, list[tuple[str, str, str]]]  # task -> (spec, label, fit)
    specs: list[str]
    out: Path
    requested: int | None  # --episodes (None: every protocol episode)


def _check_flags(args: argparse.Namespace) -> None:
    given = [text for key, text in NOT_WITH_PROTOCOL if getattr(args, key, None) not in (None, False, [], {})]
    if given:
        raise UsageError(f"--protocol does not take {', '.join(given)}")
    check_backend_arguments(args)
    if args.episodes is not None and args.episodes < 1:
        raise UsageError(f"--episodes must be >= 1, got {args.episodes}")
    if args.write_references and args.policies:
        raise UsageError("--write-references plays the references (random and ncca); drop --policies")
    if args.write_references and args.episodes is not None:
        raise UsageError("--write-references measures every protocol episode of a task; drop --episodes")
    if args.resume and (args.policies or args.env or args.episodes is not None or args.out):
        raise UsageError(
            "--resume reuses the folder's protocol settings; drop --policies, --env, --episodes, --out"
        )


def _model_fit(
    spec: str, task: str, config: dict[str, Any], registry: PolicySource
) -> tuple[str | None, str]:
    """``(own / transfer, "")`` when the model's spaces fit ``task``, else ``(None, why not)``."""
    env = make_env({"env_id": task, "env_kwargs": {}})
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            registry.make_policy(spec, env, seed=SEED_BASE, allow_env_mismatch=True,
                                 trust_model=bool(config.get("trust_model")))  # fmt: skip
    except ValueError as e:
        return None, one_line(e)
    finally:
        env.close()
    return ("transfer" if any("was trained on" in str(w.message) for w in caught) else "own"), ""


def _model_tasks(spec: str, tasks: Sequence[str], args: argparse.Namespace, registry: PolicySource) -> dict:
    """``{task: own / transfer}``: where the model file ``spec`` plays (its own task; with
    ``--allow-env-mismatch`` every task whose spaces it fits). ``UsageError`` for a file that does not
    load or does not fit its own task."""
    from stressbot_gym.model_files import read_metadata
    from stressbot_gym.registration import native_id

    try:
        meta = read_metadata(spec, trust_model=args.trust_model)
    except (OSError, ValueError) as e:
        raise UsageError(f"model file {spec!r}: {one_line(e)}") from None
    named = meta.get("env_id") or meta.get("train_env_id")
    try:
        own = native_id(named) if isinstance(named, str) else None
    except (KeyError, ValueError):
        own = None
    candidates = list(tasks) if args.allow_env_mismatch or own is None else [t for t in tasks if t == own]
    fits = {}
    for t in candidates:
        try:
            fit, why = _model_fit(spec, t, {"trust_model": args.trust_model}, registry)
        except (OSError, TypeError) as e:
            raise UsageError(f"model file {spec!r}: {one_line(e)}") from None
        if fit is None and t == own:
            raise UsageError(why)
        if fit == "own" or (fit == "transfer" and args.allow_env_mismatch):
            fits[t] = fit
    return fits


def _resolve(args: argparse.Namespace, registry: PolicySource) -> _Plan:
    """Every input checked (nothing written): tasks, episodes, policies and where each one plays."""
    import stressbot_gym  # noqa: F401  (registers the ids)

    saved: dict[str, Any] = {}
    if args.resume:
        out = Path(args.resume)
        try:
            saved = read_json(out / "protocol.json", "protocol run settings")
        except OutputDirError as e:
            raise UsageError(f"cannot resume: {one_line(e)}") from None
        if saved.get("protocol") != PROTOCOL:
            raise UsageError(
                f"cannot resume: {str(out)!r} is a run of {saved.get('protocol')!r}, not {PROTOCOL}"
            )
    if args.env and args.env not in TASKS:
        raise UsageError(
            f"{args.env!r} is not a protocol task{did_you_mean(args.env, TASKS)}; tasks: {', '.join(TASKS)}"
        )
    tasks = saved.get("tasks") or ([args.env] if args.env else list(TASKS))
    if not isinstance(tasks, list) or any(t not in TASKS for t in tasks):
        raise UsageError(f"cannot resume: the tasks {tasks!r} of {str(args.resume)!r} are not protocol tasks")
    wanted = saved.get("episodes") or args.episodes
    episodes = {t: TASKS[t] if wanted is None else min(int(wanted), TASKS[t]) for t in tasks}
    if args.write_references:
        specs = list(REFERENCE_POLICIES)
    else:
        shipped = [str(p) for p in registry.shipped_models()]
        specs = saved.get("policies") or args.policies or [*SCRIPTED_DEFAULTS, *shipped]
    explicit = bool(saved.get("policies") or args.policies)
    plan: dict[str, list[tuple[str, str, str]]] = {t: [] for t in tasks}
    seen: set[str] = set()
    for spec in specs:
        try:
            s = registry.resolve(spec)
        except (ValueError, FileNotFoundError, ImportError) as e:
            raise UsageError(one_line(e)) from None
        key = str(Path(s).resolve()) if registry.is_model_path(s) else s
        if key in seen:
            raise UsageError(f"policy {spec!r} is listed twice; name each policy once")
        seen.add(key)
        if not registry.is_model_path(s):
            for t in tasks:
                plan[t].append((s, registry.label(s), "any"))
            continue
        try:
            label = _label(s, registry.label(s), registry)
        except OSError as e:
            raise UsageError(f"cannot read model file {s!r}: {e.strerror or e}") from None
        fits = _model_tasks(s, tasks, args, registry)
        if not fits and not explicit:  # a default shipped model of another task: not in this run
            continue
        if not fits:
            raise UsageError(
                f"model {s!r} plays none of the tasks ({', '.join(tasks)}): it was trained for another env"
                + (
                    ""
                    if args.allow_env_mismatch
                    else " (--allow-env-mismatch: every task whose spaces it fits)"
                )
            )
        for t, fit in fits.items():
            plan[t].append((s, label, fit))
    if args.resume:
        out = Path(args.resume)
    else:
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        out = Path(args.out) if args.out else DEFAULT_OUT / stamp
        ev.check_out(out)
        prior = out / "protocol.json"
        if prior.exists():
            try:
                old = read_json(prior, "protocol run settings")
            except OutputDirError as e:
                raise UsageError(one_line(e)) from None
            if old.get("protocol") != PROTOCOL:
                raise UsageError(f"{str(out)!r} holds a run of {old.get('protocol')!r}; choose another --out")
        elif out.is_dir() and any(
            p.is_symlink() or not p.is_dir() or p.name not in TASKS for p in out.iterdir()
        ):
            # The run writes scores.csv, leaderboard.md, ... beside its task folders: never over a user's.
            raise UsageError(
                f"{str(out)!r} holds files or folders that are not a protocol run's; choose another --out"
            )
    for t in tasks:  # an existing task folder must hold this protocol's episodes
        cfg = out / t / "config.json"
        if cfg.is_file():
            try:
                old = read_json(cfg, "config")
            except OutputDirError as e:
                raise UsageError(one_line(e)) from None
            if (
                old.get("seed") != SEED_BASE
                or old.get("env_kwargs")
                or old.get("max_steps")
                or old.get("env_id") != t
            ):
                raise UsageError(
                    f"{str(out / t)!r} holds episodes of other seeds or settings; choose another --out"
                )
    return _Plan(tasks, episodes, plan, [str(s) for s in specs], out, wanted)


def _sweep_task(task: str, pl: _Plan, args: argparse.Namespace, registry: PolicySource) -> tuple[list, bool]:
    """Play the missing protocol episodes of ``task`` in its evaluate.py folder; ``(rows, interrupted)``."""
    out = pl.out / task
    policies = [(s, lab) for s, lab, _ in pl.plan[task]]
    config: dict[str, Any] = {
        "tool": ev.TOOL, "env_id": task, "env_kwargs": {}, "episodes": pl.episodes[task], "seed": SEED_BASE,
        "max_steps": None, "workers": args.workers, "backend": args.backend, "plot_episode": 0,
        "trust_model": args.trust_model,
        "allow_env_mismatch": any(fit == "transfer" for _, _, fit in pl.plan[task]),
    }  # fmt: skip
    if (out / "config.json").is_file():
        saved, lock = ev.open_resume(out)
        known = {lab for _, lab in saved["policies"]}
        all_policies = [*saved["policies"], *([s, lab] for s, lab in policies if lab not in known)]
        episodes = max(int(saved["episodes"]), pl.episodes[task])
    else:
        lock = ev.claim_folder(out, overwrite=False)
        all_policies, episodes = [list(p) for p in policies], pl.episodes[task]
    try:
        ev.write_json_atomic(out / "config.json", ev.saved_config({**config, "episodes": episodes,
                                                                    "policies": all_policies}))  # fmt: skip
        try:
            backend = ev.make_backend(
                args.backend or "local", args.workers, getattr(args, "ray_address", None)
            )
        except (ValueError, BackendError) as e:
            raise UsageError(one_line(e)) from None
        try:
            whole = {
                **config,
                "episodes": episodes,
                "policies": all_policies,
            }  # the folder's log may hold more
            progress = not args.no_progress
            rows, interrupted = ev.sweep(whole, policies, out, progress, registry, backend, pl.episodes[task])
        finally:
            backend.close()
        labels = [lab for _, lab in policies]
        rows = [r for r in rows if r["policy"] in labels and r["episode"] < pl.episodes[task]]
        ev.write_outputs(out, config, labels, rows, False, {"interrupted": interrupted})
    finally:
        lock.release()
    return rows, interrupted


def _write_results(
    pl: _Plan,
    rows_by_task: dict[str, list],
    references: dict[str, dict],
    registry: PolicySource,
    extra: dict[str, Any],
) -> tuple[list, list]:
    policies = [(s, lab) for t in pl.tasks for s, lab, _ in pl.plan[t]]
    policies = list(dict.fromkeys(policies))
    groups = ev.seed_groups(policies, registry)
    scores, aggregates = score_run(
        rows_by_task, {t: pl.plan[t] for t in pl.tasks}, pl.episodes, references, groups
    )
    write_csv(pl.out / "scores.csv", scores, SCORE_FIELDS)
    write_csv(pl.out / "aggregate.csv", aggregates, AGGREGATE_FIELDS)
    data = {"protocol": PROTOCOL, "episodes": pl.episodes, "groups": groups, "references": references,
            "scores": scores, "aggregates": aggregates, **extra}  # fmt: skip
    write_json_atomic(pl.out / "scores.json", data)
    md = leaderboard_markdown(scores, aggregates, pl.tasks)
    atomic_write_bytes(pl.out / "leaderboard.md", (md + "\n").encode())
    return scores, aggregates


def main(args: argparse.Namespace, registry: PolicySource, prog: str = "evaluate.py") -> int:
    """``evaluate.py --protocol`` / ``--write-references``: 0 done, 2 bad input, 130 interrupted (``prog``
    names the tool in error lines)."""
    ref_path = Path(args.references) if args.references else REFERENCES_PATH
    try:
        _check_flags(args)
        if args.write_references:
            with folder_errors(f"write {str(ref_path)!r}"):
                ev.check_writable_dir(ref_path.parent, "references folder")
            if ref_path.exists() and not ref_path.is_file():
                raise UsageError(f"--references {str(ref_path)!r} is not a file")
        pl = _resolve(args, registry)
        references = {} if args.write_references else load_references(ref_path, pl.tasks)
        with folder_errors(f"write to {str(pl.out)!r}"):
            ev.make_dirs(pl.out)
            settings = {"protocol": PROTOCOL, "tasks": pl.tasks, "episodes": pl.requested,
                        "policies": pl.specs, "seed_base": SEED_BASE,
                        "write_references": bool(args.write_references)}  # fmt: skip
            write_json_atomic(pl.out / "protocol.json", settings)
    except UsageError as e:
        return report_usage_error(prog, e)
    partial = any(pl.episodes[t] < TASKS[t] for t in pl.tasks)
    print(
        f"{PROTOCOL}: {len(pl.tasks)} task(s), seeds {SEED_BASE} + k; "
        + ("the first " + str(min(pl.episodes.values())) + " episodes of each (a partial run, not the "
           "leaderboard's count); " if partial else "")
        + f"-> {pl.out}",
        flush=True,
    )  # fmt: skip
    rows_by_task: dict[str, list] = {}
    interrupted = False
    t0 = time.perf_counter()
    with sigterm_as_interrupt():
        try:
            for k, task in enumerate(pl.tasks):
                shown = ", ".join(
                    lab + (" (transfer)" if fit == "transfer" else "") for _, lab, fit in pl.plan[task]
                )
                print(
                    f"[{k + 1}/{len(pl.tasks)}] {task}: {pl.episodes[task]} episodes of {shown}", flush=True
                )
                rows_by_task[task], interrupted = _sweep_task(task, pl, args, registry)
                if interrupted:
                    break
                if not args.write_references:
                    _write_results(pl, rows_by_task, references, registry, {"interrupted": False})
        except KeyboardInterrupt:
            interrupted = True
        except UsageError as e:
            return report_usage_error(prog, e)
    if args.write_references:
        if interrupted:
            again = f"python evaluate.py --protocol --write-references --resume {pl.out}"
            print(f"interrupted: nothing stored; continue with {again}", file=sys.stderr)
            return 130
        labels = {name: name for name in REFERENCE_POLICIES}
        try:
            entries = {t: reference_entry(t, rows_by_task[t], labels) for t in pl.tasks}
        except UsageError as e:
            return report_usage_error(prog, e)
        command = "python evaluate.py --write-references" + (f" --env {args.env}" if args.env else "")
        write_references(ref_path, entries, command)
        for t, e in entries.items():
            flag = "  DEGENERATE (ncca <= random)" if e["degenerate"] else ""
            print(f"{t}: random {e['random']:.3f}, ncca {e['ncca']:.3f} over {e['episodes']} episodes{flag}")
        print(f"references of {len(entries)} task(s) in {ref_path} ({time.perf_counter() - t0:.0f} s)")
        return 0
    done = {t: rows_by_task.get(t, []) for t in pl.tasks}
    scores, aggregates = _write_results(pl, done, references, registry, {"interrupted": interrupted})
    print()
    print(format_tables(scores, aggregates))
    print(
        f"\n{time.perf_counter() - t0:.1f} s; results in {pl.out} (scores.csv, aggregate.csv, leaderboard.md)"
    )
    if interrupted:
        print(f"interrupted: continue with python evaluate.py --protocol --resume {pl.out}", file=sys.stderr)
        return 130
    return 0
