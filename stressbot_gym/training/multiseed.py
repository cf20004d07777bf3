"""``train.py --seeds S1 S2 ...``: one run per seed, a held-out evaluation of each, statistics over seeds.

Each seed's run is exactly what ``train.py --seed S`` (same other options) makes, in its own run folder
``<runs>/<algo>_<adapter id>_s<S>/``. Running the same command again resumes what an interruption
left: a seed whose run is complete is not trained again, a seed with a checkpoint continues from it
(:func:`stressbot_gym.training.trainer.resume_run`), a seed without one starts. An existing run whose
settings differ from the command's is refused, not mixed in (``--overwrite`` starts every seed anew).

After training, each seed's *final* model (``model.zip``) is evaluated on held-out episodes through the
evaluation library (:mod:`stressbot_gym.evaluation.comparison`): episodes ``reset(seed=k)`` for
``k < --heldout-episodes`` (evaluate.py's default seeds), disjoint from every training env's seeds
(``>= TRAIN_SEED_BASE``), from the benchmark protocol's (``90000 ..``,
:mod:`~stressbot_gym.evaluation.protocol`) and from the periodic evaluations' (``EVAL_SEED_BASE + k``); see
:mod:`stressbot_gym.training.config`. Those sweeps are evaluate.py folders under
``<runs>/<algo>_<adapter id>_seeds/heldout_s<S>/`` (resumable; redone when the model changes), and
the summary over seeds goes beside them as ``seeds_summary.json`` / ``seeds_summary.csv`` and is printed:
per seed the held-out success rate and mean travel, and over seeds their mean with a 95 % t interval
and interquartile mean (IQM) with a 95 % stratified-bootstrap interval
(:func:`stressbot_gym.evaluation.stats.across_seeds`).

Seeds run one after another (``--backend local``) or as Ray tasks (``--backend ray``, one task per
seed with ``--threads`` CPUs, through :mod:`stressbot_gym.evaluation.backends`); a Ctrl-C stops them
with a checkpoint each (Ray: the tasks are cancelled, which raises ``KeyboardInterrupt`` in them).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from stressbot_gym.evaluation import comparison as ev
from stressbot_gym.evaluation.backends import BACKENDS, Backend, BackendError, make_backend
from stressbot_gym.evaluation.protocol import SEED_BASE as PROTOCOL_SEED_BASE
from stressbot_gym.evaluation.stats import across_seeds, format_across, write_csv
from stressbot_gym.io import DirLock, write_json_atomic
from stressbot_gym.training import runs
from stressbot_gym.training.config import (
    DEFAULT_RUNS,
    RESUME_CHANGEABLE,
    TRAIN_SEED_BASE,
    TrainConfig,
    build_config,
)
from stressbot_gym.types import PolicySource
from stressbot_gym.usage import UsageError

DEFAULT_HELDOUT_EPISODES = 100
CANCEL_GRACE_S = 120.0
"""Seconds a cancelled Ray seed task gets to save its checkpoint after Ctrl-C [s]."""
HELDOUT_SEED = 0
"""Held-out episode k is ``reset(seed=HELDOUT_SEED + k)``: evaluate.py's default episodes."""
METRICS = ("success_rate", "travel_mean")
"""The held-out numbers of a seed that the summary aggregates over seeds."""
SEED_FIELDS = ("seed", "status", "num_timesteps", "episodes", *METRICS, "run_dir")
AGG_FIELDS = ("metric", "n", "mean", "mean_ci_low", "mean_ci_high", "iqm", "iqm_ci_low", "iqm_ci_high",
              "min", "max")  # fmt: skip


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """train.py's ``--seeds``, ``--backend``, ``--ray-address``, ``--heldout-episodes``."""
    parser.add_argument(
        "--seeds", nargs="+", type=int, metavar="S",
        help="one run per seed (each as --seed S makes it), resumed where interrupted, then a held-out "
        "evaluation of each final model and statistics over seeds",
    )  # fmt: skip
    parser.add_argument(
        "--backend", choices=BACKENDS, default="local",
        help="with --seeds: local (seeds one after another) or ray (seeds as Ray tasks)",
    )  # fmt: skip
    parser.add_argument("--ray-address", metavar="ADDR", help="with --backend ray: an existing cluster")
    parser.add_argument(
        "--heldout-episodes", type=int, default=DEFAULT_HELDOUT_EPISODES,
        help="with --seeds: held-out episodes (reset seeds 0..N-1) per seed's final model",
    )  # fmt: skip


