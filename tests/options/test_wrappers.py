"""Structured action, collision-aware action and reward options: exact decoding, zero contacts, sums."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import stressbot_gym  # noqa: F401  (registers the ids)
from stressbot_gym.options.arithmetic import common_radius, free_input, max_turns, structured_input
from stressbot_gym.options.wrappers import (
    CollisionAwareAction,
    EgocentricObservation,
    RewardOptions,
    StructuredAction,
    group_free_inputs,
    make_rl_env,
)
from stressbot_gym.sim.geometry import SKIN

TWO_PI = 2.0 * math.pi
# r = 0.05 as in the paper (11 whole turns fit in u_max = 3.5) and the ladder's r = u_max / 2 pi (one turn).
PAPER_R = {"n_robots": 3, "turning_radius": 0.05, "collision": "pass", "arena_size": (200.0, 200.0)}


def _angle_diff(a: np.ndarray, b: float) -> np.ndarray:
    return np.abs((a - b + math.pi) % TWO_PI - math.pi)


def _all_actions(env: StructuredAction) -> list:
    if env.form == "discrete":
        return list(range(int(env.action_space.n)))
    return [np.array(a) for a in np.ndindex(*env.action_space.nvec)]


@pytest.mark.parametrize("form", ["multidiscrete", "discrete"])
@pytest.mark.parametrize("kwargs", [PAPER_R, {"collision": "pass"}], ids=["r=0.05", "ladder"])
def test_every_discrete_action_gives_the_stated_motion(form, kwargs):
    env_id = "StressBot-v0" if kwargs is PAPER_R else "StressBot-ThreeRobots-v0"
    extra = {"starts": [[100.0, 100.0], [80.0, 80.0], [120.0, 60.0]]} if kwargs is PAPER_R else {}
    env = StructuredAction(gym.make(env_id, **kwargs, **extra), form=form, n_phi=6)
    r, u_max = env.r, env.u_max
    assert env.n_turns == max_turns(r, u_max) + 1 == (12 if kwargs is PAPER_R else 2)
    members = env.unwrapped.scenario.members
    for action in _all_actions(env):
        env.reset(seed=0)
        base = env.unwrapped
        p0, th0 = base.positions.copy(), base.headings.copy()
        _, _, _, _, info = env.step(action)
        d = info["structured"]
        g, c, phi, u = d["group"], d["c"], d["phi"], d["u"]
        assert u == pytest.approx(TWO_PI * r * c + r * phi, abs=1e-12) and 0.0 <= u <= u_max
        m = members[g]
        # members drive u along their headings and keep them; everyone else turns by phi (mod 2 pi)
        expected = p0 + u * np.stack((np.cos(th0), np.sin(th0)), axis=-1) * m[:, None]
        np.testing.assert_allclose(base.positions, expected, atol=1e-12)
        np.testing.assert_array_equal(base.headings[m], th0[m])
        assert np.all(_angle_diff(base.headings[~m] - th0[~m], phi) < 1e-9)


def test_turns_are_clipped_to_u_max_and_phi_is_kept():
    r, u_max = 0.05, 3.5
    u, c = structured_input(11, 7 * math.pi / 4, r, u_max)
    assert c == 10 and u == pytest.approx(TWO_PI * r * 10 + r * 7 * math.pi / 4) and u <= u_max
    assert structured_input(11, 0.0, r, u_max) == pytest.approx((TWO_PI * r * 11, 11))
    # the ladder's r = u_max / 2 pi: exactly one whole turn fits, at phi = 0 only
    lr = u_max / TWO_PI
    assert max_turns(lr, u_max) == 1 and structured_input(1, 0.0, lr, u_max) == (u_max, 1)
    assert structured_input(1, 1.0, lr, u_max)[1] == 0
    with pytest.raises(ValueError, match="u_max"):
        structured_input(0, 6.0, 1.0, u_max)
    with pytest.raises(ValueError, match="phi"):
        structured_input(0, TWO_PI, r, u_max)


def test_box_form_decodes_its_corners():
    env = StructuredAction(gym.make("StressBot-v0", **PAPER_R), form="box")
    env.reset(seed=0)
    assert env.action_space.shape == (5,)
    assert env.decode(np.array([0.0, 1.0, -1.0, -1.0, -1.0])) == (1, 0, 0.0)
    assert env.decode(np.array([0.0, 0.0, 0.0, 1.0, 0.0])) == (0, 11, math.pi)
    g, c, phi = env.decode(np.array([0.0, 0.0, 5.0, 9.0, 1.0]))  # out of bounds: clipped; phi 2 pi -> 0
    assert (g, c, phi) == (2, 11, 0.0)
    env.step(np.array([0.0, 0.0, 1.0, 1.0, 0.5], dtype=np.float32))
    assert env.last["c"] == max_turns(0.05, 3.5, env.last["phi"])


def test_per_robot_radii_and_too_large_radii_are_refused():
    with pytest.raises(ValueError, match="per-robot radii"):
        StructuredAction(gym.make("StressBot-v0", n_robots=3, turning_radius=[0.05, 0.06, 0.05]))
    with pytest.raises(ValueError, match="per-robot radii"):
        common_radius(np.array([0.1, 0.2]))
    with pytest.raises(ValueError, match="2 pi r <= u_max"):
        StructuredAction(gym.make("StressBot-v0", n_robots=3, turning_radius=1.0))
    with pytest.raises(ValueError, match="form"):
        StructuredAction(gym.make("StressBot-ThreeRobots-v0"), form="tuple")


@pytest.mark.parametrize(
    "form, bad",
    [
        ("multidiscrete", np.array([3, 0, 0])),
        ("multidiscrete", np.array([0, 0])),
        ("discrete", 48),
        ("box", np.ones(4)),
    ],
)
def test_invalid_structured_actions_raise_and_change_nothing(form, bad):
    env = StructuredAction(gym.make("StressBot-ThreeRobots-v0"), form=form)
    env.reset(seed=0)
    p0, h0 = env.unwrapped.positions.copy(), env.unwrapped.headings.copy()
    with pytest.raises(ValueError, match="expected"):
        env.step(bad)
    np.testing.assert_array_equal(env.unwrapped.positions, p0)
    np.testing.assert_array_equal(env.unwrapped.headings, h0)


# --------------------------------------------------------------------------- collision-aware action
@pytest.mark.parametrize("env_id", ["StressBot-Random5Easy-v0", "StressBot-ObstaclesEasy-v0"])
@pytest.mark.parametrize("mode", ["clip", "turns"])
def test_collision_aware_random_play_never_collides(env_id, mode):
    env = CollisionAwareAction(gym.make(env_id), mode=mode)
    env.action_space.seed(0)
    env.reset(seed=0)
    limited = 0
    for _ in range(400):
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        assert info["collisions"] == 0
        assert 0.0 <= info["u_applied"] <= info["u_requested"]
        limited += info["u_applied"] < info["u_requested"]
        if mode == "turns" and info["heading_kept"]:
            turn = TWO_PI * env.unwrapped.scenario.turning_radius[0]
            k = (info["u_requested"] - info["u_applied"]) / turn
            assert k == pytest.approx(round(k), abs=1e-9)
        if terminated or truncated:
            env.reset()
    assert limited > 0  # random play does run into things, so the option was exercised


def test_free_input_stops_just_short_of_a_wall():
    env = gym.make("StressBot-OneRobot-v0", starts=[[5.0, 5.0]], headings=0.0, goals=[[1.0, 1.0]])
    env.reset(seed=0)
    base = env.unwrapped
    members = base.scenario.members[1]  # G2 drives the robot
    cs = np.array([[1.0, 0.0]])
    assert free_input(base.world, base.positions, cs, members, 3.5) == 3.5  # 5 units to the wall
    free = free_input(base.world, np.array([[8.0, 5.0]]), cs, members, 3.5)
    assert 2.0 - 1e-6 < free < 2.0  # stops short of the wall at x = 10
    assert free_input(base.world, np.array([[10.0, 5.0]]), cs, members, 3.5) == 0.0
    assert (
        free_input(base.world, np.array([[10.0 - SKIN / 4, 5.0]]), -cs, members, 3.5) == 3.5
    )  # driving away


def test_collision_aware_passes_free_actions_unchanged():
    plain = gym.make("StressBot-ThreeRobots-v0")
    aware = CollisionAwareAction(gym.make("StressBot-ThreeRobots-v0"))
    plain.reset(seed=4)
    aware.reset(seed=4)
    for _ in range(30):
        action = (1, np.array([0.3]))
        _, _, _, _, info = aware.step(action)
        if info["u_applied"] != info["u_requested"]:
            break
        plain.step(action)
        np.testing.assert_array_equal(plain.unwrapped.positions, aware.unwrapped.positions)


# --------------------------------------------------------------------------- reward options
def test_reward_parts_shaping_telescopes_and_effort_is_eq8():
    env = RewardOptions(
        gym.make("StressBot-ThreeRobots-v0"), shaping=1.0, paper_effort=0.5, contact=2.0, gamma=1.0
    )
    _, info = env.reset(seed=2)
    base = env.unwrapped
    n_members = base.scenario.members.sum(axis=1)
    phi0 = -base.distances.sum()
    total, terminated = 0.0, False
    rng = np.random.default_rng(0)
    for _ in range(40):
        g, u = int(rng.integers(3)), float(rng.uniform(0, 3.5))
        _, reward, terminated, truncated, info = env.step((g, np.array([u])))
        parts = {k[len("reward_") :]: v for k, v in info.items() if k.startswith("reward_")}
        assert set(parts) >= {
            "progress",
            "effort",
            "collision",
            "success",
            "shaping",
            "paper_effort",
            "contact",
        }
        assert reward == pytest.approx(sum(parts.values()))
        assert parts["paper_effort"] == pytest.approx(-0.5 * n_members[g] * u)
        assert parts["contact"] == -2.0 * info["collisions"]
        total += parts["shaping"]
        if terminated or truncated:
            break
    phi_end = 0.0 if terminated else -base.distances.sum()
    assert total == pytest.approx(phi_end - phi0)
    with pytest.raises(ValueError, match="gamma"):
        RewardOptions(gym.make("StressBot-ThreeRobots-v0"), gamma=0.0)


def test_default_reward_options_leave_the_reward_unchanged():
    plain, opt = gym.make("StressBot-TwoRobots-v0"), RewardOptions(gym.make("StressBot-TwoRobots-v0"))
    plain.reset(seed=1)
    opt.reset(seed=1)
    for g in (0, 1, 0, 1):
        a = (g, np.array([2.0]))
        assert plain.step(a)[1] == opt.step(a)[1]


# --------------------------------------------------------------------------- composition, check_env, training
COMBOS = {
    "ego-structured-ca": {"observation": "egocentric", "action": "structured", "collision_aware": "clip"},
    "structured-discrete-turns": {"action": "structured-discrete", "collision_aware": "turns"},
    "structured-box-shaping": {"action": "structured-box", "reward": {"shaping": 1.0}},
    "egou-discrete": {"observation": "egocentric", "scale": "u_max", "action": "discrete"},
}


@pytest.mark.parametrize("name", sorted(COMBOS))
def test_check_env_on_composed_ids(name):
    env_id = f"StressBotTest-{name}-v0"
    if env_id not in gym.registry:
        gym.register(
            env_id,
            entry_point="stressbot_gym.options.wrappers:make_rl_env",
            kwargs={"env_id": "StressBot-ThreeRobots-v0", **COMBOS[name]},
        )
    env = gym.make(env_id)
    with pytest.warns(UserWarning):  # gymnasium notes that the env is wrapped
        check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)


def test_make_rl_env_rejects_unknown_options():
    with pytest.raises(ValueError, match="observation"):
        make_rl_env("StressBot-ThreeRobots-v0", observation="pixels")
    with pytest.raises(ValueError, match="action"):
        make_rl_env("StressBot-ThreeRobots-v0", action="tuple")
    with pytest.raises(ValueError, match="mode"):
        make_rl_env("StressBot-ThreeRobots-v0", collision_aware="maybe")


@pytest.mark.parametrize("name", sorted(COMBOS))
def test_smoke_training(name):
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    env = make_rl_env("StressBot-ThreeRobots-v0", **COMBOS[name])
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=128)
    assert model.num_timesteps == 128
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)
    obs, reward, *_ = env.step(action)
    assert env.observation_space.contains(obs) and np.isfinite(reward)


def test_smoke_training_dqn_structured_discrete():
    import torch
    from stable_baselines3 import DQN

    torch.set_num_threads(1)
    env = make_rl_env("StressBot-ThreeRobots-v0", observation="egocentric", action="structured-discrete")
    model = DQN("MlpPolicy", env, learning_starts=32, buffer_size=1000, seed=0, device="cpu")
    model.learn(total_timesteps=128)
    assert model.num_timesteps == 128 and model.replay_buffer.size() == 128
    obs, _ = env.reset(seed=0)
    action, _ = model.predict(obs, deterministic=True)
    assert env.action_space.contains(action)


def test_egocentric_wrapper_reads_the_base_state_anywhere_in_the_stack():
    env = EgocentricObservation(CollisionAwareAction(gym.make("StressBot-ThreeRobots-v0")))
    obs, _ = env.reset(seed=0)
    obs2, *_ = env.step((0, np.array([1.0])))
    assert obs.shape == obs2.shape == env.observation_space.shape


@pytest.mark.slow
def test_ablation_script_quick_run_is_resumable(tmp_path, capsys):
    from benchmarks import rl_ablation as mod

    out = tmp_path / "a.csv"
    argv = ["--quick", "--configs", "ego-bin", "--out", str(out), "--models", str(tmp_path / "m")]
    assert mod.main(argv) == 0
    rows = mod.read_rows(out)
    assert [r["config"] for r in rows] == ["ego-bin", "ego-bin+shield"]
    assert float(rows[1]["collisions"]) == 0.0  # the shield removes every contact
    assert mod.main(argv) == 0  # finished runs are not repeated
    assert len(mod.read_rows(out)) == 2
    assert mod.main([*argv, "--sampled"]) == 0  # the saved tensors load back (weights only, no pickle)
    assert "ego-bin@sampled" in [r["config"] for r in mod.read_rows(out)]
    assert "| ego-bin+shield |" in capsys.readouterr().out


# --------------------------------------------------------------------------- action masks
@pytest.mark.parametrize("action", ["discrete", "structured-discrete"])
def test_masked_actions_are_never_cut_and_never_collide(action):
    # ThreeRobots has a group with no member (it turns everyone), so some action is always free.
    env = make_rl_env("StressBot-ThreeRobots-v0", action=action, collision_aware="clip", mask=True)
    rng = np.random.default_rng(0)
    env.reset(seed=5)
    blocked = fallback = 0
    for _ in range(300):
        mask = env.get_wrapper_attr("action_masks")()
        assert mask.shape == (env.action_space.n,) and mask.any()
        blocked += not mask.all()
        a = int(rng.choice(np.flatnonzero(mask)))
        g, u = env.unwrapped.check_action(env.get_wrapper_attr("action")(a))
        fits = u <= group_free_inputs(env)[g]  # False only where every action is blocked
        fallback += not fits
        _, _, terminated, truncated, info = env.step(a)
        assert info["collisions"] == 0
        if fits:
            assert info["u_applied"] == info["u_requested"]  # an allowed action runs in full
        if terminated or truncated:
            env.reset()
    assert blocked > 0 and fallback == 0


def test_mask_needs_a_flat_discrete_action():
    with pytest.raises(ValueError, match="mask"):
        make_rl_env("StressBot-ThreeRobots-v0", action="structured", mask=True)


def test_smoke_training_maskable_ppo():
    import torch
    from sb3_contrib import MaskablePPO

    torch.set_num_threads(1)
    env = make_rl_env("StressBot-ThreeRobots-v0", observation="egocentric", collision_aware="clip", mask=True)
    model = MaskablePPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=128)
    obs, _ = env.reset(seed=0)
    mask = env.get_wrapper_attr("action_masks")()
    action, _ = model.predict(obs, deterministic=True, action_masks=mask)
    assert mask[int(action)]


def _locked(env, u_live: float) -> bool:
    sc = env.unwrapped.scenario
    free = group_free_inputs(env)[np.asarray(sc.members).any(axis=1)]
    return bool(np.all(free < u_live * (1.0 - 1e-9)))


def _successor(env, action: int) -> tuple[np.ndarray, np.ndarray]:
    """The nominal successor (positions, (cos, sin)) of ``action`` in ``env``'s state."""
    from stressbot_gym.options.live import nominal_successors

    base = env.unwrapped
    sc = base.scenario
    g, u = base.check_action(env.get_wrapper_attr("action")(int(action)))
    radius = np.broadcast_to(sc.turning_radius, (sc.n_robots,))
    P2, cs2 = nominal_successors(
        base.positions[None], base.headings[None], sc.members, radius, np.array([g]), np.array([u])
    )
    return P2[0, 0], cs2[0, 0]


