"""Robustness of numerical control to imperfect robots (the paper's future work, Sec. VI).

    .venv/bin/python -m benchmarks.robustness                    # combined sweep, 20 cases
    .venv/bin/python -m benchmarks.robustness --quick            # 2 cases, levels 0 and 1 (about a minute)
    .venv/bin/python -m benchmarks.robustness --sweeps misfire,drive,turn,radius --cases 5
    .venv/bin/python -m benchmarks.robustness --levels 0 0.25 0.5 1 2
    .venv/bin/python -m benchmarks.robustness --resume           # finish an interrupted run
    .venv/bin/python -m benchmarks.robustness --backend ray      # episodes as Ray tasks (or --workers 2)

Every episode is a seeded ``StressBot-Random5-v0`` case (5 robots, 3 groups, 20 x 20, r = 0.05,
goal tolerance 0.1, at most 1000 steps): case ``i`` is ``env.reset(seed=i)`` and the policy is reset
with the same seed, so every policy and level faces the same starts and goals (the layout of a seed
does not depend on the uncertainty options).  The robots' imperfections are those of
:class:`stressbot_gym.sim.uncertainty.Actuation`, passed to ``gym.make`` as keyword options:

    base = Actuation(pfsm_error_rate=0.02, drive_noise=0.05, turn_noise=0.05, turning_radius_spread=0.05)

Sweeps (``--sweeps``): ``combined`` scales all four by the level (``base.scaled(level)``);
``misfire``, ``drive``, ``turn`` and ``radius`` scale one source and leave the others off.  Level 0 is
the exact environment (nothing drawn, identical to ``gym.make`` without the options); it is run once
and shared by every sweep.  Default levels: 0, 0.01, 0.05, 0.25, 1 (the suggested 0.25 / 0.5 / 1 / 2
are all past the point where every policy fails, see below).

Policies (``--policies``)
    ``nc``: :class:`stressbot_gym.agents.open_loop.ReplanningNCPolicy` with ``replan_on_deviation=False`` on
    ``collision="pass"``: the paper's collision-unaware minimum-effort plan, solved once from the
    start and played blindly.  The episode ends when the plan is used up (or at the goals); its
    final error is where the imperfect robots end up.
    ``ncca``: :class:`stressbot_gym.agents.ncca.NCCAPolicy` with its defaults on the default
    ``collision="stop"``
    (Algorithm 1; it re-plans from the actual state whenever the state deviates from the plan by
    more than ``replan_tolerance = 1e-6``).
    ``ncca_tol``: the same with ``replan_tolerance = --replan-tolerance`` (default 0.05, half the
    goal tolerance): it keeps following its plan through small deviations.

NC-CA's episodes end at the goals, at the env's 1000-step limit, or when the policy's own budget
(``--time-budget`` seconds of planning, default 10; NCCAPolicy's default is 120) is used up, after
which it would only hold.  Episodes that hit the time budget make results depend on machine speed.

Output (``--out``, default ``results/robustness/``): ``episodes.csv``, one row per finished episode,
written as it finishes (``--resume`` keeps the rows already there and runs the rest; rows recorded
with other ``agents/`` or ``stressbot_gym/`` sources, column ``code``, are rerun); ``summary.csv``
and the printed table, per sweep, level and policy: success rate, mean / median of the final
largest robot-goal distance, time-outs and median planning time; ``robustness.png``, success rate
and median final error against the level.

BLAS threads are pinned to 1 before numpy loads (small problems on a shared machine).
"""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

from benchmarks import harness

harness.pin_blas_threads()

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

from stressbot_gym.evaluation.runner import run_episode  # noqa: E402
from stressbot_gym.sim.uncertainty import Actuation  # noqa: E402

