import subprocess
import sys

import gymnasium as gym
import pytest

import stressbot_gym
from stressbot_gym.registration import SCENARIOS, register_envs


def test_register_is_idempotent():
    before = {k: gym.registry[k] for k in stressbot_gym.registered_ids()}
    register_envs()
    register_envs()
    for k, spec in before.items():
        assert gym.registry[k] is spec


def test_paper_ids_are_versioned_and_time_limited():
    for env_id in SCENARIOS:
        spec = gym.spec(env_id)
        assert env_id.endswith("-v0")
        assert spec.max_episode_steps and spec.max_episode_steps > 0


def test_make_without_prior_import():
    code = (
        "import gymnasium as gym; e = gym.make('stressbot_gym:StressBot-Paper6-v0'); "
        "print(e.reset(seed=0)[0].shape)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "(48,)"


def test_one_table_drives_registration():
    from stressbot_gym.registration import ADAPTED, LADDER, LADDER_ORDER, SCALE, SPECS, adapter_id

    ids = [s.id for s in SPECS]
    assert len(ids) == len(set(ids)) and stressbot_gym.registered_ids() == ids
    for s in SPECS:
        spec = gym.spec(s.id)
        assert spec.kwargs == dict(s.kwargs) and spec.max_episode_steps == s.max_episode_steps
        for adapter in ("discrete", "multidiscrete", "box"):
            aid = adapter_id(s.id, adapter)
            assert ADAPTED[aid] == (s.id, adapter)
            assert gym.spec(aid).max_episode_steps == s.max_episode_steps
    assert set(SCENARIOS) | set(LADDER) | set(SCALE) == set(ids)
    rungs = [s for s in SPECS if s.rung is not None]
    assert LADDER_ORDER == tuple(s.id for s in sorted(rungs, key=lambda s: s.rung))


def test_rl_option_ids_are_the_contract():
    """``StressBot-X-EgoSafe-v0`` = make_rl_env(native id, egocentric, discrete, clip, mask), native limit."""
    from stressbot_gym.options import RLOptions
    from stressbot_gym.registration import (
        ADAPTED,
        RL_ENTRY_POINT,
        RL_OPTION_IDS,
        RL_OPTIONS,
        RL_VECTOR_ENTRY_POINT,
        SPECS,
        native_id,
        rl_option_id,
        rl_option_ids,
    )

    with_options = [s for s in SPECS if s.family in ("paper", "ladder")]
    observations = {
        "EgoSafe": "egocentric",
        "LiveSafe": "egocentric",
        "Live8Safe": "egocentric",
        "SteerSafe": "egocentric",
        "PathSafe": "egocentric-path",
    }
    assert list(RL_OPTIONS) == list(observations)
    assert rl_option_ids() == [rl_option_id(s.id, o) for s in with_options for o in observations]
    assert not any(f"{s.id[:-3]}-{o}-v0" in gym.registry
                   for s in SPECS if s.family == "scale" for o in observations)  # fmt: skip
    assert rl_option_id("StressBot-ThreeRobots-v0", "EgoSafe") == "StressBot-ThreeRobots-EgoSafe-v0"
    assert not set(rl_option_ids()) & (set(stressbot_gym.registered_ids()) | set(ADAPTED))
    for s in with_options:
        for option, observation in observations.items():
            oid = rl_option_id(s.id, option)
            spec = gym.spec(oid)
            assert RL_OPTION_IDS[oid] == (s.id, option) and native_id(oid) == s.id
            assert spec.entry_point == RL_ENTRY_POINT and spec.vector_entry_point == RL_VECTOR_ENTRY_POINT
            assert spec.max_episode_steps == s.max_episode_steps
            mask = {"LiveSafe": "live", "Live8Safe": "live8", "SteerSafe": "steerable"}.get(option, True)
            # the preset's keywords that differ from the defaults (the action is the default "discrete")
            assert spec.kwargs == {"env_id": s.id, "observation": observation,
                                   "collision_aware": "clip", "mask": mask, **s.kwargs}  # fmt: skip
            assert RL_OPTIONS[option] == RLOptions(observation=observation, action="discrete",
                                                   collision_aware="clip", mask=mask)  # fmt: skip
    env = gym.make("StressBot-ThreeRobots-EgoSafe-v0")
    env.reset(seed=0)
    assert env.get_wrapper_attr("action_masks")().dtype == bool
    before = {k: gym.registry[k] for k in rl_option_ids()}
    register_envs()
    assert all(gym.registry[k] is v for k, v in before.items())
    with pytest.raises(ValueError, match="unknown RL option"):
        rl_option_id("StressBot-v0", "egosafe")


def test_scale_ids_keep_the_paper_density_and_fewest_groups():
    from stressbot_gym.registration import SCALE, SCALE_SIZES

    assert list(SCALE) == [f"StressBot-Random{n}-v0" for n in SCALE_SIZES]
    for n in SCALE_SIZES:
        sc = gym.make(f"StressBot-Random{n}-v0").unwrapped.scenario
        w, h = sc.arena_size
        assert sc.n_robots == n and w == h and n / (w * h) == pytest.approx(5 / 400)
        assert n <= 2**sc.n_groups - 2 and n > 2 ** (sc.n_groups - 1) - 2
        assert sc.goal_tolerance == gym.make("StressBot-Random5-v0").unwrapped.scenario.goal_tolerance
        assert float(sc.turning_radius[0]) == 0.05


def test_the_large_ladder_rungs_are_random5easy_at_scale():
    """Random{14,30}Easy: the scale ids' arena and fewest groups (Random5's density, side sqrt(80 n)) with
    the ladder's radius, tolerance and u_max, on the ladder after ObstaclesEasy, before the paper's."""
    import math

    from stressbot_gym.registration import EASY_SCALE_SIZES, LADDER, LADDER_ORDER, SPEC_BY_ID

    assert EASY_SCALE_SIZES == (14, 30)
    easy5 = gym.make("StressBot-Random5Easy-v0").unwrapped.scenario
    for n, m in zip(EASY_SCALE_SIZES, (4, 5), strict=True):
        env_id = f"StressBot-Random{n}Easy-v0"
        assert env_id in LADDER and SPEC_BY_ID[env_id].family == "ladder"
        sc = gym.make(env_id).unwrapped.scenario
        big = gym.make(f"StressBot-Random{n}-v0").unwrapped.scenario
        assert (sc.n_robots, sc.n_groups) == (n, m) == (big.n_robots, big.n_groups)
        assert sc.arena_size == big.arena_size == pytest.approx((math.sqrt(80 * n),) * 2)
        assert sc.n_robots / (sc.arena_size[0] * sc.arena_size[1]) == pytest.approx(
            easy5.n_robots / (easy5.arena_size[0] * easy5.arena_size[1])
        )
        assert sc.goal_tolerance == easy5.goal_tolerance == 1.0 and sc.u_max == easy5.u_max
        assert list(sc.turning_radius) == [easy5.turning_radius[0]] * n
    i = LADDER_ORDER.index
    assert i("StressBot-ObstaclesEasy-v0") < i("StressBot-Random14Easy-v0") < i("StressBot-Random30Easy-v0")
    assert i("StressBot-Random30Easy-v0") < i("StressBot-Random5-v0")
