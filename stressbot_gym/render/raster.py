"""Fast ``rgb_array`` frames of a swarm by direct numpy rasterisation (no plotting library per frame).

The env uses :class:`RasterRenderer` for ``render_mode="rgb_array"`` (videos, ``RecordVideo``,
rl-zoo3's ``record_video``); :mod:`stressbot_gym.render.figure` (matplotlib) stays for ``"human"`` and
for figures with axes and labels.  A frame shows what the matplotlib one shows, without text: the
arena (white, dark border) inside a grey margin, circular and polygonal obstacles, each robot's
trail, its goal (an ``x``), its footprint (a disc) and a black heading tick, all coloured by group
pattern (:func:`stressbot_gym.render.figure.pattern_colors`, so both renderers agree on colours).

Everything static (arena, obstacles) is drawn once into a background; a frame copies it and blends
in trails, goals and robots with vectorised scatter writes, so the cost grows with the pixels the
robots cover, not with a figure's artists.  Frames are a pure function of the state: the same
state gives the same bytes.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable

import numpy as np

from stressbot_gym.render.figure import pattern_colors
from stressbot_gym.scenarios import Scenario
from stressbot_gym.types import FloatArray

DEFAULT_SIZE_PX = 600
"""Side of the square frame [px]."""

MARGIN = (240, 240, 240)
ARENA = (255, 255, 255)
BORDER = (51, 51, 51)
OBSTACLE_FILL = (140, 140, 140)
OBSTACLE_EDGE = (77, 77, 77)
TICK = (0, 0, 0)
DISC_ALPHA = 0.5  # footprint fill opacity, as in the matplotlib renderer
TRAIL_ALPHA = 0.6


class RasterRenderer:
    """Draws ``(size_px, size_px, 3)`` uint8 frames of one scenario; see the module docstring."""

    def __init__(self, scenario: Scenario, size_px: int = DEFAULT_SIZE_PX) -> None:
        if type(size_px) is not int or size_px < 16:
            raise ValueError(f"size_px must be an integer >= 16, got {size_px!r}")
        self.scenario = scenario
        self.size = size_px
        w, h = scenario.arena_size
        pad = 2.0 * scenario.robot_radius  # the matplotlib renderer's margin
        self.scale = size_px / max(w + 2 * pad, h + 2 * pad)  # [px / length unit]
        # world (x, y) -> continuous pixel coordinates (col, row), y pointing up, arena centred
        self._ox = (size_px - w * self.scale) / 2.0
        self._oy = (size_px - h * self.scale) / 2.0
        self.colors = np.round(pattern_colors(scenario.groups) * 255.0)  # (n, 3) float
        # trails: the robot colour at TRAIL_ALPHA over the white arena, written without blending
        self._trail_colors = np.round(TRAIL_ALPHA * self.colors + (1 - TRAIL_ALPHA) * 255.0).astype(np.uint8)
        self._trail_cache: dict[tuple[int, int], tuple[np.ndarray, np.ndarray, FloatArray, FloatArray]] = {}
        self._radius_px = scenario.robot_radius * self.scale
        self._background = self._draw_background()
        k = math.ceil(self._radius_px + 1.0)
        self._disc_offsets = np.arange(-k, k + 1)
        hs = max(3, round(0.6 * self._radius_px))  # goal marker half size [px]
        t = np.arange(-hs, hs + 1)
        cross = np.concatenate([np.stack([t, t], 1), np.stack([t, -t], 1)])
        self._goal_offsets = np.concatenate([cross, cross + np.array([1, 0])])  # (col, row), 2 px thick
        self.tick_length = 1.6 * scenario.robot_radius  # [length units], as in the matplotlib renderer

    # ------------------------------------------------------------------ coordinates
    def to_pixel(self, xy: FloatArray) -> FloatArray:
        """Continuous ``(col, row)`` pixel coordinates of world points ``(..., 2)`` (row 0 at the top)."""
        xy = np.asarray(xy, dtype=np.float64)
        col = xy[..., 0] * self.scale + self._ox
        row = self.size - (xy[..., 1] * self.scale + self._oy)
        return np.stack([col, row], axis=-1)

    # ------------------------------------------------------------------ background (once)
    def _draw_background(self) -> np.ndarray:
        sc, s = self.scenario, self.size
        img = np.empty((s, s, 3), dtype=np.float64)
        img[:] = MARGIN
        centres = np.arange(s) + 0.5
        cols, rows = np.meshgrid(centres, centres)  # pixel centres, (s, s) each
        # back to world coordinates, to test containment in world units
        x = (cols - self._ox) / self.scale
        y = (s - rows - self._oy) / self.scale
        w, h = sc.arena_size
        img[(x >= 0) & (x <= w) & (y >= 0) & (y <= h)] = ARENA
        px = 1.0 / self.scale  # one pixel [length units]
        for ox, oy, r in sc.obstacles:
            d = np.hypot(x - ox, y - oy)
            _blend(img, np.clip((r - d) / px + 0.5, 0.0, 1.0), OBSTACLE_FILL)
            _blend(img, np.clip(1.0 - np.abs(d - r) / px, 0.0, 1.0), OBSTACLE_EDGE)
        for poly in sc.polygons:
            pts = np.asarray(poly, dtype=np.float64)
            img[_inside_polygon(x, y, pts)] = OBSTACLE_FILL
            self._stroke(img, pts, closed=True, color=OBSTACLE_EDGE)
        corners = np.array([(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)])
        self._stroke(img, corners, closed=True, color=BORDER, width=2)
        return np.round(img).astype(np.uint8)

    def _stroke(
        self, img: np.ndarray, pts: FloatArray, closed: bool, color: tuple[int, int, int], width: int = 1
    ) -> None:
        ends = np.concatenate([pts, pts[:1]]) if closed else pts
        p = self.to_pixel(ends)
        cols, rows = _segment_samples(p[:-1], p[1:])[:2]
        for dc in range(width):
            _put(img, cols + dc, rows, np.asarray(color, dtype=np.float64), 1.0)

    # ------------------------------------------------------------------ per frame
    def draw(
        self,
        positions: FloatArray,
        headings: FloatArray,
        goals: FloatArray,
        trail: Iterable[FloatArray],
        step: int = 0,
        travel: float = 0.0,
    ) -> np.ndarray:
        """One frame; ``step`` and ``travel`` are accepted for the matplotlib renderer's signature."""
        del step, travel  # no text in raster frames
        img = self._background.copy()
        tr = list(trail)
        if len(tr) > 1:
            self._draw_trails(img, tr)
        self._draw_goals(img, np.asarray(goals, dtype=np.float64))
        self._draw_robots(img, np.asarray(positions, dtype=np.float64), np.asarray(headings, np.float64))
        return img

    def close(self) -> None:
        """Nothing to release (no window, no figure)."""

    def _draw_trails(self, img: np.ndarray, trail: list[FloatArray]) -> None:
        # A trail is a window over the episode's position arrays; each step adds one segment per
        # robot, so the pixels of a segment are computed once and reused while it is in the window.
        # Positions are read-only arrays replaced (never written) each step, so (id, id) keys are
        # exact while the cache holds the arrays; a writeable array is never cached.
        cache: dict[tuple[int, int], tuple[np.ndarray, np.ndarray, FloatArray, FloatArray]] = {}
        idx, rgb = [], []
        for a, b in itertools.pairwise(trail):
            key = (id(a), id(b))
            hit = self._trail_cache.get(key)
            if hit is None or hit[2] is not a or hit[3] is not b:
                hit = (*self._segment_pixels(a, b), a, b)
            if not (a.flags.writeable or b.flags.writeable):
                cache[key] = hit
            idx.append(hit[0])
            rgb.append(hit[1])
        self._trail_cache = cache
        img.reshape(-1, 3)[np.concatenate(idx)] = np.concatenate(rgb)

    def _segment_pixels(self, a: FloatArray, b: FloatArray) -> tuple[np.ndarray, np.ndarray]:
        """Flat pixel indices and colours of the trail segments ``a[j] -> b[j]`` of every robot j."""
        pa, pb = self.to_pixel(a), self.to_pixel(b)
        moved = np.flatnonzero(np.any(pa != pb, axis=1))  # robots turning in place leave no segment
        cols, rows, seg = _segment_samples(pa[moved], pb[moved])
        inside = (cols >= 0) & (cols < self.size) & (rows >= 0) & (rows < self.size)
        flat = rows[inside] * self.size + cols[inside]
        return flat, self._trail_colors[moved[seg[inside]]]

    def _draw_goals(self, img: np.ndarray, goals: FloatArray) -> None:
        g = np.floor(self.to_pixel(goals)).astype(np.int64)  # (n, 2)
        off = self._goal_offsets
        cols = (g[:, None, 0] + off[None, :, 0]).ravel()
        rows = (g[:, None, 1] + off[None, :, 1]).ravel()
        _put(img, cols, rows, np.repeat(self.colors, len(off), axis=0), 1.0)

    def _draw_robots(self, img: np.ndarray, positions: FloatArray, headings: FloatArray) -> None:
        c = self.to_pixel(positions)  # (n, 2)
        base = np.floor(c).astype(np.int64)
        off = self._disc_offsets
        cols = base[:, 0, None] + off  # (n, B)
        rows = base[:, 1, None] + off
        dx = (cols + 0.5 - c[:, 0, None])[:, None, :]
        dy = (rows + 0.5 - c[:, 1, None])[:, :, None]
        d = np.sqrt(dx * dx + dy * dy)  # (n, B, B): rows x cols
        r = self._radius_px
        fill = np.clip(r - d + 0.5, 0.0, 1.0) * DISC_ALPHA
        edge = np.clip(1.0 - np.abs(d - r), 0.0, 1.0)
        # fill then edge in one blend: out = img (1 - a) + colour a with the combined coverage
        alpha = 1.0 - (1.0 - fill) * (1.0 - edge)
        shape = d.shape
        cc = np.broadcast_to(cols[:, None, :], shape).ravel()
        rr = np.broadcast_to(rows[:, :, None], shape).ravel()
        col = np.repeat(self.colors, shape[1] * shape[2], axis=0)
        a = alpha.ravel()
        keep = a > 0.0
        _put(img, cc[keep], rr[keep], col[keep], a[keep, None])
        # heading ticks from the pivot out to 1.6 R, like the matplotlib renderer
        tip = positions + self.tick_length * np.stack([np.cos(headings), np.sin(headings)], axis=1)
        tcols, trows, _ = _segment_samples(c, self.to_pixel(tip))
        width = 2 if r >= 6.0 else 1
        for dc in range(width):
            _put(img, tcols + dc, trows, np.asarray(TICK, dtype=np.float64), 1.0)


