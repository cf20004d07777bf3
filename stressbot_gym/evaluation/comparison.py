"""The resumable evaluation sweep: every policy on the same seeded episodes, saved as each one ends.

Owns the run folder of ``evaluate.py`` and its rules:

- everything is checked before the first byte is written (env id and kwargs by building the env and
  resetting it, every policy by constructing it, the output folder by :func:`stressbot_gym.io.
  check_writable_dir`); bad input is a :class:`stressbot_gym.usage.UsageError` (one line, exit 2);
- the folder carries evaluate.py's marker with the manifest of what it wrote; ``--overwrite`` removes
  exactly those entries, at any depth, of a folder evaluate.py made and refuses while anything else is
  there (:func:`stressbot_gym.io.claim_output_dir`), so a training run or a user's files are never
  deleted, and no link inside the folder is ever followed;
- the folder is locked (:class:`stressbot_gym.io.DirLock`) for the whole sweep: a second
  ``--overwrite`` or ``--resume`` on a running folder refuses instead of mixing rows;
- ``episodes.jsonl`` is appended one flushed line per episode; on loading, a torn last line is cut off
  before the next append and ``(policy, episode)`` duplicates are dropped; every row names the env id
  and the fingerprint of the sweep's settings (:func:`run_key`), and a resume refuses a log holding a
  row of another sweep, another policy, or an episode outside the sweep (:func:`check_rows`);
- where episodes run is a :class:`stressbot_gym.evaluation.backends.Backend` (this process, worker
  processes that die with their parent, or Ray tasks): one loop saves every result as it comes back,
  whichever backend computed it, and a chunk of episodes is the same function call everywhere
  (:func:`run_chunk`), so every backend gives the same rows.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import hashlib
import io
import json
import math
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stressbot_gym.evaluation.backends import Backend, make_backend
from stressbot_gym.evaluation.runner import ROW_FIELDS, make_env, run_episode
from stressbot_gym.evaluation.stats import (
    SUMMARY_FIELDS,
    across_seeds,
    format_across,
    summarize,
    write_csv,
)
from stressbot_gym.io import (
    DirLock,
    JsonlWriter,
    OutputDirError,
    atomic_write_bytes,
    check_own_dir,
    check_writable_dir,
    claim_locked_output_dir,
    make_dirs,
    read_json,
    read_jsonl,
    write_json_atomic,
)
from stressbot_gym.limits import short_repr
from stressbot_gym.types import PolicySource
from stressbot_gym.usage import UsageError, did_you_mean, folder_errors, one_line

TOOL = "evaluate.py"
DEFAULT_POLICIES = ("ncca", "nc", "random", "default-model")
DEFAULT_ENV = "StressBot-TwoRobots-v0"
DEFAULT_EPISODES = 100
DEFAULT_SEED = 0
DEFAULT_RESULTS = Path("results") / "evaluate"
OWNED = (
    "config.json",
    "episodes.jsonl",
    "episodes.csv",
    "summary.csv",
    "summary.json",
    "metrics.png",
    "trajectory_*.png",
    "trajectories/",
    "trajectories/*.npz",
    "trajectories/.*.tmp",
    "video_episode*.mp4",
    "video_episode*.gif",
    ".*.tmp",
    ".*.tmp.*",
)
"""What evaluate.py writes in its folder, as path patterns (``/`` at the end: a folder). A folder's
manifest says what ``--overwrite`` may remove; these patterns judge folders made before manifests."""
RUNTIME_KEYS = ("trust_model", "allow_env_mismatch")
"""Settings of one invocation, not of the sweep: never saved, given again on ``--resume``."""


# --------------------------------------------------------------------------- checking input
def check_env(config: dict[str, Any]) -> None:
    """``UsageError`` unless the env id is a native StressBot id and its kwargs build and reset an env."""
    import stressbot_gym
    from stressbot_gym.registration import adapter_ids, native_id, rl_option_ids

    env_id = config["env_id"]
    if env_id in adapter_ids() or env_id in rl_option_ids():
        raise UsageError(
            f"{env_id} is an {'adapter' if env_id in adapter_ids() else 'RL option'} id; evaluate on its "
            f"native id {native_id(env_id)} (policies take native actions; models trained on it act there)"
        )
    if env_id not in stressbot_gym.registered_ids():
        raise UsageError(
            f"unknown env id {env_id!r}{did_you_mean(env_id, stressbot_gym.registered_ids())}; "
            f"valid ids: {', '.join(stressbot_gym.registered_ids())}"
        )
    try:
        env = make_env(config)
        try:
            env.reset(seed=config["seed"])
        finally:
            env.close()
    except Exception as e:  # any failure to build this env is the user's settings, said in one line
        given = ", ".join(f"{k}={v!r}" for k, v in config["env_kwargs"].items()) or "none"
        raise UsageError(
            f"bad --env-kwargs for {env_id} ({given}): {type(e).__name__}: {one_line(e)}"
        ) from None


def resolve_policies(
    specs: Sequence[str], explicit: bool, config: dict[str, Any], registry: PolicySource
) -> tuple[list[tuple[str, str]], list[dict[str, str]]]:
    """``([(spec, label)], skipped)``; builds each policy once on the env so bad input fails up front.

    A default policy whose module does not exist is skipped with a warning; one named on the command
    line is an error. Model files are checked as data before any of their content is loaded.
    ``config["policy_options"]`` (``evaluate.py --policy-options``: by policy as given, a ``preset`` and
    options) is re-keyed by resolved spec, checked by building each policy with them, and labels that
    policy's rows (:func:`option_label`); options for a policy not among ``specs`` are an error.
    ``registry`` turns names into policies (``stressbot_gym.agents.registry.REGISTRY``; the library never
    imports the policies itself).
    """
    env = make_env(config)
    out: list[tuple[str, str]] = []
    skipped: list[dict[str, str]] = []
    labels: set[str] = set()
    given = dict(config.get("policy_options") or {})
    options: dict[str, Any] = {}  # by resolved spec, which is what workers and --resume look up
    for spec in specs:  # first, so that every occurrence of a policy gets (and is labelled with) them
        with contextlib.suppress(ValueError, FileNotFoundError, ImportError):  # reported below
            s = registry.resolve(spec, config["env_id"])
            if spec in given or s in given:
                options[s] = given.pop(spec) if spec in given else given.pop(s)
    if given:
        raise UsageError(
            f"--policy-options names {', '.join(map(repr, given))}, which "
            f"{'is' if len(given) == 1 else 'are'} not among the policies ({', '.join(specs)})"
        )
    if "policy_options" in config:
        config["policy_options"] = options
    try:
        for spec in specs:
            try:
                s = registry.resolve(spec, config["env_id"])
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    make_policy(s, env, config, registry)
                for w in caught:
                    print(f"{TOOL}: warning: {one_line(w.message)}", file=sys.stderr)
            except ImportError as e:
                if explicit:
                    raise UsageError(str(e)) from None
                print(f"{TOOL}: warning: skipping {spec}: {e}", file=sys.stderr)
                skipped.append({"policy": spec, "reason": str(e)})
                continue
            except (ValueError, FileNotFoundError, TypeError, OSError) as e:
                raise UsageError(str(e)) from None
            label = option_label(registry.label(s), options.get(s))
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


def make_policy(spec: str, env: Any, config: dict[str, Any], registry: PolicySource) -> Any:
    """``spec``'s policy on ``env`` with the sweep's seed, its ``--policy-options`` and, for a model
    file, this invocation's choices about it (:data:`RUNTIME_KEYS`)."""
    given = (config.get("policy_options") or {}).get(spec) or {}
    if registry.is_model_path(spec):
        options = registry.policy_options(spec, given) if given else {}
        options.update({k: True for k in RUNTIME_KEYS if config.get(k)})
    else:  # a scripted policy may choose a preset by swarm size (registry.auto_preset)
        options = registry.policy_options(spec, given, env.unwrapped.scenario.n_robots)
    return registry.make_policy(spec, env, seed=config["seed"], **options)


