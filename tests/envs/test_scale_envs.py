"""The large-swarm ids (family "scale"): a small case end to end (reset, step, render, evaluate.py)."""

from __future__ import annotations

import csv
import json

import gymnasium as gym
import numpy as np

import evaluate
import stressbot_gym  # noqa: F401  (registers the ids)


def test_random30_steps_and_renders_without_labels():
    env = gym.make("StressBot-Random30-v0", render_mode="rgb_array")
    _, info = env.reset(seed=3)
    sc = env.unwrapped.scenario
    assert info["positions"].shape == (30, 2) and sc.n_groups == 5
    assert np.all(info["positions"] >= 0) and np.all(info["positions"] <= sc.arena_size[0])
    env.action_space.seed(3)
    first = env.render()
    for _ in range(20):
        trunc = env.step(env.action_space.sample())[3]
        assert not trunc
    frame = env.render()
    assert frame.shape == first.shape and frame.dtype == np.uint8
    assert (frame != first).any()  # robots moved, trails appeared
    env.close()


def test_random254_renders_with_matplotlib_thin_trails_and_no_labels():
    from matplotlib.figure import Figure

    from stressbot_gym.render.scene import draw_scene

    env = gym.make("StressBot-Random254-v0")
    _, info = env.reset(seed=0)
    sc = env.unwrapped.scenario
    trail = np.stack([info["positions"], info["positions"] + 0.5])
    ax = Figure().add_subplot()
    draw_scene(ax, sc, info["positions"], info["headings"], info["goals"], trail)
    assert not ax.texts  # no "R1".."R254" labels
    assert len(ax.lines) >= 254 and max(line.get_linewidth() for line in ax.lines[:254]) < 0.8


def test_evaluate_runs_on_a_scale_id(tmp_path, capsys):
    out = tmp_path / "run"
    rc = evaluate.main(
        [
            *("--env", "StressBot-Random30-v0", "--episodes", "1", "--policies", "random"),
            *("--max-steps", "30", "--out", str(out), "--no-progress", "--no-plots"),
        ]
    )
    assert rc == 0, capsys.readouterr().err
    with open(out / "episodes.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 1 and rows[0]["steps"] == "30" and rows[0]["end"] == "step_limit"
    assert json.loads((out / "config.json").read_text())["env_id"] == "StressBot-Random30-v0"
