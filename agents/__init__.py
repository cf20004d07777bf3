"""The design's public path for the policies, in the repository only: ``agents.X`` is
``stressbot_gym.agents.X``.

The policies live in :mod:`stressbot_gym.agents`, so that an installed wheel claims no top-level name
but ``stressbot_gym`` (``agents`` is a name any other project may own). A checkout keeps the shorter path
the project's layout names: ``from agents.ncca import NCCAPolicy`` imports the very module
``stressbot_gym.agents.ncca`` (one module object under both names, so classes compare equal and a
pickled policy names one module). This folder is not part of the wheel.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import sys
from types import ModuleType

import stressbot_gym.agents as _target

_PREFIX = __name__ + "."
_REAL = _target.__name__ + "."


class _AliasLoader(importlib.abc.Loader):
    """Hands out the already imported real module instead of loading a second copy."""

    def __init__(self, real: str) -> None:
        self.real = real

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType:
        return importlib.import_module(self.real)

    def exec_module(self, module: ModuleType) -> None:
        # The real module ran when it was imported; running it again would make new classes.
        pass


class _AliasFinder(importlib.abc.MetaPathFinder):
    """Maps ``agents.X`` to ``stressbot_gym.agents.X`` for every submodule, present and future."""

    def find_spec(
        self, fullname: str, path: object = None, target: object = None
    ) -> importlib.machinery.ModuleSpec | None:
        if not fullname.startswith(_PREFIX):
            return None
        real = _REAL + fullname[len(_PREFIX) :]
        if importlib.util.find_spec(real) is None:
            return None
        return importlib.util.spec_from_loader(fullname, _AliasLoader(real))


if not any(isinstance(f, _AliasFinder) for f in sys.meta_path):
    sys.meta_path.insert(0, _AliasFinder())

# ``import agents`` itself is the real package too, with its lazy names (``from agents import NCCAPolicy``).
sys.modules[__name__] = _target
