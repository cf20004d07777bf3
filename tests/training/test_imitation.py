"""Learning from NC-CA (stressbot_gym.training.imitation): labels, demonstrations and their cache, BC, DAgger,
and train.py --pretrain."""

from __future__ import annotations

import json

import numpy as np
import pytest

import train
from stressbot_gym.options.wrappers import make_rl_env
from stressbot_gym.training import imitation
from stressbot_gym.training.config import EVAL_SEED_BASE, TRAIN_SEED_BASE
from stressbot_gym.training.imitation import (
    DEMO_SEED_BASE,
    Demos,
    ExpertLabeler,
    cached_demos,
    collect_demos,
    dagger,
    pretrain_policy,
)

SAFE = {"observation": "egocentric", "action": "discrete", "collision_aware": "clip", "mask": True}


def ncca(env, seed):
    from stressbot_gym.agents.ncca import NCCAPolicy

    return NCCAPolicy(env, seed=seed, check_values=False)


def _ppo(env, cls=None):
    import torch
    from stable_baselines3 import PPO

    torch.set_num_threads(1)
    return (cls or PPO)("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")


def test_demo_seeds_are_disjoint_from_evaluation_and_training_seeds():
    assert DEMO_SEED_BASE > 10_000  # held-out seeds 0..
    assert DEMO_SEED_BASE > TRAIN_SEED_BASE + 10_000 * 10_000
    assert DEMO_SEED_BASE + 100_000_000 < EVAL_SEED_BASE


def test_label_is_the_nearest_allowed_bin_of_the_experts_group():
    env = make_rl_env("StressBot-TwoRobots-v0", **SAFE)  # 2 groups x 7 bins, u = 0.5, 1.0, ..., 3.5
    lab = ExpertLabeler(env)
    assert lab.label(1, 1.1) == 7 + 1  # group 1, u = 1.0
    assert lab.label(0, 0.0) == 0  # u = 0 (hold) -> the smallest bin
    mask = np.ones(14, dtype=bool)
    mask[[8, 9, 10, 11, 12, 13]] = False  # group 1: only u = 0.5 allowed
    assert lab.label(1, 3.4, mask) == 7
    mask[7] = False  # none of group 1: the nearest bin of another group
    assert lab.label(1, 3.4, mask) == 6


def test_expert_demonstrations_are_labelled_allowed_and_deterministic():
    env = make_rl_env("StressBot-TwoRobots-v0", **SAFE)
    d = collect_demos(env, 2, ncca, progress=False)
    assert d.n_episodes == 2 and d.success.all()  # NC-CA solves TwoRobots
    assert d.obs.shape == (len(d), *env.observation_space.shape) and d.obs.dtype == np.float32
    assert d.masks[np.arange(len(d)), d.actions].all()  # every label is an allowed action
    assert d.last.sum() == 2 and d.last[-1] and d.terminated[-1]
    # Bins u = 0.5, 1.0, ..., 3.5: an unmasked label is within half a bin, or below the first bin.
    free = d.masks.all(axis=1)
    assert free.any() and np.all(d.u_error[free] <= 0.5 + 1e-9)
    again = collect_demos(env, 2, ncca, progress=False)
    np.testing.assert_array_equal(d.obs, again.obs)
    np.testing.assert_array_equal(d.actions, again.actions)


def test_label_mode_executes_the_labels():
    env = make_rl_env("StressBot-OneRobot-v0", **SAFE)
    d = collect_demos(env, 1, ncca, execute="label", progress=False)
    env.reset(seed=DEMO_SEED_BASE)
    replay = [env.step(int(a))[0] for a in d.actions[:-1]]  # the same labels give the same states
    np.testing.assert_allclose(np.array(replay), d.obs[1:])


def test_cache_serves_prefixes_extends_and_refuses_other_settings(tmp_path, monkeypatch):
    env = make_rl_env("StressBot-OneRobot-v0", **SAFE)
    key = {"env": "StressBot-OneRobot-v0", **SAFE}
    two, path = cached_demos(env, key, 2, tmp_path, ncca, progress=False)
    assert path.suffix == ".npz" and path.is_file()
    with np.load(path, allow_pickle=False) as data:  # plain arrays and a JSON key, no pickle
        assert json.loads(str(data["key"]))["env"] == "StressBot-OneRobot-v0"
    three, _ = cached_demos(env, key, 3, tmp_path, ncca, progress=False)  # collects episode 2 only
    np.testing.assert_array_equal(three.first(2).actions, two.actions)
    assert three.n_episodes == 3 and set(three.episode) == {0, 1, 2}

    def fail(*a, **k):
        raise AssertionError("collected although cached")

    monkeypatch.setattr(imitation, "collect_demos", fail)
    one, _ = cached_demos(env, key, 1, tmp_path, ncca, progress=False)
    np.testing.assert_array_equal(one.obs, two.first(1).obs)
    with pytest.raises(ValueError, match="other settings"):
        Demos.load(path, {**key, "env": "elsewhere"})


