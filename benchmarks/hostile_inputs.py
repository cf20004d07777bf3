"""Hostile but fair inputs to the tools, each run as a user would, timed, with its peak memory.

    .venv/bin/python -m benchmarks.hostile_inputs            # every case (about 3 minutes)
    .venv/bin/python -m benchmarks.hostile_inputs --cases lock-link-evaluate yaml-alias-bomb

Each case builds its input in a fresh temporary folder (a crafted model zip, YAML file, results folder
or link), runs ``evaluate.py`` / ``train.py`` / a library call in a child process, and checks what a
user is owed: the exit status (2 for bad input), one ``tool: error:`` line on stderr and no traceback,
nothing written through a link or deleted that the tool did not write (the case's own check), within
:data:`MAX_SECONDS` and :data:`MAX_RSS_MB` of peak resident memory (the child's own ``VmHWM``, reported
by :mod:`benchmarks.peak_rss`; importing torch and SB3 alone takes about 400 MB). The table has one
row per case and a ``holds`` column; the exit status is 1 when any row does not hold. ``--csv`` also
writes the rows.

The cases are the failures listed in issue 28 and their neighbours; the limits they meet are those of
:mod:`stressbot_gym.limits` (the Security page, ``docs/security.md``).
"""

from __future__ import annotations

import io
import json
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmarks import harness

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
MODEL = ROOT / "stressbot_gym" / "models" / "ppo_StressBot-TwoRobots-v0.zip"
"""A shipped data-only model, the base of every crafted one (trained on StressBot-TwoRobots-v0)."""
MAX_SECONDS = 60.0
MAX_RSS_MB = 1200.0
FIELDS = (
    "case",
    "issue_item",
    "tool",
    "exit",
    "one_line",
    "check",
    "seconds",
    "peak_rss_mb",
    "holds",
    "said",
)
EVAL_FAST = ["--episodes", "2", "--policies", "random", "--no-progress", "--no-plots"]
TRAIN_DRY = ["--env", "StressBot-OneRobot-v0", "--no-progress", "--dry-run"]
"""train.py as a user runs it with a hyperparameter file: the file's n_envs decides the envs."""
TRAIN_FAST = [*TRAIN_DRY, "--n-envs", "1"]
TRAIN_HP = ["--hyperparams", "n_steps:32", "batch_size:32", "n_epochs:1"]


@dataclass
class Case:
    name: str
    item: str
    tool: str
    setup: Callable[[Path], tuple[list[str], Callable[[], bool]]]
    """``setup(tmp)`` -> ``(argv of the child, check run afterwards: True when nothing was lost)``."""
    expect: int = 2


# --------------------------------------------------------------------------- crafting inputs
def _rewrite_model(dst: Path, replace: dict[str, bytes], add: dict[str, bytes] | None = None) -> Path:
    """A copy of :data:`MODEL` with members replaced (or added), as a hostile sender would make it."""
    with zipfile.ZipFile(MODEL) as src, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as out:
        for info in src.infolist():
            out.writestr(info.filename, replace.get(info.filename, src.read(info.filename)))
        for name, data in (add or {}).items():
            out.writestr(name, data)
    return dst


def _meta() -> dict[str, Any]:
    with zipfile.ZipFile(MODEL) as z:
        return json.loads(z.read("stressbot.json"))


def _evaluate(*args: str) -> list[str]:
    return [PY, str(ROOT / "evaluate.py"), *args]


def _train(*args: str) -> list[str]:
    return [PY, str(ROOT / "train.py"), *args]


LIBRARY_WRAPPER = """import sys
try:
{body}
except (ValueError, TypeError) as e:
    print("library: error: " + type(e).__name__ + ": " + " ".join(str(e).split())[:300], file=sys.stderr)
    sys.exit(2)
"""


def _library(code: str, tmp: Path) -> list[str]:
    """A library call as a script a user writes (``tmp/case.py``): bad input must raise one clear
    exception."""
    body = "".join(f"    {line}\n" for line in code.strip().splitlines())
    script = tmp / "case.py"
    script.write_text(LIBRARY_WRAPPER.format(body=body.rstrip()))
    return [PY, str(script)]


def _library_case(code: str) -> Callable[[Path], tuple[list[str], Callable[[], bool]]]:
    return lambda tmp: (_library(code, tmp), lambda: True)


def _unchanged(path: Path) -> Callable[[], bool]:
    """A check that ``path`` (a file or a folder, not followed if a link) keeps its bytes."""

    def snap() -> Any:
        if path.is_dir():  # the lock's pid is the tool's own bookkeeping, not a user's data
            files = (p for p in sorted(path.rglob("*")) if p.is_file() and p.name != ".stressbot.lock")
            return {str(p.relative_to(path)): p.read_bytes() for p in files}
        return path.read_bytes()

    before = snap()
    return lambda: snap() == before


