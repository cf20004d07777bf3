"""Side-by-side runner of the batched vector env and gymnasium's SyncVectorEnv (shared by the tests)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

INFO_KEYS = (
    "positions",
    "headings",
    "goals",
    "travel",
    "step_travel",
    "distances",
    "realised_drive",
    "realised_turn",
    "collisions",
    "at_goal",
    "is_success",
    "misfires",
    "reward_progress",
    "reward_effort",
    "reward_collision",
    "reward_success",
)
"""The info keys of the equality contract: each equal bit for bit, dtype included (docs/vector_env.md)."""


def compare_infos(ours: dict[str, Any], ref: dict[str, Any], where: str) -> None:
    for key in INFO_KEYS:
        assert key in ours, f"{where}: info lacks {key}"
        np.testing.assert_array_equal(ours["_" + key], ref["_" + key], err_msg=f"{where}: mask of {key}")
        mask = ref["_" + key]
        a, b = np.asarray(ours[key])[mask], np.asarray(ref[key])[mask]
        assert a.dtype == b.dtype, f"{where}: dtype of {key}: {a.dtype} vs {b.dtype}"
        np.testing.assert_array_equal(a, b, err_msg=f"{where}: {key}")
        assert a.tobytes() == b.tobytes(), f"{where}: {key} equal in value but not in bits (-0.0, NaN)"


def run_side_by_side(
    env_id: str,
    num_envs: int,
    steps: int,
    seed: int = 0,
    action_seed: int = 1,
    same_step: bool = False,
    **kwargs: Any,
) -> dict[str, int]:
    """Run both vector envs on the same seeds and actions, asserting the equality contract each step.

    Returns counters (contacts, episode ends, terminations) so callers can check the run exercised what
    it should.
    """
    mode = AutoresetMode.SAME_STEP if same_step else AutoresetMode.NEXT_STEP
    ours = gym.make_vec(
        env_id, num_envs, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kwargs
    )
    ref = gym.make_vec(
        env_id, num_envs, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}, **kwargs
    )
    try:
        assert ours.single_observation_space == ref.single_observation_space
        assert ours.single_action_space == ref.single_action_space
        assert ours.observation_space == ref.observation_space
        assert ours.action_space == ref.action_space
        o1, i1 = ours.reset(seed=seed)
        o2, i2 = ref.reset(seed=seed)
        assert o1.dtype == o2.dtype == np.float32
        np.testing.assert_array_equal(o1, o2, err_msg="reset obs")
        compare_infos(i1, i2, "reset")
        ours.action_space.seed(action_seed)
        counts = {"contacts": 0, "ends": 0, "successes": 0}
        for t in range(steps):
            a = ours.action_space.sample()
            r1 = ours.step(a)
            r2 = ref.step(a)
            where = f"{env_id} step {t}"
            np.testing.assert_array_equal(r1[0], r2[0], err_msg=f"{where}: obs")
            np.testing.assert_array_equal(r1[1], r2[1], err_msg=f"{where}: reward")
            np.testing.assert_array_equal(r1[2], r2[2], err_msg=f"{where}: terminated")
            np.testing.assert_array_equal(r1[3], r2[3], err_msg=f"{where}: truncated")
            compare_infos(r1[4], r2[4], where)
            if same_step and "final_obs" in r2[4]:
                done = r2[4]["_final_obs"]
                np.testing.assert_array_equal(r1[4]["_final_obs"], done)
                for i in np.flatnonzero(done):
                    np.testing.assert_array_equal(r1[4]["final_obs"][i], r2[4]["final_obs"][i])
                compare_infos(r1[4]["final_info"], r2[4]["final_info"], where + " final_info")
            counts["contacts"] += int(np.asarray(r2[4]["collisions"]).sum())
            counts["ends"] += int((r2[2] | r2[3]).sum())
            counts["successes"] += int(r2[2].sum())
        return counts
    finally:
        ours.close()
        ref.close()


# A small, crowded arena: robots hit each other, the walls, a circle and a polygon within a few steps.
CROWDED = {
    "n_robots": 6,
    "arena_size": (6.0, 6.0),
    "obstacles": [(3.0, 4.5, 0.6)],
    "polygons": [[(1.0, 1.0), (2.2, 1.2), (1.6, 2.3)]],
    "turning_radius": 0.7,
    "u_max": 2.0,
    "sample_clearance": 0.05,
}
