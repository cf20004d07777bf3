"""BatchedSwarms against the single env on random scenarios (hypothesis), compiled and reference paths."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from stressbot_gym.batched import BatchedSwarms
from stressbot_gym.envs.stressbot import StressBotEnv


@st.composite
def scenarios(draw: st.DrawFn) -> dict[str, Any]:
    n = draw(st.integers(1, 7))
    side = draw(st.floats(3.0, 12.0))
    kw: dict[str, Any] = {
        "n_robots": n,
        "arena_size": (side, side),
        "turning_radius": draw(st.floats(0.2, 2.0)),
        "u_max": draw(st.floats(0.5, 4.0)),
        "collision": draw(st.sampled_from(["stop", "pass", "terminate"])),
        "sample_clearance": 0.05,
        "goal_tolerance": draw(st.floats(0.2, 2.0)),
    }
    kw["obstacles"] = [
        (draw(st.floats(0.0, side)), draw(st.floats(0.0, side)), draw(st.floats(0.1, side / 6)))
        for _ in range(draw(st.integers(0, 2)))
    ]
    if draw(st.booleans()):
        x, y, s = draw(st.floats(0.0, side)), draw(st.floats(0.0, side)), draw(st.floats(0.2, side / 5))
        kw["polygons"] = [[(x, y), (x + s, y + 0.1 * s), (x + 0.4 * s, y + s)]]
    if draw(st.booleans()):
        kw["control"] = draw(st.sampled_from(["abstract", "pfsm"]))
        kw["pfsm_error_rate"] = draw(st.sampled_from([0.0, 0.2]))
        kw["drive_noise"] = draw(st.sampled_from([0.0, 0.2]))
        kw["turn_noise"] = draw(st.sampled_from([0.0, 0.2]))
        kw["turning_radius_spread"] = draw(st.sampled_from([0.0, 0.2]))
    return kw


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kw=scenarios(), seed=st.integers(0, 2**31), jit=st.booleans())
@pytest.mark.slow
def test_batched_swarms_equal_single_envs(kw: dict[str, Any], seed: int, jit: bool) -> None:
    N, steps = 3, 12
    try:
        singles = [StressBotEnv(**kw) for _ in range(N)]
        for i, env in enumerate(singles):
            env.reset(seed=seed + i)
    except (ValueError, RuntimeError):
        assume(False)  # an invalid or over-crowded random scenario
    sim = BatchedSwarms(singles[0].scenario, singles[0].world, N, jit=jit)
    sim.rngs = [np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed + i))) for i in range(N)]
    sim.reset(np.arange(N))
    rng = np.random.default_rng(seed)
    m, u_max = singles[0].scenario.n_groups, singles[0].scenario.u_max
    for _ in range(steps):
        g = rng.integers(0, m, N)
        u = rng.uniform(0.0, u_max, N)
        out = sim.step(g, u)
        obs = sim.observation()
        for i, env in enumerate(singles):
            o, r, term, _trunc, info = env.step((int(g[i]), np.array([u[i]])))
            np.testing.assert_array_equal(obs[i], o)
            assert out.reward[i] == r and bool(out.terminated[i]) == term
            assert out.collisions[i] == info["collisions"]
            np.testing.assert_array_equal(sim.positions[i], info["positions"])
            np.testing.assert_array_equal(sim.headings[i], info["headings"])
            np.testing.assert_array_equal(sim.misfires[i], info["misfires"])
            assert sim.travel[i] == info["travel"]
            for p in out.parts:  # every weighted reward part, reported flat in info
                assert out.parts[p][i] == info[f"reward_{p}"]
            assert out.step_travel[i] == info["step_travel"]
            for key in ("goals", "distances", "at_goal", "is_success", "realised_drive", "realised_turn"):
                a, b = np.asarray(getattr(sim, key)[i]), np.asarray(info[key])
                assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), key
        # restart swarms that ended, as the vector env does
        done = np.flatnonzero(out.terminated)
        sim.reset(done)
        for i in done.tolist():
            singles[i].reset()


def test_batched_core_does_not_import_gymnasium() -> None:
    import ast
    from pathlib import Path

    from stressbot_gym.batched import core, step_kernels
    from stressbot_gym.sim import contact_kernels

    for module in (core, step_kernels, contact_kernels):
        tree = ast.parse(Path(module.__file__).read_text())
        names = [a.name for node in ast.walk(tree) if isinstance(node, ast.Import) for a in node.names]
        names += [node.module or "" for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)]
        assert not [m for m in names if m.split(".")[0] in ("gymnasium", "stable_baselines3")], module
        assert "stressbot_gym.envs" not in names, module