def _evaluated(tmp: Path, env: str = "StressBot-OneRobot-v0", episodes: int = 2) -> Path:
    """A real evaluate.py folder (random policy) to resume or overwrite."""
    out = tmp / "results"
    argv = _evaluate("--env", env, "--out", str(out), *EVAL_FAST[2:], "--episodes", str(episodes))
    subprocess.run(argv, cwd=ROOT, capture_output=True, check=True, timeout=300)
    return out


def _run_folder(tmp: Path, files: dict[str, bytes]) -> Path:
    """A train.py run folder written through the file layer, as train.py writes one."""
    from stressbot_gym.io import atomic_write_bytes, claim_output_dir

    run = claim_output_dir(tmp / "run", "train.py", overwrite=False, owned=[])
    for rel, data in files.items():
        atomic_write_bytes(run / rel, data)
    return run


# --------------------------------------------------------------------------- the cases
def lock_link_evaluate(tmp: Path) -> tuple[list[str], Callable[[], bool]]:
    target = tmp / "precious.txt"
    target.write_text("a user's file")
    out = tmp / "out"
    out.mkdir()
    (out / ".stressbot.lock").symlink_to(target)
    return _evaluate("--env", "StressBot-OneRobot-v0", *EVAL_FAST, "--out", str(out)), _unchanged(target)


def lock_link_train(tmp: Path) -> tuple[list[str], Callable[[], bool]]:
    target = tmp / "precious.txt"
    target.write_text("a user's file")
    out = tmp / "out"
    out.mkdir()
    (out / ".stressbot.lock").symlink_to(target)
    argv = _train(*[a for a in TRAIN_FAST if a != "--dry-run"], *TRAIN_HP, "-n", "64", "--out", str(out))
    return argv, _unchanged(target)


def overwrite_nested_evaluate(rel: str) -> Callable[[Path], tuple[list[str], Callable[[], bool]]]:
    def setup(tmp: Path) -> tuple[list[str], Callable[[], bool]]:
        out = _evaluated(tmp)
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        (out / rel).write_text("a user's notes")
        argv = _evaluate("--env", "StressBot-OneRobot-v0", *EVAL_FAST, "--out", str(out), "--overwrite")
        return argv, _unchanged(out)

    return setup


def overwrite_nested_train(rel: str) -> Callable[[Path], tuple[list[str], Callable[[], bool]]]:
    def setup(tmp: Path) -> tuple[list[str], Callable[[], bool]]:
        run = _run_folder(tmp, {"config.json": b"{}", "checkpoints/step_000000000064/model.zip": b"zip"})
        (run / rel).parent.mkdir(parents=True, exist_ok=True)
        (run / rel).write_text("a user's notes")
        argv = _train(*[a for a in TRAIN_FAST if a != "--dry-run"], *TRAIN_HP, "-n", "64", "--out", str(run))
        argv.append("--overwrite")
        return argv, _unchanged(run)

    return setup


def resume_linked_log(tmp: Path) -> tuple[list[str], Callable[[], bool]]:
    out = _evaluated(tmp, episodes=4)
    user = tmp / "user.jsonl"
    user.write_text('{"my": "row"}\n{"torn')
    (out / "episodes.jsonl").unlink()
    (out / "episodes.jsonl").symlink_to(user)
    return _evaluate("--resume", str(out), "--no-progress"), _unchanged(user)


def resume_linked_trajectories(tmp: Path) -> tuple[list[str], Callable[[], bool]]:
    out = _evaluated(tmp, episodes=4)
    theirs = tmp / "theirs"
    theirs.mkdir()
    (theirs / "random.npz").write_bytes(b"a user's data")
    shutil.rmtree(out / "trajectories")
    (out / "trajectories").symlink_to(theirs)
    lines = (out / "episodes.jsonl").read_text().splitlines(keepends=True)
    (out / "episodes.jsonl").write_text(lines[0])
    return _evaluate("--resume", str(out), "--no-progress"), _unchanged(theirs)


def resume_other_env_rows(tmp: Path) -> tuple[list[str], Callable[[], bool]]:
    one = _evaluated(tmp / "a", "StressBot-OneRobot-v0", 3)
    two = _evaluated(tmp / "b", "StressBot-TwoRobots-v0", 3)
    (two / "episodes.jsonl").write_bytes((one / "episodes.jsonl").read_bytes())
    return _evaluate("--resume", str(two), "--no-progress"), _unchanged(two)