def test_returns_are_discounted_per_episode():
    d = Demos(
        obs=np.zeros((3, 1), np.float32), actions=np.zeros(3, np.int64), masks=np.ones((3, 2), bool),
        rewards=np.array([1.0, 2.0, 4.0], np.float32), episode=np.array([0, 0, 1]),
        last=np.array([False, True, True]), terminated=np.array([False, True, True]),
        u_error=np.zeros(3), success=np.array([True, False]),
    )  # fmt: skip
    np.testing.assert_allclose(d.returns(0.5), [2.0, 2.0, 4.0])
    assert len(d.successful()) == 2


@pytest.mark.parametrize("maskable", [False, True], ids=["ppo", "maskable_ppo"])
def test_behaviour_cloning_fits_the_labels(maskable):
    import torch
    from sb3_contrib import MaskablePPO

    env = make_rl_env("StressBot-TwoRobots-v0", **SAFE)
    d = collect_demos(env, 3, ncca, progress=False)
    model = _ppo(env, MaskablePPO if maskable else None)
    first = pretrain_policy(model, d, epochs=1, progress=False)
    last = pretrain_policy(model, d, epochs=60, learning_rate=3e-3, progress=False)
    assert last["bc_loss"] < first["bc_loss"] and last["accuracy"] > 0.6
    assert last["value_loss"] < first["value_loss"]
    if maskable:  # masked cross-entropy: a forbidden action gets no probability
        i = int(np.flatnonzero(~d.masks.all(axis=1))[0]) if (~d.masks).any() else 0
        dist = model.policy.get_distribution(
            torch.as_tensor(d.obs[i : i + 1]), action_masks=d.masks[i : i + 1]
        )
        probs = dist.distribution.probs.detach().numpy()[0]
        assert np.all(probs[~d.masks[i]] == 0.0)
    else:
        with pytest.raises(ValueError, match="do not fit the model"):
            pretrain_policy(_ppo(make_rl_env("StressBot-ThreeRobots-v0", **SAFE)), d, progress=False)


@pytest.mark.slow
def test_dagger_labels_the_learners_states():
    env = make_rl_env("StressBot-OneRobot-v0", **SAFE)
    d = collect_demos(env, 1, ncca, progress=False)
    model = _ppo(env)
    pretrain_policy(model, d, epochs=2, progress=False)
    agg, history = dagger(model, env, d, ncca, rounds=1, episodes=1, epochs=2, progress=False)
    assert agg.n_episodes == 2 and len(agg) > len(d)
    assert len(history) == 1 and 0.0 <= history[0]["learner_success"] <= 1.0


# --------------------------------------------------------------------------- train.py --pretrain
FAST = ["-n", "128", "--n-envs", "1", "--eval-freq", "128", "--eval-episodes", "1", "--no-progress"]
SMALL = ["--hyperparams", "n_steps:64", "batch_size:32", "n_epochs:1"]


def test_train_pretrain_smoke_and_resume(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the demo cache goes to runs/demos of the working folder
    out = tmp_path / "run"
    argv = ["--env", "StressBot-OneRobot-Discrete-v0", "--pretrain", "ncca", "--pretrain-episodes", "2"]
    assert train.main([*argv, "--pretrain-epochs", "2", *FAST, "--out", str(out), *SMALL]) == 0
    report = json.loads((out / "pretrain.json").read_text())
    assert report["demo_episodes"] == 2 and report["expert_success"] == 1.0 and report["cloned_steps"] > 0
    config = json.loads((out / "config.json").read_text())
    assert config["pretrain"]["episodes"] == 2 and config["pretrain"]["expert"] == "ncca"
    assert list((tmp_path / "runs" / "demos").glob("ncca_*.npz"))
    assert train.main(["--resume", str(out), "-n", "192", "--no-progress"]) == 0  # no second cloning


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--pretrain", "nca"], "did you mean"),
        (["--pretrain-episodes", "3"], "need --pretrain"),
        (["--pretrain", "ncca", "--algo", "dqn"], "actor-critic"),
        (["--pretrain", "ncca", "--adapter", "box"], "Discrete"),
        (["--pretrain", "ncca", "--pretrain-episodes", "0"], ">= 1"),
    ],
)
def test_train_pretrain_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, extra, message):
    out = tmp_path / "run"
    assert train.main(["--env", "StressBot-OneRobot-v0", *extra, *FAST, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.slow
def test_ablation_bc_config_and_demos_table(tmp_path, capsys):
    from benchmarks import rl_ablation as mod

    out = tmp_path / "a.csv"
    common = ["--quick", "--env", "StressBot-TwoRobots-v0", "--demo-cache", str(tmp_path / "demos")]
    argv = [*common, "--configs", "ego-bin-ca-mask-bc", "--out", str(out), "--models", str(tmp_path / "m")]
    assert mod.main(argv) == 0
    rows = {r["config"]: r for r in mod.read_rows(out)}
    assert set(rows) == {"ego-bin-ca-mask-bc@bc", "ego-bin-ca-mask-bc"}
    assert (
        rows["ego-bin-ca-mask-bc@bc"]["steps"] == "0" and float(rows["ego-bin-ca-mask-bc"]["collisions"]) == 0
    )
    assert mod.main([*common, "--demos", "--demo-episodes", "1"]) == 0
    table = capsys.readouterr().out
    assert "| StressBot-TwoRobots-v0 | expert | 1 | 100 |" in table and "| label | 1 |" in table
