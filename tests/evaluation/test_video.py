"""evaluate.py --video N: every policy side by side, one frame per step, GIF and MP4, on a resumed run."""

from __future__ import annotations

import importlib.util

import gymnasium as gym
import numpy as np
import pytest
from PIL import Image

import evaluate
from stressbot_gym.agents.registry import REGISTRY
from stressbot_gym.evaluation import video

ENV = "StressBot-OneRobot-v0"
ARGS = ["--env", ENV, "--episodes", "2", "--policies", "nc", "random", "--no-plots", "--no-progress"]


def test_frames_tile_the_policies_and_follow_the_episode():
    config = {"env_id": ENV, "env_kwargs": {}, "seed": 5, "max_steps": None}
    tracks = video.replay(config, [("nc", "nc"), ("random", "random")], 1, REGISTRY)
    env = gym.make(ENV)
    _, info = env.reset(seed=6)  # episode 1 of seed 5
    np.testing.assert_array_equal(tracks[0].positions[0], info["positions"])
    frames = list(video.frames(tracks, "heading"))
    assert len(frames) == max(len(t) for t in tracks)  # one per step of the longest episode, + the start
    assert frames[0].shape == (video.BAR_PX * 2 + video.PANEL_PX, 2 * video.PANEL_PX, 3)
    assert frames[0].shape[0] % 16 == 0 and frames[0].shape[1] % 16 == 0  # what H.264 wants
    assert not np.array_equal(frames[0], frames[1])  # the robots moved
    assert "reached the goals" in tracks[0].outcome


@pytest.mark.slow
def test_gif_on_a_resumed_run(tmp_path, capsys):
    out = tmp_path / "run"
    assert evaluate.main([*ARGS, "--out", str(out)]) == 0
    rows = (out / "episodes.jsonl").read_text()
    resume = ["--resume", str(out), "--video", "1", "--video-format", "gif", "--no-progress"]
    assert evaluate.main(resume) == 0
    assert (out / "episodes.jsonl").read_text() == rows  # nothing rerun, nothing added
    gif = Image.open(out / "video_episode1.gif")
    assert gif.n_frames > 2 and gif.size == (2 * video.PANEL_PX, 2 * video.BAR_PX + video.PANEL_PX)
    assert "video_episode1.gif" in capsys.readouterr().out


@pytest.mark.skipif(importlib.util.find_spec("imageio_ffmpeg") is None, reason="needs .[video]")
def test_mp4(tmp_path):
    import imageio.v2 as imageio

    out = tmp_path / "run"
    assert evaluate.main([*ARGS, "--out", str(out), "--video", "0"]) == 0
    reader = imageio.get_reader(out / "video_episode0.mp4")
    assert reader.count_frames() > 2 and reader.get_meta_data()["size"] == (2 * video.PANEL_PX, 384)


def test_bad_video_episode_refuses_before_writing(tmp_path, capsys):
    out = tmp_path / "run"
    assert evaluate.main([*ARGS, "--out", str(out), "--video", "2"]) == 2
    assert "--video must be an episode in 0..1" in capsys.readouterr().err and not out.exists()