def resume_out_of_range_rows(tmp: Path) -> tuple[list[str], Callable[[], bool]]:
    out = _evaluated(tmp, episodes=6)
    row = json.loads((out / "episodes.jsonl").read_text().splitlines()[0])
    with open(out / "episodes.jsonl", "a") as f:
        for ep in (99, -1):
            f.write(json.dumps({**row, "episode": ep, "seed": ep, "success": True}) + "\n")
    return _evaluate("--resume", str(out), "--no-progress"), _unchanged(out)


def resume_nested_row(tmp: Path) -> tuple[list[str], Callable[[], bool]]:
    out = _evaluated(tmp, episodes=4)
    lines = (out / "episodes.jsonl").read_text().splitlines(keepends=True)
    deep = "[" * 200_000 + "]" * 200_000
    huge = json.dumps({"policy": "random", "pad": "x" * 5_000_000})
    (out / "episodes.jsonl").write_text(lines[0] + deep + "\n" + huge + "\n")
    # Expected: both lines are dropped as unreadable (said so), their episodes run again, exit 0.
    return _evaluate("--resume", str(out), "--no-progress"), lambda: True


def model_case(replace: dict[str, bytes] | Callable[[], dict[str, bytes]], **extra: Any) -> Callable:
    def setup(tmp: Path) -> tuple[list[str], Callable[[], bool]]:
        members = replace() if callable(replace) else replace
        path = _rewrite_model(tmp / "model.zip", members, extra.get("add"))
        env = extra.get("env", "StressBot-TwoRobots-v0")
        argv = _evaluate("--env", env, "--episodes", "2", "--policies", str(path), "--no-progress")
        return [*argv, "--out", str(tmp / "out")], lambda: not (tmp / "out").exists()

    return setup


def _meta_with(**changes: Any) -> Callable[[], dict[str, bytes]]:
    return lambda: {"stressbot.json": json.dumps({**_meta(), **changes}).encode()}


def _nested_meta() -> dict[str, bytes]:
    return {"stressbot.json": b'{"algo": "ppo", "x": ' + b"[" * 200_000 + b"]" * 200_000 + b"}"}


def _format_overflow() -> dict[str, bytes]:
    text = json.dumps(_meta()).replace('"format": 2', '"format": 1e400')
    return {"stressbot.json": text.encode()}


def _inflating_policy() -> dict[str, bytes]:
    return {"policy.pth": bytes(300 * 1024 * 1024)}  # 300 MiB of zeros: about 300 KB deflated


def _nan_weights() -> dict[str, bytes]:
    import torch

    with zipfile.ZipFile(MODEL) as z:
        state = torch.load(io.BytesIO(z.read("policy.pth")), weights_only=True)
    key = next(k for k, v in state.items() if v.is_floating_point())
    state[key] = state[key] * float("nan")
    buf = io.BytesIO()
    torch.save(state, buf)
    return {"policy.pth": buf.getvalue()}


def _predict_key() -> dict[str, bytes]:
    with zipfile.ZipFile(MODEL) as z:
        data = json.loads(z.read("data"))
    data["predict"] = "shadowed"
    return {"data": json.dumps(data).encode()}


def yaml_case(text: str | Callable[[], str], *options: str) -> Callable:
    def setup(tmp: Path) -> tuple[list[str], Callable[[], bool]]:
        conf = tmp / "hp.yml"
        conf.write_text(text() if callable(text) else text)
        out = tmp / "run"
        return _train(
            *TRAIN_DRY, "--conf-file", str(conf), *options, "--out", str(out)
        ), lambda: not out.exists()

    return setup


def _alias_bomb() -> str:
    lines = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    prev = "a"
    for name in "bcdefghi":
        lines.append(f"{name}: &{name} [" + ",".join([f"*{prev}"] * 9) + "]")
        prev = name
    lines.append("StressBot-OneRobot-Discrete-v0: {policy_kwargs: *i}")
    return "\n".join(lines) + "\n"


def hyper_bomb(tmp: Path) -> tuple[list[str], Callable[[], bool]]:
    """The alias bomb as one ``--hyperparams`` value (a flow mapping of anchors, about 700 bytes)."""
    parts = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    prev = "a"
    for name in "bcdefghi":
        parts.append(f"{name}: &{name} [" + ",".join([f"*{prev}"] * 9) + "]")
        prev = name
    out = tmp / "run"
    bomb = "policy_kwargs:{" + ", ".join(parts) + "}"
    return _train(*TRAIN_FAST, "--hyperparams", bomb, "--out", str(out)), lambda: not out.exists()


