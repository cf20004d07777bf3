"""Ray as a backend: evaluate.py, a benchmark and train.py --seeds on a local 2-CPU Ray cluster.

One module-scoped cluster (``ray.init(num_cpus=2)``, ~10 s to start) serves every test here and is
shut down at the end; each test adds a couple of seconds of work. The backends that need no Ray
are tested in tests/evaluation/test_backends.py.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

import evaluate  # noqa: E402
import train  # noqa: E402
from benchmarks import nc_paper as nc_bench  # noqa: E402
from stressbot_gym.evaluation.backends import RayBackend  # noqa: E402

ENV = "StressBot-OneRobot-v0"
TIMING = {"policy_time_s", "planning_time_s", "wall_time_s"}


@pytest.fixture(scope="module")
def cluster():
    ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING")
    yield
    ray.shutdown()


def _jsonl(path: Path) -> dict[tuple[str, int], dict]:
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    return {(r["policy"], r["episode"]): {k: v for k, v in r.items() if k not in TIMING} for r in rows}


def test_backend_streams_results_and_raises_the_tasks_error(cluster):
    backend = RayBackend()
    assert backend.parallelism == 2 and backend.parallel
    assert sorted(backend.map_unordered(pow, [(2, k) for k in range(6)])) == [2**k for k in range(6)]
    with pytest.raises(ZeroDivisionError):
        list(backend.map_unordered(divmod, [(1, 0)]))
    backend.close()
    assert ray.is_initialized()  # a cluster it did not start stays up


def test_evaluate_ray_gives_the_local_rows_and_resumes(cluster, tmp_path, capsys):
    args = ["--env", ENV, "--episodes", "4", "--policies", "random", "nc", "--no-plots", "--no-progress"]
    assert evaluate.main([*args, "--out", str(tmp_path / "local")]) == 0
    assert evaluate.main([*args, "--out", str(tmp_path / "ray"), "--backend", "ray"]) == 0
    assert "Ray tasks on 2 CPU(s)" in capsys.readouterr().out
    local, remote = _jsonl(tmp_path / "local" / "episodes.jsonl"), _jsonl(tmp_path / "ray" / "episodes.jsonl")
    assert local == remote and len(local) == 8
    # as after a Ctrl-C: half the rows; --resume --backend ray runs only the rest
    log = tmp_path / "ray" / "episodes.jsonl"
    log.write_text("".join(log.read_text().splitlines(keepends=True)[:3]))
    assert evaluate.main(["--resume", str(tmp_path / "ray"), "--backend", "ray", "--no-progress"]) == 0
    assert _jsonl(log) == local and len(log.read_text().splitlines()) == 8


def test_nc_benchmark_on_ray_solves_as_locally(cluster, tmp_path):
    argv = ["--sections", "table2", "--cases", "2", "--threads", "1"]
    assert nc_bench.main([*argv, "--out", str(tmp_path / "a")]) == 0
    assert nc_bench.main([*argv, "--out", str(tmp_path / "b"), "--backend", "ray"]) == 0

    def runs(folder: str) -> dict[str, tuple[str, str]]:
        with open(tmp_path / folder / "table2_runs.csv", newline="") as f:
            return {r["case"]: (r["success"], r["travel"]) for r in csv.DictReader(f)}

    assert runs("a") == runs("b") and len(runs("a")) == 2


TINY = [
    *("--env", ENV, "--n-envs", "1", "--eval-freq", "128", "--eval-episodes", "2"),
    *("--checkpoint-freq", "128"),
    *("-n", "128", "--hyperparams", "n_steps:64", "batch_size:32", "n_epochs:1", "--no-progress"),
]
RUN = "ppo_StressBot-OneRobot-Discrete-v0"


def test_train_seeds_on_ray_make_what_seed_s_makes(cluster, tmp_path):
    from stressbot_gym.agents.sb3_policy import load_model

    out = tmp_path / "runs"
    ray_args = ["--backend", "ray", "--out", str(out), "--heldout-episodes", "2"]
    assert train.main([*TINY, "--seeds", "0", "1", *ray_args]) == 0
    single = tmp_path / "single"
    assert train.main([*TINY, "--seed", "1", "--out", str(single)]) == 0
    a = load_model(out / f"{RUN}_s1" / "model.zip")[0].policy.state_dict()
    b = load_model(single / "model.zip")[0].policy.state_dict()
    assert a.keys() == b.keys() and all((a[k] == b[k]).all() for k in a)
    summary = json.loads((out / f"{RUN}_seeds" / "seeds_summary.json").read_text())
    assert [r["seed"] for r in summary["per_seed"]] == [0, 1]
    assert {r["status"] for r in summary["per_seed"]} == {"trained"}
    assert all(r["episodes"] == 2 for r in summary["per_seed"])
    assert summary["over_seeds"][0]["metric"] == "success_rate" and summary["over_seeds"][0]["n"] == 2
