"""Reproduce the paper's collision-avoidance results: Tables II and III, the composition RRT, Figs. 3-4.

    .venv/bin/python -m benchmarks.collision_avoidance                 # full run (200 cases per table)
    .venv/bin/python -m benchmarks.collision_avoidance --quick         # smoke run (a few minutes)
    .venv/bin/python -m benchmarks.collision_avoidance --cases 50 --resume --workers 2
    .venv/bin/python -m benchmarks.collision_avoidance --backend ray --ray-address auto   # on a Ray cluster

Sections (``--sections``, default all):

``table2``
    StressBot-Random5-v0, cases = env seeds 0 .. N-1 (5 robots / 3 groups, starts and goals
    sampled in [0, 20]^2).  Per case: the collision-unaware minimum-effort plan
    (:class:`stressbot_gym.agents.open_loop.OpenLoopNCPolicy` on ``collision="pass"``, so that its collisions
    are counted rather than prevented) and NC-CA (:class:`stressbot_gym.agents.ncca.NCCAPolicy`, default
    options).
``table3``
    StressBot-ObstaclesA-v0 and -B-v0, the same two policies (min travel added).
``rrt``
    :class:`stressbot_gym.agents.rrt.CompositionRRTPolicy` on the first ``--rrt-cases`` Table II cases with a
    ``--rrt-budget`` second search budget, pure (the paper's) and with NC goal connection.
``figures``
    Fig. 3 (composition RRT vs. Algorithm 1 on one case) and Fig. 4 (Algorithm 1 in the two obstacle
    environments) as PNG.

Every NC-CA and RRT episode is re-checked by :func:`stressbot_gym.agents.recording.replay`, the independent
fine sub-stepping replay of its actions (no use of the simulator's collision code); the tables count an
episode as a success only if the replay finds it collision-free and at the goals.  A time-out is
reported two ways: the policy's own (its step or time budget ran out, or it did not finish), and the
paper's ("an execution time longer than 15 times the average").

Every finished case appends a row to ``<out>/cases.csv`` at once, so an interrupted run keeps what
finished and ``--resume`` skips it.  Tables are printed beside the paper's numbers and saved as
``<out>/tables.txt``.  Timings are wall-clock seconds spent in ``predict`` on this machine (the paper:
MATLAB on a 2.7 GHz MacBook).  BLAS is kept single-threaded (set below, before numpy is imported):
NC's SLSQP calls BLAS on tiny matrices, and on a shared, oversubscribed 2-core machine threaded BLAS
was once measured 8x slower per solve (0.56 s vs. 0.07 s); on an idle machine it makes no difference.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmarks import harness

harness.pin_blas_threads()

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import stressbot_gym  # noqa: E402, F401  (registers the ids)
from stressbot_gym.agents.ncca import NCCAPolicy  # noqa: E402
from stressbot_gym.agents.open_loop import OpenLoopNCPolicy  # noqa: E402
from stressbot_gym.agents.recording import EpisodeRecord, replay  # noqa: E402
from stressbot_gym.agents.recording import record_episode as replay_record  # noqa: E402
from stressbot_gym.agents.rrt import CompositionRRTPolicy  # noqa: E402

RANDOM5 = "StressBot-Random5-v0"
OBSTACLES = ("StressBot-ObstaclesA-v0", "StressBot-ObstaclesB-v0")
SECTIONS = ("table2", "table3", "rrt", "figures")
FIELDS = (
    "section",
    "env_id",
    "case",
    "policy",
    "travel",
    "planning_time",
    "wall_time",
    "n_steps",
    "env_success",
    "replay_ok",
    "replay_collisions",
    "env_collisions",
    "min_gap",
    "timed_out",
    "status",
    "n_replans",
    "n_nc_calls",
    "n_random_walk_steps",
    "extra",
)

PAPER_TABLE2 = {
    "nc": {"travel": 154.1513, "time": 9.7456, "timeout": 0.0},
    "ncca": {"travel": 344.7541, "time": 73.5157, "timeout": 0.01},
}
PAPER_TABLE3 = {
    "StressBot-ObstaclesA-v0": {"travel": 491.6381, "min_travel": 405.3294, "timeout": 0.0},
    "StressBot-ObstaclesB-v0": {"travel": 758.9985, "min_travel": 445.4527, "timeout": 0.04},
}


@dataclass(frozen=True)
class Task:
    """One case of one section for one policy."""

    section: str
    env_id: str
    case: int
    policy: str
    rrt_budget: float = 60.0

    @property
    def key(self) -> tuple[str, str, str, str]:
        return (self.section, self.env_id, str(self.case), self.policy)


def make_policy(name: str, env: Any, seed: int, rrt_budget: float) -> Any:
    """The policy of a task, seeded by the case."""
    if name == "nc":
        return OpenLoopNCPolicy(env, seed=seed)
    if name == "ncca":
        return NCCAPolicy(env, seed=seed)
    if name == "rrt":
        return CompositionRRTPolicy(env, seed=seed, time_budget=rrt_budget)
    if name == "rrt_nc":
        return CompositionRRTPolicy(env, seed=seed, time_budget=rrt_budget, connect="nc")
    raise ValueError(f"unknown policy {name!r}")


def run_task(task: Task) -> dict[str, Any]:
    """Run, replay-check and summarise one task (the unit of work of every backend)."""
    kwargs = {"collision": "pass"} if task.policy == "nc" else {}
    env = gym.make(task.env_id, **kwargs)
    policy = make_policy(task.policy, env, task.case, task.rrt_budget)
    rec = record_episode(env, policy, task.case)
    res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
    env.close()
    info = rec.policy_info
    if rec.env_positions is not None and res.collision_free:
        # Without collisions the env and the replay integrate the same equations: they must agree.
        drift = float(np.abs(res.positions[-1] - rec.env_positions).max()) if rec.n_steps else 0.0
        if drift > 1e-6:
            raise RuntimeError(f"replay and environment disagree by {drift:.3g} on {task}")
    extra = {
        k: info[k]
        for k in ("first_plan_travel", "n_nodes", "found_by", "best_distance", "n_walks", "n_creep_steps")
        if k in info
    }
    return {
        "section": task.section,
        "env_id": task.env_id,
        "case": task.case,
        "policy": task.policy,
        "travel": rec.travel,
        "planning_time": info.get("planning_time", math.nan),
        "wall_time": rec.wall_time,
        "n_steps": rec.n_steps,
        "env_success": int(rec.is_success),
        "replay_ok": int(res.ok),
        "replay_collisions": len(res.collisions),
        "env_collisions": rec.env_collisions,
        "min_gap": res.min_gap,
        "timed_out": int(bool(info.get("timed_out", False)) or not rec.is_success),
        "status": info.get("status", ""),
        "n_replans": info.get("n_replans", 0),
        "n_nc_calls": info.get("n_nc_calls", 0),
        "n_random_walk_steps": info.get("n_random_walk_steps", 0),
        "extra": repr(extra),
    }


def record_episode(env: Any, policy: Any, seed: int) -> EpisodeRecord:
    """One episode through the shared runner, with the policy reseeded by the episode's seed."""
    return replay_record(env, policy, seed=seed, policy_seed=seed)


