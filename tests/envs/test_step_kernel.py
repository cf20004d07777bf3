"""Issue 25: the compiled step (``contact.step_single``) against the numpy / pymunk reference step.

The single env steps through the batched env's kernels, so the batched-vs-sync tests no longer
compare two implementations.  This file keeps an independent one: the env's former numpy step
(``CollisionWorld.sweep`` with pymunk's obstacle queries, numpy's ``mod``, ``cos``, ``hypot`` and
sums, the observation encoder, Python's ``sum`` of the reward parts), written out below, must give
the same bits as the env, step by step, for every native id and for contacts, ``"pass"`` /
``"terminate"``, polygons and the uncertainty options.
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from vector_harness import CROWDED

from stressbot_gym.envs import StressBotEnv, encode_observation
from stressbot_gym.registration import registered_ids
from stressbot_gym.scenarios import REWARD_PARTS
from stressbot_gym.sim.dynamics import TWO_PI


def reference_step(env: StressBotEnv, group: int, u: float, rng: np.random.Generator) -> dict[str, Any]:
    """The step of ``env`` from its current state, computed the former way (``rng``: a copy of its
    generator, for the uncertainty options' draws)."""
    sc = env.scenario
    if env._exact:
        drive, dtheta = u * env._drive_unit[group], u / env._turn_radius[group]
        misfire = np.zeros(sc.n_robots, dtype=bool)
    else:
        act = sc.actuation(rng, env._members[group], u, env.true_turning_radius, group=group, robot=sc.robot)
        drive, dtheta, misfire = act.drive, act.dtheta, act.misfire
    cos_sin = np.empty((sc.n_robots, 2))
    np.cos(env.headings, out=cos_sin[:, 0])
    np.sin(env.headings, out=cos_sin[:, 1])
    sweep = env.world.sweep(env.positions, drive[:, None] * cos_sin, sc.collision)
    headings = np.mod(env.headings + dtheta, TWO_PI)
    realised = drive * sweep.fraction
    d = env.goals - sweep.positions
    dist = np.hypot(d[:, 0], d[:, 1])
    at_goal = dist <= sc.goal_tolerance
    success = float(at_goal.all())
    raw = (env._dist_sum - float(dist.sum()), -float(realised.sum()), -float(sweep.n_collisions), success)
    parts = [float(sc.reward_weights[p]) * v for p, v in zip(REWARD_PARTS, raw, strict=True)]
    clip = sc.collision == "pass"
    return {
        "obs": encode_observation(sweep.positions, headings, env.goals, sc.arena_size, clip=clip),
        "reward": sum(parts),
        "terminated": raw[3] > 0 or (sc.collision == "terminate" and sweep.n_collisions > 0),
        "positions": sweep.positions,
        "headings": headings,
        "distances": dist,
        "at_goal": at_goal,
        "realised_drive": realised,
        "realised_turn": dtheta,
        "misfires": misfire,
        "collisions": np.int64(sweep.n_collisions),
        "travel": np.float64(env.travel + float(realised.sum())),
        "reward_parts": parts,
        "contacts": sweep.contacts,
    }


def check_against_reference(env: StressBotEnv, steps: int, seed: int) -> int:
    """Step ``env`` with random actions, each step compared with :func:`reference_step`; returns the
    number of contact events seen."""
    actions = np.random.default_rng(seed)
    env.reset(seed=seed)
    contacts = 0
    for k in range(steps):
        group = int(actions.integers(env.scenario.n_groups))
        u = float(actions.uniform(0.0, env.scenario.u_max))
        want = reference_step(env, group, u, copy.deepcopy(env.np_random))
        obs, reward, terminated, _, info = env.step((group, np.array([u])))
        where = f"step {k}"
        assert obs.tobytes() == want["obs"].tobytes() and obs.dtype == want["obs"].dtype, where
        assert type(reward) is float and reward == want["reward"], where
        assert np.float64(reward).tobytes() == np.float64(want["reward"]).tobytes(), where
        assert terminated is want["terminated"], where
        for key in ("positions", "headings", "distances", "at_goal", "realised_drive", "realised_turn"):
            a, b = info[key], want[key]
            assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), (where, key)
        assert info["misfires"].tobytes() == want["misfires"].tobytes(), where
        assert info["collisions"] == want["collisions"] and info["travel"] == want["travel"], where
        assert [info["reward_parts"][p] for p in REWARD_PARTS] == want["reward_parts"], where
        assert info["contacts"] == want["contacts"], where
        contacts += int(info["collisions"])
        if terminated:
            env.reset()
    return contacts


@pytest.mark.parametrize("env_id", registered_ids())
def test_every_native_id_steps_as_the_reference(env_id: str) -> None:
    n = gym.spec(env_id).kwargs.get("n_robots", 6)
    env = gym.make(env_id, detailed_info=True).unwrapped
    check_against_reference(env, 40 if n > 100 else 150, seed=3)


@pytest.mark.parametrize("collision", ["stop", "pass", "terminate"])
def test_contacts_obstacles_and_polygons_step_as_the_reference(collision: str) -> None:
    env = StressBotEnv(detailed_info=True, collision=collision, **CROWDED)
    assert check_against_reference(env, 200, seed=5) > 20


@pytest.mark.parametrize(
    "option",
    [
        {"pfsm_error_rate": 0.2, "drive_noise": 0.2, "turn_noise": 0.2, "turning_radius_spread": 0.3},
        {"control": "pfsm"},
        {"control": "pfsm", "pfsm_error_rate": 0.1},
        {"headings": [-1e-20, 0.0, 1.0, 2.0, 3.0, 4.0]},
    ],
    ids=repr,
)
def test_uncertainty_options_and_fixed_headings_step_as_the_reference(option: dict[str, Any]) -> None:
    env = StressBotEnv(detailed_info=True, **{**CROWDED, **option})
    assert check_against_reference(env, 150, seed=6) > 20


def test_large_swarm_in_pass_mode_steps_as_the_reference() -> None:
    # above the sweep's small-swarm size, with crossings counted rather than stopped
    env = StressBotEnv(detailed_info=True, n_robots=40, arena_size=(25.0, 25.0), collision="pass")
    assert check_against_reference(env, 60, seed=7) > 0