def option_label(label: str, given: dict[str, Any] | None) -> str:
    """A policy's row label with its ``--policy-options`` (``ncca[preset=scale,d=0.5]``): rows of one
    policy with other options are other rows."""
    if not given:
        return label
    shown = ",".join(
        f"{k}={v if isinstance(v, str) else json.dumps(v, separators=(',', ':'))}" for k, v in given.items()
    )
    return f"{label}[{shown if len(shown) <= 80 else shown[:77] + '...'}]"


def _int(value: Any, what: str, low: int | None = None, none: bool = False) -> int | None:
    if value is None and none:
        return None
    if isinstance(value, bool) or not isinstance(value, int):
        raise UsageError(f"{what} must be an integer, got {value!r}")
    if low is not None and value < low:
        raise UsageError(f"{what} must be >= {low}, got {value}")
    return value


def check_config(config: Any, where: str) -> dict[str, Any]:
    """A sweep config (as in ``config.json``) with every field checked; ``UsageError`` names the bad one."""
    if not isinstance(config, dict):
        raise UsageError(f"{where} holds a {type(config).__name__}, expected a JSON object")
    need = ("env_id", "env_kwargs", "episodes", "seed", "policies")
    missing = [k for k in need if k not in config]
    if missing:
        raise UsageError(f"{where} is incomplete: it lacks {', '.join(missing)}")
    if not isinstance(config["env_id"], str):
        raise UsageError(f"{where}: env_id must be a string, got {config['env_id']!r}")
    if not isinstance(config["env_kwargs"], dict):
        raise UsageError(f"{where}: env_kwargs must be an object, got {config['env_kwargs']!r}")
    _int(config["episodes"], f"{where}: episodes", 1)
    _int(config["seed"], f"{where}: seed", 0)
    _int(config.get("max_steps"), f"{where}: max_steps", 1, none=True)
    _int(config.get("plot_episode", 0), f"{where}: plot_episode")
    pols = config["policies"]
    if (
        not isinstance(pols, list)
        or not pols
        or not all(isinstance(p, list) and len(p) == 2 and all(isinstance(x, str) for x in p) for p in pols)
    ):
        raise UsageError(f"{where}: policies must be a non-empty list of [spec, label] pairs, got {pols!r}")
    return config


