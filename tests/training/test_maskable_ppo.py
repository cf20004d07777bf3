"""MaskablePPO on the EgoSafe RL option ids: smoke training, resume, data-only model files, and a model
acting on the native env exactly as on the wrapped training env (SB3Policy builds the same stack)."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("sb3_contrib")

import train
from stressbot_gym import model_files
from stressbot_gym.agents.sb3_policy import SB3Policy
from stressbot_gym.model_files import inspect_model, load_model, read_metadata
from stressbot_gym.training.config import build_config

NATIVE = "StressBot-ThreeRobots-v0"
EGO = "StressBot-ThreeRobots-EgoSafe-v0"
FAST = ["--algo", "maskable_ppo", "--env", EGO, "--n-envs", "4", "--eval-freq", "256", "--eval-episodes", "2"]
FAST += ["--checkpoint-freq", "256", "--no-progress"]
FAST += ["--hyperparams", "n_steps:64", "batch_size:64", "n_epochs:1"]


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    """A 512-step smoke training run (two rollouts of 4 envs x 64 steps)."""
    out = tmp_path_factory.mktemp("mppo") / "run"
    assert train.main([*FAST, "-n", "512", "--out", str(out)]) == 0
    return out


def test_smoke_training_writes_a_data_only_maskable_model(run):
    from sb3_contrib import MaskablePPO

    cfg = json.loads((run / "config.json").read_text())
    assert (cfg["algo"], cfg["env_id"], cfg["train_env_id"], cfg["adapter"]) == (
        "maskable_ppo", NATIVE, EGO, "discrete"
    )  # fmt: skip
    rows = (run / "evaluations.csv").read_text().splitlines()
    assert rows[0].startswith("step,success_rate") and [r.split(",")[0] for r in rows[1:]] == ["256", "512"]
    for name in ("model.zip", "best_model.zip"):
        mf = inspect_model(run / name)  # no trust needed: nothing pickled
        assert not mf.legacy and mf.algo == "maskable_ppo"
        model, meta, _ = load_model(run / name)
        assert isinstance(model, MaskablePPO) and meta["train_env_id"] == EGO
    with zipfile.ZipFile(run / "model.zip") as zf:
        assert ":serialized:" not in zf.read("data").decode()


def test_resume_continues_a_maskable_run(run, tmp_path):
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(run, copy)
    argv = ["--resume", str(copy), "--total-steps", "768", "--eval-episodes", "2", "--no-progress"]
    assert train.main(argv) == 0
    assert read_metadata(copy / "model.zip")["num_timesteps"] == 768


def test_a_native_id_means_its_egosafe_id_and_adapter_ids_are_refused(capsys):
    cfg = build_config(algo="maskable_ppo", env=NATIVE, total_steps=64, n_envs=1, vec_env="dummy")
    assert (cfg.env_id, cfg.train_env_id) == (NATIVE, EGO)
    from stressbot_gym.training.runs import default_run_dir

    assert default_run_dir(cfg).name == f"maskable_ppo_{EGO}_s0"
    argv = ["--algo", "maskable_ppo", "--env", "StressBot-ThreeRobots-Discrete-v0", "--dry-run"]
    assert train.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "needs action masks" in err and EGO in err


def test_batched_falls_back_to_dummy_only_for_ids_it_cannot_build(monkeypatch, capsys):
    from stressbot_gym.integrations import sb3 as bsb3
    from stressbot_gym.training.trainer import Trainer

    def refuse(env_id, n, **kw):
        raise NotImplementedError(f"no batched env for {env_id}")

    monkeypatch.setattr(bsb3, "make_sb3_vec_env", refuse)
    cfg = build_config(algo="maskable_ppo", env=EGO, total_steps=64, n_envs=2, vec_env="batched")
    trainer = Trainer(cfg, Path("unused"), progress=False)
    venv = trainer._make_venv()
    try:
        from stable_baselines3.common.vec_env import DummyVecEnv

        assert isinstance(venv, DummyVecEnv) and venv.num_envs == 2
        venv.reset()
        assert venv.env_method("action_masks")[0].dtype == bool
    finally:
        venv.close()
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "training on dummy envs" in err
    # A native adapter id is the batched env's own: a failure there is a real error, not a fallback.
    cfg = build_config(algo="ppo", env="StressBot-ThreeRobots-Discrete-v0", total_steps=64, n_envs=2)
    with pytest.raises(NotImplementedError):
        Trainer(cfg, Path("unused"), progress=False)._make_venv()


def test_model_file_round_trip_and_convert(tmp_path):
    from sb3_contrib import MaskablePPO

    env = gym.make(EGO)
    model = MaskablePPO("MlpPolicy", env, n_steps=32, batch_size=32, n_epochs=1, seed=3)
    model.learn(32)
    meta = {"algo": "maskable_ppo", "env_id": NATIVE, "train_env_id": EGO, "adapter": "discrete", "n_bins": 7}
    model_files.save_model(model, tmp_path / "a.zip", meta)
    again, got, _ = load_model(tmp_path / "a.zip")
    obs = np.stack([env.observation_space.sample() for _ in range(50)])
    masks = np.ones((50, env.action_space.n), dtype=bool)
    masks[:, ::2] = False
    for m in (None, masks):
        a1, _ = model.predict(obs, deterministic=True, action_masks=m)
        a2, _ = again.predict(obs, deterministic=True, action_masks=m)
        np.testing.assert_array_equal(a1, a2)
    assert got["algo"] == "maskable_ppo"
    # A plain (pickled) MaskablePPO save needs trust, and converts to the data-only format.
    model.save(tmp_path / "legacy.zip")
    with pytest.raises(model_files.UnsafeModelError):
        inspect_model(tmp_path / "legacy.zip")
    assert model_files.main(["convert", str(tmp_path / "legacy.zip"), str(tmp_path / "new.zip")]) == 2
    args = ["convert", str(tmp_path / "legacy.zip"), str(tmp_path / "new.zip"), "--trust-model"]
    assert model_files.main(args) == 0
    mf = inspect_model(tmp_path / "new.zip")
    assert mf.algo == "maskable_ppo" and not mf.legacy


def _wrapped_episode(model, seed: int, all_allowed: bool = False):
    """model.predict on the registered EgoSafe env: native (group, u applied) per step, and rewards."""
    env = gym.make(EGO)
    obs, _ = env.reset(seed=seed)
    n_bins, steps = 7, []
    while True:
        masks = env.get_wrapper_attr("action_masks")()
        masks = np.ones_like(masks) if all_allowed else masks
        a, _ = model.predict(obs, deterministic=True, action_masks=masks)
        obs, r, term, trunc, info = env.step(a)
        steps.append((int(a) // n_bins, info["u_applied"], info["u_requested"], float(r), info["collisions"]))
        if term or trunc:
            return steps


def _native_episode(policy, seed: int):
    env = policy.env  # the native env the policy was built on, as evaluate.py does
    obs, _ = env.reset(seed=seed)
    policy.reset(seed=seed)
    steps = []
    while True:
        (g, u), _ = policy.predict(obs)
        obs, r, term, trunc, info = env.step((g, u))
        steps.append((int(g), float(np.asarray(u).reshape(())), float(r), info["collisions"]))
        if term or trunc:
            return steps


def test_sb3_policy_on_the_native_env_plays_the_wrapped_episode(run):
    model, _, _ = load_model(run / "model.zip")
    for seed in (0, 1, 2):
        wrapped = _wrapped_episode(model, seed)
        policy = SB3Policy(gym.make(NATIVE), run / "model.zip")
        native = _native_episode(policy, seed)
        assert native == [(g, u, r, c) for g, u, _, r, c in wrapped], seed


def test_the_collision_aware_clip_is_part_of_the_decoded_action(run):
    """Without masks the model asks for inputs the clip cuts: the native env must get the cut input."""
    model, _, _ = load_model(run / "model.zip")
    clipped = 0
    for seed in (0, 1, 2, 3):
        wrapped = _wrapped_episode(model, seed, all_allowed=True)
        policy = SB3Policy(gym.make(NATIVE), run / "model.zip")
        policy._masks = lambda: np.ones(21, dtype=bool)
        native = _native_episode(policy, seed)
        assert native == [(g, u, r, c) for g, u, _, r, c in wrapped], seed
        clipped += sum(u < req for _, u, req, _, _ in wrapped)
        assert sum(c for *_, c in native) == 0
    assert clipped > 0, "no step exercised the clip; pick other seeds"


def test_evaluate_runs_the_egosafe_model_on_the_native_env(run, tmp_path, capsys):
    import evaluate

    out = tmp_path / "ev"
    argv = ["--env", NATIVE, "--episodes", "2", "--policies", str(run / "model.zip"), "--out", str(out)]
    assert evaluate.main([*argv, "--no-plots", "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())["summary"][0]
    assert summary["episodes"] == 2 and summary["collisions_mean"] == 0


def test_the_hyperparameter_file_covers_the_egosafe_rungs_with_rl_ablations_settings():
    from stressbot_gym.registration import LADDER_ORDER, rl_option_id
    from stressbot_gym.training.hyperparams import check_hyperparams, load_hyperparams

    # rl_ablation's settings, with 10 epochs where they measured better (docs/training.md, MaskablePPO)
    epochs = {"StressBot-ThreeRobots-v0": 10}
    for rung in LADDER_ORDER:
        ego = rl_option_id(rung, "EgoSafe")
        hp, source = load_hyperparams("maskable_ppo", ego, rung, None)
        assert source == f"maskable_ppo.yml:{ego}"
        hp = check_hyperparams("maskable_ppo", hp, source)
        want = {"n_envs": 8, "n_steps": 256, "batch_size": 256, "n_epochs": epochs.get(rung, 4),
                "learning_rate": 3e-4, "gamma": 0.99, "gae_lambda": 0.95, "ent_coef": 0.01}  # fmt: skip
        assert {k: hp[k] for k in want} == want
        assert hp["policy_kwargs"]["net_arch"] == {"pi": [64, 64], "vf": [64, 64]}
        assert 1e5 <= hp["n_timesteps"] <= 2e6
    # the LiveSafe and Live8Safe 5-robot rungs: their own entries, 10 epochs, the shipped models' budgets
    budgets = {("StressBot-Random5Easy-v0", "LiveSafe"): 1e6, ("StressBot-ObstaclesEasy-v0", "LiveSafe"): 2e6}
    budgets |= {
        ("StressBot-Random5Easy-v0", "Live8Safe"): 1e6,
        ("StressBot-ObstaclesEasy-v0", "Live8Safe"): 1e6,
    }
    for (rung, option), steps in budgets.items():
        live = rl_option_id(rung, option)
        hp, source = load_hyperparams("maskable_ppo", live, rung, None)
        assert source == f"maskable_ppo.yml:{live}"
        hp = check_hyperparams("maskable_ppo", hp, source)
        assert hp["n_epochs"] == 10 and hp["n_timesteps"] == steps and hp["n_envs"] == 8


def test_smoke_training_on_a_live8safe_rung(tmp_path):
    """The 8-step look-ahead mask trains through the batched env on a rung that can lock."""
    out = tmp_path / "live8"
    fast = [a if a != EGO else "StressBot-Random5Easy-Live8Safe-v0" for a in FAST]
    assert train.main([*fast, "-n", "256", "--out", str(out)]) == 0
    cfg = json.loads((out / "config.json").read_text())
    assert (cfg["train_env_id"], cfg["vec_env"]) == ("StressBot-Random5Easy-Live8Safe-v0", "batched")
    _model, meta, _ = load_model(out / "model.zip")
    assert meta["train_env_id"] == "StressBot-Random5Easy-Live8Safe-v0"