ENV_ID = "stressbot_gym:StressBot-Random5-v0"
BASE = Actuation(pfsm_error_rate=0.02, drive_noise=0.05, turn_noise=0.05, turning_radius_spread=0.05)
NOISE_FIELDS = ("pfsm_error_rate", "drive_noise", "turn_noise", "turning_radius_spread")
SWEEPS: dict[str, tuple[str, ...]] = {
    "combined": NOISE_FIELDS,
    "misfire": ("pfsm_error_rate",),
    "drive": ("drive_noise",),
    "turn": ("turn_noise",),
    "radius": ("turning_radius_spread",),
}
LEVELS = (0.0, 0.01, 0.05, 0.25, 1.0)
QUICK_LEVELS = (0.0, 1.0)
POLICIES = ("nc", "ncca", "ncca_tol")
CASES = 20
QUICK_CASES = 2
TIME_BUDGET = 10.0
QUICK_TIME_BUDGET = 5.0
REPLAN_TOLERANCE = 0.05
OUT = Path("results/robustness")
ERROR_FLOOR = 1e-6

EPISODE_FIELDS = (
    "policy",
    "sweep",
    "level",
    "case",
    "seed",
    *NOISE_FIELDS,
    "control",
    "collision",
    "success",
    "final_error",
    "min_error",
    "end",
    "steps",
    "collisions",
    "misfires",
    "timed_out",
    "timeout_reason",
    "planning_time",
    "nc_time",
    "n_nc_calls",
    "n_replans",
    "wall_time",
    "code",
)


def code_version() -> str:
    """Short hash of the sources an episode depends on (``agents/`` and ``stressbot_gym/``).

    The policies and the environment are still being worked on; ``--resume`` reruns episodes
    recorded with other sources instead of mixing versions in one table.
    """
    import hashlib

    h = hashlib.sha1()
    root = harness.ROOT
    for path in sorted([*root.glob("agents/**/*.py"), *root.glob("stressbot_gym/**/*.py")]):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:10]


def actuation(sweep: str, level: float, control: str = "abstract") -> Actuation:
    """The imperfections of ``sweep`` at ``level``: the sweep's sources of :data:`BASE` times ``level``.

    Raises:
        ValueError: unknown sweep, or a negative level.
    """
    if sweep not in SWEEPS:
        raise ValueError(f"unknown sweep {sweep!r}; known: {', '.join(SWEEPS)}")
    if not (math.isfinite(level) and level >= 0):
        raise ValueError(f"level must be finite and >= 0, got {level!r}")
    scaled = replace(BASE, control=control).scaled(level)  # type: ignore[arg-type]
    off = {f: 0.0 for f in NOISE_FIELDS if f not in SWEEPS[sweep]}
    return replace(scaled, **off)


def env_kwargs(act: Actuation, collision: str) -> dict[str, Any]:
    """``gym.make`` keyword options for ``act`` and a collision mode."""
    return {"collision": collision, "control": act.control, **{f: getattr(act, f) for f in NOISE_FIELDS}}


@dataclass(frozen=True)
class PolicySpec:
    """How one benchmarked policy is built and run.

    Attributes:
        name: column label.
        collision: the environment's collision mode for this policy.
        build: ``build(env, seed, time_budget, replan_tolerance) -> policy``.
        single_plan: the episode ends when the policy's first plan is used up (open loop).
    """

    name: str
    collision: str
    build: Callable[[Any, int, float, float], Any]
    single_plan: bool = False


def _nc(env: Any, seed: int, time_budget: float, replan_tolerance: float) -> Any:
    from stressbot_gym.agents.open_loop import OpenLoopNCPolicy

    return OpenLoopNCPolicy(env, seed=seed, replan_on_deviation=False, time_budget=time_budget)


def _ncca(env: Any, seed: int, time_budget: float, replan_tolerance: float) -> Any:
    from stressbot_gym.agents.ncca import NCCAPolicy

    return NCCAPolicy(env, seed=seed, time_budget=time_budget)


def _ncca_tol(env: Any, seed: int, time_budget: float, replan_tolerance: float) -> Any:
    from stressbot_gym.agents.ncca import NCCAPolicy

    return NCCAPolicy(env, seed=seed, time_budget=time_budget, replan_tolerance=replan_tolerance)


