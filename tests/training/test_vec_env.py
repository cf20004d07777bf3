"""train.py's vector envs: the batched env (the default) trains exactly what DummyVecEnv trains."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from stressbot_gym.integrations.sb3 import StressBotSB3VecEnv
from stressbot_gym.training.config import build_config
from stressbot_gym.training.trainer import Trainer


def _trained(tmp_path: Path, algo: str, vec_env: str, steps: int, hyperparams: list[str]) -> Trainer:
    config = build_config(
        algo=algo,
        env="StressBot-OneRobot-v0",
        n_envs=4,
        vec_env=vec_env,
        seed=3,
        total_steps=steps,
        eval_episodes=0,
        hyperparams=hyperparams,
    )
    trainer = Trainer(config, tmp_path / vec_env, progress=False)
    trainer.build_new()
    trainer.model.learn(steps)
    return trainer


def _assert_same_parameters(a: Trainer, b: Trainer) -> None:
    pa, pb = a.model.policy.state_dict(), b.model.policy.state_dict()
    assert list(pa) == list(pb)
    for name in pa:
        assert torch.equal(pa[name], pb[name]), name


@pytest.mark.parametrize(
    ("algo", "hyperparams"),
    [
        # VecNormalize too: its statistics see the same observations and rewards
        ("ppo", ["n_steps:64", "batch_size:64", "n_epochs:2", "normalize:true"]),
        ("dqn", ["learning_starts:100", "buffer_size:2000", "batch_size:32", "train_freq:4"]),
    ],
)
@pytest.mark.slow
def test_batched_and_dummy_train_the_same_model(algo, hyperparams, tmp_path):
    """Same seed, bit-equal envs: the same episodes, so the same gradients and parameters, bit for bit.

    OneRobot's 50-step limit makes both time-limit truncations (bootstrapped from
    ``terminal_observation``) and goal terminations happen inside the run.
    """
    with (
        _trained(tmp_path, algo, "batched", 1024, hyperparams) as batched,
        _trained(tmp_path, algo, "dummy", 1024, hyperparams) as dummy,
    ):
        assert isinstance(batched.venv.unwrapped, StressBotSB3VecEnv)
        assert batched.model.num_timesteps == dummy.model.num_timesteps == 1024
        _assert_same_parameters(batched, dummy)
        if algo == "ppo":
            for stat in ("mean", "var"):
                np.testing.assert_array_equal(
                    getattr(batched.vecnormalize.obs_rms, stat), getattr(dummy.vecnormalize.obs_rms, stat)
                )
        else:  # the replay buffers hold the same transitions
            for key in ("observations", "actions", "rewards", "dones", "timeouts"):
                np.testing.assert_array_equal(
                    getattr(batched.model.replay_buffer, key), getattr(dummy.model.replay_buffer, key)
                )
        # and the episode statistics agree: lengths exactly; returns to float32 precision, since
        # VecMonitor sums the float32 rewards SB3 passes on and Monitor the env's float64 ones (rounded)
        ends = [
            sorted((int(e["l"]), float(e["r"])) for e in t.model.ep_info_buffer) for t in (batched, dummy)
        ]
        assert [n for n, _ in ends[0]] == [n for n, _ in ends[1]] and ends[0]
        np.testing.assert_allclose([r for _, r in ends[0]], [r for _, r in ends[1]], rtol=1e-5, atol=1e-5)


def test_default_is_batched_and_every_kind_is_accepted():
    assert build_config().vec_env == "batched"
    for kind in ("batched", "dummy", "subproc"):
        assert build_config(vec_env=kind, env="StressBot-OneRobot-v0").vec_env == kind


@pytest.mark.parametrize("kind", ["batched", "dummy", "subproc"])
@pytest.mark.slow
def test_dry_run_builds_each_kind_and_writes_nothing(kind, tmp_path, capsys):
    import train

    out = tmp_path / "run"
    argv = ["--env", "StressBot-TwoRobots-Discrete-v0", "--n-envs", "2", "--vec-env", kind, "--out", str(out)]
    assert train.main([*argv, "--dry-run", "--no-progress"]) == 0
    assert f"2 {kind} envs" in capsys.readouterr().out
    assert not out.exists()