# -------------------------------------------------------------------------------------------- tables


def _f(rows: Iterable[dict[str, str]], key: str) -> list[float]:
    return [float(r[key]) for r in rows]


def _stats(rows: Sequence[dict[str, str]]) -> dict[str, float]:
    t = _f(rows, "planning_time")
    mean_t = harness.mean(t)
    trav = _f(rows, "travel")
    ok = [int(r["replay_ok"]) for r in rows]
    return {
        "n": len(rows),
        "travel": harness.mean(trav),
        "min_travel": min(trav) if trav else math.nan,
        "time": mean_t,
        "median_time": harness.median(t),
        "timeout": harness.mean([int(r["timed_out"]) for r in rows]),
        "timeout_15x": harness.mean([x > 15.0 * mean_t for x in t]),
        "ok": harness.mean(ok),
        "collision_free": harness.mean([r["replay_collisions"] == "0" for r in rows]),
        "collisions": harness.mean(_f(rows, "env_collisions")),
        "with_collisions": harness.mean([float(r["env_collisions"]) > 0 for r in rows]),
        "replay_collisions": sum(int(r["replay_collisions"]) for r in rows),
        "steps": harness.mean(_f(rows, "n_steps")),
        "max_steps": max(_f(rows, "n_steps")) if rows else math.nan,
    }


def _select(rows: list[dict[str, str]], section: str, env_id: str, policy: str) -> list[dict[str, str]]:
    return [r for r in rows if r["section"] == section and r["env_id"] == env_id and r["policy"] == policy]


