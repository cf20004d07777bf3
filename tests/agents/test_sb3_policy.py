"""SB3Policy: save/load round trip, exact adapter decoding, and refusal of bad model files."""

from __future__ import annotations

import json
import warnings
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import DQN, PPO, SAC
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

import stressbot_gym  # noqa: F401
from stressbot_gym.agents import registry
from stressbot_gym.agents.sb3_policy import SB3Policy
from stressbot_gym.envs.adapters import unwrap_adapter
from stressbot_gym.model_files import UnsafeModelError, algo_class, load_model, read_metadata, save_model

ENV = "StressBot-OneRobot-v0"


def _meta(algo: str, adapter: str, env_id: str = ENV, n_bins: int = 7) -> dict:
    return {"algo": algo, "env_id": env_id, "adapter": adapter, "n_bins": n_bins, "env_kwargs": {}}


@pytest.fixture(scope="module")
def ppo_file(tmp_path_factory) -> Path:
    env = gym.make("StressBot-OneRobot-Discrete-v0")
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(128)
    path = tmp_path_factory.mktemp("models") / "ppo_one.zip"
    save_model(model, path, _meta("ppo", "discrete"))
    return path


def _rollout(policy, env_id=ENV, seed=5, steps=15):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=seed)
    policy.reset(seed=seed)
    actions = []
    for _ in range(steps):
        action, _ = policy.predict(obs)
        g, u = env.unwrapped.check_action(action)  # a valid native action
        actions.append((g, u))
        obs, _, term, trunc, _ = env.step(action)
        if term or trunc:
            break
    return actions


def test_predict_decodes_the_model_action_exactly(ppo_file):
    env = gym.make(ENV)
    policy = SB3Policy(env, ppo_file)
    adapted = gym.make("StressBot-OneRobot-Discrete-v0")
    dec = unwrap_adapter(adapted)
    obs, _ = env.reset(seed=1)
    for _ in range(10):
        raw, _ = policy.model.predict(obs, deterministic=True)
        action, _ = policy.predict(obs)
        assert action[0] == dec.action(raw)[0] and action[1][0] == dec.action(raw)[1][0]
        obs, *_ = env.step(action)
    assert policy.info["steps"] == 10 and policy.info["inference_time"] > 0
    assert policy.info["timed_out"] is False


def test_save_load_round_trip_gives_the_same_actions(ppo_file, tmp_path):
    model, meta, vn = load_model(ppo_file)
    assert meta["algo"] == "ppo" and meta["adapter"] == "discrete" and vn is None
    again = tmp_path / "again.zip"
    save_model(model, again, meta)
    a = _rollout(SB3Policy(gym.make(ENV), ppo_file))
    b = _rollout(SB3Policy(gym.make(ENV), again))
    assert a == b and len(a) > 0
    assert read_metadata(again)["env_id"] == ENV


def test_plain_sb3_files_load_with_inferred_adapter(tmp_path):
    """Files without stressbot.json (rl-zoo3's) are pickled: refused, then read with trust_model."""
    cases = [
        (DQN, "StressBot-OneRobot-Discrete-v0", {"learning_starts": 10, "buffer_size": 500}),
        (PPO, "StressBot-OneRobot-MultiDiscrete-v0", {"n_steps": 32, "batch_size": 32}),
        (SAC, "StressBot-OneRobot-Box-v0", {"learning_starts": 10, "buffer_size": 500}),
    ]
    for cls, env_id, kw in cases:
        model = cls("MlpPolicy", gym.make(env_id), seed=0, device="cpu", **kw)
        path = tmp_path / f"{cls.__name__}.zip"
        model.save(path)
        with pytest.raises(UnsafeModelError, match="--trust-model"):
            SB3Policy(gym.make(ENV), path)
        policy = SB3Policy(gym.make(ENV), path, trust_model=True)
        assert policy.algo == cls.__name__.lower()
        assert policy.adapter.action_space == model.action_space
        assert len(_rollout(policy, steps=3)) > 0


