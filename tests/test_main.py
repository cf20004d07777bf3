"""``python -m stressbot_gym`` and the package's one version."""

from __future__ import annotations

import importlib.metadata
import subprocess
import sys

import stressbot_gym
from stressbot_gym import __main__ as cli
from stressbot_gym.registration import adapter_ids, mixture_ids, registered_ids, rl_option_ids


def test_ids_lists_every_registered_id(capsys):
    assert cli.main(["--ids"]) == 0
    listed = capsys.readouterr().out.split()
    assert listed == [*registered_ids(), *adapter_ids(), *rl_option_ids(), *mixture_ids()]


def test_the_overview_names_every_native_id_and_the_tools(capsys):
    assert cli.main([]) == 0
    out = capsys.readouterr().out
    assert all(eid in out for eid in registered_ids())
    assert "stressbot-evaluate" in out and "stressbot-train" in out and stressbot_gym.__version__ in out


def test_python_dash_m_runs_it():
    done = subprocess.run(
        [sys.executable, "-m", "stressbot_gym", "--version"], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0 and done.stdout.strip() == f"stressbot-gym {stressbot_gym.__version__}"


def test_the_installed_version_is_the_package_version():
    assert importlib.metadata.version("stressbot-gym") == stressbot_gym.__version__