# --------------------------------------------------------------------------- one seed
def seed_dirs(config: TrainConfig, out: Path | None) -> tuple[Path, Path]:
    """``(run folder, summary folder)`` of ``config``'s seed, both in ``out`` (default ``runs/train``)."""
    parent = out if out is not None else DEFAULT_RUNS
    return parent / runs.default_run_dir(config).name, parent / f"{config.algo}_{config.train_env_id}_seeds"


def _fixed(config: TrainConfig) -> dict[str, Any]:
    return {k: v for k, v in config.to_dict().items() if k not in RESUME_CHANGEABLE}


def plan_seed(config: TrainConfig, run_dir: Path, overwrite: bool) -> str:
    """What a seed needs: ``start`` (anew), ``resume`` (from its checkpoint) or ``done``; writes nothing.

    ``UsageError`` when ``run_dir`` holds a different run (other algorithm, env, hyperparameters...).
    """
    if overwrite or not (run_dir / "config.json").is_file():
        return "start"
    checkpoint = runs.latest_checkpoint(run_dir)
    if checkpoint is None:
        return "start"  # stopped before its first checkpoint: nothing to keep
    saved = runs.read_config(run_dir)
    old, new = _fixed(saved), _fixed(config)
    differ = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
    if differ:
        raise UsageError(
            f"{str(run_dir)!r} holds another run (its {', '.join(differ)} differ from this command's); "
            "pass --overwrite to start the seeds anew, or another --out"
        )
    done = runs.read_checkpoint_state(checkpoint)["num_timesteps"]
    if done >= config.total_steps and (run_dir / "model.zip").is_file():
        return "done"
    return "resume"


def train_seed(config_data: dict[str, Any], run_dir: str, overwrite: bool, progress: bool) -> dict[str, Any]:
    """Train (start, resume or skip) one seed's run: what ``train.py --seed S`` does, resumable.

    Takes plain data so that it runs as a Ray task as well as here. Returns ``seed``, ``status``
    (``trained``, ``resumed``, ``done`` or ``interrupted``), ``num_timesteps`` and ``run_dir``.
    """
    from stressbot_gym.training.trainer import resume_run, start_run

    config = TrainConfig.from_dict(config_data)
    path = Path(run_dir)
    plan = plan_seed(config, path, overwrite)
    result: dict[str, Any] = {"seed": config.seed, "run_dir": run_dir}
    if plan == "done":
        state = runs.read_checkpoint_state(runs.latest_checkpoint(path))  # type: ignore[arg-type]
        return {**result, "status": "done", "num_timesteps": int(state["num_timesteps"])}
    if plan == "start":
        trainer = start_run(config, path, overwrite=True, progress=progress)  # only train.py's files go
    else:
        trainer = resume_run(path, progress, **{k: getattr(config, k) for k in RESUME_CHANGEABLE})
    with trainer:
        out = trainer.learn()
    status = "interrupted" if out["interrupted"] else ("trained" if plan == "start" else "resumed")
    return {**result, "status": status, "num_timesteps": int(out["num_timesteps"])}