# --------------------------------------------------------------------------- the run folder
def claim_folder(out: Path, overwrite: bool) -> DirLock:
    """Create (or, with ``overwrite``, empty) evaluate.py's folder ``out`` and return its held lock.

    Refusals are ``UsageError``; the lock is taken before anything is deleted and kept, so no other
    run can slip in between the claim and the sweep.
    """
    with folder_errors(f"create output folder {str(out)!r}"):
        return claim_locked_output_dir(out, TOOL, overwrite, OWNED)


def check_out(out: Path) -> None:
    """``UsageError`` unless ``out`` could be created / written (called before anything is written)."""
    with folder_errors(f"write to {str(out)!r}"):
        check_writable_dir(out)


def lock_folder(out: Path) -> DirLock:
    """The held lock of ``out`` (``UsageError`` when another run holds it)."""
    with folder_errors(f"lock {str(out)!r}"):
        return DirLock(out).acquire()


def _looks_like_ours(path: Path) -> bool:
    """A folder from before markers: its config.json says evaluate.py made it."""
    try:
        cfg = read_json(path / "config.json", "config")
    except OutputDirError:
        return False
    return cfg.get("tool") == TOOL


def open_resume(out: Path) -> tuple[dict[str, Any], DirLock]:
    """Lock a folder to resume and read its checked config; ``UsageError`` for anything wrong."""
    try:
        check_own_dir(out, TOOL, legacy=_looks_like_ours, owned=OWNED)
    except OutputDirError as e:
        raise UsageError(f"cannot resume: {one_line(e)}") from None
    lock = lock_folder(out)
    try:
        try:
            config = read_json(out / "config.json", "config", expect=object)
        except OutputDirError as e:
            raise UsageError(f"cannot resume: {one_line(e)}") from None
        config = check_config(config, f"cannot resume: {str(out / 'config.json')!r}")
        load_log(out / "episodes.jsonl", config, [label for _, label in config["policies"]])
        return config, lock
    except BaseException:
        lock.release()
        raise


def saved_config(config: dict[str, Any]) -> dict[str, Any]:
    """``config`` without the settings of one invocation (what ``config.json`` holds)."""
    return {k: v for k, v in config.items() if k not in RUNTIME_KEYS}


RUN_KEYS = ("env_id", "env_kwargs", "seed", "max_steps")
"""The settings that make two sweeps' episodes the same episodes (what :func:`run_key` hashes)."""