SPECS: dict[str, PolicySpec] = {
    "nc": PolicySpec("nc", "pass", _nc, single_plan=True),
    "ncca": PolicySpec("ncca", "stop", _ncca),
    "ncca_tol": PolicySpec("ncca_tol", "stop", _ncca_tol),
}


@dataclass(frozen=True)
class Job:
    """One episode to run: a policy on a case under one set of imperfections."""

    policy: str
    sweep: str
    level: float
    case: int
    act: Actuation

    def key(self) -> tuple[str, ...]:
        """Identity of the episode (the sweep label is not part of it: level 0 is shared)."""
        return (self.policy, str(self.case), *_noise_key(asdict(self.act)))


def _noise_key(values: dict[str, Any]) -> tuple[str, ...]:
    # repr(float) round-trips exactly, so keys read back from the CSV equal freshly built ones.
    return (*(repr(float(values[f])) for f in NOISE_FIELDS), str(values["control"]))


def _row_key(row: dict[str, Any]) -> tuple[str, ...]:
    return (str(row["policy"]), str(int(row["case"])), *_noise_key(row))


def make_jobs(
    policies: Sequence[str], sweeps: Sequence[str], levels: Sequence[float], cases: int, control: str
) -> list[Job]:
    """Every episode of a run, level by level (cheap levels first), without duplicates."""
    jobs: dict[tuple[str, ...], Job] = {}
    for level in sorted(levels):
        for sweep in sweeps:
            act = actuation(sweep, level, control)
            for case in range(cases):
                for policy in policies:
                    job = Job(policy, sweep, float(level), case, act)
                    jobs.setdefault(job.key(), job)
    return list(jobs.values())


def play_case(
    env_id: str,
    env_kwargs: dict[str, Any],
    build: Callable[[Any, int], Any],
    seed: int,
    stop: Callable[[Any, dict[str, Any]], str | None] | None = None,
) -> dict[str, Any]:
    """One seeded episode under imperfections: the measures every robustness benchmark records.

    ``build(env, seed)`` makes the policy; ``stop`` is the runner's early-stop rule (default: end when
    the policy reports a time-out, after which it only holds).  Collisions are the contact events
    the env counted while sweeping the *realised* (noisy) drives of every step.  An exception from
    the policy or the env ends the episode as a failure (``end`` holds it) instead of the sweep.
    Returns a dict with ``success``, ``final_error`` (largest robot-goal distance at the end),
    ``min_error``, ``end``, ``steps``, ``collisions``, ``travel``, ``misfires``, ``timed_out``,
    ``timeout_reason``, ``planning_time`` (the policy's own, else its ``predict`` time), ``nc_time``,
    ``n_nc_calls``, ``n_replans``, ``wall_time``, and ``info`` (the policy's ``info``) and
    ``true_turning_radius`` for callers that report more.
    """
    env = gym.make(env_id, **env_kwargs)
    t0 = time.perf_counter()
    misfires = 0
    errors: list[float] = []
    policy: Any = None
    row: dict[str, Any] = {"steps": 0, "collisions": 0, "travel": 0.0, "planning_time_s": math.nan}

    def on_step(step: int, action: Any, obs: Any, reward: float, info: dict[str, Any]) -> None:
        nonlocal misfires
        sim = env.unwrapped
        misfires += int(np.count_nonzero(info["misfires"]))
        errors.append(float(np.max(np.linalg.norm(sim.positions - sim.goals, axis=1))))

    try:
        policy = build(env, seed)
        row, _ = run_episode(policy, env, seed, on_step=on_step, stop=stop or stop_on_timeout)
        end = f"error: {row['error']}" if row["error"] else row["end"]
    except Exception as e:  # one broken episode (here: the policy's constructor) must not end a long sweep
        end = f"error: {type(e).__name__}: {e}"
    sim = env.unwrapped
    final = (
        float(np.max(np.linalg.norm(sim.positions - sim.goals, axis=1)))
        if sim.positions is not None
        else math.nan
    )
    tol = float(sim.scenario.goal_tolerance)
    pinfo: dict[str, Any] = dict(getattr(policy, "info", {}) or {})
    radius = getattr(sim, "true_turning_radius", None)
    env.close()
    return {
        "success": int(final <= tol and not end.startswith("error")),
        "final_error": final,
        "min_error": min(errors) if errors else final,
        "end": end,
        "steps": int(row["steps"]),
        "collisions": int(row["collisions"]),
        "travel": round(float(row["travel"]), 4),
        "misfires": misfires,
        "timed_out": int(bool(pinfo.get("timed_out", False))),
        "timeout_reason": pinfo.get("timeout_reason", ""),
        "planning_time": round(float(pinfo.get("planning_time", row["planning_time_s"])), 4),
        "nc_time": round(float(pinfo.get("nc_time", math.nan)), 4),
        "n_nc_calls": int(pinfo.get("n_nc_calls", 0)),
        "n_replans": int(pinfo.get("n_replans", 0)),
        "wall_time": round(time.perf_counter() - t0, 4),
        "info": pinfo,
        "true_turning_radius": None if radius is None else np.array(radius),
    }


