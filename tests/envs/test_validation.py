"""Issue 10, items 10-12: strict actions, the after-termination contract, and construction checks."""

from __future__ import annotations

import copy
import dataclasses
import warnings

import gymnasium as gym
import numpy as np
import pytest

from stressbot_gym.envs import StressBotEnv
from stressbot_gym.envs.adapters import BoxAction, DiscreteAction, MultiDiscreteAction
from stressbot_gym.scenarios import PAPER6


def _paper6(**kw):
    return StressBotEnv(**{**PAPER6, **kw})


def _snapshot(env: StressBotEnv) -> dict:
    e = env.unwrapped
    return {
        "positions": e.positions.copy(),
        "headings": e.headings.copy(),
        "steps": e.steps,
        "travel": e.travel,
        "rng": copy.deepcopy(e.np_random.bit_generator.state),
        "dist": e._dist.copy(),
        "at_goal": e._at_goal.copy(),
        "trail": len(e._trail),
        "terminated": getattr(e, "_terminated", None),
    }


def _assert_same(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], np.ndarray):
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
        else:
            assert a[k] == b[k], k


# ---------------------------------------------------------------- item 10: native actions
BAD_U = [
    np.array(["1.0"]),
    np.array([b"1.0"]),
    np.array("1.0"),
    "1.0",
    b"1.0",
    np.array([True]),
    True,
    np.bool_(True),
    1 + 0j,
    np.complex128(1.0),
    np.array([1.0 + 0j]),
    np.array([1.0], dtype=object),
    None,
    [1.0],
    np.nan,
    np.array([np.inf]),
    -0.1,
    3.6,
    np.float32(3.6),
    10**400,
    np.array([[1.0]]),
]
BAD_GROUP = [True, np.bool_(False), 1.0, np.float64(1.0), "0", None, 3, -1, np.int64(3), np.array([True])]


@pytest.mark.parametrize("u", BAD_U, ids=repr)
@pytest.mark.parametrize("container", [tuple, list])
def test_bad_u_is_rejected_and_changes_nothing(u, container):
    env = _paper6()
    env.reset(seed=0)
    env.step((0, 1.0))
    before = _snapshot(env)
    with pytest.raises(ValueError, match=r"action u must be .*\[0, 3\.5\]"):
        env.step(container((0, u)))
    _assert_same(before, _snapshot(env))


@pytest.mark.parametrize("g", BAD_GROUP, ids=repr)
def test_bad_group_is_rejected_and_changes_nothing(g):
    env = _paper6()
    env.reset(seed=0)
    before = _snapshot(env)
    with pytest.raises(ValueError, match=r"action group must be"):
        env.step((g, np.array([1.0])))
    _assert_same(before, _snapshot(env))


@pytest.mark.parametrize(
    "action",
    [
        (1, 1.0),
        (np.int32(1), np.float32(1.0)),
        (np.int64(1), np.array(1.0)),
        [1, np.array([1])],
        (1, np.uint8(1)),
        (np.array([1]), 1),
        (np.array(1), np.array([1.0], dtype=np.float32)),
    ],
    ids=repr,
)
def test_every_real_form_of_u_is_the_same_step(action):
    ref, env = _paper6(), _paper6()
    ref.reset(seed=0)
    env.reset(seed=0)
    r_ref = ref.step((1, np.array([1.0])))
    r = env.step(action)
    np.testing.assert_array_equal(r[0], r_ref[0])
    assert r[1] == r_ref[1]
    assert env.check_action(action) == (1, 1.0)


# ---------------------------------------------------------------- item 10: adapters
def _adapted(cls, **kw):
    env = cls(_paper6(), **kw)
    env.reset(seed=0)
    return env


BAD_BOX = [
    np.array([1 + 0j, 0, 0, 0]),
    [1.0, 0.0, 0.0, 1j],
    np.array([True, False, False, True]),
    [True, 0.0, 0.0, 0.5],
    np.array(["1", "0", "0", "0"]),
    np.array([1.0, 0, 0, 0], dtype=object),
    np.array([np.nan, 0, 0, 0]),
    np.zeros(3),
    None,
]
BAD_DISCRETE = [
    True,
    np.bool_(True),
    1.0,
    2.5,
    np.float32(2.0),
    "1",
    [True],
    np.array(True),
    -1,
    21,
    [1, 2],
    None,
]
BAD_MULTI = [
    [True, 1],
    [0, True],
    [0, 1.0],
    np.array([0.0, 1.0]),
    ["0", "1"],
    [0, 7],
    [3, 0],
    [-1, 0],
    [0],
    None,
]
BAD_ADAPTED = (
    [(BoxAction, a, "Box action") for a in BAD_BOX]
    + [(DiscreteAction, a, r"Discrete\(21\) action|\[0, 21\)") for a in BAD_DISCRETE]
    + [(MultiDiscreteAction, a, "MultiDiscrete action|expected group") for a in BAD_MULTI]
)