def _lockstep(narrow_mask, wide_mask, seeds, steps, rng_seed):
    """Random play with the narrower mask's actions on two ObstaclesEasy envs in lock step.

    Yields ``(narrow env, narrow mask, wide mask, action)`` before each step, then the step's ``info``
    (the caller takes it with ``next``); checks that the narrow mask is a non-empty subset of the wide
    one and that no step collides."""
    kw = {"observation": "egocentric", "collision_aware": "clip"}
    narrow = make_rl_env("StressBot-ObstaclesEasy-v0", mask=narrow_mask, **kw)
    wide = make_rl_env("StressBot-ObstaclesEasy-v0", mask=wide_mask, **kw)
    rng = np.random.default_rng(rng_seed)
    for seed in seeds:
        narrow.reset(seed=seed)
        wide.reset(seed=seed)
        for _ in range(steps):
            m_n, m_w = narrow.get_wrapper_attr("action_masks")(), wide.get_wrapper_attr("action_masks")()
            assert m_n.any() and not (m_n & ~m_w).any()
            a = int(rng.choice(np.flatnonzero(m_n)))
            yield narrow, m_n, m_w, a
            _, _, term, trunc, info = narrow.step(a)
            wide.step(a)
            assert info["collisions"] == 0
            yield info
            if term or trunc:
                break


