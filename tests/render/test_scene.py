"""The shared scene-drawing helper (used by the renderer and the figures)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from matplotlib.figure import Figure

from stressbot_gym.render.scene import draw_scene, draw_trails, pattern_colors
from stressbot_gym.scenarios import OBSTACLES_A, ScenarioConfig, build_scenario


def test_draw_scene_draws_every_part() -> None:
    sc = build_scenario(ScenarioConfig.from_kwargs(**OBSTACLES_A, polygons=[[(3, 3), (5, 3), (4, 5)]]))
    rng = np.random.default_rng(0)
    P, H, G = rng.uniform(1, 19, (5, 2)), rng.uniform(0, 6, 5), rng.uniform(1, 19, (5, 2))
    ax = Figure().add_subplot()
    draw_scene(ax, sc, P, H, G, trail=np.stack([P, P + 0.5, P + 1.0]))
    # arena outline + 2 circles + 1 polygon + 5 footprints
    assert len(ax.patches) == 1 + 2 + 1 + 5
    # 5 trails, 5 goal crosses, 5 heading ticks
    assert len(ax.lines) == 15
    assert ax.get_xlim() == (-0.6, 20.6)


def test_draw_trails_returns_the_colours_it_used() -> None:
    ax = Figure().add_subplot()
    trails = np.cumsum(np.ones((4, 3, 2)), axis=0)
    colors = draw_trails(ax, trails, starts=True, goals=trails[-1], labels=True)
    assert len(colors) == 3 and len(set(colors)) == 3
    assert [ln.get_label() for ln in ax.lines[::3]] == ["R1", "R2", "R3"]
    fixed = pattern_colors(np.array([[0, 1, 1], [1, 0, 1]]))
    assert fixed.shape == (3, 3)
