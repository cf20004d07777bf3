"""The backends without Ray: in-process and worker processes give the same results; bad settings refuse.

Ray itself (a local 2-CPU cluster) is tested in tests/test_ray.py.
"""

from __future__ import annotations

import argparse
import sys

import pytest

from stressbot_gym.evaluation import backends
from stressbot_gym.evaluation.backends import BackendError, InProcess, ProcessPool, make_backend


@pytest.mark.slow
def test_in_process_and_pool_give_the_same_results():
    tasks = [(3, k) for k in range(7)]
    serial = list(InProcess().map_unordered(pow, tasks))
    assert serial == [3**k for k in range(7)]  # in order
    with make_backend("local", 2) as pool:
        assert isinstance(pool, ProcessPool) and pool.parallelism == 2
        assert sorted(pool.map_unordered(pow, tasks)) == serial


def test_a_failing_call_raises_its_own_error():
    with pytest.raises(ZeroDivisionError):
        list(InProcess().map_unordered(divmod, [(1, 0)]))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"name": "dask"}, "unknown backend 'dask'"),
        ({"workers": 0}, "--workers must be >= 1"),
        ({"address": "auto"}, "--ray-address needs --backend ray"),
        ({"name": "ray", "workers": 2, "address": "auto"}, "drop it with --ray-address"),
    ],
)
def test_bad_settings_refuse(kwargs, message):
    with pytest.raises(ValueError, match=message):
        make_backend(**kwargs)


def test_missing_ray_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(BackendError, match=r"pip install -e '\.\[ray\]'"):
        make_backend("ray")


def test_the_cli_options_build_the_backend():
    p = argparse.ArgumentParser()
    backends.add_backend_arguments(p)
    assert isinstance(backends.backend_from_args(p.parse_args([])), InProcess)
    args = p.parse_args(["--backend", "ray", "--ray-address", "auto"])
    assert (args.backend, args.ray_address, args.workers) == ("ray", "auto", None)


def test_evaluate_without_ray_refuses_before_writing(monkeypatch, tmp_path, capsys):
    import evaluate

    monkeypatch.setitem(sys.modules, "ray", None)
    out = tmp_path / "run"
    argv = ["--env", "StressBot-OneRobot-v0", "--episodes", "1", "--policies", "random", "--backend", "ray"]
    assert evaluate.main([*argv, "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("evaluate.py: error: --backend ray needs Ray") and not out.exists()
    assert evaluate.main([*argv[:-2], "--ray-address", "auto", "--out", str(out)]) == 2
    assert "--ray-address needs --backend ray" in capsys.readouterr().err and not out.exists()
