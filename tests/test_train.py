"""train.py (`train.main` over stressbot_gym.training): smoke runs, save/load, resume, every bad input."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import train
from stressbot_gym.agents.sb3_policy import SB3Policy, load_model, read_metadata
from stressbot_gym.training.config import DEFAULT_ADAPTER, DEFAULT_ALGO, DEFAULT_ENV, OFF_POLICY, build_config
from stressbot_gym.training.hyperparams import build_model_kwargs, hyperparams_file, normalize_kwargs
from stressbot_gym.training.runs import default_run_dir, latest_checkpoint

ROOT = Path(__file__).resolve().parent.parent

ENV = "StressBot-OneRobot-v0"
# Tiny runs: a few hundred steps, one env, evaluations and checkpoints every 128 steps.
FAST = [
    "--env",
    ENV,
    "--n-envs",
    "1",
    "--eval-freq",
    "128",
    "--eval-episodes",
    "2",
    "--checkpoint-freq",
    "128",
]
SMALL = {
    "ppo": ["n_steps:64", "batch_size:32", "n_epochs:1"],
    "a2c": ["n_steps:16"],
    "dqn": ["learning_starts:64", "buffer_size:1000", "batch_size:32"],
    "sac": ["learning_starts:64", "buffer_size:1000", "batch_size:32"],
    "td3": ["learning_starts:64", "buffer_size:1000", "batch_size:32"],
}


def _train(out: Path, *extra: str, algo: str = "ppo", steps: int = 256) -> int:
    """``extra``: hyperparameters (``key:value``), then train.py options (``--flag value``)."""
    hps = [e for e in extra if ":" in e]
    options = [e for e in extra if ":" not in e]
    argv = ["--algo", algo, *FAST, "-n", str(steps), "--out", str(out), "--no-progress", *options]
    return train.main([*argv, "--hyperparams", *SMALL[algo], *hps])


def _evaluations(run: Path) -> list[dict]:
    with open(run / "evaluations.csv", newline="") as f:
        return list(csv.DictReader(f))


@pytest.mark.parametrize(
    ("algo", "vec_env"),
    [(a, "batched") for a in ("ppo", "a2c", "dqn", "sac", "td3")] + [("ppo", "dummy"), ("sac", "dummy")],
)
@pytest.mark.slow
def test_smoke_run_per_algorithm(algo, vec_env, tmp_path):
    run = tmp_path / algo
    assert _train(run, "--vec-env", vec_env, algo=algo, steps=300) == 0
    assert json.loads((run / "config.json").read_text())["vec_env"] == vec_env
    for name in ("config.json", "model.zip", "best_model.zip", "evaluations.csv"):
        assert (run / name).is_file(), name
    assert list((run / "tb").rglob("events.out.tfevents*")), "TensorBoard logs"
    ckpt = latest_checkpoint(run)
    assert ckpt is not None and (ckpt / "model.zip").is_file()
    assert (ckpt / "replay_buffer.npz").is_file() == (algo in OFF_POLICY)
    meta = read_metadata(run / "model.zip")
    assert meta["algo"] == algo and meta["env_id"] == ENV and meta["num_timesteps"] >= 300
    assert meta["adapter"] == DEFAULT_ADAPTER[algo]
    # the saved model runs on the native env through the policy interface
    env = gym.make(ENV)
    policy = SB3Policy(env, run / "best_model.zip")
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs)
    env.unwrapped.check_action(action)
    assert [int(r["step"]) for r in _evaluations(run)] == sorted(int(r["step"]) for r in _evaluations(run))


def test_save_load_round_trip(tmp_path):
    run = tmp_path / "run"
    assert _train(run, steps=128) == 0
    model, meta, _ = load_model(run / "model.zip")
    assert model.num_timesteps == meta["num_timesteps"] == 128
    env = gym.make(ENV)
    a = SB3Policy(env, run / "model.zip")
    b = SB3Policy(env, latest_checkpoint(run) / "model.zip")
    obs, _ = env.reset(seed=4)
    for _ in range(5):
        (g1, u1), _ = a.predict(obs)
        (g2, u2), _ = b.predict(obs)
        assert g1 == g2 and u1[0] == u2[0]
        obs, *_ = env.step((g1, u1))


@pytest.mark.parametrize("algo", ["ppo", "sac"])
@pytest.mark.slow
def test_resume_continues_the_step_count(algo, tmp_path):
    run = tmp_path / "run"
    # PPO with VecNormalize: its statistics must carry over too
    extra = ["normalize:true"] if algo == "ppo" else []
    assert _train(run, *extra, algo=algo, steps=256) == 0
    first = load_model(run / "model.zip")
    assert first[0].num_timesteps == 256
    if algo == "ppo":
        assert first[2] is not None and first[2].obs_rms.count > 256
    rows_before = _evaluations(run)
    # trained on the batched env (the default), continued on single envs: the same envs, bit for bit
    assert train.main(["--resume", str(run), "-n", "512", "--vec-env", "dummy", "--no-progress"]) == 0
    assert json.loads((run / "config.json").read_text())["vec_env"] == "dummy"
    second = load_model(run / "model.zip")
    assert second[0].num_timesteps == 512
    assert read_metadata(run / "model.zip")["num_timesteps"] == 512
    if algo == "ppo":
        assert second[2].obs_rms.count > first[2].obs_rms.count  # continued, not restarted
    rows = _evaluations(run)
    assert rows[: len(rows_before)] == rows_before and int(rows[-1]["step"]) == 512
    assert json.loads((run / "config.json").read_text())["total_steps"] == 512
    assert len(list((run / "tb").iterdir())) == 1, "resumed run logs into the same TensorBoard folder"
    if algo == "sac":  # the replay buffer holds the transitions of both segments
        ckpt = latest_checkpoint(run)
        assert ckpt.name.endswith("512")
        with np.load(ckpt / "replay_buffer.npz", allow_pickle=False) as z:  # plain arrays, no pickle
            assert int(z["pos_full"][0]) == 512 % len(z["rewards"]) or bool(z["pos_full"][1])
            assert np.count_nonzero(z["actions"].reshape(len(z["actions"]), -1).any(axis=1)) > 0


@pytest.mark.slow
def test_resume_after_ctrl_c_keeps_the_checkpoint(tmp_path):
    """A real interrupted process: SIGINT saves a checkpoint, --resume finishes the run."""
    run = tmp_path / "run"
    cmd = [sys.executable, str(ROOT / "train.py"), *FAST, "-n", "1000000", "--out", str(run), "--no-progress"]
    cmd += ["--hyperparams", *SMALL["ppo"]]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 90
    while latest_checkpoint(run) is None and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.2)
    assert latest_checkpoint(run) is not None, proc.communicate()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "python train.py --resume" in err
    done = json.loads((latest_checkpoint(run) / "state.json").read_text())["num_timesteps"]
    assert done >= 128
    target = done + 128
    assert train.main(["--resume", str(run), "-n", str(target), "--no-progress"]) == 0
    assert read_metadata(run / "model.zip")["num_timesteps"] >= target


@pytest.mark.slow
def test_cli_entry_point_prints_usage():
    out = subprocess.run([sys.executable, "train.py", "--help"], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0 and "--resume" in out.stdout and "--hyperparams" in out.stdout


# --------------------------------------------------------------------------- bad input
def _fails(capsys, argv: list[str], match: str) -> None:
    assert train.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("train.py: error:") and match in err, err


@pytest.mark.parametrize(
    "argv, match",
    [
        (["--algo", "ddpg"], "unknown algorithm 'ddpg'"),
        (["--algo", "PPOO"], "did you mean 'ppo'"),
        (["--env", "StressBot-TwoRobot-v0"], "did you mean 'StressBot-TwoRobots-v0'"),
        (["--env", "CartPole-v1"], "unknown env id"),
        (["--hyperparams", "learning_rat:0.1"], "did you mean 'learning_rate'"),
        (["--hyperparams", "n_steps"], "key:value"),
        (["--hyperparams", "seed:3"], "set by train.py"),
        (["--hyperparams", "frame_stack:4"], "rl-zoo3 only"),
        (["--algo", "dqn", "--adapter", "box"], "DQN cannot use the 'box'"),
        (["--algo", "sac", "--env", "StressBot-OneRobot-Discrete-v0"], "SAC cannot use the 'discrete'"),
        (["--env", "StressBot-OneRobot-Box-v0", "--adapter", "discrete"], "contradicts"),
        (["--env-kwargs", "n_robot:3"], "did you mean 'n_robots'"),
        (["--env-kwargs", "goal_tolerance:-1"], "goal_tolerance"),
        (["--algo", "sac", "--n-bins", "5"], "--n-bins applies"),
        (["-n", "0"], "--total-steps"),
        (["--hyperparams", "policy_kwargs:dict(net_arch=[64,"], "policy_kwargs"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, match, capsys, tmp_path):
    out = tmp_path / "run"
    _fails(capsys, [*argv, "--out", str(out), "--no-progress"], match)
    assert not out.exists(), "nothing is written on bad input"


def test_unknown_key_in_yaml_file(tmp_path, capsys):
    conf = tmp_path / "ppo.yml"
    conf.write_text("default:\n  n_steps: 64\n  learnig_rate: 0.001\n")
    _fails(capsys, ["--conf-file", str(conf), "--out", str(tmp_path / "r")], "learnig_rate")
    _fails(
        capsys, ["--conf-file", str(tmp_path / "none.yml"), "--out", str(tmp_path / "r")], "does not exist"
    )
    conf.write_text("default: [1, 2\n")
    _fails(capsys, ["--conf-file", str(conf), "--out", str(tmp_path / "r")], "cannot parse")


def test_yaml_entry_lookup_and_zoo_conventions(tmp_path):
    conf = tmp_path / "ppo.yml"
    conf.write_text(
        "default: &d\n  n_steps: 32\n  learning_rate: lin_0.001\n"
        "StressBot-OneRobot-Discrete-v0:\n  <<: *d\n  n_envs: 3\n  n_timesteps: !!float 2e3\n"
        '  policy_kwargs: "dict(net_arch=[16])"\n'
        "  normalize: \"{'norm_obs': True, 'norm_reward': False}\"\n"
    )
    cfg = build_config(env=ENV, conf_file=str(conf))
    assert cfg.n_envs == 3 and cfg.total_steps == 2000
    assert cfg.hyperparams_source.endswith("StressBot-OneRobot-Discrete-v0")
    kwargs = build_model_kwargs("ppo", cfg.hyperparams, 1)
    assert kwargs["policy_kwargs"] == {"net_arch": [16]} and kwargs["learning_rate"](0.5) == pytest.approx(
        5e-4
    )
    assert normalize_kwargs(cfg.hyperparams) == {"norm_obs": True, "norm_reward": False}
    cfg2 = build_config(env="StressBot-TwoRobots-v0", conf_file=str(conf))
    assert cfg2.hyperparams_source.endswith(":default")


def test_existing_output_folder_is_refused_and_untouched(tmp_path, capsys):
    run = tmp_path / "run"
    assert _train(run, steps=64) == 0
    before = {p: p.stat().st_mtime_ns for p in run.rglob("*") if p.is_file()}
    _fails(capsys, [*FAST, "-n", "64", "--out", str(run), "--no-progress"], "already exists")
    assert {p: p.stat().st_mtime_ns for p in run.rglob("*") if p.is_file()} == before
    # --overwrite replaces a run folder, but never a folder that is not one
    assert _train(run, "--overwrite", steps=64) == 0
    other = tmp_path / "precious"
    other.mkdir()
    (other / "thesis.tex").write_text("do not delete")
    _fails(capsys, [*FAST, "--out", str(other), "--overwrite"], "was not made by train.py")
    assert (other / "thesis.tex").read_text() == "do not delete"


def test_bad_resume(tmp_path, capsys):
    _fails(capsys, ["--resume", str(tmp_path)], "not a train.py run folder")
    run = tmp_path / "run"
    assert _train(run, steps=64) == 0
    _fails(capsys, ["--resume", str(run), "--algo", "sac"], "drop --algo")
    _fails(capsys, ["--resume", str(run), "-n", "10"], "below the")


def test_default_rung_and_algorithm_are_registered():
    assert DEFAULT_ENV in gym.registry and DEFAULT_ALGO == "ppo"
    cfg = build_config()
    assert cfg.vec_env == "batched" and cfg.train_env_id == "StressBot-TwoRobots-Discrete-v0"
    assert default_run_dir(cfg) == Path("runs/train/ppo_StressBot-TwoRobots-Discrete-v0_s0")
    assert os.path.basename(hyperparams_file("ppo", None)) == "ppo.yml"