def _blend(img: np.ndarray, alpha: np.ndarray, color: tuple[int, int, int]) -> None:
    """In place over the whole (float) image: ``img = img (1 - alpha) + color alpha``."""
    a = alpha[..., None]
    img *= 1.0 - a
    img += a * np.asarray(color, dtype=np.float64)


def _put(
    img: np.ndarray, cols: np.ndarray, rows: np.ndarray, color: np.ndarray, alpha: float | np.ndarray
) -> None:
    """Blend ``color`` (one RGB or one per point) into uint8 ``img`` at integer points inside the frame.

    Where several points hit one pixel, the last one wins (no accumulation), as painting would.
    """
    h, w = img.shape[:2]
    inside = (cols >= 0) & (cols < w) & (rows >= 0) & (rows < h)
    if not inside.all():
        cols, rows = cols[inside], rows[inside]
        if np.ndim(color) == 2:
            color = color[inside]
        if np.ndim(alpha) == 2:
            alpha = alpha[inside]
    flat, idx = img.reshape(-1, 3), rows * w + cols
    if isinstance(alpha, float) and alpha == 1.0:
        flat[idx] = np.round(color)
        return
    old = flat[idx].astype(np.float64)
    flat[idx] = np.round(old + (color - old) * alpha)


def _segment_samples(a: FloatArray, b: FloatArray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integer pixels ``(cols, rows, segment index)`` along segments ``a[i] -> b[i]`` (pixel coords).

    About one sample per pixel of length, so a line is connected whatever its direction.
    """
    delta = b - a
    counts = np.ceil(np.abs(delta).max(axis=1)).astype(np.int64) + 1
    seg = np.repeat(np.arange(len(a)), counts)
    start = np.cumsum(counts) - counts
    k = np.arange(int(counts.sum())) - np.repeat(start, counts)
    t = k / np.repeat(np.maximum(counts - 1, 1), counts)
    pts = a[seg] + delta[seg] * t[:, None]
    p = np.floor(pts).astype(np.int64)
    return p[:, 0], p[:, 1], seg


def _inside_polygon(x: np.ndarray, y: np.ndarray, poly: FloatArray) -> np.ndarray:
    """Even-odd point-in-polygon test of points ``(x, y)`` against the vertices ``poly`` (k, 2)."""
    inside = np.zeros(x.shape, dtype=bool)
    x0, y0 = poly[-1]
    for x1, y1 in poly:
        if y0 != y1:
            crosses = (y1 > y) != (y0 > y)
            xc = x1 + (y - y1) * (x0 - x1) / (y0 - y1)
            inside ^= crosses & (x < xc)
        x0, y0 = x1, y1
    return inside
