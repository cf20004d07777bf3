"""The observation encoder: one definition of the observation layout, shared by every reader.

:func:`encode_observation` (and :class:`ObservationEncoder`, which keeps the per-episode goal
features) maps exact states to the ``Box(-1, 1, (8 n,), float32)`` observation of
:class:`stressbot_gym.envs.StressBotEnv` (robot-major, features :data:`OBS_FEATURES`).  The
environments write the same float32 bits inside their compiled step (the kernels
:func:`~stressbot_gym.batched.step_kernels.observe` and ``post_step``, tested equal to this
encoder), the scripted policies check observations against it, and it works over any leading batch
dimensions (positions ``(..., n, 2)``, headings ``(..., n)``, goals ``(..., n, 2)``) so that a
vectorised environment can encode all its copies in one call.  No gymnasium here.
"""

from __future__ import annotations

import numpy as np

from stressbot_gym.types import FloatArray

__all__ = ["OBS_FEATURES", "ObservationEncoder", "encode_observation"]

OBS_FEATURES = ("x", "y", "cos_theta", "sin_theta", "goal_x", "goal_y", "dx", "dy")
"""Per-robot features: position and goal scaled to ``[-1, 1]`` by ``2 p / (w, h) - 1``, heading as
``cos, sin``, and goal minus position divided by ``(w, h)``."""


class ObservationEncoder:
    """Encodes states of one arena; the goal features are computed once per set of goals.

    ``set_goals(goals)`` (at every reset) writes the goal columns; ``encode(positions, headings)``
    then fills the state columns of the same buffer, so an environment step costs only what changed.
    Shapes may carry leading batch dimensions, as in :func:`encode_observation`.

    Args:
        arena_size: ``(w, h)`` [length units].
        clip: clip to ``[-1, 1]`` (values leave it only when robots leave the arena, in ``"pass"`` mode).
    """

    def __init__(self, arena_size: tuple[float, float] | FloatArray, *, clip: bool = True) -> None:
        self.scale = np.asarray(arena_size, dtype=np.float64)
        self.obs_scale = 2.0 / self.scale
        self.clip = bool(clip)
        self._goals: FloatArray | None = None
        self._buf: FloatArray | None = None

    def set_goals(self, goals: FloatArray) -> None:
        """Fix the goals ``(..., n, 2)`` of the states encoded next."""
        G = np.array(goals, dtype=np.float64)
        buf = np.empty((*G.shape[:-1], len(OBS_FEATURES)))
        np.multiply(G, self.obs_scale, out=buf[..., 4:6])
        buf[..., 4:6] -= 1.0
        self._goals, self._buf = G, buf

    def encode(
        self, positions: FloatArray, headings: FloatArray | None = None, *, cos_sin: FloatArray | None = None
    ) -> np.ndarray:
        """The float32 observation ``(..., 8 n)`` of ``positions`` and ``headings`` (or their ``cos_sin``)."""
        buf, G = self._buf, self._goals
        if buf is None or G is None:
            raise ValueError("ObservationEncoder.encode called before set_goals()")
        P = np.asarray(positions, dtype=np.float64)
        np.multiply(P, self.obs_scale, out=buf[..., 0:2])
        buf[..., 0:2] -= 1.0
        if cos_sin is None:
            H = np.asarray(headings, dtype=np.float64)
            np.cos(H, out=buf[..., 2])
            np.sin(H, out=buf[..., 3])
        else:
            buf[..., 2:4] = cos_sin
        np.subtract(G, P, out=buf[..., 6:8])
        buf[..., 6:8] /= self.scale
        out = buf.reshape((*buf.shape[:-2], -1)).astype(np.float32)
        return np.clip(out, -1.0, 1.0, out=out) if self.clip else out


def encode_observation(
    positions: FloatArray,
    headings: FloatArray,
    goals: FloatArray,
    arena_size: tuple[float, float] | FloatArray,
    *,
    clip: bool = True,
    cos_sin: FloatArray | None = None,
) -> np.ndarray:
    """The float32 observation ``(..., 8 n)`` of the states ``(positions, headings, goals)``.

    Args:
        positions: ``(..., n, 2)`` pivot positions [length units].
        headings: ``(..., n)`` headings [rad].
        goals: ``(..., n, 2)`` goals [length units].
        arena_size: ``(w, h)`` [length units].
        clip: clip to ``[-1, 1]`` (values leave it only when robots leave the arena, in ``"pass"`` mode).
        cos_sin: ``(..., n, 2)`` precomputed ``cos, sin`` of ``headings`` (the environment keeps them).
    """
    enc = ObservationEncoder(arena_size, clip=clip)
    enc.set_goals(goals)
    return enc.encode(positions, headings, cos_sin=cos_sin)