def stop_on_timeout(policy: Any, info: dict[str, Any]) -> str | None:
    """End an episode once the policy reports a time-out: it only holds from there on."""
    return "timed_out" if getattr(policy, "info", {}).get("timed_out") else None


def episode_row(
    spec: PolicySpec, job: Job, time_budget: float, replan_tolerance: float, code: str = ""
) -> dict[str, Any]:
    """Play one episode (:func:`play_case`) and return its :data:`EPISODE_FIELDS` row.

    ``code`` is the :func:`code_version` recorded with the row.
    """

    def stop(policy: Any, info: dict[str, Any]) -> str | None:
        if spec.single_plan and (policy.plan is None or policy.plan.remaining == 0):
            return "plan_used_up" if policy.plan is not None else "no_plan"
        return stop_on_timeout(policy, info)

    out = play_case(
        ENV_ID,
        env_kwargs(job.act, spec.collision),
        lambda env, seed: spec.build(env, seed, time_budget, replan_tolerance),
        job.case,
        stop,
    )
    row = {
        "policy": spec.name,
        "sweep": job.sweep,
        "level": job.level,
        "case": job.case,
        "seed": job.case,
        **{f: getattr(job.act, f) for f in NOISE_FIELDS},
        "control": job.act.control,
        "collision": spec.collision,
        "code": code,
    }
    return {f: row[f] if f in row else out[f] for f in EPISODE_FIELDS}


def _run_job(
    spec: PolicySpec, job: Job, budget: float, tolerance: float, code: str
) -> tuple[Job, dict[str, Any]]:
    """One episode with its job (the unit of work of every backend: results come back in any order)."""
    return job, episode_row(spec, job, budget, tolerance, code)


def summary_rows(
    rows: Sequence[dict[str, Any]],
    policies: Sequence[str],
    sweeps: Sequence[str],
    levels: Sequence[float],
    control: str,
) -> list[dict[str, Any]]:
    """Per sweep, level and policy: episodes, success rate, final error statistics, time-outs, timing.

    Episodes are matched by their imperfections, so the shared level-0 episodes count for every
    sweep.
    """
    by_key: dict[tuple[str, ...], list[dict[str, Any]]] = {}
    for r in rows:
        by_key.setdefault((str(r["policy"]), *_noise_key(r)), []).append(r)
    out: list[dict[str, Any]] = []
    for sweep in sweeps:
        for level in sorted(levels):
            act = actuation(sweep, level, control)
            for policy in policies:
                eps = by_key.get((policy, *_noise_key(asdict(act))), [])
                if not eps:
                    continue
                err = [float(e["final_error"]) for e in eps]
                out.append(
                    {
                        "sweep": sweep,
                        "level": level,
                        **{f: getattr(act, f) for f in SWEEPS[sweep]},
                        "policy": policy,
                        "episodes": len(eps),
                        "success_rate": round(
                            harness.mean([float(e["success"]) for e in eps], finite=True), 3
                        ),
                        "mean_error": round(harness.mean(err, finite=True), 4),
                        "median_error": round(harness.median(err, finite=True), 4),
                        "timeouts": sum(int(e["timed_out"]) for e in eps),
                        "median_steps": harness.median([float(e["steps"]) for e in eps], finite=True),
                        "median_plan_s": round(
                            harness.median([float(e["planning_time"]) for e in eps], finite=True), 3
                        ),
                        "median_nc_calls": harness.median([float(e["n_nc_calls"]) for e in eps], finite=True),
                        "mean_misfires": round(
                            harness.mean([float(e["misfires"]) for e in eps], finite=True), 1
                        ),
                    }
                )
    return out