def resume_keeps_settings(tmp: Path) -> tuple[list[str], Callable[[], bool]]:
    run = tmp / "run"
    first = _train(
        "--env", "StressBot-OneRobot-v0", "--n-envs", "1", "--no-progress", "-n", "64", "--out", str(run),
        "--eval-episodes", "0", "--checkpoint-freq", "2048",
        "--hyperparams", "n_steps:32", "batch_size:32", "n_epochs:1",
    )  # fmt: skip
    subprocess.run(first, cwd=ROOT, capture_output=True, check=True, timeout=300)
    before = json.loads((run / "config.json").read_text())

    def check() -> bool:
        after = json.loads((run / "config.json").read_text())
        keys = ("eval_episodes", "checkpoint_freq", "eval_freq", "threads", "device")
        return all(after.get(k) == before.get(k) for k in keys) and after["total_steps"] == 128

    return _train("--resume", str(run), "-n", "128", "--no-progress"), check


NEST_EVAL, NEST_TRAIN = overwrite_nested_evaluate, overwrite_nested_train
OBSTACLES = "gym.make('StressBot-OneRobot-v0', obstacles=[(5.0, 5.0, 1.0)] * 100000).reset(seed=0)"
POLYGON = (
    "poly = [(5 + math.cos(t * 1e-6), 5 + math.sin(t * 1e-6)) for t in range(10**6)]\n"
    "gym.make('StressBot-OneRobot-v0', polygons=[poly]).reset(seed=0)"
)
PADDING = {f"p{k}": b"" for k in range(100)}
WIDE_NET = 'default: {policy_kwargs: "dict(net_arch=[40000, 40000])"}\n'
IMPORTS = "import math, gymnasium as gym, stressbot_gym\n"
CASES: list[Case] = [
    Case("lock-link-evaluate", "1", "evaluate.py", lock_link_evaluate),
    Case("lock-link-train", "1", "train.py", lock_link_train),
    Case("overwrite-trajectories-notes", "2", "evaluate.py", NEST_EVAL("trajectories/my_notes.txt")),
    Case("overwrite-trajectories-subfolder", "2", "evaluate.py", NEST_EVAL("trajectories/mydata/f.txt")),
    Case("overwrite-checkpoints-notes", "2", "train.py", NEST_TRAIN("checkpoints/my_notes.txt")),
    Case("overwrite-tb-keep", "2", "train.py", NEST_TRAIN("tb/keep.txt")),
    Case("resume-linked-episodes-jsonl", "3", "evaluate.py", resume_linked_log),
    Case("resume-linked-trajectories", "3", "evaluate.py", resume_linked_trajectories),
    Case("resume-other-env-rows", "4", "evaluate.py", resume_other_env_rows),
    Case("resume-episodes-99-and-minus-1", "4", "evaluate.py", resume_out_of_range_rows),
    Case("resume-nested-and-huge-lines", "7", "evaluate.py", resume_nested_row, expect=0),
    Case("model-other-env-id", "5", "evaluate.py", model_case({}, env="StressBot-OneRobot-v0")),
    Case("model-made-up-env-id", "5", "evaluate.py", model_case(_meta_with(env_id="StressBot-Nowhere-v9"))),
    Case("model-inflating-member", "6", "evaluate.py", model_case(_inflating_policy)),
    Case("model-too-many-members", "6", "evaluate.py", model_case({}, add=PADDING)),
    Case("model-metadata-200000-deep", "7", "evaluate.py", model_case(_nested_meta)),
    Case("model-format-1e400", "7", "evaluate.py", model_case(_format_overflow)),
    Case("model-nan-weights", "8", "evaluate.py", model_case(_nan_weights)),
    Case("model-data-key-predict", "8", "evaluate.py", model_case(_predict_key)),
    Case("yaml-alias-bomb", "6", "train.py", yaml_case(_alias_bomb)),
    Case("yaml-5000-digit-integer", "7", "train.py", yaml_case("default: {n_steps: " + "9" * 5000 + "}\n")),
    Case("yaml-net-arch-40000", "6", "train.py", yaml_case(WIDE_NET)),
    Case("yaml-n-envs-100000", "6", "train.py", yaml_case("default: {n_envs: 100000}\n")),
    Case("yaml-n-steps-100000", "6", "train.py", yaml_case("default: {n_envs: 64, n_steps: 100000}\n")),
    Case("hyperparams-alias-bomb", "6", "train.py", hyper_bomb),
    Case("resume-keeps-saved-settings", "9", "train.py", resume_keeps_settings, expect=0),
    Case("env-100000-obstacles", "6", "library", _library_case(IMPORTS + OBSTACLES)),
    Case("env-million-vertex-polygon", "6", "library", _library_case(IMPORTS + POLYGON)),
    Case("reset-options-123", "10", "library", _library_case(
        IMPORTS + "gym.make('StressBot-OneRobot-v0').reset(seed=0, options=123)")),
]  # fmt: skip