@pytest.mark.parametrize(
    ("cls", "bad", "match"), BAD_ADAPTED, ids=[f"{c.__name__}-{a!r}" for c, a, _ in BAD_ADAPTED]
)
def test_adapters_refuse_non_real_bool_float_and_out_of_range_actions(cls, bad, match):
    env = _adapted(cls)
    before = _snapshot(env)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning (or any other) on the way to the error
        with pytest.raises(ValueError, match=match):
            env.step(bad)
    _assert_same(before, _snapshot(env))


def test_box_adapter_accepts_real_forms():
    env = _adapted(BoxAction)
    for a in ([1.0, 0, 0, 0.5], np.array([1, 0, 0, 0]), np.array([1, 0, 0, 0.5], dtype=np.float32)):
        assert env.action(a)[0] == 0


def test_discrete_adapters_accept_integer_forms():
    d = _adapted(DiscreteAction)
    for a in (3, np.int64(3), np.int32(3), np.array(3), np.array([3])):
        assert d.action(a) == d.action(3)
    md = _adapted(MultiDiscreteAction)
    for a in ([0, 1], (0, 1), np.array([0, 1], dtype=np.int32)):
        g, u = md.action(a)
        assert g == 0 and u[0] == pytest.approx(1.0)


@pytest.mark.parametrize("cls", [DiscreteAction, MultiDiscreteAction, BoxAction])
def test_encode_refuses_bool_and_string(cls):
    env = cls(_paper6())
    with pytest.raises(ValueError, match="group"):
        env.encode(True, 1.0)
    with pytest.raises(ValueError, match="u must be"):
        env.encode(0, "1.0")


# ---------------------------------------------------------------- item 11: after termination
def _at_goal_env(**kw):
    # One robot (pattern 01: in G2 only) starting on its goal; G1 turns it in place, so the first
    # step reaches every goal.
    return StressBotEnv(n_robots=1, n_groups=2, starts=[(5.0, 5.0)], goals=[(5.0, 5.0)], **kw)


def test_success_is_paid_once_then_step_raises_until_reset():
    env = _at_goal_env()
    env.reset(seed=0)
    _, reward, terminated, truncated, info = env.step((0, 1.0))
    assert terminated and not truncated and info["reward_success"] == 10.0 and reward == 10.0
    before = _snapshot(env)
    for _ in range(2):
        with pytest.raises(RuntimeError, match=r"reset\(\)"):
            env.step((0, 1.0))
    _assert_same(before, _snapshot(env))
    env.reset(seed=1)
    assert env.step((0, 1.0))[2]


def test_collision_termination_also_ends_the_episode():
    env = StressBotEnv(n_robots=2, n_groups=2, collision="terminate", starts=[(1, 1), (2, 1)], headings=0.0)
    env.reset(seed=0)
    # Group 1 (G2) holds robot 1 (pattern 01), which drives straight into robot 2.
    _, _, terminated, _, info = env.step((1, 1.0))
    assert terminated and info["collisions"] > 0
    with pytest.raises(RuntimeError, match="terminated"):
        env.step((0, 1.0))


def test_make_wrappers_pass_the_error_through():
    env = gym.make("StressBot-v0", n_robots=1, n_groups=2, starts=[(5.0, 5.0)], goals=[(5.0, 5.0)])
    env.reset(seed=0)
    assert env.step((0, 1.0))[2]
    with pytest.raises(RuntimeError, match=r"reset\(\)"):
        env.step((0, 1.0))
    adapted = gym.make("StressBot-Discrete-v0", n_robots=1, n_groups=2, starts=[(5, 5)], goals=[(5, 5)])
    adapted.reset(seed=0)
    assert adapted.step(0)[2]
    with pytest.raises(RuntimeError, match=r"reset\(\)"):
        adapted.step(0)


def test_truncation_is_the_time_limit_s_and_does_not_raise():
    env = gym.make("StressBot-v0", max_episode_steps=2)
    env.reset(seed=0)
    assert not env.step((0, 0.1))[3]
    assert env.step((0, 0.1))[3]
    env.step((0, 0.1))  # documented: TimeLimit does not stop further steps


