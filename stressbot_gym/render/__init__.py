"""Pictures of a swarm: the matplotlib figure renderer, the numpy raster renderer and the scene drawing.

* :mod:`stressbot_gym.render.figure`: :class:`Renderer`, matplotlib figures and ``"human"`` windows.
* :mod:`stressbot_gym.render.raster`: :class:`RasterRenderer`, fast ``rgb_array`` frames (videos).
* :mod:`stressbot_gym.render.scene`: the arena, obstacles, robots, goals and trails drawn onto an
  ``Axes``, shared by the renderer and every figure of the benchmarks and the evaluation.

Nothing here imports gymnasium; matplotlib is imported only when a figure is drawn.
"""

from stressbot_gym.render.figure import Renderer
from stressbot_gym.render.raster import RasterRenderer
from stressbot_gym.render.scene import draw_scene, pattern_colors

__all__ = ["RasterRenderer", "Renderer", "draw_scene", "pattern_colors"]