def print_summary(summary: Sequence[dict[str, Any]], file: Any = None) -> None:
    """Print the summary, one block per sweep (columns differ between sweeps)."""
    for sweep in dict.fromkeys(r["sweep"] for r in summary):
        block = [{k: v for k, v in r.items() if k != "sweep"} for r in summary if r["sweep"] == sweep]
        print(f"\n== sweep: {sweep}", file=file)
        print("\n".join(harness.text_table(block, list(block[0]))), file=file)


def plot(path: Path, summary: Sequence[dict[str, Any]], title: str | None = None) -> None:
    """Success rate and median final error against the level, one column per sweep (``title``: first line)."""
    plt = harness.pyplot()
    sweeps = list(dict.fromkeys(r["sweep"] for r in summary))
    width = max(3.6 * len(sweeps), 6.5)
    fig, axes = plt.subplots(2, len(sweeps), figsize=(width, 6.5), squeeze=False, sharex=True)
    levels = sorted({float(r["level"]) for r in summary})
    positive = [x for x in levels if x > 0]
    linthresh = positive[0] if positive else 1.0
    for c, sweep in enumerate(sweeps):
        for i, policy in enumerate(dict.fromkeys(r["policy"] for r in summary)):
            # Different markers and sizes: several policies often lie on the same points.
            style = {"marker": "os^dv"[i % 5], "ms": 8 - 2 * (i % 3), "label": policy}
            pts = sorted(
                ((float(r["level"]), r) for r in summary if r["sweep"] == sweep and r["policy"] == policy),
                key=lambda p: p[0],
            )
            if not pts:
                continue
            x = [p[0] for p in pts]
            axes[0, c].plot(x, [p[1]["success_rate"] for p in pts], "-", **style)
            # Exact plans end ~1e-12 from the goals: clip to keep them on the log axis.
            axes[1, c].plot(x, [max(p[1]["median_error"], ERROR_FLOOR) for p in pts], "-", **style)
        axes[0, c].set_title(sweep)
        axes[0, c].set_ylim(-0.05, 1.05)
        axes[1, c].set_yscale("log")
        axes[1, c].axhline(0.1, color="grey", ls=":", lw=1, label="goal tolerance")
        for ax in axes[:, c]:
            ax.set_xscale("symlog", linthresh=linthresh)
            ax.set_xlim(-0.3 * linthresh, 1.5 * max(levels[-1], linthresh))
            ax.grid(alpha=0.3)
        axes[1, c].set_xlabel("level (x base)")
    axes[0, 0].set_ylabel("success rate")
    axes[1, 0].set_ylabel(f"median final max robot-goal distance\n(floor {ERROR_FLOOR:g})")
    axes[0, 0].legend(fontsize=8)
    axes[1, 0].legend(fontsize=8)
    fig.suptitle(
        (title or "StressBot-Random5-v0, NC under imperfect robots")
        + "; base (level 1):\n"
        + ", ".join(f"{f}={getattr(BASE, f):g}" for f in NOISE_FIELDS),
        fontsize=9,
    )
    fig.tight_layout()
    harness.save_figure(fig, path, dpi=110)