def table2(rows: list[dict[str, str]]) -> str:
    me = _stats(_select(rows, "table2", RANDOM5, "nc"))
    ca = _stats(_select(rows, "table2", RANDOM5, "ncca"))
    p = PAPER_TABLE2
    lines = [
        f"Table II: {RANDOM5}, {ca['n']} cases (paper: 200)",
        f"{'':34}{'min effort':>12}{'paper':>10}{'NC-CA':>12}{'paper':>10}",
        f"{'mean travel length':34}{me['travel']:>12.2f}{p['nc']['travel']:>10.2f}"
        f"{ca['travel']:>12.2f}{p['ncca']['travel']:>10.2f}",
        f"{'mean execution (planning) time [s]':34}{me['time']:>12.3f}{p['nc']['time']:>10.2f}"
        f"{ca['time']:>12.3f}{p['ncca']['time']:>10.2f}",
        f"{'median time [s]':34}{me['median_time']:>12.3f}{'':>10}{ca['median_time']:>12.3f}{'':>10}",
        f"{'time-out rate (> 15x mean time)':34}{me['timeout_15x']:>12.3f}{p['nc']['timeout']:>10.2f}"
        f"{ca['timeout_15x']:>12.3f}{p['ncca']['timeout']:>10.2f}",
        f"{'not finished (budget / failure)':34}{me['timeout']:>12.3f}{'':>10}{ca['timeout']:>12.3f}{'':>10}",
        f"{'collision-free (replay)':34}{me['collision_free']:>12.3f}{'':>10}"
        f"{ca['collision_free']:>12.3f}{'':>10}",
        f"{'collision-free & at goals (replay)':34}{me['ok']:>12.3f}{'':>10}{ca['ok']:>12.3f}{'':>10}",
        f"{'mean collisions per case':34}{me['collisions']:>12.2f}{'':>10}{ca['collisions']:>12.2f}{'':>10}",
        f"{'cases with a collision':34}{me['with_collisions']:>12.3f}{'':>10}"
        f"{ca['with_collisions']:>12.3f}{'':>10}",
        f"{'mean / max steps':34}{_pair(me['steps'], me['max_steps']):>12}{'':>10}"
        f"{_pair(ca['steps'], ca['max_steps']):>12}",
        f"goals: NC-CA time <= 2 s: {_ok(ca['time'] <= 2.0)}; "
        f"travel <= 344.75: {_ok(ca['travel'] <= 344.75)}; "
        f"time-outs <= 1%: {_ok(max(ca['timeout'], ca['timeout_15x']) <= 0.01)}; every case collision-free "
        f"(replay): {_ok(ca['collision_free'] == 1.0)}",
    ]
    return "\n".join(lines)


def table3(rows: list[dict[str, str]]) -> str:
    lines = [
        "Table III: NC-CA in the obstacle environments (paper: a / b)",
        f"{'':28}" + "".join(f"{e.split('-')[1]:>12}{'paper':>10}" for e in OBSTACLES),
    ]
    st = {e: _stats(_select(rows, "table3", e, "ncca")) for e in OBSTACLES}
    me = {e: _stats(_select(rows, "table3", e, "nc")) for e in OBSTACLES}
    for label, key, fmt in (
        ("cases", "n", ">12.0f"),
        ("ave travel length", "travel", ">12.2f"),
        ("min travel length", "min_travel", ">12.2f"),
        ("time-out rate (> 15x mean)", "timeout_15x", ">12.3f"),
        ("not finished (budget)", "timeout", ">12.3f"),
        ("mean planning time [s]", "time", ">12.3f"),
        ("median planning time [s]", "median_time", ">12.3f"),
        ("collision-free (replay)", "collision_free", ">12.3f"),
        ("collision-free & at goals", "ok", ">12.3f"),
        ("mean steps", "steps", ">12.0f"),
    ):
        cells = []
        for e in OBSTACLES:
            v = st[e][key]
            paper = (
                PAPER_TABLE3[e].get({"timeout_15x": "timeout"}.get(key, key)) if key != "timeout" else None
            )
            cells.append(f"{v:{fmt}}" + (f"{paper:>10.2f}" if paper is not None else f"{'':>10}"))
        lines.append(f"{label:28}" + "".join(cells))
    lines.append(
        f"{'min effort: travel / coll.':28}"
        + "".join(f"{me[e]['travel']:>7.1f} /{me[e]['collisions']:>4.1f}{'':>10}" for e in OBSTACLES)
    )
    goals = []
    for e in OBSTACLES:
        s = st[e]
        goals.append(
            f"{e.split('-')[1]}: time-outs <= 4%: {_ok(max(s['timeout'], s['timeout_15x']) <= 0.04)}, "
            "travel <= "
            f"paper: {_ok(s['travel'] <= PAPER_TABLE3[e]['travel'])}, every case collision-free (replay): "
            f"{_ok(s['collision_free'] == 1.0)}"
        )
    lines.append("goals: " + "; ".join(goals))
    return "\n".join(lines)


