"""The curriculum (stressbot_gym.training.curriculum): padded egocentric rows, policy transfer between rungs,
and train.py --curriculum."""

from __future__ import annotations

import json

import numpy as np
import pytest

import train
from stressbot_gym.options import features
from stressbot_gym.options.wrappers import EgocentricObservation, make_rl_env
from stressbot_gym.training.curriculum import transfer_policy

SAFE = {"observation": "egocentric", "action": "discrete", "collision_aware": "clip", "mask": True}


def test_pad_robots_appends_presence_and_zero_rows():
    rows = np.arange(2 * 3 * 4, dtype=float).reshape(2, 3, 4) / 100.0  # batch 2, 3 robots, 4 features
    out = features.pad_robots(rows, 5)
    assert out.shape == (2, 5, 5)
    np.testing.assert_array_equal(out[:, :3, :4], rows)
    np.testing.assert_array_equal(out[:, :3, 4], 1.0)
    np.testing.assert_array_equal(out[:, 3:], 0.0)
    with pytest.raises(ValueError, match="n_max"):
        features.pad_robots(rows, 2)


def test_padded_rungs_share_one_space_and_keep_each_robots_features():
    three = make_rl_env("StressBot-ThreeRobots-v0", **SAFE, pad_robots=5)
    five = make_rl_env("StressBot-Random5Easy-v0", **SAFE, pad_robots=5)
    assert three.observation_space == five.observation_space and three.action_space == five.action_space
    plain = make_rl_env("StressBot-ThreeRobots-v0", **SAFE)
    a, _ = three.reset(seed=3)
    b, _ = plain.reset(seed=3)
    width = features.n_features(3)
    padded = a.reshape(5, width + 1)
    np.testing.assert_array_equal(padded[:3, :width], b.reshape(3, width))
    np.testing.assert_array_equal(padded[:, width], [1, 1, 1, 0, 0])
    assert three.observation_space.contains(a)
    assert three.get_wrapper_attr("feature_names")[-1] == "present"


def test_bad_padding_is_refused():
    with pytest.raises(ValueError, match="pad_robots"):
        make_rl_env("StressBot-Random5Easy-v0", **SAFE, pad_robots=3)
    with pytest.raises(ValueError, match="egocentric"):
        make_rl_env("StressBot-ThreeRobots-v0", pad_robots=5)
    import gymnasium as gym

    with pytest.raises(ValueError, match="pad_robots"):
        EgocentricObservation(gym.make("StressBot-ThreeRobots-v0"), pad_robots=True)


def test_transfer_copies_the_policy_between_padded_rungs_only():
    import torch
    from sb3_contrib import MaskablePPO

    torch.set_num_threads(1)

    def model(env_id, **kw):
        env = make_rl_env(env_id, **SAFE, **kw)
        return MaskablePPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=1, device="cpu")

    src = model("StressBot-ThreeRobots-v0", pad_robots=5)
    src.learn(64)
    dst = model("StressBot-Random5Easy-v0", pad_robots=5)
    transfer_policy(src, dst)
    for k, v in src.policy.state_dict().items():
        assert torch.equal(v, dst.policy.state_dict()[k])
    dst.learn(64)  # and it trains on from there
    with pytest.raises(ValueError, match="pad_robots"):
        transfer_policy(model("StressBot-ThreeRobots-v0"), model("StressBot-Random5Easy-v0"))


FAST = ["-n", "128", "--n-envs", "1", "--eval-freq", "128", "--eval-episodes", "1", "--no-progress"]
SMALL = ["--hyperparams", "n_steps:64", "batch_size:32", "n_epochs:1"]


def test_train_curriculum_smoke_reuses_finished_rungs(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["--env", "StressBot-Random5-Discrete-v0", "--curriculum", "StressBot-Random5Easy-Discrete-v0"]
    argv += ["--curriculum-steps", "64", *FAST, "--out", str(out), *SMALL]
    assert train.main(argv) == 0
    rung = tmp_path / "run.rung0"
    assert (rung / "model.zip").is_file() and (out / "model.zip").is_file()
    assert json.loads((out / "config.json").read_text())["init_from"] == str(rung)
    assert json.loads((rung / "config.json").read_text())["total_steps"] == 64
    capsys.readouterr()
    assert train.main(argv) == 0  # the same command again: every rung is already trained
    assert capsys.readouterr().out.count("already trained") == 2


def test_train_curriculum_refuses_rungs_of_other_spaces_before_writing(tmp_path, capsys):
    out = tmp_path / "run"
    argv = ["--env", "StressBot-TwoRobots-Discrete-v0", "--curriculum", "StressBot-OneRobot-Discrete-v0"]
    assert train.main([*argv, *FAST, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "spaces differ" in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and not (tmp_path / "run.rung0").exists()
    assert train.main([*argv, "--pretrain", "ncca", *FAST, "--out", str(out)]) == 2


@pytest.mark.slow
def test_ablation_curriculum_config(tmp_path):
    from benchmarks import rl_ablation as mod

    out = tmp_path / "a.csv"
    argv = ["--quick", "--env", "StressBot-Random5Easy-v0", "--configs", "ego-bin-ca-mask-pad5-cur"]
    assert mod.main([*argv, "--out", str(out), "--models", str(tmp_path / "m")]) == 0
    rows = {r["config"]: r for r in mod.read_rows(out)}
    assert set(rows) == {"ego-bin-ca-mask-pad5-cur@transfer", "ego-bin-ca-mask-pad5-cur"}
    assert rows["ego-bin-ca-mask-pad5-cur"]["steps"] == "2048"  # both rungs' steps together
