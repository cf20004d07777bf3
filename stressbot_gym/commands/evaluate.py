"""Compare policies on the same seeded episodes of a StressBot env (the project's main job).

Installed (``pip install .``), the same tool is ``stressbot-evaluate``, with the same arguments; from a
checkout it is ``python evaluate.py``::

    python evaluate.py                 # NC-CA, open-loop NC, random and the shipped model, default rung
    python evaluate.py --env StressBot-OneRobot-v0 --episodes 200 --workers 2 \\
        --policies ncca random runs/train/ppo_StressBot-OneRobot-Discrete-v0_s0/best_model.zip
    python evaluate.py --resume results/evaluate/StressBot-TwoRobots-v0_20260101-120000   # finish a sweep
    python evaluate.py --backend ray [--ray-address auto]      # episodes as Ray tasks (local or a cluster)
    python evaluate.py --resume DIR --video 3                  # + episode 3 of every policy as an MP4

Policies are names (``ncca``, ``nc``, ``random``, ``rrt``, ``default-model``; see
:mod:`stressbot_gym.agents.registry`) or paths to SB3 model files (``train.py`` or rl-zoo3).
Episode ``i`` is ``env.reset(seed=seed + i)`` for every policy, and the policy is
reset with the same seed, so all policies face identical episodes and every
episode is reproducible on its own, whatever ``--workers`` or ``--backend`` is (the local
processes and Ray tasks run the same function on the same chunks: the same rows, timings aside).

Success, time-outs, travel, collisions and times are counted from the env as
:mod:`stressbot_gym.evaluation.runner` says.

Outputs, in the run folder (default ``results/evaluate/<env>_<time>/``)::

    config.json                    the settings (what --resume reuses)
    episodes.jsonl                 one line per finished episode, appended as it finishes
    episodes.csv                   the same as a table
    summary.csv, summary.json      per policy: success rate (95 % Wilson interval), travel
                                   mean (seeded bootstrap interval) / median, steps,
                                   collisions, time-outs, time per episode
    metrics.png                    bar charts of the summary
    trajectory_<policy>.png        each policy on the shared episode --plot-episode
    trajectories/<policy>.npz      that episode's positions, for re-plotting
    video_episode<N>.mp4 / .gif    with --video N: episode N of every policy side by side

Episodes are saved as they finish, so an interrupted sweep (Ctrl-C) keeps them and
``--resume DIR`` runs only the missing ones.  Bad input (unknown policy or env id, env
kwargs that build no env, a missing, corrupt, unsafe or mismatched model file, an
unusable output folder) is reported in one line ``evaluate.py: error: ...`` with exit
status 2 before anything is written.  Model files are loaded as data only; a legacy file
with pickled content needs ``--trust-model``, and one whose metadata names another env id
``--allow-env-mismatch`` (its spaces must still fit).  ``--policy-options POLICY:KEY=VALUE``
passes data options (or a ``preset``) to a policy and labels its rows with them.
``--overwrite`` only empties a folder that evaluate.py made, and a running sweep locks its folder.
``--protocol`` runs the benchmark protocol instead (fixed seeds per task, normalized scores 0 = random,
100 = NC-CA, IQM / mean with stratified-bootstrap intervals; :mod:`stressbot_gym.evaluation.protocol`,
docs/protocol.md), ``--write-references`` measures its references.
The logic lives in :mod:`stressbot_gym.evaluation`.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from stressbot_gym.agents.registry import NAMES, REGISTRY
from stressbot_gym.evaluation import comparison as ev
from stressbot_gym.evaluation import protocol
from stressbot_gym.evaluation.backends import (
    Backend,
    BackendError,
    add_backend_arguments,
    check_backend_arguments,
    make_backend,
)
from stressbot_gym.evaluation.stats import format_table
from stressbot_gym.evaluation.video import FORMATS as VIDEO_FORMATS
from stressbot_gym.usage import (
    UsageError,
    parse_key_values,
    parse_policy_options,
    report_usage_error,
    sigterm_as_interrupt,
)

DEFAULT_POLICIES, DEFAULT_ENV = ev.DEFAULT_POLICIES, ev.DEFAULT_ENV
DEFAULT_EPISODES, DEFAULT_SEED = ev.DEFAULT_EPISODES, ev.DEFAULT_SEED
FIXED_BY_RESUME = ("policies", "policy_options", "env", "env_kwargs", "episodes", "seed", "max_steps")


PROG = "evaluate.py"
"""The name errors and help give when run as ``python evaluate.py``; ``stressbot-evaluate`` gives its own."""


def build_parser(prog: str = PROG) -> argparse.ArgumentParser:
    """The command line of evaluate.py (see the module docstring)."""
    p = argparse.ArgumentParser(
        prog=prog,
        description="Compare policies on the same seeded episodes of a StressBot env.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("--policies", nargs="+", metavar="POLICY", help=f"names ({', '.join(NAMES)}) "
                   f"or model .zip paths (default: {' '.join(DEFAULT_POLICIES)})")  # fmt: skip
    p.add_argument("--env", help=f"native env id (default {DEFAULT_ENV})")
    p.add_argument("--env-kwargs", nargs="*", metavar="KEY:VALUE", help="env options, e.g. n_robots:3")
    p.add_argument("--policy-options", nargs="*", metavar="POLICY:KEY=VALUE", help="options of one of "
                   "the --policies, e.g. ncca:preset=scale ncca:time_budget=300 (values are data; an "
                   "unknown option names the nearest one)")  # fmt: skip
    p.add_argument("--episodes", type=int, help=f"episodes per policy (default {DEFAULT_EPISODES})")
    p.add_argument("--seed", type=int, help=f"episode i is reset(seed=seed + i) (default {DEFAULT_SEED})")
    p.add_argument("--max-steps", type=int, help="override the id's step limit (max_episode_steps)")
    add_backend_arguments(p, "parallel worker processes (episodes in parallel)")
    p.add_argument("--out", help="output folder (default results/evaluate/<env>_<time>)")
    p.add_argument("--overwrite", action="store_true", help="replace an output folder evaluate.py made")
    p.add_argument("--resume", metavar="DIR", help="finish the sweep in DIR (its settings are reused)")
    p.add_argument("--plot-episode", type=int, default=0, help="the shared episode of the trajectory figures")
    p.add_argument("--trust-model", action="store_true", help="allow model files with pickled content "
                   "(legacy SB3 / rl-zoo3 files); loading them can run code")  # fmt: skip
    p.add_argument("--allow-env-mismatch", action="store_true", help="play a model file whose "
                   "metadata names another env id (when its spaces fit), "
                   "with a warning, not an error")  # fmt: skip
    p.add_argument("--video", type=int, metavar="N", help="also write episode N of every policy side by side "
                   "as video_episodeN.mp4 (or .gif) in the run folder (replayed from its seed)")  # fmt: skip
    p.add_argument("--video-format", choices=VIDEO_FORMATS, default="mp4",
                   help="mp4 (needs pip install -e '.[video]') or gif (Pillow)")  # fmt: skip
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    protocol.add_arguments(p)
    return p


def _new_config(args: argparse.Namespace) -> dict[str, Any]:
    episodes = DEFAULT_EPISODES if args.episodes is None else args.episodes
    config = {
        "tool": ev.TOOL,
        "env_id": args.env or DEFAULT_ENV,
        "env_kwargs": parse_key_values(args.env_kwargs, "--env-kwargs"),
        "episodes": episodes,
        "seed": DEFAULT_SEED if args.seed is None else args.seed,
        "max_steps": args.max_steps,
        "workers": args.workers,
        "backend": args.backend,
        "plot_episode": args.plot_episode,
        "policies": [["-", "-"]],  # checked below
        "policy_options": parse_policy_options(args.policy_options),
    }
    checks = (("--episodes", episodes, 1), ("--max-steps", args.max_steps, 1), ("--seed", config["seed"], 0))
    for flag, value, low in checks:
        if value is not None and value < low:
            raise UsageError(f"{flag} must be >= {low}, got {value}")
    return config


def _start_backend(args: argparse.Namespace) -> Backend:
    """The backend of ``--backend`` / ``--workers`` / ``--ray-address`` (a Ray cluster starts here)."""
    try:
        return make_backend(args.backend, args.workers, args.ray_address)
    except (ValueError, BackendError) as e:
        raise UsageError(str(e)) from None


def _check_video(args: argparse.Namespace, config: dict[str, Any]) -> None:
    if args.video is None:
        return
    if not 0 <= args.video < config["episodes"]:
        raise UsageError(f"--video must be an episode in 0..{config['episodes'] - 1}, got {args.video}")
    from stressbot_gym.evaluation.video import check_writer

    try:
        check_writer(args.video_format)
    except ImportError as e:
        raise UsageError(str(e)) from None


def _prepare(args: argparse.Namespace) -> tuple[dict[str, Any], list, list, Path, Any, Backend]:
    """Everything checked, the backend started, the folder claimed and locked.

    Returns ``(config, policies, skipped, out, lock, backend)``.
    """
    check_backend_arguments(args)
    if args.resume:
        fixed = [k for k in FIXED_BY_RESUME if getattr(args, k) is not None]
        if fixed or args.overwrite or args.out:
            fixed += ["overwrite"] * args.overwrite + ["out"] * bool(args.out)
            flags = " ".join("--" + k.replace("_", "-") for k in fixed)
            raise UsageError(f"--resume reuses the folder's settings; drop {flags}")
        out = Path(args.resume)
        config, lock = ev.open_resume(out)
        try:
            config.update(
                workers=args.workers,
                backend=args.backend,
                trust_model=args.trust_model,
                allow_env_mismatch=args.allow_env_mismatch,
            )
            config.setdefault("plot_episode", 0)
            _check_video(args, config)
            ev.check_env(config)
            policies, _ = ev.resolve_policies([p[0] for p in config["policies"]], True, config, REGISTRY)
            if [lab for _, lab in policies] != [p[1] for p in config["policies"]]:
                raise UsageError(f"cannot resume: the policies of {str(out)!r} no longer resolve as they did")
            backend = _start_backend(args)
        except BaseException:
            lock.release()
            raise
        return config, policies, config.get("skipped", []), out, lock, backend
    config = _new_config(args)
    config["trust_model"] = args.trust_model
    config["allow_env_mismatch"] = args.allow_env_mismatch
    _check_video(args, config)
    out = Path(args.out) if args.out else ev.default_out(config)
    ev.check_out(out)
    ev.check_env(config)
    policies, skipped = ev.resolve_policies(
        args.policies or DEFAULT_POLICIES, bool(args.policies), config, REGISTRY
    )
    config.update(policies=[list(p) for p in policies], skipped=skipped)
    backend = _start_backend(args)
    try:
        lock = ev.claim_folder(out, args.overwrite)
    except BaseException:
        backend.close()
        raise
    ev.write_json_atomic(out / "config.json", ev.saved_config(config))
    return config, policies, skipped, out, lock, backend


def main(argv: Sequence[str] | None = None, prog: str = PROG) -> int:
    """Run the CLI; returns the exit status (0 done, 2 bad input, 130 interrupted)."""
    args = build_parser(prog).parse_args(argv)
    if args.protocol or args.write_references:  # the benchmark protocol (docs/protocol.md)
        return protocol.main(args, REGISTRY, prog)
    if args.references:
        return report_usage_error(prog, "--references goes with --protocol or --write-references")
    try:
        config, policies, skipped, out, lock, backend = _prepare(args)
    except UsageError as e:
        return report_usage_error(prog, e)
    labels = [lab for _, lab in policies]
    try:  # the folder stays locked until its outputs are written
        print(
            f"evaluating {', '.join(labels)} on {config['env_id']}: {config['episodes']} episodes "
            f"(seeds {config['seed']}..{config['seed'] + config['episodes'] - 1}), "
            f"{backend.describe()} -> {out}",
            flush=True,
        )
        t0 = time.perf_counter()
        try:
            with sigterm_as_interrupt():
                rows, interrupted = ev.sweep(config, policies, out, not args.no_progress, REGISTRY, backend)
        finally:
            backend.close()
        extra: dict[str, Any] = {"skipped": skipped, "interrupted": interrupted}
        groups = ev.seed_groups(policies, REGISTRY)  # several seeds of one algorithm and env
        summary = ev.write_outputs(out, config, labels, rows, not args.no_plots, extra, groups)
        if args.video is not None and not interrupted:
            from stressbot_gym.evaluation.video import record_video

            print(f"writing the video of episode {args.video} ...", flush=True)
            video = record_video(config, policies, args.video, REGISTRY, out, args.video_format)
    except UsageError as e:  # the folder changed under the run (a link planted in it, say)
        return report_usage_error(prog, e)
    finally:
        lock.release()
    print()
    print(format_table(summary))
    if extra.get("across_seeds"):
        print(
            "\nacross training seeds (models alike but for the seed):\n"
            + ev.format_groups(extra["across_seeds"])
        )
    if args.video is not None and not interrupted:
        print(f"video: {video}")
    print(f"\n{len(rows)} episodes in {time.perf_counter() - t0:.1f} s; results in {out}")
    if interrupted:
        again = "python evaluate.py" if prog == PROG else prog
        print(f"interrupted: continue with {again} --resume {out}", file=sys.stderr)
        return 130
    return 0


def console_main() -> None:
    """The ``stressbot-evaluate`` console script (``pip install`` puts it on PATH)."""
    sys.exit(main(prog="stressbot-evaluate"))


if __name__ == "__main__":
    sys.exit(main())
