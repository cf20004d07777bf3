"""benchmarks/option_cost.py: a short run prints one row per stack, the generalist's among them."""

from __future__ import annotations

import pytest

from benchmarks import option_cost


def test_quick_run_prints_every_stack(capsys: pytest.CaptureFixture[str]) -> None:
    assert option_cost.main(["--n", "3", "--quick", "--num-envs", "2"]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines()[1:]]
    assert [r[1] for r in rows] == list(option_cost.STACKS)
    for r in rows:
        assert r[0] == "3"
        assert float(r[2]) > 0  # the step
    by_stack = {r[1]: r for r in rows}
    assert float(by_stack["Ego"][3]) == 0  # no mask
    assert float(by_stack["Generalist"][3]) > 0  # the live mask, padded to 8 groups
    assert by_stack["Generalist"][4] == "-"  # the batched option env refuses pad_groups
    assert float(by_stack["Live8Safe"][4]) > 0


def test_refuses_an_unregistered_size() -> None:
    with pytest.raises(SystemExit):
        option_cost.main(["--n", "4"])
