"""Rendering of a swarm with matplotlib (imported lazily; headless-safe): figures and frames.

The scene is drawn by :mod:`stressbot_gym.render.scene`, shared with the benchmark and evaluation figures.

``rgb_array`` draws on an off-screen Agg canvas and returns an ``(H, W, 3)``
uint8 array, so it works without a display and with
``gymnasium.wrappers.RecordVideo``.  ``human`` opens a matplotlib window when an
interactive backend is available and otherwise warns once and draws off-screen.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from stressbot_gym.render.scene import draw_scene, pattern_colors, require_matplotlib
from stressbot_gym.scenarios import Scenario
from stressbot_gym.types import FloatArray


class Renderer:
    """Draws arena, obstacles, robots (disc + heading tick, coloured by group pattern), goals and trails.

    The scene itself is :func:`stressbot_gym.render.scene.draw_scene`; this class owns the figure and the
    frames.
    """

    def __init__(self, scenario: Scenario, mode: str, size_px: int = 512) -> None:
        matplotlib = require_matplotlib()
        self.scenario = scenario
        self.mode = mode
        self.colors = pattern_colors(scenario.groups)
        from matplotlib.figure import Figure

        dpi = 100
        self._human = None
        if mode == "human":
            import matplotlib.pyplot as plt

            if matplotlib.get_backend().lower() in ("agg", "pdf", "svg", "ps", "cairo", "template"):
                import warnings

                warnings.warn(
                    "render_mode='human' needs an interactive matplotlib backend and a display; "
                    "drawing off-screen instead",
                    stacklevel=3,
                )
                self.fig = Figure(figsize=(size_px / dpi, size_px / dpi), dpi=dpi)
            else:
                plt.ion()
                self.fig = plt.figure(figsize=(size_px / dpi, size_px / dpi), dpi=dpi)
                self._human = plt
        else:
            self.fig = Figure(figsize=(size_px / dpi, size_px / dpi), dpi=dpi)
        if self._human is None:
            from matplotlib.backends.backend_agg import FigureCanvasAgg

            FigureCanvasAgg(self.fig)
        self.ax = self.fig.add_axes((0.09, 0.07, 0.87, 0.86))

    def draw(
        self,
        positions: FloatArray,
        headings: FloatArray,
        goals: FloatArray,
        trail: Iterable[FloatArray],
        step: int,
        travel: float,
    ) -> np.ndarray | None:
        ax = self.ax
        ax.clear()
        tr = np.asarray(list(trail))
        draw_scene(ax, self.scenario, positions, headings, goals, tr, self.colors)
        ax.tick_params(labelsize=7)
        ax.set_title(f"step {step}   travel {travel:.2f}", fontsize=9)
        if self._human is not None:
            self.fig.canvas.draw_idle()
            self._human.pause(0.001)
            return None
        self.fig.canvas.draw()
        if self.mode == "human":
            return None
        buf = np.asarray(self.fig.canvas.buffer_rgba())
        return np.ascontiguousarray(buf[:, :, :3])

    def close(self) -> None:
        if self._human is not None:
            self._human.close(self.fig)
