"""Every rung of the RL ladder: NC-CA vs NC vs random vs the learned models, on the same held-out seeds.

    nice -n 10 .venv/bin/python -m benchmarks.ladder                  # the five small rungs, 100 episodes
    nice -n 10 .venv/bin/python -m benchmarks.ladder --rungs large --episodes 20   # 14 and 30 robots
    nice -n 10 .venv/bin/python -m benchmarks.ladder --paper          # ... and the paper's four scenarios
    .venv/bin/python -m benchmarks.ladder --rungs StressBot-ThreeRobots-v0 --episodes 20 --seeds 0 1 2
    .venv/bin/python -m benchmarks.ladder --rungs paper --baselines ncca nc --no-learned --episodes 3
    .venv/bin/python -m benchmarks.ladder --hardest-shipped           # what scripts/run.sh reads

Per rung (``--rungs``: ids, or ``ladder`` / ``large`` / ``paper`` for the registration's families, default
``ladder``, the rungs of up to 6 robots; ``large`` the ladder's 14- and 30-robot rungs; ``--paper`` adds
``paper``) the policies are the baselines (``--baselines``, default NC-CA,
re-planning NC and random), the rung's shipped model (``default-model``, resolved per env as
``evaluate.py`` does; :func:`stressbot_gym.agents.registry.default_model`), the shipped generalist
(``generalist``, one model for every rung; its scores are recorded per rung) and, when present, the
per-training-seed
runs of train.py: ``runs/train/<algo>_<id>_s<seed>/model.zip``, the final model, as ``train.py --seeds``'s
summary evaluates it (``--run-model best_model`` for the one its periodic evaluation picked), for the
shipped model's ``<algo>_<id>``, for ``maskable_ppo`` on each of the rung's RL option ids and for the
generalist's runs on every mixture id (``maskable_ppo_StressBot-SmallSwarms-Generalist-v0_s<seed>``),
``--seeds`` choosing the training seeds (default: every one found).  Per-seed figures are summarised as
the mean and the 95 % Student t interval over the seeds.  Every policy plays episodes
``reset(seed=seed + i)``, ``i < --episodes`` (held out: training uses seeds from 100000, its periodic
evaluation 900000000 on), through evaluate.py's own sweep and episode runner.

Columns: success rate, collisions per episode, mean travel of the successful episodes, and travel
ratio vs NC-CA: the summed travel of the episodes that both the policy and NC-CA solved, divided by
NC-CA's on the same episodes.

Outputs under ``--out`` (default ``results/ladder/``): one evaluate.py folder per rung
(``<rung>/``: ``episodes.jsonl`` appended as episodes end, ``summary.csv``, ``learning_curves.png`` from
the training runs' ``evaluations.csv``), ``ladder.csv`` (the table as data, rewritten after every rung)
and the markdown table printed at the end.  The run is resumable: an interrupted or repeated run plays
only the missing (policy, episode) pairs; a model file's rows are keyed by its content hash, so a
retrained model is played again.  The shipped models' scores go to ``--scores`` (default
``stressbot_gym/models/scores.json``, keyed by file name, with the file's sha256): ``--hardest-shipped``
prints the
hardest rung whose shipped model scored >= 80 % there and is still the same file (scripts/run.sh).

Costs: NC-CA plans for seconds per episode on the 5-robot rungs (about 5 s on Random5Easy, 20 s on
ObstaclesEasy, 4-26 s on the paper's scenarios on the loaded 2-core machine; 15 s on Random14Easy and its
whole 120 s budget on Random30Easy, docs/scale.md); run it with ``nice -n 10``.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from benchmarks import harness
from stressbot_gym.agents import registry
from stressbot_gym.agents.registry import NoShippedModelError
from stressbot_gym.evaluation.stats import iqm, summarize, t_mean_half_width
from stressbot_gym.io import read_json
from stressbot_gym.registration import MIXTURES, RL_OPTIONS, SPECS, rl_option_id
from stressbot_gym.usage import UsageError, report_usage_error, sigterm_as_interrupt

ROOT = harness.ROOT

_RUNGS = {fam: [s for s in sorted(SPECS, key=lambda s: s.rung or 0) if s.rung is not None and s.family == fam]
          for fam in ("ladder", "paper")}  # fmt: skip
LARGE_FROM = 7
"""Rungs of more robots than this are ``--rungs large``, not ``ladder``: NC-CA spends its whole budget per
episode there (docs/scale.md), so the default run leaves them out."""
FAMILIES: dict[str, list[str]] = {
    "ladder": [s.id for s in _RUNGS["ladder"] if s.kwargs.get("n_robots", 0) < LARGE_FROM],
    "large": [s.id for s in _RUNGS["ladder"] if s.kwargs.get("n_robots", 0) >= LARGE_FROM],
    "paper": [s.id for s in _RUNGS["paper"]],
}
"""``--rungs ladder`` / ``large`` / ``paper``: the registered rungs of each family, easiest first (``large``:
the ladder's rungs of :data:`LARGE_FROM` robots or more)."""
ORDER = [s.id for s in _RUNGS["ladder"]] + FAMILIES["paper"]
BASELINES = ("ncca", "nc", "random")
NAMES = {"ncca": "NC-CA", "nc": "NC (re-planning)", "random": "random", "nc-open-loop": "NC (open loop)"}
LEARNER = "maskable_ppo"
"""The per-seed runs looked for beside the shipped model's: MaskablePPO on each of the rung's RL option
ids (every option of RL_OPTIONS: EgoSafe, LiveSafe, Live8Safe, SteerSafe, PathSafe)."""
SUCCESS_FOR_RUN_SH = 0.8
FIELDS = (
    "rung", "policy", "kind", "seeds", "episodes", "success", "success_hw", "success_iqm", "collisions",
    "collisions_hw", "travel", "travel_hw", "travel_ratio", "travel_ratio_hw", "steps",
)  # fmt: skip


def sha256(path: Path) -> str:
    """The hex sha256 of a file (what ties a score to the model file it was measured on)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def rungs_of(names: Sequence[str]) -> list[str]:
    """Rung ids for ``--rungs`` values (ids or family names), in ladder order, each once."""
    ids: list[str] = []
    for name in names:
        new = FAMILIES.get(name, [name])
        for i in new:
            if i not in ORDER:
                raise UsageError(f"unknown rung {i!r}; use ladder, large, paper or one of {', '.join(ORDER)}")
        ids += [i for i in new if i not in ids]
    return sorted(ids, key=ORDER.index)


def model_family(path: Path) -> str:
    """``<algo>_<id>`` of a model named ``<algo>_<id>.zip``."""
    return path.stem


def seed_runs(
    family: str, runs_dir: Path, seeds: Sequence[int] | None, run_model: str
) -> list[tuple[int, Path]]:
    """``[(training seed, model file)]`` of train.py's runs ``<runs_dir>/<family>_s<seed>/``."""
    found = []
    for d in sorted(runs_dir.glob(f"{family}_s*")):
        tail = d.name[len(family) + 2 :]
        if not tail.isdigit() or (seeds is not None and int(tail) not in seeds):
            continue
        f = d / f"{run_model}.zip"
        if not f.is_file():
            f = d / "model.zip"
        if f.is_file():
            found.append((int(tail), f))
    return sorted(found)


def learned(
    rung: str, runs_dir: Path, seeds: Sequence[int] | None, run_model: str
) -> tuple[Path | None, dict]:
    """The rung's shipped model (or None) and ``{family: [(seed, model file)]}`` of its training runs."""
    try:
        shipped: Path | None = registry.default_model(rung)
    except NoShippedModelError:
        shipped = None
    families = [f"{LEARNER}_{rl_option_id(rung, option)}" for option in RL_OPTIONS]
    families += [f"{LEARNER}_{mix}" for mix in MIXTURES]  # the generalist's runs play every rung
    if shipped is not None and model_family(shipped) not in families:
        families.insert(0, model_family(shipped))
    runs = {fam: seed_runs(fam, runs_dir, seeds, run_model) for fam in families}
    return shipped, {fam: r for fam, r in runs.items() if r}


def _label(spec: str, label: str) -> str:
    # A model's rows are keyed by its content: a retrained file is a new policy, never stale rows.
    return f"{label}@{sha256(Path(spec))[:8]}" if registry.is_model_path(spec) else label


def sweep_rung(rung: str, specs: Sequence[str], args: argparse.Namespace) -> tuple[list[dict], dict, bool]:
    """Play the missing episodes of ``specs`` on ``rung`` in its evaluate.py folder (a model's rows keyed
    by its content).  Returns ``(rows, labels, interrupted)``; ``labels`` maps each spec to its row label.
    """
    return harness.sweep_folder(Path(args.out) / rung, rung, specs, args, relabel=_label)


def _travel_ratio(rows: list[dict], reference: dict[int, dict]) -> float:
    both = [(r["travel"], reference[r["episode"]]["travel"]) for r in rows
            if r["success"] and reference.get(r["episode"], {}).get("success")]  # fmt: skip
    return (
        sum(a for a, _ in both) / sum(b for _, b in both)
        if both and sum(b for _, b in both) > 0
        else math.nan
    )


def _metrics(rows: list[dict], label: str, reference: dict[int, dict]) -> dict[str, float]:
    s = summarize(rows, [label])[0]
    mine = [r for r in rows if r["policy"] == label]
    return {
        "episodes": s["episodes"],
        "success": s["success_rate"],
        "collisions": s["collisions_mean"],
        "travel": s["travel_success_mean"],
        "travel_ratio": _travel_ratio(mine, reference),
        "steps": s["steps_mean"],
    }


def summarise_rung(rung: str, rows: list[dict], labels: dict[str, str], shipped: Path | None,
                   runs: dict[str, list[tuple[int, Path]]]) -> list[dict[str, Any]]:  # fmt: skip
    """The table rows of one rung (baselines, shipped model, per-seed families)."""
    ref_label = labels.get("ncca")
    reference = {r["episode"]: r for r in rows if r["policy"] == ref_label} if ref_label else {}
    out: list[dict[str, Any]] = []
    for spec, label in labels.items():
        if registry.is_model_path(spec):
            continue
        out.append({"rung": rung, "policy": NAMES.get(spec, spec), "kind": "baseline", "seeds": "",
                    **_metrics(rows, label, reference)})  # fmt: skip
    if shipped is not None:
        out.append({"rung": rung, "policy": f"{shipped.name} (shipped)", "kind": "shipped", "seeds": "",
                    **_metrics(rows, labels[str(shipped)], reference)})  # fmt: skip
    general = str(registry.GENERALIST_MODEL)
    if general in labels:
        out.append({"rung": rung, "policy": f"{registry.GENERALIST_MODEL.name} (shipped generalist)",
                    "kind": "generalist", "seeds": "",
                    **_metrics(rows, labels[general], reference)})  # fmt: skip
    for fam, found in runs.items():
        per_seed = [_metrics(rows, labels[str(f)], reference) for _, f in found]
        row: dict[str, Any] = {"rung": rung, "policy": f"{fam} (per training seed)", "kind": "seeds",
                               "seeds": " ".join(str(s) for s, _ in found),
                               "episodes": per_seed[0]["episodes"]}  # fmt: skip
        for key in ("success", "collisions", "travel", "travel_ratio", "steps"):
            values = [m[key] for m in per_seed if not math.isnan(m[key])]
            row[key], half = t_mean_half_width(values) if values else (math.nan, math.nan)
            if key != "steps":
                row[f"{key}_hw"] = half
        row["success_iqm"] = iqm([m["success"] for m in per_seed])
        out.append(row)
    return out


def learning_curves(rung: str, runs: dict[str, list[tuple[int, Path]]], path: Path) -> bool:
    """Plot the runs' ``evaluations.csv`` success rates to ``path``; False when there is nothing to plot."""
    from stressbot_gym.evaluation.plots import plot_learning_curves

    curves = {}
    for fam, found in runs.items():
        for seed, model in found:
            log = model.parent / "evaluations.csv"
            if log.is_file():
                rs = harness.read_csv(log)
                curves[f"{fam} s{seed}"] = (
                    [int(r["step"]) for r in rs],
                    [float(r["success_rate"]) for r in rs],
                )
    if curves:
        plot_learning_curves(curves, path, rung)
    return bool(curves)


def _value_pm(row: dict[str, Any], key: str, pct: bool = False) -> str:
    """``row[key]`` with its ``± row[key_hw]`` where there is one (``-`` for none)."""
    v, hw = row.get(key, math.nan), row.get(f"{key}_hw", math.nan)
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    f = (lambda x: f"{100 * x:.0f} %") if pct else (lambda x: f"{x:.2f}")
    return f(v) if hw is None or (isinstance(hw, float) and math.isnan(hw)) else f"{f(v)} ± {f(hw)}"


def markdown(rows: Sequence[dict[str, Any]]) -> str:
    """The ladder table (``±``: 95 % t interval over training seeds)."""
    header = [
        "rung",
        "policy",
        "episodes",
        "success",
        "collisions / ep",
        "travel (successes)",
        "travel / NC-CA",
        "success IQM (seeds)",
    ]
    body = [
        [r["rung"], r["policy"] + (f" (seeds {r['seeds']})" if r["seeds"] else ""), r["episodes"],
         _value_pm(r, "success", True), _value_pm(r, "collisions"), _value_pm(r, "travel"),
         _value_pm(r, "travel_ratio"),
         f"{100 * r['success_iqm']:.1f} %" if r.get("success_iqm") is not None else ""]
        for r in rows
    ]  # fmt: skip
    return "\n".join(harness.markdown(body, header, fmt=str))


def record_scores(
    path: Path, rung: str, shipped: Path, row: dict[str, Any], args: argparse.Namespace
) -> None:
    """Merge the shipped model's score on ``rung`` into the scores file (keyed by the model's name);
    the entries of models no longer shipped beside it are dropped."""
    scores = read_json(path, "scores") if path.is_file() else {}
    scores = {name: entry for name, entry in scores.items() if (shipped.parent / name).is_file()}
    entry = {
        "env_id": rung,
        "success_rate": row["success"],
        "collisions_mean": row["collisions"],
        "travel_ratio_vs_ncca": row["travel_ratio"],
        "episodes": row["episodes"],
        "seed": args.seed,
        "sha256": sha256(shipped),
        "command": f"python -m benchmarks.ladder --rungs {rung} --episodes {args.episodes}",
    }
    if row["kind"] == "generalist":  # one file, a score per rung it played
        old = scores.get(shipped.name) or {}
        rungs = old.get("rungs", {}) if old.get("sha256") == entry["sha256"] else {}
        scores[shipped.name] = {
            "sha256": entry["sha256"],
            "rungs": dict(sorted({**rungs, rung: entry}.items())),
        }
    else:
        scores[shipped.name] = entry
    harness.write_json(path, dict(sorted(scores.items())))


def hardest_shipped(scores_path: Path, threshold: float = SUCCESS_FOR_RUN_SH) -> str | None:
    """The hardest rung whose shipped model (as ``default-model`` resolves there) scored >= ``threshold``
    on that rung in ``scores_path`` and is still the same file; None when there is none."""
    scores = read_json(scores_path, "scores") if scores_path.is_file() else {}
    for rung in reversed(ORDER):
        try:
            model = registry.default_model(rung)
        except NoShippedModelError:
            continue
        entry = scores.get(model.name) or {}
        if entry.get("env_id") == rung and entry.get("sha256") == sha256(model):
            if float(entry.get("success_rate", 0.0)) >= threshold:
                return rung
    return None


def build_parser() -> argparse.ArgumentParser:
    p = harness.parser(__doc__, full_doc=True)
    p.add_argument(
        "--rungs", nargs="+", default=["ladder"], help="rung ids, or ladder / large / paper (default ladder)"
    )
    p.add_argument("--paper", action="store_true", help="add the paper's scenarios (= --rungs ... paper)")
    p.add_argument("--episodes", type=int, default=100, help="held-out episodes per policy and rung")
    p.add_argument("--seed", type=int, default=0, help="episode i is reset(seed=seed + i)")
    p.add_argument("--seeds", type=int, nargs="+", help="training seeds of the runs to include (default all)")
    p.add_argument(
        "--baselines", nargs="*", default=list(BASELINES), help="scripted policies (default: %(default)s)"
    )
    p.add_argument(
        "--no-learned", action="store_true", help="only the baselines (no shipped or trained models)"
    )
    p.add_argument("--runs-dir", default="runs/train", help="where train.py's run folders are")
    p.add_argument("--run-model", choices=("best_model", "model"), default="model",
                   help="which model of a training run to evaluate")  # fmt: skip
    p.add_argument("--workers", type=int, default=1, help="evaluation worker processes")
    p.add_argument("--out", default="results/ladder", help="output folder")
    p.add_argument(
        "--scores",
        default=str(ROOT / "stressbot_gym" / "models" / "scores.json"),
        help="shipped models' scores file",
    )
    p.add_argument(
        "--hardest-shipped",
        action="store_true",
        help=f"print the hardest rung whose shipped model scored >= {SUCCESS_FOR_RUN_SH * 100:.0f} %% there, "
        "and exit",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark; 0 done, 2 bad input, 130 interrupted (``--hardest-shipped``: 1 when none)."""
    args = build_parser().parse_args(argv)
    args.progress = not args.no_progress
    if args.hardest_shipped:
        rung = hardest_shipped(Path(args.scores))
        if rung:
            print(rung)
        return 0 if rung else 1
    table: list[dict[str, Any]] = []
    interrupted = False
    with sigterm_as_interrupt():
        try:
            if args.episodes < 1 or args.workers < 1:
                raise UsageError("--episodes and --workers must be >= 1")
            rungs = rungs_of([*args.rungs, *(["paper"] if args.paper else [])])
            for rung in rungs:
                shipped, runs = (
                    (None, {}) if args.no_learned
                    else learned(rung, Path(args.runs_dir), args.seeds, args.run_model)
                )  # fmt: skip
                specs = [*args.baselines, *([str(shipped)] if shipped else [])]
                if not args.no_learned and registry.GENERALIST_MODEL.is_file():
                    specs.append(str(registry.GENERALIST_MODEL))
                specs += [str(f) for found in runs.values() for _, f in found]
                print(
                    f"{rung}: {', '.join(Path(s).stem if s.endswith('.zip') else s for s in specs)}",
                    flush=True,
                )
                rows, labels, interrupted = sweep_rung(rung, specs, args)
                rung_rows = summarise_rung(rung, rows, labels, shipped, runs)
                table += rung_rows
                harness.write_csv(Path(args.out) / "ladder.csv", table, FIELDS)
                if learning_curves(rung, runs, Path(args.out) / rung / "learning_curves.png"):
                    print(f"learning curves: {Path(args.out) / rung / 'learning_curves.png'}")
                if interrupted:
                    break
                for row in rung_rows:
                    if row["kind"] == "shipped" and shipped is not None:
                        record_scores(Path(args.scores), rung, shipped, row, args)
                    elif row["kind"] == "generalist":
                        record_scores(Path(args.scores), rung, registry.GENERALIST_MODEL, row, args)
        except UsageError as e:
            return report_usage_error("ladder.py", e)
        except KeyboardInterrupt:
            interrupted = True
    print()
    print(markdown(table))
    if interrupted:
        print("interrupted: run the same command again to finish", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