def heldout_eval(run_dir: str, summary_dir: str, episodes: int, registry: PolicySource) -> dict[str, Any]:
    """Evaluate ``run_dir/model.zip`` on held-out episodes ``0..episodes-1`` through evaluate.py's sweep.

    The sweep's folder is ``summary_dir/heldout_s<seed>`` (an evaluate.py folder: resumable, and
    redone when the model or the episode count changed). Returns the model's summary row.
    """
    from stressbot_gym.model_files import read_metadata

    model = Path(run_dir) / "model.zip"
    config = runs.read_config(Path(run_dir))
    steps = int(read_metadata(model).get("num_timesteps", -1))
    out = Path(summary_dir) / f"heldout_s{config.seed}"
    ev_config: dict[str, Any] = {
        "tool": ev.TOOL,
        "env_id": config.env_id,
        "env_kwargs": config.env_kwargs,
        "episodes": episodes,
        "seed": HELDOUT_SEED,
        "max_steps": None,
        "workers": 1,
        "plot_episode": 0,
        "model": str(model),
        "model_num_timesteps": steps,
    }
    policies, _ = ev.resolve_policies([str(model)], True, ev_config, registry)
    ev_config["policies"] = [list(p) for p in policies]
    lock: DirLock | None = None
    if (out / "config.json").is_file():
        try:
            old, lock = ev.open_resume(out)
        except UsageError:
            old = None
        if old is not None and {**old, "workers": 1} != {**ev_config, "workers": 1}:
            lock.release()  # type: ignore[union-attr]
            lock = None
    if lock is None:
        lock = ev.claim_folder(out, overwrite=True)
        write_json_atomic(out / "config.json", ev_config)
    try:
        rows, interrupted = ev.sweep(ev_config, policies, out, False, registry)
        if interrupted:
            raise KeyboardInterrupt
        summary = ev.write_outputs(out, ev_config, [policies[0][1]], rows, False, {"skipped": []})
    finally:
        lock.release()
    return summary[0]


def run_seed(
    config_data: dict[str, Any],
    run_dir: str,
    summary_dir: str,
    overwrite: bool,
    progress: bool,
    heldout_episodes: int,
    registry: PolicySource,
) -> dict[str, Any]:
    """One seed, end to end: :func:`train_seed`, then (unless interrupted) :func:`heldout_eval`."""
    result = train_seed(config_data, run_dir, overwrite, progress)
    if result["status"] != "interrupted" and heldout_episodes > 0:
        row = heldout_eval(run_dir, summary_dir, heldout_episodes, registry)
        result.update(episodes=row["episodes"], **{m: row[m] for m in METRICS})
    return result


