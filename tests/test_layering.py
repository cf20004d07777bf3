"""The house rules of the package layout: import edges run downward, public paths keep working.

Layers, top to bottom: the CLIs (``stressbot_gym.commands``, behind ``train.py`` and ``evaluate.py``) and
``benchmarks/``; the policies in ``stressbot_gym.agents`` (``agents`` in a checkout); the environment
(``stressbot_gym.envs``, registration, wrappers, rendering); the planning maths (``stressbot_gym.planning``)
and the analysis; the simulator (``stressbot_gym.sim``). The independent checker
(``stressbot_gym.verification``) stands apart from all of them.
"""

from __future__ import annotations

import ast
import importlib
import subprocess
import sys
import textwrap
from pathlib import Path

import gymnasium as gym
import pytest

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "stressbot_gym"
POLICIES = PKG / "agents"
COMMANDS = PKG / "commands"
TOOLS = ("agents", "stressbot_gym.commands", "train", "evaluate", "benchmarks")
"""What no module of the package imports (``agents`` is the checkout's alias, never used inside)."""


def _modules(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*.py") if "__pycache__" not in p.parts)


def _import_statements(path: Path) -> list[tuple[str, tuple[str, ...]]]:
    """``(module, names)`` of every import in ``path``, at any depth of its code: ``import m`` is
    ``("m", ())``, ``from m import a, b`` is ``("m", ("a", "b"))``."""
    out: list[tuple[str, tuple[str, ...]]] = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            out.extend((a.name, ()) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}: relative import; use absolute imports"
            if node.module is not None:
                out.append((node.module, tuple(a.name for a in node.names)))
    return out


def _imports(path: Path) -> set[str]:
    """Every module ``path`` imports (absolute names; ``from m import a`` gives ``m`` and ``m.a``)."""
    return {name for m, names in _import_statements(path) for name in (m, *(f"{m}.{a}" for a in names))}


def _hits(path: Path, banned: tuple[str, ...]) -> list[str]:
    return sorted(m for m in _imports(path) if any(m == b or m.startswith(b + ".") for b in banned))


def _library() -> list[Path]:
    return [p for p in _modules(PKG) if not p.is_relative_to(POLICIES) and not p.is_relative_to(COMMANDS)]


@pytest.mark.parametrize("path", _library(), ids=lambda p: str(p.relative_to(ROOT)))
def test_library_never_imports_policies_or_scripts(path: Path) -> None:
    assert not _hits(path, (*TOOLS, "stressbot_gym.agents"))


@pytest.mark.parametrize("path", _modules(POLICIES), ids=lambda p: str(p.relative_to(ROOT)))
def test_policies_never_import_the_tools(path: Path) -> None:
    assert not _hits(path, TOOLS)


LOWER = ("sim", "planning", "verification")


@pytest.mark.parametrize(
    "path",
    [p for layer in LOWER for p in _modules(PKG / layer)],
    ids=lambda p: str(p.relative_to(ROOT)),
)
def test_simulator_planning_and_checker_import_no_gymnasium_nor_env(path: Path) -> None:
    assert not _hits(path, ("gymnasium", "stressbot_gym.envs", "stressbot_gym.registration"))
    assert not _hits(
        path, ("stressbot_gym.envs.adapters", "stressbot_gym.render.figure", "stressbot_gym.scenarios")
    )


@pytest.mark.parametrize("path", _modules(PKG / "sim"), ids=lambda p: str(p.relative_to(ROOT)))
def test_simulator_imports_nothing_above_it(path: Path) -> None:
    assert not _hits(path, ("stressbot_gym.planning", "stressbot_gym.analysis", "stressbot_gym.verification"))


@pytest.mark.parametrize("path", _modules(PKG / "analysis"), ids=lambda p: str(p.relative_to(ROOT)))
def test_analysis_imports_planning_not_policies(path: Path) -> None:
    assert not _hits(path, ("agents", "stressbot_gym.agents", "gymnasium", "stressbot_gym.envs"))


def test_checker_imports_only_numpy_and_shared_types() -> None:
    for path in _modules(PKG / "verification"):
        project = {m for m in _imports(path) if m.startswith("stressbot_gym")}
        extra = {
            m for m in project if not m.startswith(("stressbot_gym.types", "stressbot_gym.verification"))
        }
        assert not extra, f"{path.name} imports {sorted(extra)}"
    # The shared types module itself needs nothing of the simulator.
    assert not _hits(PKG / "types.py", ("stressbot_gym",))


def test_checker_runs_without_the_simulator_loaded() -> None:
    # Load the checker with the package's __init__ (which registers the env ids) skipped, replay a
    # tiny episode, and check that no simulator, planning or environment module was ever imported.
    code = textwrap.dedent(
        f"""
        import sys, types
        pkg = types.ModuleType("stressbot_gym")
        pkg.__path__ = [{str(PKG)!r}]
        sys.modules["stressbot_gym"] = pkg
        from types import SimpleNamespace
        import numpy as np
        from stressbot_gym.verification.replay import replay
        sc = SimpleNamespace(groups=np.array([[0, 1], [1, 0]], dtype=np.int8), turning_radius=0.05,
                             arena_size=(10.0, 10.0), robot_radius=0.3, obstacles=[(5.0, 5.0, 1.0)],
                             polygons=(), goal_tolerance=0.1, u_max=3.5)
        res = replay(sc, np.array([[1.0, 1.0], [1.0, 3.0]]), np.zeros(2), np.array([[2.0, 1.0], [1.0, 3.0]]),
                     [(1, 1.0)])
        assert res.collision_free and res.success, res
        bad = sorted(m for m in sys.modules if m.split(".")[0] in ("gymnasium", "pymunk", "scipy")
                     or m.startswith(("stressbot_gym.sim", "stressbot_gym.planning", "stressbot_gym.envs")))
        print("LOADED", bad)
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "LOADED []", out.stdout + out.stderr


@pytest.mark.parametrize(
    "path", [*_modules(PKG), *_modules(ROOT / "agents")], ids=lambda p: str(p.relative_to(ROOT))
)
def test_every_module_says_what_it_owns(path: Path) -> None:
    doc = ast.get_docstring(ast.parse(path.read_text()))
    assert doc and len(doc.split()) >= 5, f"{path} has no opening docstring"


@pytest.mark.parametrize("path", _modules(POLICIES), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_policy_imports_another_modules_private_helpers(path: Path) -> None:
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if not isinstance(node, ast.ImportFrom) or not node.module or node.module == "__future__":
            continue
        if node.module.startswith(("agents", "stressbot_gym")):
            private = [a.name for a in node.names if a.name.startswith("_")]
            assert not private, f"{path.name} imports private {private} from {node.module}"
            hidden = [part for part in node.module.split(".") if part.startswith("_")]
            assert not hidden, f"{path.name} imports the private module {node.module}"


PUBLIC = [
    ("stressbot_gym.planning.nc", "solve_min_effort"),
    ("stressbot_gym.planning.nc", "NCResult"),
    ("stressbot_gym.agents.ncca", "NCCAPolicy"),
    ("stressbot_gym.agents.ncca", "SweepChecker"),
    ("stressbot_gym.agents.rrt", "CompositionRRTPolicy"),
    ("stressbot_gym.agents.open_loop", "OpenLoopNCPolicy"),
    ("stressbot_gym.agents.open_loop", "ScriptedPolicy"),
    ("stressbot_gym.agents.scripted", "ScriptedPolicy"),
    ("stressbot_gym.agents.random_policy", "RandomPolicy"),
    ("stressbot_gym.agents.recording", "replay"),
    ("stressbot_gym.agents.recording", "record_episode"),
    ("agents", "NCCAPolicy"),
    ("agents", "ScriptedPolicy"),
    ("stressbot_gym.agents.ncca", "NCCAPolicy"),
    ("stressbot_gym.agents.registry", "REGISTRY"),
    ("stressbot_gym.agents", "NCCAPolicy"),
    ("stressbot_gym.commands.evaluate", "main"),
    ("stressbot_gym.commands.train", "main"),
    ("stressbot_gym", "group_matrix"),
    ("stressbot_gym.analysis", "accessibility_rank"),
    ("stressbot_gym.sim", "pfsm"),
    ("stressbot_gym.planning", "solve_min_effort"),
    ("stressbot_gym.planning", "SweepChecker"),
    ("stressbot_gym.verification", "replay"),
    ("stressbot_gym.sim.robot", "RobotModel"),
    ("stressbot_gym.envs.observation", "encode_observation"),
    ("stressbot_gym.envs.state", "EnvState"),
    ("stressbot_gym.render.scene", "draw_scene"),
]


@pytest.mark.parametrize(("module", "name"), PUBLIC, ids=lambda x: str(x))
def test_public_import_paths_work(module: str, name: str) -> None:
    assert hasattr(importlib.import_module(module), name)


def test_moved_names_are_the_same_objects() -> None:
    import stressbot_gym.agents.ncca
    import stressbot_gym.agents.open_loop
    import stressbot_gym.agents.recording
    import stressbot_gym.agents.scripted
    import stressbot_gym.planning as planning
    import stressbot_gym.planning.nc
    import stressbot_gym.verification as verification

    assert stressbot_gym.planning.nc.solve_min_effort is planning.solve_min_effort
    assert stressbot_gym.agents.ncca.SweepChecker is planning.SweepChecker
    assert stressbot_gym.agents.recording.replay is verification.replay
    assert stressbot_gym.agents.open_loop.ScriptedPolicy is stressbot_gym.agents.scripted.ScriptedPolicy


def test_the_checkout_alias_is_the_package_itself() -> None:
    # One module object under both names: classes compare equal and a pickle names one module.
    import agents
    import stressbot_gym.agents
    import stressbot_gym.agents.ncca
    import stressbot_gym.agents.registry

    assert agents is stressbot_gym.agents
    assert stressbot_gym.agents.ncca is stressbot_gym.agents.ncca
    assert stressbot_gym.agents.registry.REGISTRY is stressbot_gym.agents.registry.REGISTRY
    assert stressbot_gym.agents.ncca.NCCAPolicy.__module__ == "stressbot_gym.agents.ncca"


def test_the_checkout_alias_leaves_unknown_names_unknown() -> None:
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("agents.no_such_policy")


def test_registered_ids_are_registered() -> None:
    import stressbot_gym
    from stressbot_gym.registration import adapter_ids

    for env_id in [*stressbot_gym.registered_ids(), *adapter_ids()]:
        assert gym.spec(env_id) is not None


# --------------------------------------------------------------------------- every layer, every edge
LAYERS: tuple[tuple[str, ...], ...] = (
    ("types",),
    ("limits",),
    ("validation",),
    ("io",),
    ("usage",),
    ("fields",),
    ("networks",),
    ("model_files",),
    ("sim",),
    ("planning",),
    ("analysis",),
    ("verification",),
    ("scenarios",),
    ("batched",),
    ("render",),
    ("envs", "wrappers"),
    ("options", "structured", "features"),
    ("registration", ""),
    ("integrations",),
    ("evaluation",),
    ("training",),
    ("agents",),
    ("commands", "__main__"),
)
"""The package's units, bottom to top: a unit is a sub-package or a top-level module (``""`` is the
package's own ``__init__``, which registers the ids).  A module may import its own unit and the units
below it, never one above; docs/architecture.md draws the same stack."""
RANK = {unit: rank for rank, units in enumerate(LAYERS) for unit in units}
GYMNASIUM_FREE = (
    "types", "limits", "validation", "io", "usage", "fields", "sim", "planning", "analysis",
    "verification", "scenarios", "batched", "render",
)  # fmt: skip


def _name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_name(p): p for p in _modules(PKG)}


def _resolve(target: str) -> str | None:
    """The package module ``target`` names (an attribute's module for ``pkg.attr``), or None if outside."""
    while target and target not in MODULES:
        if "." not in target:
            return None
        target = target.rsplit(".", 1)[0]
    return target or None


def _edges(path: Path) -> set[str]:
    """The package modules ``path`` imports; ``from pkg import mod`` names ``pkg.mod``, not ``pkg``."""
    targets: set[str] = set()
    for m, names in _import_statements(path):
        if not names:
            targets.add(m)
        targets.update(f"{m}.{a}" if f"{m}.{a}" in MODULES else m for a in names)
    return {m for m in (_resolve(t) for t in targets if t.startswith("stressbot_gym")) if m}


def _unit(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_every_module_has_a_layer() -> None:
    assert not sorted(m for m in MODULES if _unit(m) not in RANK)


@pytest.mark.parametrize("module", sorted(MODULES), ids=str)
def test_imports_never_run_upward(module: str) -> None:
    own = RANK[_unit(module)]
    upward = sorted(t for t in _edges(MODULES[module]) if RANK[_unit(t)] > own)
    assert not upward, f"{module} (layer {_unit(module) or 'stressbot_gym'}) imports {upward} from above it"


def test_no_import_cycles() -> None:
    # Every import counts, lazy ones inside functions too: a cycle hidden in a function is still one.
    graph = {m: sorted(_edges(p) - {m}) for m, p in MODULES.items()}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    assert not cycles, f"import cycles: {cycles}"


@pytest.mark.parametrize("module", sorted(m for m in MODULES if _unit(m) in GYMNASIUM_FREE), ids=str)
def test_the_simulation_layers_import_no_gymnasium(module: str) -> None:
    assert not _hits(MODULES[module], ("gymnasium", "stable_baselines3", "sb3_contrib"))
