"""The installable package: the wheel built from this tree works without the repository.

One wheel is built from a copy of the package (so nothing is written into the checkout), installed into
a fresh virtual environment, and run from a folder outside the repository: ``stressbot-evaluate`` plays
the shipped default model (package data), ``stressbot-train --dry-run`` finds its hyperparameter file
(package data), ``python -m stressbot_gym`` answers, and no top-level ``agents`` is installed. The fresh
venv reaches the test venv's dependencies (torch, SB3, ...) through a ``.pth`` line, which does not run
the editable install's finder, so every ``stressbot_gym`` import comes from the installed wheel.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

import stressbot_gym

ROOT = Path(__file__).resolve().parent.parent
pytestmark = pytest.mark.slow


def _run(cmd: list[str], cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    return subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    src = tmp_path_factory.mktemp("src")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    shutil.copytree(
        ROOT / "stressbot_gym", src / "stressbot_gym", ignore=shutil.ignore_patterns("__pycache__")
    )
    dist = tmp_path_factory.mktemp("dist")
    cmd = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-w", str(dist), "."]
    done = _run(cmd, src)
    assert done.returncode == 0, done.stdout + done.stderr
    (path,) = dist.glob("stressbot_gym-*.whl")
    return path


@pytest.fixture(scope="module")
def venv(wheel: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("venv")
    done = _run([sys._base_executable, "-m", "venv", "--without-pip", str(root)], root)
    assert done.returncode == 0, done.stderr
    python = root / "bin" / "python"
    site = _run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], root)
    Path(site.stdout.strip(), "test-venv-deps.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    done = _run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", str(wheel)], root
    )
    assert done.returncode == 0, done.stdout + done.stderr
    return root


def test_the_wheel_holds_the_package_its_data_and_the_console_scripts(wheel: Path) -> None:
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert tops == {"stressbot_gym"}, tops  # no top-level `agents` claimed in site-packages
    shipped = {p.name for p in (ROOT / "stressbot_gym" / "models").iterdir() if p.suffix in (".zip", ".json")}
    assert {n.rsplit("/", 1)[-1] for n in names if n.startswith("stressbot_gym/models/")} == shipped
    yml = {p.name for p in (ROOT / "stressbot_gym" / "hyperparams").glob("*.yml")}
    assert {n.rsplit("/", 1)[-1] for n in names if n.startswith("stressbot_gym/hyperparams/")} == yml
    entry = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
    text = zipfile.ZipFile(wheel).read(entry).decode()
    assert "stressbot-evaluate = stressbot_gym.commands.evaluate:console_main" in text
    assert "stressbot-train = stressbot_gym.commands.train:console_main" in text


def test_the_installed_package_is_the_wheel_and_claims_no_agents_name(venv: Path, tmp_path: Path) -> None:
    code = (
        "import importlib.util, stressbot_gym, stressbot_gym.agents.registry as r; "
        "print(stressbot_gym.__file__); print(stressbot_gym.__version__); print(r.MODELS_DIR); "
        "print(importlib.util.find_spec('agents'))"
    )
    done = _run([str(venv / "bin" / "python"), "-c", code], tmp_path)
    assert done.returncode == 0, done.stderr
    where, version, models, agents = done.stdout.split("\n")[:4]
    assert Path(where).is_relative_to(venv) and Path(models).is_relative_to(venv), done.stdout
    assert version == stressbot_gym.__version__ and agents == "None"


def test_stressbot_evaluate_plays_the_shipped_model_outside_the_repository(
    venv: Path, tmp_path: Path
) -> None:
    out = tmp_path / "out"
    cmd = [
        str(venv / "bin" / "stressbot-evaluate"),
        "--env",
        "StressBot-TwoRobots-v0",
        "--policies",
        "default-model",
        "random",
        "--episodes",
        "2",
        "--out",
        str(out),
        "--no-plots",
        "--no-progress",
    ]
    done = _run(cmd, tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    summary = json.loads((out / "summary.json").read_text())
    specs = dict((label, spec) for spec, label in json.loads((out / "config.json").read_text())["policies"])
    model = Path(specs["maskable_ppo_StressBot-TwoRobots-EgoSafe-v0"])
    assert model.is_relative_to(venv) and model.parent.name == "models", specs  # the wheel's package data
    assert summary and "random" in done.stdout


def test_stressbot_evaluate_errors_are_one_line_under_its_own_name(venv: Path, tmp_path: Path) -> None:
    done = _run([str(venv / "bin" / "stressbot-evaluate"), "--env", "StressBot-Nope-v0"], tmp_path)
    assert done.returncode == 2 and done.stderr.startswith("stressbot-evaluate: error:"), done.stderr


def test_stressbot_train_finds_its_hyperparameters_in_the_wheel(venv: Path, tmp_path: Path) -> None:
    done = _run(
        [str(venv / "bin" / "stressbot-train"), "--dry-run", "--n-envs", "4", "--out", str(tmp_path / "run")],
        tmp_path,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    # The settings are ppo.yml's entry for the rung: only the wheel's package data holds that file here.
    assert "hyperparameters: ppo.yml:StressBot-TwoRobots-Discrete-v0" in done.stdout, done.stdout
    assert not (tmp_path / "run").exists()


def test_python_dash_m_names_the_console_scripts(venv: Path, tmp_path: Path) -> None:
    done = _run([str(venv / "bin" / "python"), "-m", "stressbot_gym"], tmp_path)
    assert done.returncode == 0 and "stressbot-evaluate" in done.stdout and "stressbot-train" in done.stdout
