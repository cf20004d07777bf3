"""The observation encoder: one definition of the observation layout, shared by every reader.

:func:`encode_observation` maps exact states to the ``Box(-1, 1, (8 n,), float32)`` observation of
:class:`stressbot_gym.envs.StressBotEnv` (robot-major, features :data:`OBS_FEATURES`).  The
environment encodes its observations with it, the scripted policies check observations against it,
and it works over any leading batch dimensions (positions ``(..., n, 2)``, headings ``(..., n)``,
goals ``(..., n, 2)``) so that a vectorised environment can encode all its copies in one call.
No gymnasium here.
"""

from __future__ import annotations

import numpy as np

from stressbot_gym.types import FloatArray

__all__ = ["OBS_FEATURES", "encode_observation"]

OBS_FEATURES = ("x", "y", "cos_theta", "sin_theta", "goal_x", "goal_y", "dx", "dy")
"""Per-robot features: position and goal scaled to ``[-1, 1]`` by ``2 p / (w, h) - 1``, heading as
``cos, sin``, and goal minus position divided by ``(w, h)``."""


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
    P = np.asarray(positions, dtype=np.float64)
    G = np.asarray(goals, dtype=np.float64)
    scale = np.asarray(arena_size, dtype=np.float64)
    obs_scale = 2.0 / scale
    obs = np.empty((*P.shape[:-1], len(OBS_FEATURES)))
    np.multiply(P, obs_scale, out=obs[..., 0:2])
    obs[..., 0:2] -= 1.0
    if cos_sin is None:
        H = np.asarray(headings, dtype=np.float64)
        np.cos(H, out=obs[..., 2])
        np.sin(H, out=obs[..., 3])
    else:
        obs[..., 2:4] = cos_sin
    np.multiply(G, obs_scale, out=obs[..., 4:6])
    obs[..., 4:6] -= 1.0
    np.subtract(G, P, out=obs[..., 6:8])
    obs[..., 6:8] /= scale
    out = obs.reshape(*obs.shape[:-2], -1).astype(np.float32)
    return np.clip(out, -1.0, 1.0, out=out) if clip else out
