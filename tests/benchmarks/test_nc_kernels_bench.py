"""benchmarks/nc_kernels.py: both evaluation paths agree, the table prints, bad arguments are refused."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks import nc_kernels


def test_both_paths_give_the_same_gradient_term():
    model, points, v = nc_kernels.make_case(20)
    for x in points:
        a, b = nc_kernels.numpy_eval(model, x, v), nc_kernels.kernel_eval(model, x, v)
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * np.abs(a).max())


def test_table_has_one_row_per_size_with_a_ratio(capsys):
    assert nc_kernels.main(["--n", "6,14", "--repeats", "1", "--calls", "2"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert lines[0].split()[:5] == ["n", "k", "numpy", "ms", "kernel"]
    rows = [line.split() for line in lines[1:]]
    assert [r[0] for r in rows] == ["6", "14"] and [r[1] for r in rows] == ["36", "84"]
    assert all(r[4].endswith("x") and float(r[4][:-1]) > 0 for r in rows)


@pytest.mark.parametrize("argv", [["--n", "x"], ["--n", "1"], ["--repeats", "0"]])
def test_bad_arguments_are_refused(argv, capsys):
    with pytest.raises(SystemExit) as e:
        nc_kernels.main(argv)
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "error:" in err and ("--n" in err or "--repeats" in err)
