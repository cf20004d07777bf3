"""rl-zoo3 end to end with a tiny budget: train, enjoy, record_video (as docs/integrations.md runs them)."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ENV = "StressBot-OneRobot-Discrete-v0"
TINY = ["--hyperparams", "n_envs:1", "n_steps:64", "batch_size:32", "n_epochs:1"]


def test_rl_zoo3_cli_imports():
    # rl_zoo3.enjoy imports requests and rl_zoo3.cli seaborn without declaring them; the dev and
    # rl_zoo3 extras bring both
    importlib.import_module("requests")
    importlib.import_module("seaborn")
    importlib.import_module("rl_zoo3.cli")
    importlib.import_module("rl_zoo3.enjoy")


def test_train_enjoy_record_video(run_script, tmp_path):
    run_script(
        ["-m", "rl_zoo3.train", "--algo", "ppo", "--env", ENV, "--gym-packages", "stressbot_gym",
         "-conf", str(ROOT / "stressbot_gym" / "hyperparams" / "ppo.yml"), "-n", "128", *TINY,
         "--eval-freq", "-1", "--seed", "0", "-f", "logs"]
    )  # fmt: skip
    run_dir = tmp_path / "logs" / "ppo" / f"{ENV}_1"
    assert (run_dir / f"{ENV}.zip").is_file()
    out = run_script(
        ["-m", "rl_zoo3.enjoy", "--algo", "ppo", "--env", ENV, "--gym-packages", "stressbot_gym",
         "-f", "logs", "--exp-id", "1", "-n", "60", "--no-render", "--deterministic"]
    )  # fmt: skip
    assert "Mean episode length" in out
    run_script(
        ["-m", "stressbot_gym.integrations.rl_zoo3", "record_video", "--algo", "ppo", "--env", ENV,
         "-f", "logs", "--exp-id", "1", "-n", "30", "-o", "videos", "--deterministic"]
    )  # fmt: skip
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 0


def test_launcher_rejects_an_unknown_script(run_script):
    err = run_script(["-m", "stressbot_gym.integrations.rl_zoo3", "trian"], fails=True)
    assert "usage: python -m stressbot_gym.integrations.rl_zoo3" in err and "'trian'" in err


@pytest.mark.parametrize("module", ["no_such_module_for_stressbot"])
def test_missing_library_names_the_extra(module):
    from stressbot_gym.integrations.common import require

    with pytest.raises(ImportError, match=r'pip install -e "\.\[rllib\]"'):
        require(module, "rllib")
