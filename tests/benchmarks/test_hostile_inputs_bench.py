"""benchmarks/hostile_inputs.py: its table on a few cheap cases (the whole run takes minutes)."""

from __future__ import annotations

import sys

from benchmarks import hostile_inputs

CHEAP = ["lock-link-evaluate", "resume-linked-episodes-jsonl", "model-format-1e400", "reset-options-123"]


def test_every_case_has_a_unique_name_and_an_issue_item():
    names = [c.name for c in hostile_inputs.CASES]
    assert len(names) == len(set(names)) and all(c.item for c in hostile_inputs.CASES)
    assert {c.item for c in hostile_inputs.CASES} == {str(k) for k in range(1, 11)}


def test_cheap_cases_hold_and_print_a_table(tmp_path, capsys):
    assert hostile_inputs.main(["--cases", *CHEAP, "--csv", str(tmp_path / "rows.csv")]) == 0
    out = capsys.readouterr().out
    assert "4 of 4 cases hold" in out and all(name in out for name in CHEAP)
    assert len((tmp_path / "rows.csv").read_text().splitlines()) == 5


def test_a_childs_peak_memory_is_its_own_not_the_parents(tmp_path):
    """``ru_maxrss`` carries the parent's memory over at fork and exec; the reported peak must not."""
    ballast = b"\x01" * (400 << 20)  # resident in this (the parent) process while the child runs
    script = tmp_path / "small.py"
    script.write_text("import sys\nsys.exit(3)\n")
    _, code, rss_mb, _, _ = hostile_inputs.run_child([sys.executable, str(script)], tmp_path)
    assert len(ballast) == 400 << 20
    assert code == 3 and 1 < rss_mb < 200, rss_mb