def run_key(config: dict[str, Any]) -> str:
    """A short fingerprint of the settings in :data:`RUN_KEYS`, stored in every row of the sweep."""
    ident = json.dumps({k: config.get(k) for k in RUN_KEYS}, sort_keys=True, default=str)
    return hashlib.sha256(ident.encode()).hexdigest()[:16]


def _row_problem(row: dict[str, Any], config: dict[str, Any], labels: set[str], key: str) -> str | None:
    """What is wrong with one row of this sweep's log (``None``: nothing)."""
    if row.get("run") != key or row.get("env_id") != config["env_id"]:
        env = row.get("env_id")
        where = f"another sweep ({env})" if isinstance(env, str) else "no sweep this evaluate.py knows"
        return f"it was recorded by {where}, not by this folder's {config['env_id']} sweep"
    if row.get("policy") not in labels:
        mine = ", ".join(sorted(labels))
        return f"its policy {short_repr(row.get('policy'))} is none of this sweep's ({mine})"
    ep = row.get("episode")
    if isinstance(ep, bool) or not isinstance(ep, int) or not 0 <= ep < config["episodes"]:
        return f"its episode {short_repr(ep)} is outside this sweep's 0..{config['episodes'] - 1}"
    if row.get("seed") != config["seed"] + ep:
        return f"its seed {short_repr(row.get('seed'))} is not episode {ep}'s ({config['seed'] + ep})"
    for name in ("success", "terminated", "truncated"):
        if not isinstance(row.get(name), bool):
            return f"its {name} {short_repr(row.get(name))} is not true or false"
    for name in ("steps", "collisions"):
        v = row.get(name)
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            return f"its {name} {short_repr(v)} is not a count"
    for name in ("travel", "return", "wall_time_s"):
        v = row.get(name)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v)):
            return f"its {name} {short_repr(v)} is not a number"
    return None


def check_rows(rows: Sequence[dict[str, Any]], config: dict[str, Any], labels: Sequence[str]) -> None:
    """``UsageError`` unless every row of a resumed log belongs to this sweep (nothing is mixed)."""
    key, wanted = run_key(config), set(labels)
    for k, row in enumerate(rows):
        problem = _row_problem(row, config, wanted, key)
        if problem is not None:
            raise UsageError(
                f"cannot resume: row {k + 1} of episodes.jsonl does not belong here: {problem}; "
                "move episodes.jsonl away (or start a new --out); nothing was changed"
            )


def load_log(path: Path, config: dict[str, Any], labels: Sequence[str]) -> tuple[list[dict[str, Any]], int]:
    """The rows of a sweep's ``episodes.jsonl``, checked (:func:`check_rows`), first row per
    ``(policy, episode)`` kept; returns ``(rows, dropped lines)`` (torn lines and duplicates)."""
    with folder_errors(f"read {str(path)!r}"):
        raw, dropped = read_jsonl(path)
    check_rows(raw, config, labels)  # before de-duplicating: a forged row never hides behind a real one
    rows, seen = [], set()
    for row in raw:
        k = (row["policy"], row["episode"])
        if k in seen:
            dropped += 1
            continue
        seen.add(k)
        rows.append(row)
    return rows, dropped


def default_out(config: dict[str, Any]) -> Path:
    """``results/evaluate/<env>_<time>``."""
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    return DEFAULT_RESULTS / f"{config['env_id']}_{stamp}"


def safe_name(label: str) -> str:
    """A label as a file name."""
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in label)


# --------------------------------------------------------------------------- units of work
def run_chunk(
    config: dict[str, Any], registry: PolicySource, spec: str, label: str, episodes: Sequence[int]
) -> list[tuple[dict[str, Any], Any]]:
    """Run ``episodes`` of one policy in a fresh env (the unit of work of a parallel backend)."""
    env = make_env(config)
    try:
        policy = make_policy(spec, env, config, registry)
        out = []
        for i in episodes:
            row, traj = run_episode(
                policy, env, config["seed"] + i, record=i == config.get("plot_episode", 0)
            )
            out.append(({"policy": label, "episode": i, **row}, traj))
    finally:
        env.close()
    return out


_CACHE: dict[str, tuple[Any, Any]] = {}


def _clear_cache() -> None:
    for env, _ in _CACHE.values():
        env.close()
    _CACHE.clear()