def test_vector_env_autoresets_never_step_a_finished_episode():
    from stable_baselines3.common.vec_env import DummyVecEnv

    kw = {"n_robots": 1, "n_groups": 2, "starts": [(5.0, 5.0)], "goals": [(5.0, 5.0)]}
    venv = DummyVecEnv([lambda: gym.make("StressBot-Discrete-v0", **kw)] * 2)
    venv.reset()
    for _ in range(4):  # every step terminates; DummyVecEnv resets before the next one
        _, _, dones, _ = venv.step(np.array([0, 0]))
        assert dones.all()
    genv = gym.vector.SyncVectorEnv([lambda: gym.make("StressBot-Discrete-v0", **kw)] * 2)
    genv.reset(seed=0)
    for _ in range(4):  # gymnasium's next-step autoreset resets instead of stepping
        genv.step(np.array([0, 0]))


# ---------------------------------------------------------------- item 12: construction
def test_numpy_scalars_are_numbers():
    env = StressBotEnv(
        n_robots=np.int64(3),
        n_groups=np.int32(3),
        arena_size=np.array([20.0, 20.0], dtype=np.float32),
        robot_radius=np.float32(0.3),
        u_max=np.float64(3.0),
        goal_tolerance=np.float32(0.25),
        turning_radius=np.float32(0.5),
        headings=np.float32(0.5),
        sample_clearance=np.float16(0.25),
        trail_length=np.uint8(5),
        reward_weights={"success": np.float32(5.0)},
        drive_noise=np.float32(0.1),
    )
    sc = env.scenario
    assert (sc.n_robots, sc.n_groups, sc.trail_length) == (3, 3, 5)
    assert sc.robot_radius == pytest.approx(0.3) and sc.u_max == 3.0 and sc.reward_weights["success"] == 5.0
    assert type(sc.n_robots) is int and type(sc.robot_radius) is float
    env.reset(seed=0)
    env.step((0, 1.0))


def test_integral_floats_still_count_as_integers():
    assert StressBotEnv(n_robots=4.0, trail_length=10.0).scenario.n_robots == 4


COVER = [(-1.0, -1.0), (30.0, -1.0), (30.0, 30.0), (-1.0, 30.0)]
BAD_KWARGS = [
    ({"n_robots": True}, "n_robots must be an integer"),
    ({"n_robots": np.bool_(True)}, "n_robots must be an integer"),
    ({"n_robots": float("nan")}, "n_robots must be an integer"),
    ({"n_robots": float("inf")}, "n_robots must be an integer"),
    ({"n_robots": 2.5}, "n_robots must be an integer"),
    ({"n_robots": "6"}, "n_robots must be an integer"),
    ({"n_robots": 10**30}, "n_robots must be an integer"),
    ({"n_groups": True}, "n_groups must be an integer"),
    ({"n_groups": 10**6}, "n_groups must be an integer"),
    ({"arena_size": (1, 1), "n_robots": 5}, "n_robots=5 .*cannot fit in start_region"),
    ({"robot_radius": 50}, "robot_radius=50.0 .*cannot fit"),
    ({"obstacles": [(12.5, 12.5, 100.0)]}, r"obstacles\[0\] .* covers the whole arena"),
    ({"obstacles": [(12.5, 12.5, 100.0)], "starts": [(1, j) for j in range(6)]}, r"obstacles\[0\] .*covers"),
    ({"polygons": [COVER]}, "could not place .*start_region.*polygons"),
    ({"goals": [(3.0, 3.0)] * 6}, r"goals\[0\] and goals\[1\] .*could never end"),
    ({"goals": [(3.0, 3.0), (3.3, 3.0), *[(9, j) for j in range(4)]]}, "could never end"),
    ({"starts": [("a", "b")] * 6}, r"starts must be an array of shape \(6, 2\)"),
    ({"starts": [(1, j) for j in range(5)] + [(True, 9)]}, "starts must be"),
    ({"headings": "x"}, "headings must be"),
    ({"headings": [1.0, 2.0]}, "headings must be"),
    ({"obstacles": [("a", 1, 1)]}, r"obstacles must be a sequence of \(x, y, radius\)"),
    ({"obstacles": None}, "obstacles must be"),
    ({"obstacles": 5}, "obstacles must be"),
    ({"obstacles": [(1, 1, -1)]}, r"obstacles\[0\] .*radius > 0"),
    ({"polygons": [[(0, 0), (1, 1), (0, 1), (1, 0)]]}, "polygon.*convex"),
    ({"polygons": "abc"}, "polygons must be"),
    ({"polygons": [[(0, 0), ("a", 1), (1, 0)]]}, r"polygons\[0\] must be"),
    ({"arena_size": ("a", 1)}, r"arena_size must be \(w, h\)"),
    ({"arena_size": (1e300, 1e300)}, "arena_size must be"),
    ({"arena_size": (10.0,)}, "arena_size must be"),
    ({"arena_size": (True, True)}, "arena_size must be"),
    ({"start_region": ("a", 0, 1, 1)}, "start_region must be"),
    ({"start_region": (0, 0, 1)}, "start_region must be"),
    ({"goal_region": (0, 0, 0.1, 0.1)}, "goal_region .*leaves no room"),
    ({"robot_radius": np.nan}, "robot_radius must be"),
    ({"robot_radius": "0.3"}, "robot_radius must be"),
    ({"u_max": True}, "u_max must be"),
    ({"u_max": 1e300}, "u_max must be"),
    ({"goal_tolerance": -1}, "goal_tolerance must be"),
    ({"sample_clearance": "a"}, "sample_clearance must be"),
    ({"turning_radius": 5e-324}, "turning_radius must be"),
    ({"turning_radius": ["a"] * 6}, "turning_radius must be"),
    ({"turning_radius": [0.1, 0.2]}, "turning_radius must be"),
    ({"trail_length": float("inf")}, "trail_length must be"),
    ({"trail_length": -1}, "trail_length must be"),
    ({"reward_weights": None}, "reward_weights must be a mapping"),
    ({"reward_weights": 5}, "reward_weights must be a mapping"),
    ({"reward_weights": {"success": "big"}}, r"reward_weights\['success'\] must be"),
    ({"reward_weights": {"success": np.inf}}, r"reward_weights\['success'\] must be"),
    ({"drive_noise": 1e200}, "drive_noise must be"),
    ({"pfsm_error_rate": "0.1"}, "pfsm_error_rate must be"),
    ({"control": ["pfsm"]}, "control must be one of"),
    ({"collision": None}, "collision must be one of"),
    ({"groups": [[1, 0], [0]]}, "groups must be"),
    ({"groups": "abc"}, "groups must be"),
]


