"""RLOptions: frozen, validated once, the presets of the option ids, the docs table, the old import paths."""

from __future__ import annotations

import dataclasses
import importlib
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import stressbot_gym  # noqa: F401  (registers the ids)
from stressbot_gym.fields import options_table
from stressbot_gym.options import (
    EGO_SAFE,
    LIVE8_SAFE,
    LIVE_SAFE,
    PATH_SAFE,
    RL_PRESETS,
    STEER_SAFE,
    RLOptions,
    make_rl_env,
    wrap_rl_env,
)
from stressbot_gym.registration import RL_OPTION_IDS, RL_OPTIONS

ROOT = Path(__file__).resolve().parents[2]


def test_frozen_and_hashable() -> None:
    o = RLOptions(observation="egocentric", reward={"shaping": 1.0, "gamma": 0.9})
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.mask = True  # type: ignore[misc]
    assert o.reward == (("gamma", 0.9), ("shaping", 1.0))  # kept as sorted pairs: immutable, hashable
    assert o.reward_weights == {"gamma": 0.9, "shaping": 1.0}
    assert hash(o) == hash(RLOptions(observation="egocentric", reward={"gamma": 0.9, "shaping": 1}))
    assert RLOptions(reward={}) == RLOptions()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"observation": "pixels"}, "observation must be one of default, egocentric, egocentric-path"),
        ({"observation": np.zeros(2)}, "observation must be one of"),
        ({"collision_aware": ["clip"]}, "collision_aware must be None or"),
        ({"action": "discrte"}, r"action must be one of .*; got 'discrte' \(did you mean 'discrete'\?\)"),
        ({"collision_aware": "maybe"}, "collision_aware must be None or a CollisionAwareAction mode"),
        ({"reward": {"shapin": 1.0}}, r"unknown reward key 'shapin' \(did you mean 'shaping'\?\)"),
        ({"reward": {"shaping": float("nan")}}, "reward shaping must be a finite number"),
        ({"reward": {"gamma": 0.0}}, "need 0 < gamma <= 1"),
        ({"reward": [1, 2]}, "reward must be a mapping"),
        ({"scale": "metres"}, "length scale must be one of"),
        ({"scale": -1.0}, "length scale must be one of"),
        ({"scale": True}, "length scale must be one of"),
        ({"n_bins": 0}, "n_bins must be a positive integer"),
        ({"n_bins": 7.0}, "n_bins must be a positive integer"),  # as the adapters refuse it
        ({"n_phi": 2.5}, "n_phi must be a positive integer"),
        ({"n_phi": float("inf")}, "n_phi must be a positive integer"),
        ({"mask": "live3"}, "mask must be False, True or one of 'live', 'live2', 'live4', 'live8'"),
        ({"mask": 1}, "mask must be"),
        (
            {"mask": True, "action": "structured"},
            "mask=True needs action 'discrete' or 'structured-discrete'",
        ),
        ({"pad_robots": 5}, "pad_robots needs an egocentric observation"),
        ({"pad_robots": 0, "observation": "egocentric"}, "pad_robots must be a positive integer"),
    ],
)
def test_every_field_is_checked_with_a_message_naming_it(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        RLOptions(**kwargs)


def test_whole_numbers_are_normalised_as_the_wrappers_take_them() -> None:
    o = RLOptions(n_bins=np.int64(5), n_phi=4.0, observation="egocentric", pad_robots=5.0)
    assert (type(o.n_bins), type(o.n_phi), type(o.pad_robots)) == (int, int, int)
    assert o == RLOptions(n_bins=5, n_phi=4, observation="egocentric", pad_robots=5)


def test_unknown_keys_name_the_nearest_option() -> None:
    with pytest.raises(
        TypeError, match=r"unexpected keyword argument 'colision_aware' \(did you mean 'collision_aware'"
    ):
        RLOptions.from_kwargs({"colision_aware": "clip"})
    with pytest.raises(TypeError, match="did you mean 'mask'"):
        wrap_rl_env(gym.make("StressBot-ThreeRobots-v0"), masks=True)
    with pytest.raises(TypeError, match="options must be an RLOptions or None, got 'egocentric'"):
        make_rl_env("StressBot-ThreeRobots-v0", "egocentric")  # the old positional form
    opts, rest = RLOptions.split({"mask": "live", "n_robots": 4}, EGO_SAFE)
    assert opts == LIVE_SAFE and rest == {"n_robots": 4}


def test_kwargs_are_the_changes_from_the_defaults() -> None:
    assert RLOptions().kwargs() == {}
    assert EGO_SAFE.kwargs() == {"observation": "egocentric", "collision_aware": "clip", "mask": True}
    o = RLOptions(reward={"shaping": 2.0}, scale=3.0, n_phi=4)
    assert o.kwargs() == {"reward": {"shaping": 2.0}, "scale": 3.0, "n_phi": 4}
    for preset in (*RL_PRESETS.values(), o):
        assert RLOptions(**preset.kwargs()) == preset


def test_presets_are_distinct_named_instances_and_the_registered_options() -> None:
    named = {"EgoSafe": EGO_SAFE, "LiveSafe": LIVE_SAFE, "Live8Safe": LIVE8_SAFE, "SteerSafe": STEER_SAFE,
             "PathSafe": PATH_SAFE}  # fmt: skip
    assert RL_PRESETS == named and RL_OPTIONS is RL_PRESETS
    assert all(isinstance(p, RLOptions) for p in RL_PRESETS.values())
    assert len(set(RL_PRESETS.values())) == len(RL_PRESETS)  # no two presets alike
    assert {p.mask for p in (EGO_SAFE, LIVE_SAFE, LIVE8_SAFE, STEER_SAFE)} == {
        True,
        "live",
        "live8",
        "steerable",
    }
    assert PATH_SAFE.observation == "egocentric-path" and PATH_SAFE.mask is True
    for env_id, (native, option) in RL_OPTION_IDS.items():
        spec = gym.spec(env_id)
        opts, rest = RLOptions.split(spec.kwargs)
        assert opts == RL_OPTIONS[option] and rest == {"env_id": native, **gym.spec(native).kwargs}


def test_make_rl_env_takes_a_preset_and_keyword_changes() -> None:
    a = make_rl_env("StressBot-ThreeRobots-v0", LIVE_SAFE, n_robots=3)
    b = gym.make("StressBot-ThreeRobots-LiveSafe-v0")
    c = make_rl_env("StressBot-ThreeRobots-v0", EGO_SAFE, mask="live")
    for env in (a, b, c):
        assert env.get_wrapper_attr("lookahead") == "live"
    obs = [env.reset(seed=3)[0] for env in (a, b, c)]
    np.testing.assert_array_equal(obs[0], obs[1])
    np.testing.assert_array_equal(obs[0], obs[2])
    with pytest.raises(ValueError, match="mask must be"):
        gym.make("StressBot-ThreeRobots-EgoSafe-v0", mask="alive")


def test_the_docs_table_is_the_fields() -> None:
    # docs/rl.md holds this table (tests/test_docs.py checks every page's generated tables)
    assert (
        "<!-- options-table stressbot_gym.options.rl_options.RLOptions -->"
        in (ROOT / "docs" / "rl.md").read_text()
    )
    table = options_table(RLOptions)
    names = [row.split("`")[1] for row in table.splitlines()[2:]]
    assert names == list(RLOptions.names()) and len(names) == 10
    assert all(f.metadata["doc"] and f.metadata["values"] for f in dataclasses.fields(RLOptions))


@pytest.mark.parametrize(
    ("old", "new", "names"),
    [
        ("stressbot_gym.structured", "stressbot_gym.options.wrappers",
         ["make_rl_env", "wrap_rl_env", "CollisionFreeMask", "EgocentricObservation", "StructuredAction",
          "CollisionAwareAction", "RewardOptions", "group_free_inputs", "OBSERVATIONS", "ACTION_FORMS",
          "DEFAULT_N_PHI"]),
        ("stressbot_gym.features", "stressbot_gym.options.features",
         ["egocentric_features", "feature_names", "length_scale", "pad_robots", "ARENA", "DEFAULT_CAP"]),
        ("stressbot_gym.envs.adapters", "stressbot_gym.envs.adapters",
         ["DiscreteAction", "MultiDiscreteAction", "BoxAction", "make_adapted", "wrap", "ADAPTERS"]),
        ("stressbot_gym.options", "stressbot_gym.options.wrappers", ["make_rl_env", "CollisionFreeMask"]),
    ],
)  # fmt: skip
def test_old_import_paths_still_work(old: str, new: str, names: list[str]) -> None:
    a, b = importlib.import_module(old), importlib.import_module(new)
    for name in names:
        assert getattr(a, name) is getattr(b, name), name


def test_import_stressbot_gym_stays_light() -> None:
    # registering the option ids makes RLOptions; the wrappers, geometry, path tables and numba load on use
    heavy = ("numba", "pymunk", "scipy", "stressbot_gym.options.wrappers")
    code = f"import sys, stressbot_gym; print(sorted(m for m in {heavy!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_ids_registered_with_the_old_entry_point_still_batch() -> None:
    from stressbot_gym.options.vector import is_rl_id, make_rl_vector_env

    old = "StressBotTest-ThreeRobots-OldPath-v0"
    if old not in gym.registry:
        gym.register(old, entry_point="stressbot_gym.structured:make_rl_env",
                     kwargs={"env_id": "StressBot-ThreeRobots-v0", **EGO_SAFE.kwargs()})  # fmt: skip
    assert is_rl_id(old)
    venv = make_rl_vector_env(old, 2)
    obs, _ = venv.reset(seed=4)
    np.testing.assert_array_equal(obs[0], gym.make(old).reset(seed=4)[0])
