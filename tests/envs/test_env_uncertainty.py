"""The env's robot-uncertainty options (issue #6): PFSM control, misfires, noise, radius spread."""

import numpy as np
import pytest

from stressbot_gym.envs import StressBotEnv
from stressbot_gym.scenarios import RANDOM5


def _episode(n_steps=80, seed=3, **kw):
    env = StressBotEnv(**{**RANDOM5, "collision": "pass", **kw})
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n_steps):
        *_, info = env.step((int(rng.integers(3)), np.array([rng.uniform(0, 3.5)])))
        out.append((info["positions"], info["headings"], info["misfires"], info["realised_drive"]))
    return out


def test_pfsm_control_equals_abstract_exactly_with_noise_off():
    a, b = _episode(control="abstract"), _episode(control="pfsm")
    for x, y in zip(a, b, strict=True):
        for u, v in zip(x, y, strict=True):
            np.testing.assert_array_equal(u, v)


@pytest.mark.parametrize("control", ["abstract", "pfsm"])
def test_noisy_episode_is_reproducible(control):
    kw = {"control": control, "pfsm_error_rate": 0.1, "drive_noise": 0.2, "turn_noise": 0.1}
    kw["turning_radius_spread"] = 0.1
    a, b = _episode(**kw), _episode(**kw)
    for x, y in zip(a, b, strict=True):
        for u, v in zip(x, y, strict=True):
            np.testing.assert_array_equal(u, v)
    c = _episode(seed=4, **kw)
    assert not np.array_equal(a[-1][0], c[-1][0])


def test_misfire_rate_matches_within_sampling_error():
    p, steps = 0.15, 400
    eps = _episode(n_steps=steps, pfsm_error_rate=p)
    k = sum(int(e[2].sum()) for e in eps)
    trials = steps * 5
    sd = np.sqrt(trials * p * (1 - p))
    assert abs(k - trials * p) < 4.5 * sd


def test_misfire_makes_a_turning_robot_drive():
    env = StressBotEnv(**{**RANDOM5, "collision": "pass", "pfsm_error_rate": 1.0})
    env.reset(seed=0)
    _, _, _, _, info = env.step((0, 1.0))
    members = env.scenario.members[0]
    assert info["misfires"].all()
    # every robot does the opposite of its command
    np.testing.assert_array_equal(info["realised_drive"] > 0, ~members)


def test_radius_spread_is_hidden_and_per_episode():
    env = StressBotEnv(**{**RANDOM5, "turning_radius_spread": 0.2})
    env.reset(seed=0)
    r0 = env.true_turning_radius.copy()
    np.testing.assert_array_equal(env.scenario.turning_radius, 0.05)
    assert not np.allclose(r0, 0.05)
    env.reset(seed=1)
    assert not np.array_equal(r0, env.true_turning_radius)


def test_layout_of_a_seed_does_not_depend_on_noise_options():
    a = StressBotEnv(**RANDOM5)
    b = StressBotEnv(**{**RANDOM5, "turning_radius_spread": 0.3, "drive_noise": 0.1})
    _, ia = a.reset(seed=9)
    _, ib = b.reset(seed=9)
    np.testing.assert_array_equal(ia["positions"], ib["positions"])
    np.testing.assert_array_equal(ia["goals"], ib["goals"])


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"pfsm_error_rate": 1.5}, "pfsm_error_rate"),
        ({"pfsm_error_rate": -0.1}, "pfsm_error_rate"),
        ({"drive_noise": -1.0}, "drive_noise"),
        ({"turn_noise": float("nan")}, "turn_noise"),
        ({"turning_radius_spread": -0.5}, "turning_radius_spread"),
        ({"control": "radio"}, "control"),
    ],
)
def test_bad_uncertainty_options(kw, match):
    with pytest.raises(ValueError, match=match):
        StressBotEnv(**{**RANDOM5, **kw})
