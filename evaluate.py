"""Compare policies on the same seeded episodes of a StressBot env (the project's main job).

    python evaluate.py                 # NC-CA, open-loop NC, random and the shipped model, default rung
    python evaluate.py --env StressBot-OneRobot-v0 --episodes 200 --workers 2 \\
        --policies ncca random runs/train/ppo_StressBot-OneRobot-Discrete-v0_s0/best_model.zip
    python evaluate.py --resume results/evaluate/StressBot-TwoRobots-v0_20260101-120000   # finish a sweep

Policies are names (``ncca``, ``nc``, ``random``, ``rrt``, ``default-model``; see
:mod:`agents.registry`) or paths to SB3 model files (``train.py`` or rl-zoo3).
Episode ``i`` is ``env.reset(seed=seed + i)`` for every policy, and the policy is
reset with the same seed, so all policies face identical episodes and every
episode is reproducible on its own, whatever ``--workers`` is.

Per episode, counted honestly from the env:

* success: the episode ended with ``terminated`` and ``info["is_success"]``;
* time-out: ``truncated`` (the id's step limit) or the policy's own
  ``info["timed_out"]`` (a planner's time budget);
* travel: the env's ``info["travel"]`` (distance driven by all robots);
  collisions: the sum of ``info["collisions"]`` (contact events);
* policy time: wall time spent in ``predict`` (planning or network inference);
  planning time: the policy's own ``info["planning_time"]`` where it reports one.

Outputs, in the run folder (default ``results/evaluate/<env>_<time>/``)::

    config.json                    the settings (what --resume reuses)
    episodes.jsonl                 one line per finished episode, appended as it finishes
    episodes.csv                   the same as a table
    summary.csv, summary.json      per policy: success rate, travel mean/median, steps,
                                   collisions, time-outs, time per episode
    metrics.png                    bar charts of the summary
    trajectory_<policy>.png        each policy on the shared episode --plot-episode
    trajectories/<policy>.npz      that episode's positions, for re-plotting

Episodes are saved as they finish, so an interrupted sweep (Ctrl-C) keeps them and
``--resume DIR`` runs only the missing ones.  Bad input (unknown policy or env id,
a missing, corrupt or mismatched model file, an existing output folder without
``--overwrite``) is reported in one line with exit status 2 before anything is written.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import csv
import datetime as _dt
import json
import math
import multiprocessing as mp
import shutil
import signal
import sys
import time
import traceback
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

DEFAULT_POLICIES = ("ncca", "nc", "random", "default-model")
DEFAULT_ENV = "StressBot-TwoRobots-v0"
DEFAULT_EPISODES = 100
DEFAULT_SEED = 0
DEFAULT_RESULTS = Path("results") / "evaluate"
ROW_FIELDS = (
    "policy",
    "episode",
    "seed",
    "success",
    "terminated",
    "truncated",
    "policy_timed_out",
    "timed_out",
    "steps",
    "travel",
    "collisions",
    "return",
    "policy_time_s",
    "planning_time_s",
    "wall_time_s",
    "status",
    "error",
)
SUMMARY_FIELDS = (
    "policy",
    "episodes",
    "success_rate",
    "travel_mean",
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


class UsageError(Exception):
    """Bad input: printed as one line, exit status 2, nothing written."""


# --------------------------------------------------------------------------- episodes
def make_env(config: dict[str, Any]) -> Any:
    """The native env of a config (``gym.make(env_id, **env_kwargs)``, optional step limit)."""
    import gymnasium as gym

    import stressbot_gym  # noqa: F401  (registers the ids in worker processes)

    kwargs = dict(config["env_kwargs"])
    if config.get("max_steps"):
        kwargs["max_episode_steps"] = int(config["max_steps"])
    return gym.make(config["env_id"], **kwargs)


def run_episode(policy: Any, env: Any, seed: int, record: bool = False) -> tuple[dict[str, Any], Any]:
    """Play one episode ``reset(seed=seed)``: ``(row, trajectory or None)``.

    An exception raised by the policy (or by the env on its action) ends the
    episode as a failure with the message in ``row["error"]``.
    """
    obs, info = env.reset(seed=seed)
    policy.reset(seed=seed)
    row: dict[str, Any] = {"seed": seed, "error": ""}
    positions = [info["positions"].copy()] if record else None
    terminated = truncated = False
    steps, collisions, ret, policy_time = 0, 0, 0.0, 0.0
    state: Any = None
    t_start = time.perf_counter()
    try:
        while not (terminated or truncated):
            t0 = time.perf_counter()
            action, state = policy.predict(
                obs, state, episode_start=np.array([steps == 0]), deterministic=True
            )
            policy_time += time.perf_counter() - t0
            obs, reward, terminated, truncated, info = env.step(action)
            steps += 1
            ret += float(reward)
            collisions += int(info.get("collisions", 0))
            if positions is not None:
                positions.append(info["positions"].copy())
    except Exception as e:  # a policy that crashes fails its episode; the sweep goes on
        row["error"] = f"{type(e).__name__}: {e}"
        row["traceback"] = traceback.format_exc()
    pinfo = getattr(policy, "info", {}) or {}
    policy_timed_out = bool(pinfo.get("timed_out", False))
    planning = pinfo.get("planning_time")
    row.update(
        success=bool(terminated and info.get("is_success", False) and not row["error"]),
        terminated=bool(terminated),
        truncated=bool(truncated),
        policy_timed_out=policy_timed_out,
        timed_out=bool(truncated or policy_timed_out),
        steps=steps,
        travel=float(info.get("travel", 0.0)),
        collisions=collisions,
        policy_time_s=policy_time,
        planning_time_s=float(planning) if planning is not None else policy_time,
        wall_time_s=time.perf_counter() - t_start,
        status=str(pinfo.get("status", "")),
    )
    row["return"] = ret
    trajectory = None
    if positions is not None:
        trajectory = {"positions": np.asarray(positions), "goals": np.asarray(info["goals"])}
    return row, trajectory


def _init_worker() -> None:
    import torch

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle (see sweep)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)

    torch.set_num_threads(1)  # the workers already use every core
    warnings.filterwarnings("ignore", category=UserWarning)


def run_chunk(
    config: dict[str, Any], spec: str, label: str, episodes: Sequence[int]
) -> list[tuple[dict[str, Any], Any]]:
    """Run ``episodes`` of one policy in a fresh env (the unit of work of ``--workers``)."""
    from agents.registry import make_policy

    env = make_env(config)
    policy = make_policy(spec, env, seed=config["seed"])
    out = []
    for i in episodes:
        row, traj = run_episode(policy, env, config["seed"] + i, record=i == config["plot_episode"])
        out.append(({"policy": label, "episode": i, **row}, traj))
    env.close()
    return out


# --------------------------------------------------------------------------- summary
def _mean(values: Sequence[float]) -> float:
    return float(np.mean(values)) if len(values) else float("nan")


def _median(values: Sequence[float]) -> float:
    return float(np.median(values)) if len(values) else float("nan")


def summarize(rows: Sequence[dict[str, Any]], labels: Sequence[str]) -> list[dict[str, Any]]:
    """One summary dict per policy (in ``labels`` order) over its finished episodes."""
    out = []
    for label in labels:
        rs = [r for r in rows if r["policy"] == label]
        ok = [r for r in rs if r["success"]]
        n = len(rs)
        out.append(
            {
                "policy": label,
                "episodes": n,
                "success_rate": len(ok) / n if n else float("nan"),
                "travel_mean": _mean([r["travel"] for r in rs]),
                "travel_median": _median([r["travel"] for r in rs]),
                "travel_success_mean": _mean([r["travel"] for r in ok]),
                "travel_success_median": _median([r["travel"] for r in ok]),
                "steps_mean": _mean([r["steps"] for r in rs]),
                "steps_median": _median([r["steps"] for r in rs]),
                "collisions_mean": _mean([r["collisions"] for r in rs]),
                "collision_episode_rate": sum(r["collisions"] > 0 for r in rs) / n if n else float("nan"),
                "timeouts": sum(bool(r["timed_out"]) for r in rs),
                "timeout_rate": sum(bool(r["timed_out"]) for r in rs) / n if n else float("nan"),
                "policy_time_mean_s": _mean([r["policy_time_s"] for r in rs]),
                "planning_time_mean_s": _mean([r["planning_time_s"] for r in rs]),
                "errors": sum(bool(r["error"]) for r in rs),
            }
        )
    return out


def format_table(summary: Sequence[dict[str, Any]]) -> str:
    """The summary as a fixed-width text table (what is printed)."""
    cols = [
        ("policy", "policy", "{}"),
        ("episodes", "eps", "{:d}"),
        ("success_rate", "success", "{:.1%}"),
        ("travel_mean", "travel mean", "{:.2f}"),
        ("travel_median", "travel med", "{:.2f}"),
        ("steps_mean", "steps", "{:.1f}"),
        ("collisions_mean", "collisions", "{:.2f}"),
        ("timeouts", "time-outs", "{:d}"),
        ("policy_time_mean_s", "time/ep [s]", "{:.4f}"),
        ("errors", "errors", "{:d}"),
    ]

    def cell(fmt: str, v: Any) -> str:
        if isinstance(v, float) and math.isnan(v):
            return "-"
        return fmt.format(v)

    body = [[cell(fmt, s[key]) for key, _, fmt in cols] for s in summary]
    head = [title for _, title, _ in cols]
    widths = [max(len(h), *(len(r[k]) for r in body)) if body else len(h) for k, h in enumerate(head)]
    lines = [
        "  ".join(
            h.ljust(w) if k == 0 else h.rjust(w) for k, (h, w) in enumerate(zip(head, widths, strict=True))
        )
    ]
    lines.append("  ".join("-" * w for w in widths))
    for r in body:
        lines.append(
            "  ".join(
                c.ljust(w) if k == 0 else c.rjust(w) for k, (c, w) in enumerate(zip(r, widths, strict=True))
            )
        )
    return "\n".join(lines)


def _write_csv(path: Path, rows: Sequence[dict[str, Any]], fields: Sequence[str]) -> None:
    import io

    from agents.sb3_policy import atomic_write_bytes

    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(fields), extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow(r)
    atomic_write_bytes(path, buf.getvalue().encode())


def _json_safe(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.generic):
        return _json_safe(value.item())
    return value


def write_json(path: Path, data: Any) -> None:
    """Write ``data`` as JSON (NaN as null), atomically."""
    from agents.sb3_policy import atomic_write_bytes

    atomic_write_bytes(path, (json.dumps(_json_safe(data), indent=2) + "\n").encode())


# --------------------------------------------------------------------------- plots
def plot_metrics(summary: Sequence[dict[str, Any]], path: Path, title: str) -> None:
    """A bar chart per metric, one bar per policy."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [
        ("success_rate", "success rate", None),
        ("travel_mean", "travel (mean; dot = median)", "travel_median"),
        ("steps_mean", "steps per episode", None),
        ("collisions_mean", "collisions per episode", None),
        ("timeout_rate", "time-out rate", None),
        ("policy_time_mean_s", "policy time per episode [s]", None),
    ]
    labels = [s["policy"] for s in summary]
    x = np.arange(len(labels))
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5))
    colors = plt.get_cmap("tab10")(np.arange(len(labels)) % 10)
    for ax, (key, name, extra) in zip(axes.ravel(), panels, strict=True):
        vals = np.array([s[key] for s in summary], dtype=float)
        ax.bar(x, np.nan_to_num(vals), color=colors)
        if extra:
            ax.plot(x, [s[extra] for s in summary], "ko", ms=4)
        for xi, v in zip(x, vals, strict=True):
            ax.annotate("-" if math.isnan(v) else f"{v:.3g}", (xi, 0 if math.isnan(v) else v), ha="center",
                        va="bottom", fontsize=8)  # fmt: skip
        ax.set_title(name, fontsize=10)
        ax.set_xticks(x, labels, rotation=20, ha="right", fontsize=8)
        if key.endswith("rate"):
            ax.set_ylim(0, 1.05)
        if key == "policy_time_mean_s" and np.nanmax(np.nan_to_num(vals)) > 0:
            ax.set_yscale("log")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_trajectory(
    config: dict[str, Any], label: str, traj: dict[str, Any], row: dict[str, Any], path: Path
) -> None:
    """The robots' paths on the shared episode, with starts, goals, obstacles and the arena."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon, Rectangle

    env = make_env(config)
    sc = env.unwrapped.scenario
    env.close()
    pos, goals = traj["positions"], traj["goals"]
    fig, ax = plt.subplots(figsize=(6, 6))
    w, h = sc.arena_size
    ax.add_patch(Rectangle((0, 0), w, h, fill=False, ec="k", lw=1))
    for x, y, r in sc.obstacles:
        ax.add_patch(Circle((x, y), r, color="0.6"))
    for poly in sc.polygons:
        ax.add_patch(Polygon(poly, color="0.6"))
    colors = plt.get_cmap("tab10")(np.arange(sc.n_robots) % 10)
    for j in range(sc.n_robots):
        c = colors[j]
        ax.plot(pos[:, j, 0], pos[:, j, 1], "-", color=c, lw=1, alpha=0.8)
        ax.plot(*pos[0, j], "o", color=c, ms=6, mfc="none")
        ax.add_patch(Circle(tuple(pos[-1, j]), sc.robot_radius, color=c, alpha=0.5))
        ax.add_patch(Circle(tuple(goals[j]), sc.goal_tolerance, fill=False, ec=c, ls="--", lw=1))
        ax.plot(*goals[j], "x", color=c, ms=7)
    ax.set_xlim(-0.5, w + 0.5)
    ax.set_ylim(-0.5, h + 0.5)
    ax.set_aspect("equal")
    outcome = "success" if row["success"] else ("time-out" if row["timed_out"] else "failure")
    ax.set_title(
        f"{label} on {config['env_id']}, episode {row['episode']} (seed {row['seed']})\n"
        f"{outcome}, {row['steps']} steps, travel {row['travel']:.2f}, {row['collisions']} collisions",
        fontsize=9,
    )
    ax.text(
        0.01, 0.01, "o start   x goal (dashed: tolerance)   disc: final", transform=ax.transAxes, fontsize=7
    )
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


# --------------------------------------------------------------------------- setup
def _safe_name(label: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in label)


def resolve_policies(specs: Sequence[str], explicit: bool, config: dict[str, Any]) -> tuple[list, list]:
    """``([(spec, label)], skipped)``; builds each policy once on the env so bad input fails up front.

    A default policy whose module does not exist is skipped with a warning; one
    named on the command line is an error.
    """
    from agents import registry

    env = make_env(config)
    out, skipped, labels = [], [], set()
    try:
        for spec in specs:
            try:
                s = registry.resolve(spec)
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    registry.make_policy(s, env, seed=config["seed"])
                for w in caught:
                    print(f"evaluate.py: warning: {w.message}", file=sys.stderr)
            except ImportError as e:
                if explicit:
                    raise UsageError(str(e)) from None
                print(f"evaluate.py: warning: skipping {spec}: {e}", file=sys.stderr)
                skipped.append({"policy": spec, "reason": str(e)})
                continue
            except (ValueError, FileNotFoundError, TypeError) as e:
                raise UsageError(str(e)) from None
            label = registry.label(s)
            base, k = label, 2
            while label in labels:
                label, k = f"{base}#{k}", k + 1
            labels.add(label)
            out.append((s, label))
    finally:
        env.close()
    if not out:
        raise UsageError("no policy to evaluate")
    return out, skipped


def check_env(config: dict[str, Any]) -> None:
    """``UsageError`` unless the env id is a native StressBot id and its kwargs build an env."""
    import stressbot_gym
    from stressbot_gym.registration import adapter_ids

    env_id = config["env_id"]
    if env_id in adapter_ids():
        raise UsageError(
            f"{env_id} is an adapter id; evaluate on its native id (policies take native actions)"
        )
    if env_id not in stressbot_gym.registered_ids():
        import difflib

        close = difflib.get_close_matches(env_id, stressbot_gym.registered_ids(), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise UsageError(
            f"unknown env id {env_id!r}{hint}; valid ids: {', '.join(stressbot_gym.registered_ids())}"
        )
    try:
        env = make_env(config)
        env.reset(seed=config["seed"])
        env.close()
    except (TypeError, ValueError) as e:
        raise UsageError(f"bad --env-kwargs for {env_id}: {e}") from None


def prepare_out(out: Path, overwrite: bool) -> None:
    """Create ``out``; an existing one only with ``overwrite`` and only if evaluate.py made it."""
    if out.exists():
        if not overwrite:
            raise UsageError(
                f"output folder {str(out)!r} already exists; pass --overwrite to replace it, "
                f"--resume {out} to finish it, or --out for another folder"
            )
        cfg = out / "config.json"
        is_ours = cfg.is_file() or (out.is_dir() and not any(out.iterdir()))
        if not is_ours:
            raise UsageError(
                f"--overwrite refused: {str(out)!r} is not an evaluate.py folder (no config.json)"
            )
        shutil.rmtree(out)
    out.mkdir(parents=True)


def load_rows(out: Path) -> tuple[list[dict[str, Any]], int]:
    """The finished episodes in ``episodes.jsonl`` (a torn last line from a crash is dropped)."""
    rows, bad = [], 0
    path = out / "episodes.jsonl"
    if path.is_file():
        for line in path.read_text().splitlines():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError:
                bad += 1
    return rows, bad


# --------------------------------------------------------------------------- the sweep
def write_outputs(
    out: Path, config: dict[str, Any], labels: list[str], rows: list[dict[str, Any]], plots: bool, extra: dict
) -> list[dict[str, Any]]:
    """Write episodes.csv, summary.csv/json and the plots from ``rows``; returns the summary."""
    order = {lab: k for k, lab in enumerate(labels)}
    rows = sorted(rows, key=lambda r: (order.get(r["policy"], 99), r["episode"]))
    summary = summarize(rows, labels)
    _write_csv(out / "episodes.csv", rows, ROW_FIELDS)
    _write_csv(out / "summary.csv", summary, SUMMARY_FIELDS)
    write_json(out / "summary.json", {"config": config, "summary": summary, **extra})
    if plots and rows:
        plot_metrics(
            summary,
            out / "metrics.png",
            f"{config['env_id']}: {max(s['episodes'] for s in summary)} episodes",
        )
        for label in labels:
            tpath = out / "trajectories" / f"{_safe_name(label)}.npz"
            row = next(
                (r for r in rows if r["policy"] == label and r["episode"] == config["plot_episode"]), None
            )
            if tpath.is_file() and row is not None:
                with np.load(tpath) as z:
                    traj = {"positions": z["positions"], "goals": z["goals"]}
                plot_trajectory(config, label, traj, row, out / f"trajectory_{_safe_name(label)}.png")
    return summary


def sweep(
    config: dict[str, Any], policies: list[tuple[str, str]], out: Path, progress: bool
) -> tuple[list, bool]:
    """Run every missing (policy, episode) pair, appending each row to ``episodes.jsonl``."""
    rows, bad = load_rows(out)
    if bad:
        print(f"evaluate.py: dropped {bad} unreadable line(s) of episodes.jsonl (an interrupted write)")
    done = {(r["policy"], r["episode"]) for r in rows}
    todo = [(s, lab, [i for i in range(config["episodes"]) if (lab, i) not in done]) for s, lab in policies]
    todo = [(s, lab, eps) for s, lab, eps in todo if eps]
    n_todo = sum(len(eps) for _, _, eps in todo)
    (out / "trajectories").mkdir(exist_ok=True)
    pbar = None
    if progress and n_todo:
        from tqdm import tqdm

        pbar = tqdm(total=n_todo, unit="ep", dynamic_ncols=True, desc="episodes")
    errors_shown: set[str] = set()
    interrupted = False
    log = open(out / "episodes.jsonl", "a")  # kept open for the whole sweep

    def record(results: list[tuple[dict[str, Any], Any]]) -> None:
        for row, traj in results:
            tb = row.pop("traceback", None)
            if tb and row["policy"] not in errors_shown:
                errors_shown.add(row["policy"])
                (pbar.write if pbar else print)(
                    f"evaluate.py: {row['policy']} failed episode {row['episode']}:\n{tb}"
                )
            if traj is not None:
                np.savez_compressed(out / "trajectories" / f"{_safe_name(row['policy'])}.npz", **traj)
            log.write(json.dumps(_json_safe(row)) + "\n")
            log.flush()
            rows.append(row)
            if pbar is not None:
                pbar.set_postfix_str(row["policy"], refresh=False)
                pbar.update(1)

    try:
        if config["workers"] <= 1:
            for spec, label, eps in todo:
                for i in eps:  # one episode per call so that each is saved as soon as it ends
                    record(_run_one(config, spec, label, i))
        else:
            chunks = []
            size = max(1, math.ceil(n_todo / (config["workers"] * 4)))
            for spec, label, eps in todo:
                for k in range(0, len(eps), size):
                    chunks.append((spec, label, eps[k : k + size]))
            ctx = mp.get_context("spawn")  # fork after torch has started its threads can deadlock
            pool = cf.ProcessPoolExecutor(config["workers"], mp_context=ctx, initializer=_init_worker)
            try:
                futures = [pool.submit(run_chunk, config, s, lab, eps) for s, lab, eps in chunks]
                for fut in cf.as_completed(futures):
                    record(fut.result())
            except KeyboardInterrupt:
                # The workers ignore SIGINT; stop them now rather than wait for their chunks.
                procs = list(getattr(pool, "_processes", {}).values())
                pool.shutdown(wait=False, cancel_futures=True)
                for proc in procs:
                    proc.terminate()
                raise
            pool.shutdown()
    except KeyboardInterrupt:
        interrupted = True
    finally:
        log.close()
        _clear_cache()
        if pbar is not None:
            pbar.close()
    return rows, interrupted


_POLICY_CACHE: dict[str, tuple[Any, Any]] = {}


def _clear_cache() -> None:
    for env, _ in _POLICY_CACHE.values():
        env.close()
    _POLICY_CACHE.clear()


def _run_one(config: dict[str, Any], spec: str, label: str, i: int) -> list[tuple[dict[str, Any], Any]]:
    # In-process runs keep one env and policy per spec instead of rebuilding them every episode.
    from agents.registry import make_policy

    key = json.dumps([spec, config["env_id"], config["env_kwargs"], config["max_steps"], config["seed"]])
    if key not in _POLICY_CACHE:
        _clear_cache()
        env = make_env(config)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # already shown by resolve_policies
            _POLICY_CACHE[key] = (env, make_policy(spec, env, seed=config["seed"]))
    env, policy = _POLICY_CACHE[key]
    row, traj = run_episode(policy, env, config["seed"] + i, record=i == config["plot_episode"])
    return [({"policy": label, "episode": i, **row}, traj)]


def _raise_keyboard_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


# --------------------------------------------------------------------------- CLI
def build_parser() -> argparse.ArgumentParser:
    """The command line of evaluate.py (see the module docstring)."""
    p = argparse.ArgumentParser(
        description="Compare policies on the same seeded episodes of a StressBot env.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument(
        "--policies",
        nargs="+",
        metavar="POLICY",
        help=f"names (ncca, nc, random, rrt, default-model) or model .zip paths "
        f"(default: {' '.join(DEFAULT_POLICIES)})",
    )
    p.add_argument("--env", help=f"native env id (default {DEFAULT_ENV})")
    p.add_argument("--env-kwargs", nargs="*", metavar="KEY:VALUE", help="env options, e.g. n_robots:3")
    p.add_argument("--episodes", type=int, help=f"episodes per policy (default {DEFAULT_EPISODES})")
    p.add_argument("--seed", type=int, help=f"episode i is reset(seed=seed + i) (default {DEFAULT_SEED})")
    p.add_argument("--max-steps", type=int, help="override the id's step limit (max_episode_steps)")
    p.add_argument("--workers", type=int, default=1, help="parallel worker processes (episodes in parallel)")
    p.add_argument("--out", help="output folder (default results/evaluate/<env>_<time>)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing output folder")
    p.add_argument("--resume", metavar="DIR", help="finish the sweep in DIR (its settings are reused)")
    p.add_argument("--plot-episode", type=int, default=0, help="the shared episode of the trajectory figures")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status (0 done, 2 bad input, 130 interrupted)."""
    args = build_parser().parse_args(argv)
    sys.path.insert(0, str(Path(__file__).resolve().parent))  # agents/ when run from elsewhere
    try:
        if args.workers < 1:
            raise UsageError(f"--workers must be >= 1, got {args.workers}")
        if args.resume:
            out = Path(args.resume)
            fixed = [
                k
                for k in ("policies", "env", "env_kwargs", "episodes", "seed", "max_steps")
                if getattr(args, k)
            ]
            if fixed:
                raise UsageError(f"--resume reuses the folder's settings; drop --{' --'.join(fixed)}")
            if not (out / "config.json").is_file():
                raise UsageError(f"cannot resume: {str(out)!r} is not an evaluate.py folder (no config.json)")
            config = json.loads((out / "config.json").read_text())
            config["workers"] = args.workers
            policies = [tuple(p) for p in config["policies"]]
            skipped = config.get("skipped", [])
        else:
            from stressbot_gym.cli import parse_key_values

            try:
                env_kwargs = parse_key_values(args.env_kwargs, "--env-kwargs")
            except Exception as e:
                raise UsageError(str(e)) from None
            episodes = DEFAULT_EPISODES if args.episodes is None else args.episodes
            if episodes < 1:
                raise UsageError(f"--episodes must be >= 1, got {episodes}")
            if args.max_steps is not None and args.max_steps < 1:
                raise UsageError(f"--max-steps must be >= 1, got {args.max_steps}")
            config = {
                "tool": "evaluate.py",
                "env_id": args.env or DEFAULT_ENV,
                "env_kwargs": env_kwargs,
                "episodes": episodes,
                "seed": DEFAULT_SEED if args.seed is None else args.seed,
                "max_steps": args.max_steps,
                "workers": args.workers,
                "plot_episode": args.plot_episode,
            }
            check_env(config)
            policies, skipped = resolve_policies(
                args.policies or DEFAULT_POLICIES, bool(args.policies), config
            )
            config["policies"] = [list(p) for p in policies]
            config["skipped"] = skipped
            stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
            out = Path(args.out) if args.out else DEFAULT_RESULTS / f"{config['env_id']}_{stamp}"
            prepare_out(out, args.overwrite)
            write_json(out / "config.json", config)
    except UsageError as e:
        print(f"evaluate.py: error: {e}", file=sys.stderr)
        return 2
    labels = [lab for _, lab in policies]
    print(
        f"evaluating {', '.join(labels)} on {config['env_id']}: {config['episodes']} episodes "
        f"(seeds {config['seed']}..{config['seed'] + config['episodes'] - 1}), "
        f"{config['workers']} worker(s) -> {out}",
        flush=True,
    )
    t0 = time.perf_counter()
    previous = signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)  # SIGTERM stops as Ctrl-C does
    try:
        rows, interrupted = sweep(config, policies, out, progress=not args.no_progress)
    finally:
        signal.signal(signal.SIGTERM, previous)
    summary = write_outputs(
        out, config, labels, rows, not args.no_plots, {"skipped": skipped, "interrupted": interrupted}
    )
    print()
    print(format_table(summary))
    print(f"\n{len(rows)} episodes in {time.perf_counter() - t0:.1f} s; results in {out}")
    if interrupted:
        print(f"interrupted: continue with python evaluate.py --resume {out}", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