def _run_one(
    config: dict[str, Any], registry: PolicySource, spec: str, label: str, i: int
) -> list[tuple[dict[str, Any], Any]]:
    # In-process runs keep one env and policy per spec instead of rebuilding them every episode.
    key = json.dumps([spec, config["env_id"], config["env_kwargs"], config.get("max_steps"), config["seed"]])
    if key not in _CACHE:
        _clear_cache()
        env = make_env(config)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # already shown by resolve_policies
            _CACHE[key] = (env, make_policy(spec, env, config, registry))
    env, policy = _CACHE[key]
    row, traj = run_episode(policy, env, config["seed"] + i, record=i == config.get("plot_episode", 0))
    return [({"policy": label, "episode": i, **row}, traj)]


# --------------------------------------------------------------------------- the sweep
def _write_npz(path: Path, arrays: dict[str, Any]) -> None:
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    atomic_write_bytes(path, buf.getvalue())


def sweep(
    config: dict[str, Any],
    policies: Sequence[tuple[str, str]],
    out: Path,
    progress: bool,
    registry: PolicySource,
    backend: Backend | None = None,
    play: int | None = None,
) -> tuple[list[dict[str, Any]], bool]:
    """Run every missing (policy, episode) pair, appending each row to ``episodes.jsonl``.

    ``backend`` runs the episodes (default: this process, or ``config["workers"]`` processes); the
    caller holds the folder's lock and closes the backend. ``play`` plays only episodes ``< play`` of
    a folder whose log may hold up to ``config["episodes"]`` (the protocol's first ``--episodes N``);
    the log may hold rows of the other policies in ``config["policies"]``, which are returned too.
    Returns ``(rows, interrupted)``.
    """
    log_path = out / "episodes.jsonl"
    known = [lab for _, lab in policies] + [p[1] for p in config.get("policies") or () if len(p) == 2]
    rows, bad = load_log(log_path, config, known)  # the folder's rows: of these policies or its others
    key = run_key(config)
    if bad:
        print(
            f"{TOOL}: dropped {bad} unreadable or duplicate line(s) of episodes.jsonl (an interrupted write)"
        )
    done = {(r["policy"], r["episode"]) for r in rows}
    n_play = config["episodes"] if play is None else min(play, config["episodes"])
    todo = [(s, lab, [i for i in range(n_play) if (lab, i) not in done]) for s, lab in policies]
    todo = [(s, lab, eps) for s, lab, eps in todo if eps]
    n_todo = sum(len(eps) for _, _, eps in todo)
    with folder_errors(f"write to {str(out)!r}"):
        make_dirs(out / "trajectories")
        log = JsonlWriter(log_path)  # cuts a torn last line off before appending
    pbar = None
    if progress and n_todo:
        from tqdm import tqdm

        pbar = tqdm(total=n_todo, unit="ep", dynamic_ncols=True, desc="episodes")
    errors_shown: set[str] = set()
    interrupted = False

    def record(results: list[tuple[dict[str, Any], Any]]) -> None:
        for row, traj in results:
            tb = row.pop("traceback", None)
            if tb and row["policy"] not in errors_shown:
                errors_shown.add(row["policy"])
                (pbar.write if pbar else print)(
                    f"{TOOL}: {row['policy']} failed episode {row['episode']}:\n{tb}"
                )
            if traj is not None and "positions" in traj:
                _write_npz(
                    out / "trajectories" / f"{safe_name(row['policy'])}.npz",
                    {"positions": traj["positions"], "goals": traj["goals"]},
                )
            row.update(env_id=config["env_id"], run=key)
            log.write(row)
            rows.append(row)
            if pbar is not None:
                pbar.set_postfix_str(row["policy"], refresh=False)
                pbar.update(1)

    if backend is None:
        backend = make_backend("local", config.get("workers"))
    if backend.parallel:
        size = max(1, math.ceil(n_todo / (backend.parallelism * 4)))
        fn: Any = run_chunk
        tasks = [
            (config, registry, s, lab, eps[k : k + size])
            for s, lab, eps in todo
            for k in range(0, len(eps), size)
        ]
    else:  # one episode per call so that each is saved as soon as it ends
        fn, tasks = _run_one, [(config, registry, s, lab, i) for s, lab, eps in todo for i in eps]
    try:
        for results in backend.map_unordered(fn, tasks):
            record(results)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        log.close()
        _clear_cache()
        if pbar is not None:
            pbar.close()
    return rows, interrupted


