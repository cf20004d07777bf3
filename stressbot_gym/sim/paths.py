"""Shortest obstacle-avoiding paths to goal points, for path-aware observations.

A robot facing an obstacle between itself and its goal learns nothing from the straight-line bearing:
the way to the goal lies around the obstacle.  :class:`PathField` answers, for any pivot position and
goal, the length of the shortest path that keeps the footprint off every obstacle and the point the
path heads for first (its *waypoint*: the goal itself when the straight segment is clear).

Method
------
The arena is covered by a square grid of cell centres (``spacing`` [length units]); a cell is free
when its centre keeps a footprint off every obstacle (:meth:`CollisionWorld.obstacle_gaps` >= 0).
Per goal, one Dijkstra run over the 8-connected free cells gives every cell's predecessor toward the
goal; a Theta*-style rule then shortens the grid path, parent before child: a cell keeps its
parent's waypoint when it sees that waypoint in a straight line, else its parent becomes its waypoint.
The rule runs lazily, only on the cells that queries reach and their paths.  Distances are sums of
straight segments between waypoints, so they are *any-angle* path lengths (no 8-direction
metrication error) and bearings are true straight-line bearings.  A segment
*sees* its end when every sample along it (half a cell apart) lies in a free cell.

A query at a pivot ``p`` with goal ``g``: if ``p`` sees ``g``, the answer is ``|p - g|`` toward ``g``
(exactly the Euclidean features); otherwise the nearest free cell's waypoint (or the cell itself when
``p`` does not see that waypoint), with the waypoint's path length added.  Goals unreachable on the
grid fall back to the straight line.

Per-goal tables are cached (least recently used first out), so an env pays one Dijkstra run per goal
per episode and a batched env's ``N`` episodes share one field.

:meth:`PathField.grid_distances` answers on the same grid without the shortening: the Dijkstra
length along the 8-connected cells (the metric NC-CA's goal potential uses,
:class:`stressbot_gym.agents.ncca.NCCAPolicy`).  No gymnasium here.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Sequence

import numba as nb
import numpy as np

from stressbot_gym.sim.geometry import CollisionWorld
from stressbot_gym.types import Circle, FloatArray

__all__ = ["DEFAULT_CELLS", "PathField"]

DEFAULT_CELLS = 80
"""Grid cells along the arena's longer side when no ``spacing`` is given."""

_GOAL = -1  # waypoint index meaning "the goal itself"
_NONE = -2  # unreachable on the grid
_UNSET = -3  # not resolved yet (tables fill lazily)

_jit = nb.njit(cache=True, nogil=True, error_model="numpy")


@_jit
def _cell_of(x: float, y: float, sx: float, sy: float, nx: int, ny: int) -> int:
    i = min(max(math.floor(x / sx + 0.5), 0), nx - 1)
    j = min(max(math.floor(y / sy + 0.5), 0), ny - 1)
    return i * ny + j


@_jit
def _sees(
    ax: float, ay: float, bx: float, by: float, free: np.ndarray, sx: float, sy: float, nx: int, ny: int
) -> bool:
    length = math.hypot(bx - ax, by - ay)
    k = math.ceil(length / (0.5 * min(sx, sy))) + 1
    for s in range(k + 1):
        t = s / k
        if not free[_cell_of(ax + t * (bx - ax), ay + t * (by - ay), sx, sy, nx, ny)]:
            return False
    return True


@_jit
def _waypoint(
    s: int, w: int, gx: float, gy: float, cells: np.ndarray, dist: np.ndarray
) -> tuple[float, float, float]:
    """Waypoint ``w`` of goal table ``s``: its point and its path length to the goal."""
    if w == _GOAL:
        return gx, gy, 0.0
    return cells[w, 0], cells[w, 1], dist[s, w]


