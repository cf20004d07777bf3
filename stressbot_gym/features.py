"""Moved to :mod:`stressbot_gym.options.features` (the egocentric observation features); this path
re-exports them."""

from stressbot_gym.options.features import (
    ARENA,
    DEFAULT_CAP,
    FOOTPRINT,
    SCALES,
    U_MAX,
    check_scale,
    egocentric_features,
    feature_names,
    length_scale,
    n_features,
    nearest_bearings,
    nearest_gaps,
    pad_robots,
)

__all__ = [
    "ARENA",
    "DEFAULT_CAP",
    "FOOTPRINT",
    "SCALES",
    "U_MAX",
    "check_scale",
    "egocentric_features",
    "feature_names",
    "length_scale",
    "n_features",
    "nearest_bearings",
    "nearest_gaps",
    "pad_robots",
]