def _parse_list(text: str, known: Iterable[str], what: str) -> list[str]:
    items = [s.strip() for s in text.split(",") if s.strip()]
    bad = [s for s in items if s not in known]
    if bad or not items:
        raise argparse.ArgumentTypeError(f"unknown {what} {bad or text!r}; choose from {', '.join(known)}")
    return items


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (see the module docstring); returns the exit status."""
    ap = harness.parser(__doc__, out=OUT, quick="2 cases, levels 0 and 1, 5 s budget")
    ap.add_argument("--cases", type=int, default=None, help=f"seeded cases per level (default {CASES})")
    ap.add_argument("--levels", type=float, nargs="+", default=None, help=f"levels (default {LEVELS})")
    ap.add_argument(
        "--sweeps",
        type=lambda s: _parse_list(s, SWEEPS, "sweep"),
        default=["combined"],
        help=f"comma-separated sweeps: {', '.join(SWEEPS)} (default combined)",
    )
    ap.add_argument(
        "--policies",
        type=lambda s: _parse_list(s, SPECS, "policy"),
        default=list(POLICIES),
        help=f"comma-separated policies: {', '.join(SPECS)} (default all)",
    )
    ap.add_argument(
        "--control", choices=("abstract", "pfsm"), default="abstract", help="how steps reach robots"
    )
    ap.add_argument("--time-budget", type=float, default=None, help=f"planning s per episode ({TIME_BUDGET})")
    ap.add_argument("--replan-tolerance", type=float, default=REPLAN_TOLERANCE, help="of ncca_tol")
    ap.add_argument("--resume", action="store_true", help="keep finished episodes of --out and run the rest")
    ap.add_argument("--no-plot", action="store_true")
    harness.add_backend_arguments(ap, "processes")
    args = ap.parse_args(argv)
    cases = args.cases if args.cases is not None else (QUICK_CASES if args.quick else CASES)
    levels = args.levels if args.levels is not None else list(QUICK_LEVELS if args.quick else LEVELS)
    budget = (
        args.time_budget
        if args.time_budget is not None
        else (QUICK_TIME_BUDGET if args.quick else TIME_BUDGET)
    )
    if cases < 1:
        ap.error("--cases must be >= 1")
    if any(not (math.isfinite(x) and x >= 0) for x in levels):
        ap.error("--levels must be finite and >= 0")
    if not budget > 0 or not args.replan_tolerance > 0:
        ap.error("--time-budget and --replan-tolerance must be > 0")
    backend = harness.backend_or_exit(ap, args)

    path = harness.out_dir(args.out) / "episodes.csv"
    code = code_version()
    try:
        # Later rows of a key replace earlier ones; rows of other sources are rerun, never mixed in.
        log = harness.ResultRows(path, _row_key, EPISODE_FIELDS, args.resume, lambda r: r["code"] == code)
    except ValueError as e:
        ap.error(str(e))
    jobs = make_jobs(args.policies, args.sweeps, levels, cases, args.control)
    todo = [j for j in jobs if j.key() not in log]
    harness.say(
        f"{len(jobs)} episodes ({len(jobs) - len(todo)} already in {path}"
        + (f", {log.stale} recorded with other sources are rerun" if log.stale else "")
        + f"), code {code}, time budget {budget:g} s, ncca_tol replan_tolerance {args.replan_tolerance:g}"
    )
    tasks = [(SPECS[job.policy], job, budget, args.replan_tolerance, code) for job in todo]
    with backend:
        for _job, row in harness.run_tasks(backend, _run_job, tasks, "episodes", "ep"):
            log.add(row)
    rows = [log.done[j.key()] for j in jobs]
    summary = summary_rows(rows, args.policies, args.sweeps, levels, args.control)
    print_summary(summary)
    harness.write_csv(args.out / "summary.csv", summary)
    if not args.no_plot:
        plot(args.out / "robustness.png", summary)
    harness.say(f"\nwrote {path}, {args.out / 'summary.csv'}" + ("" if args.no_plot else ", robustness.png"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