@_jit
def _resolve(
    s: int,
    c: int,
    pred: np.ndarray,
    way: np.ndarray,
    dist: np.ndarray,
    gx: float,
    gy: float,
    cells: np.ndarray,
    free: np.ndarray,
    sx: float,
    sy: float,
    nx: int,
    ny: int,
    stack: np.ndarray,
) -> None:
    """Fill ``way[s, c]`` and ``dist[s, c]`` and those of the cells on ``c``'s path that are unset.

    Lazily, parent before child (the Theta*-style rule of the module docstring): a waypoint depends
    only on the cell's grid path, so the order cells are resolved in never changes a result."""
    top = 0
    while way[s, c] == _UNSET:
        stack[top] = c
        top += 1
        p = pred[s, c]
        if p < 0:
            way[s, c] = _NONE
            dist[s, c] = np.inf
            top -= 1
            break
        c = p
    while top > 0:
        top -= 1
        c = stack[top]
        p = pred[s, c]
        cx, cy = cells[c, 0], cells[c, 1]
        if way[s, p] == _NONE:
            way[s, c] = _NONE
            dist[s, c] = np.inf
            continue
        w = way[s, p]
        wx, wy, dw = _waypoint(s, w, gx, gy, cells, dist)
        if _sees(cx, cy, wx, wy, free, sx, sy, nx, ny):
            way[s, c] = w
            dist[s, c] = math.hypot(wx - cx, wy - cy) + dw
        else:
            way[s, c] = p
            dist[s, c] = math.hypot(cells[p, 0] - cx, cells[p, 1] - cy) + dist[s, p]


@_jit
def _query(
    P: np.ndarray,
    slots: np.ndarray,
    goals: np.ndarray,
    pred: np.ndarray,
    dist: np.ndarray,
    way: np.ndarray,
    cells: np.ndarray,
    free: np.ndarray,
    free_idx: np.ndarray,
    sx: float,
    sy: float,
    nx: int,
    ny: int,
    out_d: np.ndarray,
    out_t: np.ndarray,
) -> None:
    stack = np.empty(cells.shape[0], dtype=np.int64)
    for k in range(P.shape[0]):
        px, py = P[k, 0], P[k, 1]
        s = slots[k]
        gx, gy = goals[s, 0], goals[s, 1]
        c = _cell_of(px, py, sx, sy, nx, ny)
        ox, oy = px, py
        if not free[c]:
            # A pivot touching an obstacle sits in a blocked cell: look from the nearest free one.
            best = np.inf
            for f in free_idx:
                d = math.hypot(cells[f, 0] - px, cells[f, 1] - py)
                if d < best:
                    best, c = d, f
            ox, oy = cells[c, 0], cells[c, 1]
        # a clear line needs no table: the common case resolves nothing
        clear = _sees(ox, oy, gx, gy, free, sx, sy, nx, ny)
        if not clear:
            _resolve(s, c, pred, way, dist, gx, gy, cells, free, sx, sy, nx, ny, stack)
        if clear or way[s, c] == _NONE:
            out_d[k] = math.hypot(gx - px, gy - py)
            out_t[k, 0], out_t[k, 1] = gx, gy
            continue
        w = way[s, c]
        wx, wy, dw = _waypoint(s, w, gx, gy, cells, dist)
        if _sees(ox, oy, wx, wy, free, sx, sy, nx, ny):
            out_d[k] = math.hypot(wx - px, wy - py) + dw
            out_t[k, 0], out_t[k, 1] = wx, wy
        else:
            out_d[k] = math.hypot(cells[c, 0] - px, cells[c, 1] - py) + dist[s, c]
            out_t[k, 0], out_t[k, 1] = cells[c, 0], cells[c, 1]