@pytest.mark.slow
def test_live_mask_keeps_the_swarm_unlocked_one_step_ahead():
    narrowed = checked = 0
    walk = _lockstep("live", True, range(4), 120, 1)
    for env, m_live, m_free, a in walk:
        u_live = env.get_wrapper_attr("u_live")
        decoded = [env.get_wrapper_attr("action")(i)[1] for i in range(env.action_space.n)]
        assert u_live == min(float(u[0]) for u in decoded if u[0] > 0)  # the smallest positive bin
        narrowed += int((m_free & ~m_live).any())
        P2, cs2 = _successor(env, a)
        info = next(walk)
        if info["u_applied"] == info["u_requested"]:  # not a fallback cut by the clip
            np.testing.assert_allclose(P2, env.unwrapped.positions, atol=1e-9)
            np.testing.assert_allclose(cs2[:, 0], np.cos(env.unwrapped.headings), atol=1e-9)
        if m_live.sum() < m_free.sum():
            assert not _locked(env, u_live)  # the shield was active: no lock after its pick
            checked += 1
    assert narrowed > 0 and checked > 0


def test_steerable_mask_narrows_the_live_one_and_keeps_blocked_robots_turnable():
    from stressbot_gym.options.live import _free
    from stressbot_gym.sim.contact_kernels import static_world

    narrower = checked = 0
    walk = _lockstep("steerable", "live", range(3), 100, 2)
    for env, m_steer, m_live, _a in walk:
        assert env.get_wrapper_attr("lookahead") == "steerable"
        u_live = env.get_wrapper_attr("u_live")
        sc = env.unwrapped.scenario
        members = np.asarray(sc.members, dtype=bool)
        static = static_world(env.unwrapped.world)
        narrower += int((m_live & ~m_steer).any())
        if (m_live & ~m_steer).any():
            # every action it keeps leaves each blocked robot outside some free group
            for kept in np.flatnonzero(m_steer):
                P2, cs2 = (np.ascontiguousarray(x[None]) for x in _successor(env, kept))
                group_free = _free(static, P2, cs2, members, u_live, True)[0] >= u_live
                robot_free = _free(static, P2, cs2, np.eye(sc.n_robots, dtype=bool), u_live, True)[0]
                for j in np.flatnonzero(robot_free < u_live):
                    assert (group_free & ~members[:, j]).any()
                checked += 1
        next(walk)
    assert narrower > 0 and checked > 0


