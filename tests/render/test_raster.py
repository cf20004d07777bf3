"""The numpy rasteriser behind ``render_mode="rgb_array"``: shape, what is drawn where, determinism."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from stressbot_gym.envs import StressBotEnv
from stressbot_gym.render import raster
from stressbot_gym.render.raster import RasterRenderer

ROOT = Path(__file__).resolve().parents[2]


def _env(**kw) -> StressBotEnv:
    base = dict(
        n_robots=2,
        n_groups=2,
        arena_size=(10.0, 10.0),
        robot_radius=0.5,
        starts=[(2.0, 2.0), (7.0, 7.0)],
        goals=[(8.0, 2.0), (2.0, 8.0)],
        headings=0.0,
        obstacles=[(5.0, 5.0, 1.0)],
        polygons=[[(1.0, 6.0), (3.0, 6.0), (3.0, 7.0), (1.0, 7.0)]],
        render_mode="rgb_array",
    )
    return StressBotEnv(**{**base, **kw})


def _pixel(frame: np.ndarray, r: RasterRenderer, xy) -> np.ndarray:
    col, row = np.floor(r.to_pixel(np.asarray(xy, dtype=np.float64))).astype(int)
    return frame[row, col].astype(int)


def test_env_selects_the_rasteriser_and_frame_is_600_square_uint8():
    env = _env()
    env.reset(seed=0)
    frame = env.render()
    assert isinstance(env._renderer, RasterRenderer)
    assert frame.shape == (600, 600, 3) and frame.dtype == np.uint8 and frame.flags.c_contiguous
    env.close()


def test_registered_id_renders_through_gym_make():
    env = gym.make("StressBot-ObstaclesB-v0", render_mode="rgb_array")
    env.reset(seed=3)
    env.step(env.action_space.sample())
    assert env.render().shape == (600, 600, 3)


def test_static_scene_pixels():
    env = _env()
    env.reset(seed=0)
    frame, r = env.render(), env._renderer
    assert tuple(frame[0, 0]) == raster.MARGIN  # outside the arena
    assert tuple(_pixel(frame, r, (5.0, 1.0))) == raster.ARENA  # empty arena
    assert tuple(_pixel(frame, r, (5.0, 5.0))) == raster.OBSTACLE_FILL  # circle centre
    assert tuple(_pixel(frame, r, (2.0, 6.5))) == raster.OBSTACLE_FILL  # inside the polygon
    assert tuple(_pixel(frame, r, (4.0, 6.5))) == raster.ARENA  # right of the polygon
    assert tuple(_pixel(frame, r, (0.0, 5.0))) == raster.BORDER  # left wall


def test_robots_goals_and_ticks_where_expected():
    env = _env()
    env.reset(seed=0)
    frame, r = env.render(), env._renderer
    R = env.scenario.robot_radius
    white = np.array(raster.ARENA)
    for j, (start, goal) in enumerate(zip(env.positions, env.goals, strict=True)):
        c = r.colors[j]
        # the goal marker's centre has the robot's colour
        np.testing.assert_array_equal(_pixel(frame, r, goal), c)
        # inside the footprint, off the tick (heading 0 points along +x): half-transparent fill
        fill = _pixel(frame, r, start + np.array([0.0, 0.5 * R]))
        np.testing.assert_allclose(fill, white + (c - white) * raster.DISC_ALPHA, atol=1)
        # the heading tick runs from the pivot to 1.6 R along +x
        assert tuple(_pixel(frame, r, start + np.array([1.3 * R, 0.0]))) == raster.TICK
        assert tuple(_pixel(frame, r, start + np.array([-1.3 * R, 0.0]))) == raster.ARENA
    assert not np.array_equal(r.colors[0], r.colors[1])  # different patterns, different colours


def test_heading_tick_follows_the_heading():
    env = _env(headings=[np.pi / 2, np.pi])
    env.reset(seed=0)
    frame, r = env.render(), env._renderer
    R = env.scenario.robot_radius
    assert tuple(_pixel(frame, r, env.positions[0] + (0.0, 1.3 * R))) == raster.TICK
    assert tuple(_pixel(frame, r, env.positions[1] + (-1.3 * R, 0.0))) == raster.TICK


def test_trail_is_drawn_behind_a_driving_robot():
    env = _env()
    env.reset(seed=0)
    # G2 = robot 1 (pattern 01) drives 3 along +x from (2, 2); robot 2 turns in place
    env.step((1, 3.0))
    frame, r = env.render(), env._renderer
    np.testing.assert_allclose(env.positions[0], (5.0, 2.0))
    tint = np.round(raster.TRAIL_ALPHA * r.colors[0] + (1 - raster.TRAIL_ALPHA) * 255.0)
    np.testing.assert_array_equal(_pixel(frame, r, (3.5, 2.0)), tint)
    # the robot now sits at (5, 2): its footprint, not the start, is drawn there
    assert tuple(_pixel(frame, r, (2.0, 2.0 + 0.5 * 0.5))) != tuple(_pixel(frame, r, (5.0, 2.0 + 0.5 * 0.5)))


def test_frames_are_deterministic_and_the_trail_cache_is_exact():
    def frames(seed: int) -> list[np.ndarray]:
        env = gym.make("StressBot-Random5Easy-v0", render_mode="rgb_array")
        env.reset(seed=seed)
        env.action_space.seed(seed)
        out = [env.render()]
        for _ in range(30):
            if env.step(env.action_space.sample())[2]:
                env.reset()
            out.append(env.render())
        return out, env.unwrapped

    a, env = frames(7)
    b, _ = frames(7)
    for fa, fb in zip(a, b, strict=True):
        np.testing.assert_array_equal(fa, fb)
    assert any(not np.array_equal(a[0], f) for f in a[1:])
    # a fresh renderer (empty trail cache) draws the same bytes as the one that followed the episode
    fresh = RasterRenderer(env.scenario).draw(env.positions, env.headings, env.goals, env._trail)
    np.testing.assert_array_equal(fresh, a[-1])
    np.testing.assert_array_equal(env.render(), a[-1])  # drawing twice changes nothing


def test_robots_outside_the_frame_do_not_fail():
    env = _env(collision="pass", starts=[(2.0, 2.0), (9.0, 5.0)], goals=[(8.0, 2.0), (2.0, 8.0)])
    env.reset(seed=0)
    for _ in range(4):
        env.step((0, 3.0))  # G1 = robot 2 drives out through the right wall
    assert env.positions[1, 0] > 15.0
    assert env.render().shape == (600, 600, 3)


def test_size_is_checked():
    env = _env()
    with pytest.raises(ValueError, match="size_px"):
        RasterRenderer(env.scenario, size_px=4)


def test_render_benchmark_quick_runs():
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = subprocess.run(
        [sys.executable, "-m", "benchmarks.render", "--quick", "--sizes", "6"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=env,
        check=True,
    ).stdout
    assert "raster ms" in out and "matplotlib ms" in out and out.strip().splitlines()[-1].split()[0] == "6"