@pytest.mark.parametrize(("kwargs", "match"), BAD_KWARGS, ids=[repr(k)[:60] for k, _ in BAD_KWARGS])
def test_bad_option_fails_at_make_naming_it(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        gym.make("StressBot-v0", **kwargs)


def test_crowded_region_fails_at_make_not_reset():
    # Passes the area bound (a necessary condition) but the rejection sampler cannot place them.
    with pytest.raises(ValueError, match="could not place n_robots=60"):
        StressBotEnv(n_robots=60, arena_size=(6.0, 6.0))


def test_layouts_that_work_still_work():
    for kw in (
        {"n_robots": 1, "robot_radius": 50.0},  # one big robot: the walls stand outside the arena
        {"goals": [(3.0, 3.0)] * 6, "collision": "pass"},  # robots pass through each other
        {"goals": [(3.0, 3.0), (3.45, 3.0), *[(9, j) for j in range(4)]], "goal_tolerance": 0.1},
        {"obstacles": [(12.5, 12.5, 12.0)]},  # large, but the corners are free
    ):
        env = StressBotEnv(**kw)
        obs, _ = env.reset(seed=3)
        assert env.observation_space.contains(obs), kw
        obs, reward, *_, info = env.step((0, 1.0))
        assert env.observation_space.contains(obs) and np.isfinite(reward), kw
        assert info["positions"].shape == (env.scenario.n_robots, 2) and np.isfinite(info["travel"]), kw


def test_sampling_failure_names_the_region():
    # A region that only a lucky seed could fill still fails at reset with a message naming it.
    env = StressBotEnv(n_robots=6)
    crowded = dataclasses.replace(env.scenario, goal_region=(0.0, 0.0, 1.5, 1.5))
    with pytest.raises(RuntimeError, match=r"in goal_region .*enlarge goal_region"):
        crowded.sample(np.random.default_rng(0), env.world)


@pytest.mark.parametrize("options, kind", [(123, "int"), ("seed", "str"), ([("a", 1)], "list"), (0, "int")])
def test_reset_options_that_are_no_mapping_are_a_clear_type_error(options, kind):
    env = _paper6()
    env.reset(seed=3)
    before = _snapshot(env)
    with pytest.raises(TypeError, match=f"reset options must be a dict or None, got {kind}$"):
        env.reset(seed=5, options=options)
    _assert_same(before, _snapshot(env))  # refused before seeding: nothing changed


def test_reset_still_refuses_unknown_options_and_takes_none_or_empty():
    env = _paper6()
    with pytest.raises(ValueError, match=r"reset takes no options, got \['level'\]"):
        env.reset(seed=0, options={"level": 2})
    a, _ = env.reset(seed=0, options=None)
    b, _ = env.reset(seed=0, options={})
    assert np.array_equal(a, b)