class PathField:
    """Shortest obstacle-avoiding path lengths and waypoints to any goal point (see the module).

    Args:
        arena_size: ``(w, h)`` [length units].
        robot_radius: footprint radius ``R`` [length units]; a pivot path keeps ``R`` off obstacles.
        obstacles: circles ``(x, y, radius)`` [length units].
        polygons: convex polygons, vertex sequences [length units].
        spacing: grid spacing [length units] (default: the longer side / :data:`DEFAULT_CELLS`).
        capacity: goals whose tables are kept (least recently used evicted; grows to twice the goals
            of one query).
    """

    def __init__(
        self,
        arena_size: Sequence[float],
        robot_radius: float,
        obstacles: Sequence[Circle] = (),
        polygons: Sequence[Sequence[tuple[float, float]]] = (),
        spacing: float | None = None,
        capacity: int = 64,
    ) -> None:
        from scipy.sparse import coo_matrix

        w, h = (float(v) for v in arena_size)
        if spacing is None:
            spacing = max(w, h) / DEFAULT_CELLS
        spacing = float(spacing)
        if not (math.isfinite(spacing) and spacing > 0.0):
            raise ValueError(f"spacing must be a positive number of length units, got {spacing!r}")
        if int(capacity) != capacity or capacity < 1:
            raise ValueError(f"capacity must be a positive integer, got {capacity!r}")
        nx, ny = max(math.ceil(w / spacing), 1) + 1, max(math.ceil(h / spacing), 1) + 1
        self.shape = (nx, ny)
        self.step = (w / (nx - 1), h / (ny - 1))
        gx, gy = np.meshgrid(np.linspace(0.0, w, nx), np.linspace(0.0, h, ny), indexing="ij")
        self.cells = np.ascontiguousarray(np.stack((gx.ravel(), gy.ravel()), axis=1))
        world = CollisionWorld(arena_size, robot_radius, obstacles=obstacles, polygons=polygons)
        self.free = np.ones(len(self.cells), dtype=np.bool_)
        if world.n_obstacles:
            self.free = world.obstacle_gaps(self.cells).min(axis=1) >= 0.0
        self.free_idx = np.flatnonzero(self.free)
        if not len(self.free_idx):
            raise ValueError("PathField: no free grid cell (the obstacles cover the arena)")
        # The 8-connected graph of free cells: each cell to its +x, +y and two diagonal neighbours.
        grid = np.arange(nx * ny).reshape(nx, ny)
        heads, tails, lens = [], [], []
        for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
            a = grid[: nx - di, max(0, -dj) : ny - max(0, dj)]
            b = grid[di:, max(0, dj) : ny - max(0, -dj)] if dj >= 0 else grid[di:, : ny + dj]
            a, b = a.ravel(), b.ravel()
            keep = self.free[a] & self.free[b]
            heads.append(a[keep])
            tails.append(b[keep])
            lens.append(np.full(int(keep.sum()), math.hypot(di * self.step[0], dj * self.step[1])))
        n = nx * ny
        self._graph = coo_matrix(
            (np.concatenate(lens), (np.concatenate(heads), np.concatenate(tails))), shape=(n, n)
        ).tocsr()
        self.capacity = int(capacity)
        self._slots: OrderedDict[bytes, int] = OrderedDict()
        self._goals = np.zeros((0, 2))
        self._dist = np.zeros((0, n))
        self._way = np.zeros((0, n), dtype=np.int32)
        self._pred = np.zeros((0, n), dtype=np.int32)
        self._grid_tables: OrderedDict[bytes, FloatArray] = OrderedDict()

    @property
    def n_cached(self) -> int:
        """Goals whose tables are held now."""
        return len(self._slots)

    def _table(self, goal: FloatArray, slot: int) -> None:
        from scipy.sparse.csgraph import dijkstra

        sx, sy = self.step
        nx, ny = self.shape
        src = self._free_cell(goal, _cell_of(float(goal[0]), float(goal[1]), sx, sy, nx, ny))
        _, pred = dijkstra(self._graph, directed=False, indices=src, return_predecessors=True)
        self._pred[slot] = pred
        self._way[slot] = _UNSET
        self._way[slot, src] = _GOAL
        self._dist[slot, src] = math.hypot(
            float(goal[0]) - self.cells[src, 0], float(goal[1]) - self.cells[src, 1]
        )
        self._goals[slot] = goal

    def _free_cell(self, p: FloatArray, c: int) -> int:
        """Cell ``c`` if it is free, else the free cell nearest to ``p``."""
        if self.free[c]:
            return int(c)
        return int(self.free_idx[np.argmin(np.hypot(*(self.cells[self.free_idx] - p).T))])

    def _rounded_cell(self, p: FloatArray) -> int:
        """The free cell of :meth:`grid_distances`: the one ``p``'s coordinates round to (halves to
        even, Python's ``round``), or the free cell nearest to ``p``."""
        nx, ny = self.shape
        i = min(max(round(float(p[0]) / self.step[0]), 0), nx - 1)
        j = min(max(round(float(p[1]) / self.step[1]), 0), ny - 1)
        return self._free_cell(p, i * ny + j)

    def _grid_table(self, goal: FloatArray, keep: int) -> FloatArray:
        """Dijkstra lengths from ``goal``'s cell to every cell (the ``keep`` most recently used kept)."""
        from scipy.sparse.csgraph import dijkstra

        key = np.ascontiguousarray(goal, dtype=np.float64).tobytes()
        table = self._grid_tables.get(key)
        if table is not None:
            self._grid_tables.move_to_end(key)
            return table
        table = dijkstra(self._graph, directed=False, indices=self._rounded_cell(goal))
        self._grid_tables[key] = table
        while len(self._grid_tables) > keep:
            self._grid_tables.popitem(last=False)
        return table

    def grid_distances(self, positions: FloatArray, goals: FloatArray) -> FloatArray:
        """``(n,)`` grid path length [length units] from each pivot of ``positions (n, 2)`` to the goal of
        the same row of ``goals (n, 2)``, without :meth:`query`'s shortening.

        The length is the Dijkstra distance along the 8-connected free cells from the goal's cell to
        the pivot's, plus the straight step from that cell to the pivot.  A point's cell is the one its
        coordinates round to (halves to even), or the nearest free cell when that one is blocked.
        """
        P = np.asarray(positions, dtype=np.float64)
        G = np.asarray(goals, dtype=np.float64)
        if P.shape != G.shape or P.ndim != 2 or P.shape[1] != 2:
            raise ValueError(f"positions and goals must share a shape (n, 2), got {P.shape} and {G.shape}")
        keep = max(self.capacity, 2 * len(G))
        out = np.empty(P.shape[0])
        for k, p in enumerate(P):
            c = self._rounded_cell(p)
            out[k] = self._grid_table(G[k], keep)[c] + math.hypot(*(self.cells[c] - p))
        return out

    def _slots_for(self, goals: FloatArray) -> np.ndarray:
        flat = np.ascontiguousarray(goals.reshape(-1, 2), dtype=np.float64)
        keys = [row.tobytes() for row in flat]
        distinct = len(set(keys))
        if 2 * distinct > self.capacity:
            self.capacity = 2 * distinct
        out = np.empty(len(keys), dtype=np.int64)
        for k, key in enumerate(keys):
            slot = self._slots.get(key)
            if slot is not None:
                self._slots.move_to_end(key)
            else:
                if len(self._slots) < len(self._goals):
                    slot = len(self._slots)
                elif len(self._goals) < self.capacity:
                    slot = len(self._goals)
                    grow = max(1, min(self.capacity, 2 * len(self._goals)) - len(self._goals))
                    self._goals = np.concatenate((self._goals, np.zeros((grow, 2))))
                    self._dist = np.concatenate((self._dist, np.zeros((grow, self._dist.shape[1]))))
                    self._way = np.concatenate((self._way, np.zeros((grow, self._way.shape[1]), np.int32)))
                    self._pred = np.concatenate((self._pred, np.zeros((grow, self._pred.shape[1]), np.int32)))
                else:
                    _, slot = self._slots.popitem(last=False)
                self._table(flat[k], slot)
                self._slots[key] = slot
            out[k] = slot
        return out

    def query(self, positions: FloatArray, goals: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Path length ``(...,)`` [length units] and waypoint ``(..., 2)`` from each pivot of
        ``positions (..., 2)`` to the goal of the same index in ``goals (..., 2)``."""
        P = np.asarray(positions, dtype=np.float64)
        G = np.asarray(goals, dtype=np.float64)
        if P.shape != G.shape or P.shape[-1:] != (2,):
            raise ValueError(f"positions and goals must share a shape (..., 2), got {P.shape} and {G.shape}")
        slots = self._slots_for(G)
        flat = np.ascontiguousarray(P.reshape(-1, 2))
        out_d = np.empty(len(flat))
        out_t = np.empty((len(flat), 2))
        sx, sy = self.step
        nx, ny = self.shape
        _query(
            flat, slots, self._goals, self._pred, self._dist, self._way, self.cells, self.free, self.free_idx,
            sx, sy, nx, ny, out_d, out_t,
        )  # fmt: skip
        return out_d.reshape(P.shape[:-1]), out_t.reshape(P.shape)
