"""The batched option stack against N single ``gym.make(option id)`` envs, bit for bit, and under SB3."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from sb3_contrib import MaskablePPO
from sb3_contrib.common.maskable.utils import get_action_masks, is_masking_supported
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

from stressbot_gym.integrations.sb3 import make_sb3_vec_env
from stressbot_gym.options.vector import StressBotRLVectorEnv, is_rl_id, make_rl_vector_env
from stressbot_gym.registration import RL_ENTRY_POINT, RL_OPTIONS, RL_VECTOR_ENTRY_POINT, SPECS, rl_option_id

EGOSAFE_OPTIONS = RL_OPTIONS["EgoSafe"].kwargs()


def egosafe_id(env_id: str) -> str:
    return rl_option_id(env_id, "EgoSafe")


RUNGS = ["StressBot-ThreeRobots-v0", "StressBot-Random5Easy-v0", "StressBot-ObstaclesEasy-v0"]
VEC_ID = "StressBotTest-ThreeRobots-EgoSafeVec-v0"


@pytest.fixture(scope="module", autouse=True)
def option_ids() -> None:
    # A test id registered here with this module's vector entry point (beside the package's own).
    if VEC_ID not in gym.registry:
        gym.register(
            VEC_ID,
            entry_point=RL_ENTRY_POINT,
            vector_entry_point=RL_VECTOR_ENTRY_POINT,
            kwargs={"env_id": "StressBot-ThreeRobots-v0", **EGOSAFE_OPTIONS},
            max_episode_steps=150,
        )


def test_egosafe_ids_are_batched_option_ids() -> None:
    for spec in (s for s in SPECS if s.family != "scale"):
        eid = egosafe_id(spec.id)
        assert is_rl_id(eid) and gym.spec(eid).vector_entry_point == RL_VECTOR_ENTRY_POINT
    assert not is_rl_id("StressBot-ThreeRobots-v0")


def _info_row(info: dict[str, Any], i: int) -> dict[str, Any]:
    skip = ("final_obs", "final_info")
    return {k: v[i] for k, v in info.items() if not k.startswith("_") and k not in skip and info["_" + k][i]}


def _assert_info_equal(batched: dict[str, Any], single: dict[str, Any]) -> None:
    assert set(batched) == set(single), set(batched) ^ set(single)
    for k, v in single.items():
        np.testing.assert_array_equal(batched[k], v, err_msg=k)
        assert np.asarray(batched[k]).dtype == np.asarray(v).dtype, k


@pytest.mark.parametrize(
    ("eid", "mode"),
    [
        *((egosafe_id(r), m) for r in RUNGS for m in ("same_step", "next_step")),
        (rl_option_id("StressBot-ObstaclesEasy-v0", "PathSafe"), "same_step"),
        (rl_option_id("StressBot-ObstaclesEasy-v0", "LiveSafe"), "next_step"),
        (rl_option_id("StressBot-Random5Easy-v0", "LiveSafe"), "same_step"),
        (rl_option_id("StressBot-ObstaclesEasy-v0", "SteerSafe"), "same_step"),
        (rl_option_id("StressBot-ObstaclesEasy-v0", "Live8Safe"), "next_step"),
        (rl_option_id("StressBot-Random5Easy-v0", "Live8Safe"), "same_step"),
    ],
)
@pytest.mark.slow
def test_equals_single_wrapped_envs(eid: str, mode: str) -> None:
    _run_equal_to_singles(eid, mode)


# A wide goal tolerance, so that uniform actions reach the goals: these runs cross success terminations
# (and their autoresets), which the time-limited runs above never do.
@pytest.mark.parametrize("mode", ["same_step", "next_step"])
@pytest.mark.parametrize("option", ["EgoSafe", "Live8Safe"])
def test_equals_single_wrapped_envs_across_successes(option: str, mode: str) -> None:
    eid = rl_option_id("StressBot-ThreeRobots-v0", option)
    counts = _run_equal_to_singles(eid, mode, goal_tolerance=6.0)
    assert counts["successes"] >= 10 and counts["ends"] > counts["successes"], counts


def test_padded_rows_equal_single_wrapped_envs() -> None:
    # pad_robots is an RLOptions field, so the batched stack takes it as the single one does
    eid = egosafe_id("StressBot-ThreeRobots-v0")
    _run_equal_to_singles(eid, "same_step", pad_robots=5)
    assert make_rl_vector_env(eid, 2, pad_robots=5).single_observation_space.shape == (5 * (9 + 3),)


def _run_equal_to_singles(eid: str, mode: str, **kwargs: Any) -> dict[str, int]:
    """Step the batched stack and 4 single envs on the same seeds and uniform actions, asserting equality
    every step; returns how many episodes ended, and how many of them were successes."""
    N, limit, steps = 4, 60, 240
    venv = make_rl_vector_env(eid, N, autoreset_mode=mode, max_episode_steps=limit, **kwargs)
    singles = [gym.make(eid, max_episode_steps=limit, **kwargs) for _ in range(N)]
    obs, info = venv.reset(seed=11)
    for i, env in enumerate(singles):
        o, inf = env.reset(seed=11 + i)
        np.testing.assert_array_equal(obs[i], o)
        _assert_info_equal(_info_row(info, i), inf)
    assert venv.single_observation_space == singles[0].observation_space
    assert venv.single_action_space == singles[0].action_space
    rng = np.random.default_rng(0)
    pending = np.zeros(N, dtype=bool)  # next_step: sub-envs whose reset comes with this step
    clipped = ends = successes = 0
    for _ in range(steps):
        masks = venv.action_masks()
        for i, env in enumerate(singles):
            np.testing.assert_array_equal(masks[i], env.get_wrapper_attr("action_masks")())
        # uniform actions, blocked ones included (a masked policy would never pick those)
        a = rng.integers(0, venv.single_action_space.n, N)
        obs, rew, term, trunc, info = venv.step(a)
        for i, env in enumerate(singles):
            if pending[i]:
                o, inf = env.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, inf = env.step(int(a[i]))
                clipped += int(inf["u_applied"] < inf["u_requested"])
                successes += bool(te and inf["is_success"])
            if mode == "same_step" and (te or tr):
                np.testing.assert_array_equal(info["final_obs"][i], o)
                _assert_info_equal(_info_row(info["final_info"], i), inf)
                o, inf = env.reset()
            np.testing.assert_array_equal(obs[i], o)
            _assert_info_equal(_info_row(info, i), inf)
            assert (rew[i], bool(term[i]), bool(trunc[i])) == (r, te, tr)
            ends += te or tr
        if mode == "next_step":
            pending = term | trunc
    assert clipped > 0 and ends >= N  # blocked actions and episode ends were crossed
    return {"ends": ends, "successes": successes}


@pytest.mark.slow
def test_sb3_vec_env_equals_dummy_vec_env_and_masks() -> None:
    for rung in RUNGS:
        eid, N = egosafe_id(rung), 3
        ours = make_sb3_vec_env(eid, N, info_keys="all", max_episode_steps=45)
        ref = DummyVecEnv([lambda eid=eid: gym.make(eid, max_episode_steps=45) for _ in range(N)])
        assert is_masking_supported(ours) and is_masking_supported(ref)
        ours.seed(5)
        ref.seed(5)
        np.testing.assert_array_equal(ours.reset(), ref.reset())
        rng = np.random.default_rng(1)
        ends = 0
        for _ in range(120):
            m1, m2 = get_action_masks(ours), get_action_masks(ref)
            np.testing.assert_array_equal(m1, m2)
            # half the time a masked choice (what MaskablePPO does), else anything
            a = np.array([rng.choice(np.flatnonzero(row)) if rng.random() < 0.5 else rng.integers(row.size)
                          for row in m1])  # fmt: skip
            o1, r1, d1, i1 = ours.step(a)
            o2, r2, d2, i2 = ref.step(a)
            np.testing.assert_array_equal(o1, o2)
            np.testing.assert_array_equal(r1, r2)
            np.testing.assert_array_equal(d1, d2)
            for x, y in zip(i1, i2, strict=True):
                assert set(x) == set(y), set(x) ^ set(y)
                for k in y:
                    np.testing.assert_array_equal(x[k], y[k], err_msg=k)
            ends += int(d2.sum())
        assert ends >= N


def test_make_vec_vector_entry_point() -> None:
    envs = gym.make_vec(VEC_ID, 3, vectorization_mode="vector_entry_point")
    assert isinstance(envs, StressBotRLVectorEnv) and envs.max_episode_steps == 150
    obs, _ = envs.reset(seed=0)
    single = gym.make(VEC_ID)
    np.testing.assert_array_equal(obs[0], single.reset(seed=0)[0])
    assert envs.action_masks().shape == (3, 21)


def test_time_limit_is_the_smaller_of_both() -> None:
    eid = egosafe_id("StressBot-ThreeRobots-v0")
    assert make_rl_vector_env(eid, 1).max_episode_steps == 150
    assert make_rl_vector_env(eid, 1, max_episode_steps=20).max_episode_steps == 20
    assert make_rl_vector_env(eid, 1, max_episode_steps=500).max_episode_steps == 150


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"action": "multidiscrete"}, "action='multidiscrete'"),
        ({"action": "structured-discrete", "mask": True}, "action='structured-discrete'"),
        ({"collision_aware": "turns"}, "collision_aware='turns'"),
        ({"reward": {"shaping": 1.0}}, "reward="),
    ],
)
def test_other_options_raise_not_implemented(options: dict[str, Any], match: str) -> None:
    kw = {"env_id": "StressBot-ThreeRobots-v0", **EGOSAFE_OPTIONS, **options}
    with pytest.raises(NotImplementedError, match=match):
        StressBotRLVectorEnv(2, **kw)


def test_without_mask_or_clip() -> None:
    # the egocentric observation alone: no mask for SB3, no clip keys, still the single env's
    eid = egosafe_id("StressBot-ThreeRobots-v0")
    off = {"collision_aware": None, "mask": False}
    env = make_rl_vector_env(eid, 2, **off)
    with pytest.raises(AttributeError, match="mask"):
        env.action_masks()
    single = gym.make(eid, **off)
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs[0], single.reset(seed=0)[0])
    obs, rew, *_, info = env.step(np.array([20, 3]))
    o, r, *_ = single.step(20)
    np.testing.assert_array_equal(obs[0], o)
    assert rew[0] == r and "u_requested" not in info
    assert not is_masking_supported(make_sb3_vec_env(eid, 2, **off))


def test_maskable_ppo_trains_on_the_batched_env() -> None:
    venv = VecMonitor(make_sb3_vec_env(egosafe_id("StressBot-ThreeRobots-v0"), 8))
    model = MaskablePPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=8 * 32 * 2)
    assert model.num_timesteps >= 512


@pytest.mark.parametrize("rung", ["StressBot-ObstaclesEasy-v0", "StressBot-Random5Easy-v0"])
def test_free_inputs_kernel_equals_free_input(rung: str) -> None:
    # contact_kernels.free_inputs against options.arithmetic.free_input query by query, at inputs that end in
    # a contact, just past one (the shortened sweep is then a few ulps long) and free ones
    from stressbot_gym.options.arithmetic import free_input
    from stressbot_gym.sim import contact_kernels
    from stressbot_gym.sim.geometry import SKIN

    env = gym.make(rung).unwrapped
    sc, world = env.scenario, env.world
    static = contact_kernels.static_world(world)
    members = np.asarray(sc.members, dtype=bool)
    rng = np.random.default_rng(3)
    P, CS, rows = [], [], []
    for e in range(12):
        env.reset(seed=e)
        for _ in range(int(rng.integers(0, 30))):  # wander, so that robots meet walls and obstacles
            env.step((int(rng.integers(sc.n_groups)), np.array([rng.uniform(0, sc.u_max)])))
        cs = np.stack((np.cos(env.headings), np.sin(env.headings)), axis=-1)
        P.append(env.positions.copy())
        CS.append(cs)
        for g in range(sc.n_groups):
            top = free_input(world, env.positions, cs, members[g], sc.u_max)
            for u in (sc.u_max, top, top + SKIN * 1.0000001, top + 1.5 * SKIN, rng.uniform(0, sc.u_max)):
                rows.append((e, g, min(float(u), sc.u_max)))
    row_env = np.array([r[0] for r in rows], dtype=np.int64)
    row_group = np.array([r[1] for r in rows], dtype=np.int64)
    u = np.array([r[2] for r in rows])
    out = np.empty(len(rows))
    contact_kernels.free_inputs(np.array(P), np.array(CS), members, row_env, row_group, u, *static, out)
    want = [free_input(world, P[e], CS[e], members[g], uu) for e, g, uu in rows]
    np.testing.assert_array_equal(out, want)
    assert (out < u).sum() > len(rows) // 10  # many queries really were cut


def test_sweep_of_a_few_ulps_toward_an_obstacle() -> None:
    # Chipmunk's circle-segment query divides by the squared segment length, 0.0 here: C gives inf
    # (no hit); the compiled kernel must not raise ZeroDivisionError either, and agree with pymunk
    from stressbot_gym.sim import contact_kernels
    from stressbot_gym.sim.geometry import SKIN

    env = gym.make("StressBot-ObstaclesEasy-v0").unwrapped
    world = env.world
    cx, cy, rad = world.obstacles[0]
    R = world.robot_radius
    P = np.array([[cx - rad - R - 1.5 * SKIN, cy], [1.0, 1.0]])  # in the obstacle's broad-phase box
    D = np.array([[1e-17, 0.0], [0.0, 0.0]])
    want = world.sweep(P, D, "stop")
    n = 2
    end, frac, ncoll = np.empty((1, n, 2)), np.empty((1, n)), np.empty(1, dtype=np.int64)
    rec = (np.empty((0, 0)), np.empty((0, 0), dtype=np.int64), np.empty((0, 0), dtype=np.int64))
    order = np.tile(np.arange(n), (1, 1))
    contact_kernels.sweep_batch(
        P[None], D[None], True, *contact_kernels.static_world(world), end, frac, ncoll, *rec, order
    )
    np.testing.assert_array_equal(end[0], want.positions)
    assert ncoll[0] == len(want.contacts)
