"""benchmarks/harness.py, the one harness of the benchmark scripts, and the rules every script follows:
run as ``python -m benchmarks.<name>``, its own experiment only (no copy of the harness), no import of
``benchmarks`` from the library."""

from __future__ import annotations

import ast
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from benchmarks import harness
from benchmarks.harness import Column, ResultRows

ROOT = Path(__file__).resolve().parents[2]
SCRIPTS = sorted(p for p in (ROOT / "benchmarks").glob("*.py") if p.stem not in ("__init__", "harness"))
HARNESS_NAMES = {"append_row", "summarise", "_median", "_mean", "_fmt", "run_episode"}
"""Definitions that belong to the harness (or, for ``run_episode``, to the library's episode runner)."""

FIELDS = ("case", "policy", "travel")


def key(row: dict) -> tuple[str, str]:
    return (str(row["case"]), str(row["policy"]))


# --------------------------------------------------------------------------- resumable rows
@pytest.mark.parametrize("name", ["rows.csv", "rows.jsonl"])
def test_rows_resume_skips_finished_keys_and_survive_a_torn_last_line(tmp_path: Path, name: str) -> None:
    path = tmp_path / "out" / name  # the folder is made
    rows = ResultRows(path, key, FIELDS)
    assert len(rows) == 0 and not rows.torn
    rows.add({"case": 0, "policy": "nc", "travel": 1.5})
    rows.add({"case": 1, "policy": "nc", "travel": 0.1 + 0.2})
    again = ResultRows(path, key, FIELDS)
    assert ("0", "nc") in again and ("1", "nc") in again and ("2", "nc") not in again
    travel = [float(r["travel"]) for r in again.rows]
    assert travel == [1.5, 0.1 + 0.2]  # floats round-trip exactly
    # A kill in the middle of the next row leaves half a line: it is cut off, and its case reruns.
    with open(path, "ab") as f:
        f.write(b"2,nc,3." if name.endswith(".csv") else b'{"case": 2, "policy": "nc", "tra')
    torn = ResultRows(path, key, FIELDS)
    assert torn.torn and len(torn) == 2 and ("2", "nc") not in torn
    torn.add({"case": 2, "policy": "nc", "travel": 3.0})
    final = ResultRows(path, key, FIELDS)
    assert [k for k in final.done] == [("0", "nc"), ("1", "nc"), ("2", "nc")] and not final.torn


def test_csv_rows_read_back_as_strings_and_add_returns_that_form(tmp_path: Path) -> None:
    rows = ResultRows(tmp_path / "r.csv", key, FIELDS)
    stored = rows.add({"case": 3, "policy": "ncca", "travel": None, "ignored": 1})
    assert stored == {"case": "3", "policy": "ncca", "travel": ""}
    assert ResultRows(tmp_path / "r.csv", key, FIELDS).rows == [stored]


def test_jsonl_rows_keep_their_types(tmp_path: Path) -> None:
    rows = ResultRows(tmp_path / "r.jsonl", key)
    rows.add({"case": 3, "policy": "ncca", "travel": 2.5, "ok": True})
    assert ResultRows(tmp_path / "r.jsonl", key).rows == [
        {"case": 3, "policy": "ncca", "travel": 2.5, "ok": True}
    ]