def seed_groups(policies: Sequence[tuple[str, str]], registry: PolicySource) -> dict[str, list[str]]:
    """The labels of the evaluated models grouped by what they were trained as, groups of 2 or more.

    A model file's ``stressbot.json`` names its algorithm, training env and seed; models alike but for
    the seed are one group (``ppo on StressBot-TwoRobots-Discrete-v0``), whose spread is the seeds'.
    Files without that metadata (rl-zoo3's) belong to no group.
    """
    from stressbot_gym.model_files import read_metadata

    groups: dict[str, list[tuple[Any, str]]] = {}
    for spec, label in policies:
        if not registry.is_model_path(spec):
            continue
        try:
            meta = read_metadata(spec)
        except (OSError, ValueError):
            continue
        if "algo" in meta and "seed" in meta:
            env = meta.get("train_env_id") or meta.get("env_id")
            key = f"{meta['algo']} on {env}" + (f" {meta['env_kwargs']}" if meta.get("env_kwargs") else "")
            groups.setdefault(key, []).append((meta["seed"], label))
    out = {}
    for key, members in groups.items():
        if len({seed for seed, _ in members}) >= 2:  # seeds differ: a spread over seeds to report
            out[key] = [label for _, label in members]
    return out


def summarize_groups(summary: Sequence[dict[str, Any]], groups: dict[str, list[str]]) -> list[dict[str, Any]]:
    """Per seed group and metric (success rate, mean travel): mean with t interval, IQM with
    stratified-bootstrap interval over the group's models (:func:`~.stats.across_seeds`)."""
    by_label = {s["policy"]: s for s in summary}
    out = []
    for key, labels in groups.items():
        rows = [by_label[lab] for lab in labels if lab in by_label and by_label[lab]["episodes"]]
        for metric in ("success_rate", "travel_mean"):
            out.append({"group": key, "models": [r["policy"] for r in rows], "metric": metric,
                        **across_seeds([float(r[metric]) for r in rows])})  # fmt: skip
    return out


def format_groups(rows: Sequence[dict[str, Any]]) -> str:
    """The seed groups as printed lines (empty without groups)."""
    return "\n".join(
        format_across(f"{r['group']}, {r['n']} seeds, {r['metric']}", r, r["metric"] == "success_rate")
        for r in rows
    )


def write_outputs(
    out: Path,
    config: dict[str, Any],
    labels: Sequence[str],
    rows: list[dict[str, Any]],
    plots: bool,
    extra: dict[str, Any],
    groups: dict[str, list[str]] | None = None,
) -> list[dict[str, Any]]:
    """Write episodes.csv, summary.csv/json and the plots from ``rows``; returns the summary.

    With seed ``groups`` (:func:`seed_groups`) their statistics go into ``extra["across_seeds"]``
    and summary.json.
    """
    order = {lab: k for k, lab in enumerate(labels)}
    rows = sorted(rows, key=lambda r: (order.get(r["policy"], 99), r["episode"]))
    summary = summarize(rows, labels)
    if groups:
        extra["across_seeds"] = summarize_groups(summary, groups)
    write_csv(out / "episodes.csv", rows, ROW_FIELDS)
    write_csv(out / "summary.csv", summary, SUMMARY_FIELDS)
    write_json_atomic(out / "summary.json", {"config": saved_config(config), "summary": summary, **extra})
    if plots and rows:
        from stressbot_gym.evaluation.plots import plot_metrics, plot_trajectory

        n = max(s["episodes"] for s in summary)
        plot_metrics(summary, out / "metrics.png", f"{config['env_id']}: {n} episodes")
        for label in labels:
            tpath = out / "trajectories" / f"{safe_name(label)}.npz"
            row = next(
                (r for r in rows if r["policy"] == label and r["episode"] == config["plot_episode"]), None
            )
            if tpath.is_file() and row is not None:
                with np.load(tpath) as z:
                    traj = {"positions": z["positions"], "goals": z["goals"]}
                plot_trajectory(config, label, traj, row, out / f"trajectory_{safe_name(label)}.png")
    return summary
