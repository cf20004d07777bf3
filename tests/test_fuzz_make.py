"""Fuzz ``gym.make`` over ``ScenarioConfig`` options (issue 10): a clear error at construction, or success.

Each example draws values for a few random options (plausible values, numpy scalars, NaN/inf,
strings, bools, None, lists of wrong shapes, huge numbers) and asserts that either construction
raises ``ValueError`` / ``TypeError`` with a message naming one of the drawn options, or the env
resets and steps with finite observations and rewards: never another exception type, never a
failure deferred to ``reset()`` or ``step()``.
"""

from __future__ import annotations

import dataclasses
import warnings

import gymnasium as gym
import numpy as np
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from stressbot_gym.scenarios import REWARD_PARTS, ScenarioConfig

FIELDS = [f.name for f in dataclasses.fields(ScenarioConfig)]

floats = st.floats(allow_nan=True, allow_infinity=True)
small = st.floats(-3.0, 30.0)
numpy_scalar = st.one_of(
    st.floats(-1e3, 1e3, width=32).map(np.float32),
    st.integers(-5, 40).map(np.int64),
    st.sampled_from([np.float64(np.nan), np.float64(np.inf), np.bool_(True), np.uint8(3)]),
)
scalar = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-5, 40),
    st.integers(),
    small,
    floats,
    numpy_scalar,
    st.text(max_size=3),
    st.binary(max_size=2),
    st.complex_numbers(max_magnitude=10),
)
ANY = st.one_of(
    scalar,
    st.lists(st.one_of(small, scalar), max_size=7),
    st.lists(st.lists(st.one_of(small, scalar), min_size=1, max_size=4), max_size=7),
    st.dictionaries(st.sampled_from([*REWARD_PARTS, "x"]), scalar, max_size=2),
)


def _pts(n: int, lo: float = 0.0, hi: float = 25.0):
    return st.lists(st.tuples(st.floats(lo, hi), st.floats(lo, hi)), min_size=n, max_size=n)


# Plausible values, so that the success path is exercised too.
PLAUSIBLE = {
    "n_robots": st.integers(1, 8),
    "n_groups": st.integers(2, 5),
    "groups": st.just([[0, 0, 0, 1, 1, 1], [0, 1, 1, 0, 0, 1], [1, 0, 1, 0, 1, 0]]),
    "arena_size": st.tuples(st.floats(0.5, 40.0), st.floats(0.5, 40.0)),
    "obstacles": st.lists(st.tuples(small, small, st.floats(0.1, 6.0)), max_size=3),
    "polygons": st.just([[(10.0, 10.0), (12.0, 10.0), (11.0, 12.0)]]),
    "robot_radius": st.floats(0.01, 3.0),
    "turning_radius": st.one_of(st.floats(1e-3, 5.0), st.lists(st.floats(1e-3, 5.0), min_size=6, max_size=6)),
    "u_max": st.floats(1e-3, 20.0),
    "goal_tolerance": st.floats(1e-3, 5.0),
    "collision": st.sampled_from(["stop", "terminate", "pass", "bounce"]),
    "starts": _pts(6, -1.0, 26.0),
    "goals": _pts(6, -1.0, 26.0),
    "headings": st.one_of(small, st.lists(small, min_size=6, max_size=6)),
    "start_region": st.tuples(small, small, small, small),
    "goal_region": st.tuples(small, small, small, small),
    "sample_clearance": st.floats(0.0, 3.0),
    "reward_weights": st.dictionaries(st.sampled_from(REWARD_PARTS), small, max_size=4),
    "trail_length": st.integers(0, 300),
    "control": st.sampled_from(["abstract", "pfsm"]),
    "pfsm_error_rate": st.floats(0.0, 1.0),
    "drive_noise": st.floats(0.0, 1.0),
    "turn_noise": st.floats(0.0, 1.0),
    "turning_radius_spread": st.floats(0.0, 1.0),
}
assert set(PLAUSIBLE) == set(FIELDS), "every ScenarioConfig option needs a plausible strategy"


@st.composite
def make_kwargs(draw: st.DrawFn) -> dict:
    keys = sorted(draw(st.sets(st.sampled_from(FIELDS), min_size=1, max_size=3)))
    # One value in four is arbitrary, the rest plausible: most examples with two or three options
    # would otherwise be refused, and the success path would be rare.
    return {k: draw(ANY if draw(st.integers(0, 3)) == 0 else PLAUSIBLE[k]) for k in keys}


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kw=make_kwargs())
def test_make_gives_a_clear_error_or_a_working_env(kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # gymnasium's checker warns about unusual spaces
        try:
            env = gym.make("stressbot_gym:StressBot-v0", **kw)
        except (ValueError, TypeError) as e:
            # gymnasium appends the kwargs to a TypeError from the creator: judge our message alone
            msg = str(e).split(" was raised from the environment creator")[0]
            assert any(k in msg for k in kw), f"error names none of {sorted(kw)}: {msg}"
            event("refused at construction")
            return
        event("built")
        obs, _ = env.reset(seed=0)
        assert np.isfinite(obs).all()
        env.action_space.seed(0)
        for _ in range(4):
            obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            assert np.isfinite(obs).all() and np.isfinite(reward)
            if terminated or truncated:
                break
        env.close()