def _reference_chain(static, P, th, members, radius, group, u, u_live, depth):
    """The longest chain (<= depth) of collision-free actions each reaching an unlocked state, by trying
    every action at every level (what live._ahead_kernel searches depth-first)."""
    import math

    from stressbot_gym.options.live import _free

    def cos_sin(t):
        return np.array([[[math.cos(x), math.sin(x)] for x in t]])

    nonempty = members.any(axis=1)
    free = _free(static, P[None], cos_sin(th), members, float(u.max()), True)[0]
    best = 0
    for a in range(len(u)):
        if not u[a] <= free[group[a]]:
            continue
        drive = members[group[a]]
        cs = cos_sin(th)[0]
        P2 = np.where(drive[:, None], P + u[a] * cs, P)
        th2 = np.where(drive, th, th + u[a] / radius)
        f2 = _free(static, np.ascontiguousarray(P2[None]), cos_sin(th2), members, float(u.max()), True)[0]
        if not (f2[nonempty] >= u_live).any():
            continue
        below = (
            _reference_chain(static, P2, th2, members, radius, group, u, u_live, depth - 1)
            if depth > 1
            else 0
        )
        best = max(best, 1 + below)
        if best == depth:
            break
    return best


def test_deep_live_search_finds_the_longest_chain_that_trying_every_action_finds(monkeypatch):
    """The depth-first kernel (compiled and as Python) against exhaustive search, on the states of random
    play with the plain mask on ObstaclesEasy (which locks, so short chains occur), and its node cap."""
    from stressbot_gym.options import live
    from stressbot_gym.sim.contact_kernels import static_world

    env = make_rl_env(
        "StressBot-ObstaclesEasy-v0", observation="egocentric", collision_aware="clip", mask=True
    )
    mask = env.get_wrapper_attr("action_masks")
    decoded = [env.get_wrapper_attr("action")(i) for i in range(env.action_space.n)]
    group = np.array([g for g, _ in decoded])
    u = np.array([float(np.asarray(x).reshape(())) for _, x in decoded])
    u_live = float(u.min())
    rng = np.random.default_rng(3)
    P, TH = [], []
    for seed in range(3):
        env.reset(seed=seed)
        for _ in range(60):
            P.append(env.unwrapped.positions.copy())
            TH.append(env.unwrapped.headings.copy())
            env.step(int(rng.choice(np.flatnonzero(mask()))))
    sc = env.unwrapped.scenario
    static = static_world(env.unwrapped.world)
    members = np.asarray(sc.members, dtype=bool)
    radius = np.broadcast_to(np.asarray(sc.turning_radius, dtype=np.float64), (sc.n_robots,))
    P, TH = np.array(P), np.array(TH)
    args = (static, P, TH, members, radius, group, u, u_live)
    for depth in (1, 2):
        got = live._live_ahead(*args, depth, True)
        np.testing.assert_array_equal(got, live._live_ahead(*args, depth, False))
        want = [
            _reference_chain(static, P[k], TH[k], members, radius, group, u, u_live, depth)
            for k in range(len(P))
        ]
        np.testing.assert_array_equal(got, want)
        assert (got < depth).any() and (got == depth).any()  # both kinds of state were met
    deep = live._live_ahead(*args, 6, True)
    monkeypatch.setattr(live, "MAX_NODES", 3)
    capped = live._live_ahead(*args, 6, True)
    assert (capped <= deep).all() and (capped < deep).any()
    np.testing.assert_array_equal(capped, live._live_ahead(*args, 6, True))  # the cap is deterministic
    with pytest.raises(ValueError, match="depth must be"):
        live.live_masks(
            static, P[:1], TH[:1], members, radius, group, u, np.ones((1, len(u)), bool), u_live, depth=0
        )


