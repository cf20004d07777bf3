"""The generalist's network: invariant to the robots' order, equivariant to the groups' labels, blind
to padding; one data-only model file that plays swarms of every size; a smoke training run."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("sb3_contrib")
import torch as th

import train
from stressbot_gym.agents.registry import GENERALIST_MODEL, NoShippedModelError, resolve
from stressbot_gym.agents.sb3_policy import SB3Policy
from stressbot_gym.limits import LimitError
from stressbot_gym.model_files import inspect_model, load_model
from stressbot_gym.networks import GROUPS, MEMBER_OFFSET, TOKEN_FEATURES, GeneralistPolicy
from stressbot_gym.options.rl_options import GENERALIST
from stressbot_gym.options.wrappers import make_rl_env
from stressbot_gym.registration import LADDER_TURNING_RADIUS

MIX = "StressBot-SmallSwarms-Generalist-v0"
FAST = ["--algo", "maskable_ppo", "--env", MIX, "--n-envs", "2", "--eval-freq", "256", "--eval-episodes", "2"]
FAST += ["--checkpoint-freq", "256", "--no-progress", "--hyperparams", "n_steps:128", "batch_size:64"]
FAST += ["n_epochs:1", "policy_kwargs:dict(embed_dim=16)"]
# Swarms the generalist never trained on: 14 and 30 robots with the ladder's dynamics, 4 and 5 groups.
LARGE = {"turning_radius": LADDER_TURNING_RADIUS, "goal_tolerance": 1.0}


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    """A 512-step smoke training run of the generalist on the mixture of small swarms."""
    out = tmp_path_factory.mktemp("generalist") / "run"
    assert train.main([*FAST, "-n", "512", "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def policy(run) -> GeneralistPolicy:
    model, _meta, _ = load_model(run / "model.zip")
    return model.policy


def _obs(env_id: str, seed: int, **kwargs) -> tuple[np.ndarray, np.ndarray, int]:
    base = gym.make(env_id, **kwargs)
    n = base.unwrapped.scenario.n_robots
    env = make_rl_env(env_id, GENERALIST, pad_robots=n, **kwargs)
    obs, _ = env.reset(seed=seed)
    return obs.reshape(n, TOKEN_FEATURES), env.action_masks(), n


def _logits(policy: GeneralistPolicy, rows: np.ndarray) -> tuple[np.ndarray, float]:
    t = th.as_tensor(rows.reshape(1, -1).astype(np.float32))
    with th.no_grad():
        logits = policy.mlp_extractor.forward_actor(t).numpy()[0]
        value = float(policy.predict_values(t)[0, 0])
    return logits, value


def test_smoke_training_writes_a_data_only_generalist(run):
    cfg = json.loads((run / "config.json").read_text())
    expected = ("maskable_ppo", "StressBot-Random5Easy-v0", MIX)  # env_id: where --seeds evaluates it
    assert (cfg["algo"], cfg["env_id"], cfg["train_env_id"]) == expected
    mf = inspect_model(run / "model.zip")  # no trust needed: nothing pickled
    assert not mf.legacy and mf.metadata["sb3"]["policy"] == "GeneralistPolicy"
    assert mf.metadata["sb3"]["policy_kwargs"] == {"embed_dim": 16}
    with zipfile.ZipFile(run / "model.zip") as zf:
        assert ":serialized:" not in zf.read("data").decode()
    model, _, _ = load_model(run / "model.zip")
    assert isinstance(model.policy, GeneralistPolicy) and model.policy.embed_dim == 16


def test_shuffling_the_robots_changes_no_logit_and_keeps_the_chosen_members(policy):
    rows, mask, n = _obs("StressBot-Random5Easy-v0", seed=4)
    logits, value = _logits(policy, rows)
    rng = np.random.default_rng(0)
    for _ in range(5):
        perm = rng.permutation(n)
        shuffled, v2 = _logits(policy, rows[perm])
        np.testing.assert_allclose(shuffled, logits, rtol=1e-5, atol=1e-5)
        assert v2 == pytest.approx(value, rel=1e-5, abs=1e-5)
        action = int(np.argmax(np.where(mask, logits, -np.inf)))
        assert action == int(np.argmax(np.where(mask, shuffled, -np.inf)))
        group = action // 7
        members = set(np.flatnonzero(rows[:, MEMBER_OFFSET + group]))
        # the chosen group's members, found in the shuffled rows, are the same robots
        assert {int(perm[i]) for i in np.flatnonzero(rows[perm][:, MEMBER_OFFSET + group])} == members


def test_padding_rows_change_nothing(policy):
    rows, _, _ = _obs("StressBot-ThreeRobots-v0", seed=1)
    logits, value = _logits(policy, rows)
    padded = np.vstack((rows, np.zeros((9, TOKEN_FEATURES), dtype=rows.dtype)))
    l2, v2 = _logits(policy, padded)
    np.testing.assert_allclose(l2, logits, rtol=1e-5, atol=1e-5)
    assert v2 == pytest.approx(value, rel=1e-5, abs=1e-5)


def test_relabelling_the_groups_permutes_their_logits(policy):
    rows, _, _ = _obs("StressBot-Random5Easy-v0", seed=2)
    logits, _ = _logits(policy, rows)
    relabel = np.array([5, 0, 7, 1, 2, 3, 4, 6])  # new column k holds old group relabel[k]
    moved = rows.copy()
    moved[:, MEMBER_OFFSET : MEMBER_OFFSET + GROUPS] = rows[:, MEMBER_OFFSET + relabel]
    l2, _ = _logits(policy, moved)
    np.testing.assert_allclose(
        l2.reshape(GROUPS, -1), logits.reshape(GROUPS, -1)[relabel], rtol=1e-5, atol=1e-5
    )


@pytest.mark.parametrize(
    ("env_id", "kwargs"),
    [
        ("StressBot-ThreeRobots-v0", {}),
        ("StressBot-Random5Easy-v0", {}),
        ("StressBot-ObstaclesEasy-v0", {}),
        ("StressBot-Random14-v0", LARGE),
        ("StressBot-Random30-v0", LARGE),
    ],
)
def test_one_model_plays_every_size(run, env_id, kwargs):
    env = gym.make(env_id, **kwargs)
    policy = SB3Policy(env, run / "model.zip")
    obs, _ = env.reset(seed=0)
    n = env.unwrapped.scenario.n_robots
    assert policy.stack.observation_space.shape == (n * TOKEN_FEATURES,)
    for _ in range(3):
        action, _ = policy.predict(obs)
        group, u = action
        assert 0 <= group < env.unwrapped.scenario.n_groups and 0.0 < float(u[0]) <= 3.5
        obs, *_ = env.step(action)


def test_refusals(run, tmp_path):
    with pytest.raises(ValueError, match="plays swarms of at most 8 groups"):
        SB3Policy(
            gym.make("StressBot-v0", n_robots=300, n_groups=9, arena_size=(200.0, 200.0)), run / "model.zip"
        )
    with pytest.raises(ValueError, match="whole 17-feature robot rows"):
        GeneralistPolicy(gym.spaces.Box(-1, 1, (20,)), gym.spaces.Discrete(56), lambda _: 3e-4)
    with pytest.raises(ValueError, match="Discrete"):
        GeneralistPolicy(gym.spaces.Box(-1, 1, (34,)), gym.spaces.Discrete(20), lambda _: 3e-4)
    # a file asking for a network wider than the limits is refused before anything is built
    bad = tmp_path / "wide.zip"
    with zipfile.ZipFile(run / "model.zip") as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "stressbot.json":
                meta = json.loads(data)
                meta["sb3"]["policy_kwargs"] = {"embed_dim": 10**7}
                data = json.dumps(meta).encode()
            dst.writestr(item, data)
    with pytest.raises(LimitError, match=r"embed_dim.*NET_WIDTH"):
        load_model(bad)


def test_the_generalist_name():
    if GENERALIST_MODEL.is_file():
        assert resolve("generalist") == str(GENERALIST_MODEL)
    else:
        with pytest.raises(NoShippedModelError, match="not shipped"):
            resolve("generalist")