def test_rows_without_resume_start_afresh_and_keep_refuses_stale_rows(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    rows = ResultRows(path, key, FIELDS)
    rows.add({"case": 0, "policy": "nc", "travel": 1.0})
    rows.add({"case": 0, "policy": "nc", "travel": 2.0})  # a later row of a key replaces the earlier one
    assert ResultRows(path, key, FIELDS).done[("0", "nc")]["travel"] == "2.0"
    kept = ResultRows(path, key, FIELDS, keep=lambda r: r["travel"] != "2.0")
    assert kept.done[("0", "nc")]["travel"] == "1.0" and kept.stale == 0
    stale = ResultRows(path, key, FIELDS, keep=lambda r: False)
    assert len(stale) == 0 and stale.stale == 1
    fresh = ResultRows(path, key, FIELDS, resume=False)
    assert len(fresh) == 0 and path.read_text().splitlines() == ["case,policy,travel"]


def test_rows_with_other_columns_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    ResultRows(path, key, FIELDS).add({"case": 0, "policy": "nc", "travel": 1.0})
    with pytest.raises(ValueError, match="other columns"):
        ResultRows(path, key, ("case", "policy"))
    with pytest.raises(ValueError, match="needs its fields"):
        ResultRows(path, key)


# --------------------------------------------------------------------------- files
def test_csv_round_trip_with_the_union_of_the_keys(tmp_path: Path) -> None:
    rows = [{"a": 1, "b": "x,y"}, {"a": 2.5, "c": 'say "hi"'}]
    path = harness.write_csv(tmp_path / "sub" / "t.csv", rows)
    assert harness.read_csv(path) == [
        {"a": "1", "b": "x,y", "c": ""},
        {"a": "2.5", "b": "", "c": 'say "hi"'},
    ]
    harness.write_csv(path, rows, ["b"])
    assert harness.read_csv(path) == [{"b": "x,y"}, {"b": ""}]
    assert harness.read_csv(tmp_path / "missing.csv") == []


def test_json_and_text_are_written_whole(tmp_path: Path) -> None:
    import numpy as np

    harness.write_json(tmp_path / "f.json", {"rate": np.float64(2.0), "nan": math.nan, "xs": (1, 2)})
    assert json.loads((tmp_path / "f.json").read_text()) == {"rate": 2.0, "nan": None, "xs": [1, 2]}
    harness.write_text(tmp_path / "t.md", "| a |\n")
    assert (tmp_path / "t.md").read_text() == "| a |\n"


# --------------------------------------------------------------------------- numbers
def test_median_mean_and_intervals() -> None:
    assert harness.median([3, 1, 2]) == 2 and isinstance(harness.median([3, 1, 2]), int)
    assert harness.median([4, 1, 2, 3]) == 2.5
    assert math.isnan(harness.median([])) and math.isnan(harness.mean([]))
    assert harness.median([1.0, math.nan, 3.0, math.inf], finite=True) == 2.0
    assert harness.mean([1.0, 2.0, math.nan], finite=True) == 1.5
    assert harness.finite([1.0, math.inf, -math.nan]) == [1.0]
    assert harness.mean_pm([0.5]) == "0.50"
    assert harness.mean_pm([0.8, 0.9], percent=True) == "85 ± 64"  # t(0.975, 1) = 12.71
    assert harness.mean_pm([1.0, 2.0, 3.0]) == "2.00 ± 2.48"


def test_alternate_interleaves_the_measurements() -> None:
    calls: list[str] = []

    def fn(name: str):
        return lambda r: calls.append(f"{name}{r}") or r

    out = harness.alternate({"a": fn("a"), "b": fn("b")}, 2)
    assert calls == ["a0", "b0", "a1", "b1"] and out == {"a": [0, 1], "b": [0, 1]}


# --------------------------------------------------------------------------- printing
def test_cell_formats() -> None:
    assert harness.cell(3.14159) == "3.142" and harness.cell(math.nan) == "nan" and harness.cell(7) == "7"
    assert harness.cell(12345.6, big=1e4) == "12346" and harness.cell(math.inf, big=1e4) == "inf"
    assert harness.cell(math.nan, digits=3, nan="-") == "-"


def test_fixed_columns_print_a_header_and_rows(capsys: pytest.CaptureFixture[str]) -> None:
    table = harness.Columns(
        Column("n", 5),
        Column("steps/s", 9, ",.0f"),
        Column("ratio", 7),
        Column("runs", 0, align="<", gap="   "),
    )
    table.print_header()
    table.print_row(6, 24897.4, f"{5.04:.1f}x", "1 2")
    assert capsys.readouterr().out.splitlines() == [
        "    n   steps/s   ratio   runs",
        "    6    24,897    5.0x   1 2",
    ]


def test_text_and_markdown_tables() -> None:
    rows = [{"n": 6, "t": 0.123456}, {"n": 14, "t": math.nan, "x": "y"}]
    assert harness.text_table(rows) == [" n       t  x", " 6  0.1235   ", "14     nan  y"]
    assert harness.text_table(rows, ["n"], fmt=str, align="<", titles=["size"], rule=True) == [
        "size",
        "----",
        "6   ",
        "14  ",
    ]
    assert harness.markdown(rows[:1]) == ["| n | t |", "|---|---|", "| 6 | 0.1235 |"]
    assert harness.markdown([[1, "a"]], ["k", "v"], fmt=str) == ["| k | v |", "|---|---|", "| 1 | a |"]
    assert harness.markdown([]) == []


def test_ratio_line() -> None:
    assert harness.ratio_line("batched / dummy", 2.3149, ".2f", "x") == "batched / dummy: 2.31x"
    line = harness.ratio_line("ratio a / b", 0.5, ".3f", note="goal >= 0.2", width=15)
    assert line == "ratio a / b:    0.500 (goal >= 0.2)"


def test_save_figure_writes_a_png(tmp_path: Path) -> None:
    plt = harness.pyplot()
    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    path = harness.save_figure(fig, tmp_path / "figs" / "f.png", dpi=50)
    assert path.read_bytes()[:4] == b"\x89PNG" and not plt.get_fignums()


def test_run_tasks_yields_every_result_of_the_backend() -> None:
    backend = harness.in_process()
    assert sorted(harness.run_tasks(backend, pow, [(2, 3), (3, 2)], disable=True)) == [8, 9]


# --------------------------------------------------------------------------- the scripts
HELP_ALL = """
import contextlib, io, json, runpy, sys
out = {}
for name in sys.argv[1:]:
    sys.argv = [name, "--help"]
    buf = io.StringIO()
    try:
        with contextlib.redirect_stdout(buf):
            runpy.run_module(f"benchmarks.{name}", run_name="__main__", alter_sys=True)
        code = None
    except SystemExit as e:
        code = e.code
    out[name] = (code, "usage:" in buf.getvalue())
print(json.dumps(out))
"""


def test_every_script_answers_help_when_run_with_dash_m() -> None:
    """Each script as ``python -m benchmarks.<name> --help`` would run it, all in one subprocess."""
    names = [p.stem for p in SCRIPTS]
    done = subprocess.run(
        [sys.executable, "-c", HELP_ALL, *names], cwd=ROOT, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result == {name: [0, True] for name in names}


def _tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text(), str(path))


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.stem)
def test_scripts_keep_only_their_experiment(script: Path) -> None:
    tree = _tree(script)
    siblings = {p.stem for p in SCRIPTS} | {"harness"}
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            assert node.name not in HARNESS_NAMES, (
                f"{script.name} defines {node.name}: use benchmarks.harness"
            )
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            f = node.func
            is_path = isinstance(f.value, ast.Attribute) and f.value.attr == "path"
            assert not (is_path and f.attr in ("insert", "append")), f"{script.name} edits sys.path"
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            top = node.module.split(".")[0]
            assert top not in siblings, f"{script.name} imports {node.module}: use benchmarks.{node.module}"
        if isinstance(node, ast.Import):
            for alias in node.names:
                assert alias.name.split(".")[0] not in siblings, f"{script.name} imports {alias.name}"
    # Run the same way: `python -m benchmarks.<name>` reaches main() through `raise SystemExit(main())`.
    tail = ast.unparse(tree.body[-1])
    assert tail == "if __name__ == '__main__':\n    raise SystemExit(main())", script.name


def test_the_library_never_imports_the_benchmarks() -> None:
    for path in (ROOT / "stressbot_gym").rglob("*.py"):
        for node in ast.walk(_tree(path)):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom) and node.level == 0
                else []
            )
            assert not any(n == "benchmarks" or n.startswith("benchmarks.") for n in names), path