def test_live8_mask_narrows_the_live_one_and_never_collides():
    narrower = 0
    walk = _lockstep("live8", "live", range(3), 100, 4)
    for env, m_deep, m_live, _a in walk:
        assert env.get_wrapper_attr("lookahead") == "live8"
        narrower += int((m_live & ~m_deep).any())
        next(walk)
    assert narrower > 0


def test_live_mask_options_are_validated():
    with pytest.raises(ValueError, match="mask must be"):
        make_rl_env("StressBot-ThreeRobots-v0", mask="alive")
    with pytest.raises(ValueError, match="'live8'"):  # the message lists the depths there are
        make_rl_env("StressBot-ThreeRobots-v0", mask="live3")
    with pytest.raises(ValueError, match="lookahead must be"):
        from stressbot_gym.options.wrappers import CollisionFreeMask

        CollisionFreeMask(make_rl_env("StressBot-ThreeRobots-v0"), lookahead="always")
    env = gym.make("StressBot-ThreeRobots-LiveSafe-v0")
    env.reset(seed=0)
    assert env.get_wrapper_attr("lookahead") == "live"
    # an empty group (ThreeRobots' G1) turns everyone without contact: the live mask is the plain one
    ego = gym.make("StressBot-ThreeRobots-EgoSafe-v0")
    ego.reset(seed=0)
    np.testing.assert_array_equal(
        env.get_wrapper_attr("action_masks")(), ego.get_wrapper_attr("action_masks")()
    )


