"""benchmarks/hostile_inputs.py: its table on a few cheap cases (the whole run takes minutes)."""

from __future__ import annotations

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