# --------------------------------------------------------------------------- all seeds
def summarize_seeds(results: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per metric of :data:`METRICS`: its statistics over the seeds that have it."""
    out = []
    for metric in METRICS:
        values = [float(r[metric]) for r in results if metric in r and not math.isnan(float(r[metric]))]
        out.append({"metric": metric, **across_seeds(values)})
    return out


def format_summary(results: Sequence[dict[str, Any]], aggregate: Sequence[dict[str, Any]]) -> str:
    """The printed table: one line per seed, then mean [t CI] and IQM [bootstrap CI] per metric."""
    lines = ["seed  status       steps  held-out eps  success  travel mean"]
    for r in results:
        lines.append(
            f"{r['seed']:>4}  {r['status']:<11}  {r['num_timesteps']:>6,}  {r.get('episodes', '-'):>12}  "
            f"{r.get('success_rate', float('nan')):>7.1%}  {r.get('travel_mean', float('nan')):>11.2f}"
        )
    for a in aggregate:
        if a["n"]:
            lines.append(
                format_across(f"{a['metric']} over {a['n']} seeds", a, a["metric"] == "success_rate")
            )
    return "\n".join(lines)


def check_without_seeds(args: argparse.Namespace) -> None:
    """``UsageError`` for the --seeds options given without ``--seeds`` (they would do nothing)."""
    flags = (
        ("--backend", args.backend != "local"),
        ("--ray-address", bool(args.ray_address)),
        ("--heldout-episodes", args.heldout_episodes != DEFAULT_HELDOUT_EPISODES),
    )
    given = [flag for flag, on in flags if on]
    if given:
        raise UsageError(f"{', '.join(given)} go(es) with --seeds; a single run trains in this process")


def check_args(args: argparse.Namespace) -> None:
    """``UsageError`` for options that do not go with ``--seeds``."""
    clash = [f for f, on in (("--seed", args.seed is not None), ("--resume", args.resume is not None),
                             ("--dry-run", args.dry_run)) if on]  # fmt: skip
    if clash:
        raise UsageError(
            f"--seeds runs (and resumes) one run per seed; drop {', '.join(clash)}"
            " (run the same --seeds command again to resume)"
        )
    if len(set(args.seeds)) != len(args.seeds):
        raise UsageError(f"--seeds has repeats: {' '.join(map(str, args.seeds))}")
    if not 0 <= args.heldout_episodes <= PROTOCOL_SEED_BASE:
        raise UsageError(
            f"--heldout-episodes must be in 0..{PROTOCOL_SEED_BASE} (held-out seeds stay below the "
            f"benchmark protocol's seeds {PROTOCOL_SEED_BASE}.. and the training envs' {TRAIN_SEED_BASE}..), "
            f"got {args.heldout_episodes}"
        )
    if args.ray_address and args.backend != "ray":
        raise UsageError("--ray-address needs --backend ray")


def main(args: argparse.Namespace, config_options: Sequence[str], registry: PolicySource) -> int:
    """``train.py --seeds``: returns the exit status (0 done, 2 bad input, 130 interrupted)."""
    check_args(args)
    out = Path(args.out) if args.out else None
    plans = []
    for seed in args.seeds:
        config = build_config(**{k: getattr(args, k) for k in config_options if k != "seed"}, seed=seed)
        run_dir, summary_dir = seed_dirs(config, out)
        runs.check_run_dir_writable(run_dir)
        plans.append((config, run_dir, summary_dir, plan_seed(config, run_dir, args.overwrite)))
    summary_dir = plans[0][2]
    ev.check_out(summary_dir)
    try:
        backend: Backend = make_backend(
            args.backend, None, args.ray_address, cpus_per_task=plans[0][0].threads, grace_s=CANCEL_GRACE_S
        )
    except (ValueError, BackendError) as e:
        raise UsageError(str(e)) from None
    progress = not args.no_progress and not backend.parallel
    print(
        f"{len(plans)} seeds ({', '.join(f's{c.seed}: {p}' for c, _, _, p in plans)}) of "
        f"{plans[0][0].summary().split(' (')[0]}, {backend.describe()}; summary -> {summary_dir}",
        flush=True,
    )
    tasks = [
        (c.to_dict(), str(d), str(sd), args.overwrite, progress, args.heldout_episodes, registry)
        for c, d, sd, _ in plans
    ]
    results: list[dict[str, Any]] = []
    interrupted = False
    bar = None
    if backend.parallel and not args.no_progress:
        from tqdm import tqdm

        bar = tqdm(total=len(tasks), unit="seed", desc="seeds", dynamic_ncols=True)
    try:
        with backend:
            for result in backend.map_unordered(run_seed, tasks):
                results.append(result)
                if bar is not None:
                    bar.update()
                if result["status"] == "interrupted":
                    interrupted = True
                    break
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
    results.sort(key=lambda r: args.seeds.index(r["seed"]))
    aggregate = summarize_seeds(results)
    summary_dir.mkdir(parents=True, exist_ok=True)
    write_json_atomic(
        summary_dir / "seeds_summary.json",
        {"seeds": args.seeds, "heldout_episodes": args.heldout_episodes, "heldout_seed": HELDOUT_SEED,
         "config": plans[0][0].to_dict() | {"seed": None}, "per_seed": results, "over_seeds": aggregate,
         "interrupted": interrupted},
    )  # fmt: skip
    write_csv(summary_dir / "seeds_summary.csv", [*results], SEED_FIELDS)
    write_csv(summary_dir / "seeds_over_seeds.csv", aggregate, AGG_FIELDS)
    print("\n" + format_summary(results, aggregate))
    print(f"\nsummary in {summary_dir / 'seeds_summary.json'}")
    if interrupted:
        print("interrupted: run the same command again to resume the unfinished seeds", file=sys.stderr)
        return 130
    return 0