def table_rrt(rows: list[dict[str, str]], budget: float) -> str:
    lines = [
        f"Composition RRT on Table II cases, search budget {budget:g} s (paper: about 10 h per case)",
        f"{'':22}{'cases':>7}{'success':>9}{'travel':>10}{'time [s]':>10}{'steps':>8}",
    ]
    rrt_rows = _select(rows, "rrt", RANDOM5, "rrt")
    cases = {r["case"] for r in rrt_rows} | {r["case"] for r in _select(rows, "rrt", RANDOM5, "rrt_nc")}
    ca = [r for r in _select(rows, "table2", RANDOM5, "ncca") if r["case"] in cases]
    for label, sel in (
        ("composition RRT", rrt_rows),
        ("RRT + NC connect", _select(rows, "rrt", RANDOM5, "rrt_nc")),
        ("NC-CA (same cases)", ca),
    ):
        if not sel:
            continue
        s = _stats(sel)
        succ = [r for r in sel if r["replay_ok"] == "1"]
        trav = harness.mean(_f(succ, "travel"))
        lines.append(f"{label:22}{s['n']:>7}{s['ok']:>9.2f}{trav:>10.1f}{s['time']:>10.2f}{s['steps']:>8.0f}")
    lines.append("(travel over the successful cases; time = planning wall time including time-outs)")
    return "\n".join(lines)


def _pair(a: float, b: float) -> str:
    return f"{a:.0f} / {b:.0f}"


def _ok(flag: bool) -> str:
    return "met" if flag else "NOT met"


# -------------------------------------------------------------------------------------------- figures


def _trajectory(
    env_id: str, policy_name: str, case: int, budget: float
) -> tuple[Any, np.ndarray, EpisodeRecord]:
    env = gym.make(env_id)
    pol = make_policy(policy_name, env, case, budget)
    rec = record_episode(env, pol, case)
    res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
    return env.unwrapped.scenario, res.positions, rec


def _draw(ax: Any, scenario: Any, P: np.ndarray, goals: np.ndarray, title: str) -> None:
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    w, h = scenario.arena_size
    colors = plt.cm.tab10(np.arange(P.shape[1]))
    for x, y, r in scenario.obstacles:
        ax.add_patch(Circle((x, y), r, color="0.6"))
    for j in range(P.shape[1]):
        ax.plot(P[:, j, 0], P[:, j, 1], "-", lw=0.8, color=colors[j])
        ax.plot(*P[0, j], "o", color=colors[j], ms=5)
        ax.plot(*goals[j], "*", color=colors[j], ms=10, mec="k", mew=0.5)
    ax.set_xlim(-0.5, w + 0.5)
    ax.set_ylim(-0.5, h + 0.5)
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=9)
    ax.plot([0, w, w, 0, 0], [0, 0, h, h, 0], "k-", lw=0.5)


def figures(out: Path, rrt_budget: float, case: int = 0) -> list[Path]:
    plt = harness.pyplot()
    paths = []
    fig, axes = plt.subplots(1, 2, figsize=(9, 4.6))
    for ax, (name, label) in zip(
        axes, (("rrt_nc", "composition RRT (+NC connect)"), ("ncca", "Algorithm 1 (NC-CA)")), strict=True
    ):
        sc, P, rec = _trajectory(RANDOM5, name, case, rrt_budget)
        status = "at goals" if rec.is_success else "timed out"
        _draw(ax, sc, P, rec.goals, f"({'ab'[name == 'ncca']}) {label}: travel {rec.travel:.1f}, {status}")
    fig.suptitle(f"Fig. 3: collision-free trajectories, {RANDOM5} case {case} (o start, * goal)", fontsize=10)
    fig.tight_layout()
    paths.append(harness.save_figure(fig, out / "fig3_rrt_vs_ncca.png", dpi=130))

    fig, axes = plt.subplots(1, 2, figsize=(9, 4.6))
    for ax, env_id, tag in zip(axes, OBSTACLES, "ab", strict=True):
        sc, P, rec = _trajectory(env_id, "ncca", case, rrt_budget)
        _draw(ax, sc, P, rec.goals, f"({tag}) {env_id}: travel {rec.travel:.1f}, {rec.n_steps} steps")
    fig.suptitle(f"Fig. 4: NC-CA in the obstacle environments, case {case}", fontsize=10)
    fig.tight_layout()
    paths.append(harness.save_figure(fig, out / "fig4_obstacles.png", dpi=130))
    return paths