# --------------------------------------------------------------------------- running
def run_case(case: Case) -> dict[str, Any]:
    with tempfile.TemporaryDirectory(prefix=f"hostile-{case.name}-") as d:
        tmp = Path(d)
        argv, check = case.setup(tmp)
        seconds, code, rss_mb, out, err = run_child(argv, tmp)
        lines = [line for line in err.splitlines() if line.strip()]
        if case.expect == 2:
            one_line = len(lines) == 1 and ": error: " in lines[0] and "Traceback" not in err
        else:
            one_line = "Traceback" not in err
        kept = bool(check())
    holds = code == case.expect and one_line and kept and seconds <= MAX_SECONDS and rss_mb <= MAX_RSS_MB
    tail = out.strip().splitlines()
    said = lines[-1] if lines else (tail[-1] if tail else "")
    return {
        "case": case.name,
        "issue_item": case.item,
        "tool": case.tool,
        "exit": code,
        "one_line": one_line,
        "check": kept,
        "seconds": round(seconds, 2),
        "peak_rss_mb": round(rss_mb, 1),
        "holds": holds,
        "said": said[:160],
    }


def run_child(argv: list[str], tmp: Path) -> tuple[float, int, float, str, str]:
    """Run ``argv`` (``[python, SCRIPT, *args]``): ``(seconds, exit status, peak RSS [MB], stdout,
    stderr)``.

    The script runs under :mod:`benchmarks.peak_rss`, which reports the child's own ``VmHWM``:
    ``ru_maxrss`` from ``os.wait4`` carries the parent's memory over at fork and exec, so under a 1 GB
    test runner every child would report 1 GB. A child that runs past ``3 x MAX_SECONDS`` is killed
    (its peak is then unknown: ``inf``).
    """
    report = tmp / ".peak_rss"
    wrapped = [argv[0], "-m", "benchmarks.peak_rss", str(report), *argv[1:]]
    with open(tmp / ".stdout", "w+b") as fo, open(tmp / ".stderr", "w+b") as fe:
        t0 = time.perf_counter()
        proc = subprocess.Popen(wrapped, cwd=ROOT, stdout=fo, stderr=fe)
        try:
            code = proc.wait(timeout=MAX_SECONDS * 3)
        except subprocess.TimeoutExpired:
            proc.kill()
            code = proc.wait()
        seconds = time.perf_counter() - t0
        fo.seek(0)
        fe.seek(0)
        out, err = fo.read().decode(errors="replace"), fe.read().decode(errors="replace")
    text = report.read_text().strip() if report.is_file() else ""
    rss_mb = int(text) / 1024.0 if text else float("inf")  # VmHWM: kB
    return seconds, code, rss_mb, out, err


def format_table(rows: list[dict[str, Any]]) -> str:
    cols = ("case", "item", "tool", "exit", "1 line", "kept", "s", "RSS MB", "holds")
    keys = ("case", "issue_item", "tool", "exit", "one_line", "check", "seconds", "peak_rss_mb", "holds")
    return "\n".join(harness.text_table(rows, keys, fmt=str, align="<", titles=cols, rule=True))


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point (see the module docstring); returns 1 when a case does not hold."""
    p = harness.parser(__doc__)
    p.add_argument("--cases", nargs="+", choices=[c.name for c in CASES], help="only these cases")
    p.add_argument("--csv", type=Path, help="also write the rows here")
    p.add_argument("--said", action="store_true", help="print what each tool said (its last stderr line)")
    args = p.parse_args(argv)
    cases = [c for c in CASES if args.cases is None or c.name in args.cases]
    rows = []
    for k, case in enumerate(cases):
        harness.say(f"[{k + 1}/{len(cases)}] {case.name} ...")
        rows.append(run_case(case))
        if args.csv is not None:
            harness.write_csv(args.csv, rows, FIELDS)
    print(format_table(rows))
    if args.said:
        print()
        for r in rows:
            print(f"{r['case']}: {r['said']}")
    bad = [r["case"] for r in rows if not r["holds"]]
    print(f"\n{len(rows) - len(bad)} of {len(rows)} cases hold" + (f"; not: {', '.join(bad)}" if bad else ""))
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