@pytest.mark.parametrize(
    "rung", ["StressBot-ObstaclesEasy-v0", "StressBot-Random14-v0", "StressBot-ThreeRobots-v0"]
)
def test_the_single_env_free_inputs_are_free_input(rung: str) -> None:
    # group_free_inputs and the clip run the compiled kernel; free_input (pymunk sweeps) is the reference,
    # also for the empty group (ThreeRobots' G1) and where robots touch after wandering
    from stressbot_gym.options.arithmetic import free_input

    env = CollisionAwareAction(gym.make(rung).unwrapped)
    base = env.unwrapped
    sc = base.scenario
    members = np.asarray(sc.members, dtype=bool)
    rng = np.random.default_rng(5)
    checked = cut = 0
    for e in range(6):
        base.reset(seed=e)
        for _ in range(int(rng.integers(0, 25))):
            base.step((int(rng.integers(sc.n_groups)), np.array([rng.uniform(0, sc.u_max)])))
        cs = np.stack((np.cos(base.headings), np.sin(base.headings)), axis=-1)
        want = [free_input(base.world, base.positions, cs, members[g], sc.u_max) for g in range(sc.n_groups)]
        np.testing.assert_array_equal(group_free_inputs(env), want)
        for g in range(sc.n_groups):
            u = float(rng.uniform(0, sc.u_max))
            _, applied = env.action((g, np.array([u])))
            assert applied[0] == free_input(base.world, base.positions, cs, members[g], u)
            checked += 1
            cut += applied[0] < u
    assert checked and cut  # some inputs really were cut