# -------------------------------------------------------------------------------------------- main


def build_tasks(args: argparse.Namespace) -> list[Task]:
    tasks: list[Task] = []
    if "table2" in args.sections:
        for c in range(args.cases):
            tasks += [Task("table2", RANDOM5, c, "nc"), Task("table2", RANDOM5, c, "ncca")]
    if "table3" in args.sections:
        for e in OBSTACLES:
            for c in range(args.obstacle_cases):
                tasks += [Task("table3", e, c, "nc"), Task("table3", e, c, "ncca")]
    if "rrt" in args.sections:
        for c in range(args.rrt_cases):
            tasks += [
                Task("rrt", RANDOM5, c, "rrt", args.rrt_budget),
                Task("rrt", RANDOM5, c, "rrt_nc", args.rrt_budget),
            ]
    return tasks


def main(argv: Sequence[str] | None = None) -> int:
    ap = harness.parser(
        __doc__,
        full_doc=True,
        quick="10 cases per table, 2 RRT cases of 10 s",
        out="results/collision_avoidance",
    )
    ap.add_argument("--cases", type=int, default=200, help="Table II cases (env seeds 0..N-1), default 200")
    ap.add_argument(
        "--obstacle-cases", type=int, default=None, help="Table III cases per environment (default --cases)"
    )
    ap.add_argument("--rrt-cases", type=int, default=5, help="Table II cases given to the composition RRT")
    ap.add_argument("--rrt-budget", type=float, default=120.0, help="RRT search budget per case [s]")
    ap.add_argument("--sections", nargs="+", choices=SECTIONS, default=list(SECTIONS))
    ap.add_argument("--resume", action="store_true", help="skip cases already in <out>/cases.csv")
    harness.add_backend_arguments(ap, "processes (the machine is shared)")
    args = ap.parse_args(argv)
    if args.quick:
        args.cases, args.rrt_cases, args.rrt_budget = min(args.cases, 10), min(args.rrt_cases, 2), 10.0
    if args.obstacle_cases is None:
        args.obstacle_cases = args.cases
    if min(args.cases, args.obstacle_cases, args.rrt_cases) < 0 or args.rrt_budget <= 0:
        ap.error("case counts must be >= 0 and --rrt-budget > 0")
    backend = harness.backend_or_exit(ap, args)
    csv_path = harness.out_dir(args.out) / "cases.csv"
    if csv_path.exists() and not args.resume:  # an earlier run's cases are kept aside, not overwritten
        csv_path.rename(csv_path.with_suffix(f".{time.strftime('%Y%m%d-%H%M%S')}.csv"))
    log = harness.ResultRows(csv_path, lambda r: (r["section"], r["env_id"], r["case"], r["policy"]), FIELDS)
    tasks = [t for t in build_tasks(args) if t.key not in log]
    print(f"{len(tasks)} cases to run ({len(log)} already in {csv_path}); {backend.describe()}", flush=True)
    t0 = time.perf_counter()
    with backend:
        for row in harness.run_tasks(backend, run_task, [(t,) for t in tasks], unit="case"):
            log.add(row)
    rows = log.rows
    report = []
    if "table2" in args.sections:
        report.append(table2(rows))
    if "table3" in args.sections:
        report.append(table3(rows))
    if "rrt" in args.sections:
        report.append(table_rrt(rows, args.rrt_budget))
    if "figures" in args.sections:
        paths = figures(args.out, args.rrt_budget)
        report.append("figures: " + ", ".join(str(p) for p in paths))
    command = "python -m benchmarks.collision_avoidance " + " ".join(sys.argv[1:] if argv is None else argv)
    report.append(f"command: {command}\nwall time of this run: {time.perf_counter() - t0:.0f} s")
    text = "\n\n".join(report)
    print("\n" + text)
    harness.write_text(args.out / "tables.txt", text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