def test_vecnormalize_statistics_are_embedded_and_used(tmp_path):
    venv = VecNormalize(DummyVecEnv([lambda: gym.make("StressBot-OneRobot-Box-v0")]), norm_reward=False)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)
    path = tmp_path / "norm.zip"
    save_model(model, path, _meta("ppo", "box"), vecnormalize=venv)
    policy = SB3Policy(gym.make(ENV), path)
    np.testing.assert_array_equal(policy.vecnormalize.obs_rms.mean, venv.obs_rms.mean)
    np.testing.assert_array_equal(policy.vecnormalize.obs_rms.var, venv.obs_rms.var)
    with zipfile.ZipFile(path) as zf:  # statistics as data, never a pickle
        assert "vecnormalize.json" in zf.namelist() and "vecnormalize.pkl" not in zf.namelist()
    np.testing.assert_array_equal(policy.vecnormalize.obs_rms.mean, venv.obs_rms.mean)
    np.testing.assert_array_equal(policy.vecnormalize.obs_rms.var, venv.obs_rms.var)
    obs, _ = gym.make(ENV).reset(seed=2)
    raw, _ = model.predict(venv.normalize_obs(obs[None])[0], deterministic=True)
    (g, u), _ = policy.predict(obs)
    g_raw, u_raw = policy.adapter.action(raw)
    assert g == g_raw and u[0] == u_raw[0]


def test_missing_file():
    with pytest.raises(FileNotFoundError, match="does not exist"):
        SB3Policy(gym.make(ENV), "no/such/model.zip")


