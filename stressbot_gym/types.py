"""Shared types of stressbot-gym (one module, as in SB3's ``common/type_aliases``)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal, Protocol, TypeAlias

import numpy as np
import numpy.typing as npt

FloatArray: TypeAlias = npt.NDArray[np.float64]
"""A float64 array; every simulator quantity is float64."""

IntArray: TypeAlias = npt.NDArray[np.int64]
BoolArray: TypeAlias = npt.NDArray[np.bool_]

GroupMatrix: TypeAlias = npt.NDArray[np.int8]
"""``(n_groups, n_robots)`` 0/1 matrix: ``groups[g, j] == 1`` iff robot j belongs to group g."""

CollisionMode: TypeAlias = Literal["stop", "terminate", "pass"]

Circle: TypeAlias = tuple[float, float, float]
"""A circular obstacle ``(x, y, radius)`` in [length units]."""

Action: TypeAlias = tuple[int, "FloatArray | float"]
"""A native env action ``(group, u)``: group index g selects G(g+1), u in [0, u_max]."""


class PolicySource(Protocol):
    """Turns policy names into policies: what the evaluation library asks of
    ``stressbot_gym.agents.registry``.

    The library takes one as an argument instead of importing the policies, so that imports run
    downward (the library never imports ``stressbot_gym.agents``). It must pickle (worker processes get it).
    """

    def resolve(self, spec: str, env_id: str | None = None) -> str:
        """The canonical spec of a name or model path for the env ``env_id`` (``ValueError`` /
        ``ImportError`` if unknown or not available there)."""
        ...

    def label(self, spec: str) -> str:
        """The row label of a resolved spec."""
        ...

    def is_model_path(self, spec: str) -> bool:
        """Whether ``spec`` names a model file rather than a registered policy."""
        ...

    def make_policy(self, spec: str, env: Any, seed: int | None = None, **options: Any) -> Any:
        """A fresh policy for ``env``."""
        ...

    def policy_options(
        self, spec: str, given: Mapping[str, Any], n_robots: int | None = None
    ) -> dict[str, Any]:
        """The constructor options of ``spec`` that ``given`` (a ``preset`` name and options) asks for,
        on a swarm of ``n_robots`` (``ValueError`` for an unknown option or preset)."""
        ...

    def shipped_models(self) -> list[Path]:
        """Every shipped model file, sorted by name (what the benchmark protocol plays by default)."""
        ...