def test_corrupt_files(tmp_path, ppo_file):
    junk = tmp_path / "junk.zip"
    junk.write_bytes(b"this is not a zip file" * 10)
    with pytest.raises(ValueError, match="not an SB3 model file"):
        SB3Policy(gym.make(ENV), junk)
    truncated = tmp_path / "truncated.zip"
    truncated.write_bytes(ppo_file.read_bytes()[: ppo_file.stat().st_size // 2])
    with pytest.raises(ValueError):
        SB3Policy(gym.make(ENV), truncated)
    other = tmp_path / "other.zip"
    with zipfile.ZipFile(other, "w") as zf:
        zf.writestr("hello.txt", "not a model")
    with pytest.raises(ValueError, match="not an SB3 model file or is corrupt"):
        SB3Policy(gym.make(ENV), other)
    broken = tmp_path / "broken.zip"
    with zipfile.ZipFile(ppo_file) as src, zipfile.ZipFile(broken, "w") as dst:
        for name in src.namelist():
            data = src.read(name)
            dst.writestr(name, data[:100] if name == "policy.pth" else data)
    with pytest.raises(ValueError, match="could not be loaded"):
        SB3Policy(gym.make(ENV), broken)


def test_model_for_another_env_is_refused(ppo_file):
    with pytest.raises(ValueError, match="trained for another env"):
        SB3Policy(gym.make("StressBot-TwoRobots-v0"), ppo_file)  # 16 observations, not 8
    with pytest.raises(ValueError, match="trained for another env"):  # same observations, 3 groups
        SB3Policy(gym.make("StressBot-v0", n_robots=1, n_groups=3), ppo_file)


def test_same_spaces_other_id_is_refused_unless_allowed(ppo_file):
    env = gym.make("StressBot-v0", n_robots=1, n_groups=2)  # the spaces of OneRobot, another id
    with pytest.raises(ValueError, match=r"trained on StressBot-OneRobot-v0, and is used on StressBot-v0.*"
                       r"allow_env_mismatch=True \(evaluate.py --allow-env-mismatch\)"):  # fmt: skip
        SB3Policy(env, ppo_file)
    with pytest.warns(UserWarning, match="trained on StressBot-OneRobot-v0"):
        policy = SB3Policy(env, ppo_file, allow_env_mismatch=True)
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs)
    assert env.action_space.contains(action)


def _with_metadata(src, dst, **changes):
    """``src`` with its stressbot.json metadata changed (a file someone edited or made)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for name in zin.namelist():
            data = zin.read(name)
            if name == "stressbot.json":
                data = json.dumps({**json.loads(data), **changes}).encode()
            zout.writestr(name, data)
    return dst


@pytest.mark.parametrize(
    "changes, match",
    [
        ({"env_id": "StressBot-Nope-v0"}, "trained on StressBot-Nope-v0, which is not a registered env id"),
        ({"train_env_id": "CartPole-v1"}, "trained on CartPole-v1, an id of CartPole-v1, though its env_id"),
        ({"env_id": "StressBot-TwoRobots-v0"}, "trained on StressBot-TwoRobots-v0, and is used on"),
    ],
)
def test_metadata_naming_another_or_unknown_env_is_refused(ppo_file, tmp_path, changes, match):
    crafted = _with_metadata(ppo_file, tmp_path / "crafted.zip", **changes)
    with pytest.raises(ValueError, match=match):
        SB3Policy(gym.make(ENV), crafted)


def test_registry_names_and_paths(ppo_file, tmp_path):
    assert registry.resolve("NCCA") == "ncca"
    assert registry.is_model_path("runs/x/best_model.zip") and not registry.is_model_path("random")
    assert registry.label(str(ppo_file)) == "ppo_one"
    run = tmp_path / "ppo_run_s0"
    run.mkdir()
    (run / "best_model.zip").write_bytes(ppo_file.read_bytes())
    assert registry.label(str(run / "best_model.zip")) == "ppo_run_s0/best_model"
    with pytest.raises(ValueError, match="did you mean 'random'"):
        registry.resolve("randm")
    with pytest.raises(FileNotFoundError):
        registry.resolve(str(tmp_path / "missing.zip"))
    policy = registry.make_policy(str(ppo_file), gym.make(ENV), seed=0)
    assert isinstance(policy, SB3Policy)
    with pytest.raises(ValueError, match="unknown algorithm"):
        algo_class("ddpg")


def test_shipped_default_models_match_the_default_rung():
    """The shipped models are small, data only, and run on evaluate.py's default env: the default one
    (MaskablePPO on the rung's EgoSafe id) and train.py's defaults' PPO model."""
    import evaluate
    import train

    for path, algo in ((registry.DEFAULT_MODEL, "maskable_ppo"), (registry.PPO_MODEL, train.DEFAULT_ALGO)):
        assert path.is_file(), "the default models must be shipped in stressbot_gym/models/"
        assert path.stat().st_size < 2 * 1024 * 1024
        meta = read_metadata(path)
        assert meta["env_id"] == train.DEFAULT_ENV == evaluate.DEFAULT_ENV
        assert meta["algo"] == algo
        assert meta["format"] == 2  # data only: loads without trust_model
        env = gym.make(train.DEFAULT_ENV)  # the policy reads the state of the env it is given: step that one
        policy = SB3Policy(env, path)
        obs, _ = env.reset(seed=5)
        policy.reset(seed=5)
        for _ in range(15):
            action, _ = policy.predict(obs)
            env.unwrapped.check_action(action)  # a valid native action
            obs, _, term, trunc, _ = env.step(action)
            if term or trunc:
                break


def test_stochastic_predict_is_seeded(ppo_file):
    env = gym.make(ENV)
    p = SB3Policy(env, ppo_file, seed=3, deterministic=False)
    obs, _ = env.reset(seed=0)
    p.reset(seed=11)
    a = [p.predict(obs, deterministic=None)[0] for _ in range(5)]
    p.reset(seed=11)
    b = [p.predict(obs, deterministic=None)[0] for _ in range(5)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert [x[0] for x in a] == [x[0] for x in b]


def test_an_option_model_on_an_env_never_reset_says_so():
    """An EgoSafe model reads the state of the env it was built with: unreset, one clear error."""
    import train

    built_on = gym.make(train.DEFAULT_ENV)
    policy = SB3Policy(built_on, registry.DEFAULT_MODEL)
    other = gym.make(train.DEFAULT_ENV)
    obs, _ = other.reset(seed=0)
    with pytest.raises(RuntimeError, match="no state yet; call reset"):
        policy.predict(obs)


def test_a_masked_model_can_act_behind_another_lookahead(ppo_file):
    """``lookahead`` swaps the mask of a model trained on a masked RL option id (same spaces)."""
    env = gym.make("StressBot-TwoRobots-v0")
    own = SB3Policy(env, registry.DEFAULT_MODEL)
    deep = SB3Policy(env, registry.DEFAULT_MODEL, lookahead="live8")
    assert own.stack.get_wrapper_attr("lookahead") is None  # EgoSafe: the plain collision-free mask
    assert deep.stack.get_wrapper_attr("lookahead") == "live8"
    obs, _ = env.reset(seed=3)
    deep.reset(seed=3)
    action, _ = deep.predict(obs)
    env.unwrapped.check_action(action)
    with pytest.raises(ValueError, match="masked RL option id"):
        SB3Policy(gym.make("StressBot-OneRobot-v0"), ppo_file, lookahead="live8")
    with pytest.raises(ValueError, match="mask must be"):
        SB3Policy(env, registry.DEFAULT_MODEL, lookahead="live3")
