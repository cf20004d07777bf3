"""Every hyperparameter value is checked by key before anything is built or written."""

from __future__ import annotations

import pytest

from stressbot_gym.training.hyperparams import build_model_kwargs, check_hyperparams, normalize_kwargs
from stressbot_gym.usage import UsageError


@pytest.mark.parametrize(
    "algo, hp, match",
    [
        ("ppo", {"learning_rate": "abc"}, "learning_rate must be a positive number or lin_<number>"),
        ("ppo", {"learning_rate": "lin_abc"}, "learning_rate"),
        ("ppo", {"learning_rate": -1}, "learning_rate"),
        ("ppo", {"gamma": [1, 2]}, "gamma must be a number >= 0 and <= 1"),
        ("ppo", {"gamma": 1.5}, "gamma"),
        ("ppo", {"n_envs": "abc"}, "n_envs must be an integer >= 1"),
        ("ppo", {"n_timesteps": "abc"}, "n_timesteps must be an integer >= 1"),
        ("ppo", {"n_timesteps": 2.5}, "n_timesteps"),
        ("ppo", {"n_steps": 0}, "n_steps must be an integer >= 1"),
        ("ppo", {"n_steps": True}, "n_steps"),
        ("ppo", {"batch_size": float("nan")}, "batch_size"),
        ("ppo", {"ent_coef": float("inf")}, "ent_coef"),
        ("ppo", {"normalize_advantage": "yes"}, "true or false"),
        ("ppo", {"normalize": "{'norm_obs': 1"}, "normalize must be a bool or a mapping"),
        ("ppo", {"normalize": {"norm_ob": True}}, "did you mean 'norm_obs'"),
        ("ppo", {"policy": "MlpPolicyy"}, "did you mean 'MlpPolicy'"),
        ("ppo", {"noise_type": "normal"}, "applies to SAC and TD3"),
        ("ppo", {"rollout_buffer_class": "x"}, "names a class"),
        ("sac", {"ent_coef": "automatic"}, "'auto', 'auto_<number>' or a number"),
        ("sac", {"train_freq": [1, "steps"]}, "train_freq"),
        ("sac", {"action_noise": "normal"}, "use noise_type"),
        ("td3", {"noise_type": "gaussian"}, "noise_type must be one of"),
        ("td3", {"noise_std": -0.1}, "noise_std"),
        ("dqn", {"exploration_final_eps": 2}, "exploration_final_eps"),
        ("dqn", {"replay_buffer_kwargs": {"handle_timeout_termination": "x"}}, "true or false"),
    ],
)
def test_bad_values_name_the_key(algo, hp, match):
    with pytest.raises(UsageError, match=match):
        check_hyperparams(algo, hp, "test")


def test_values_are_normalised_to_plain_data():
    hp = check_hyperparams(
        "sac",
        {"n_timesteps": "2e3", "learning_rate": "1e-3", "ent_coef": "auto_0.1", "train_freq": [4, "episode"],
         "n_envs": 2.0, "policy_kwargs": "dict(net_arch=[32])", "noise_type": None},
        "test",
    )  # fmt: skip
    assert hp["n_timesteps"] == 2000 and isinstance(hp["n_timesteps"], int)
    assert hp["learning_rate"] == pytest.approx(1e-3) and hp["ent_coef"] == "auto_0.1"
    assert hp["n_envs"] == 2 and hp["policy_kwargs"] == {"net_arch": [32]}
    kwargs = build_model_kwargs("sac", hp, 2)
    assert kwargs["train_freq"] == (4, "episode") and "n_envs" not in kwargs and "n_timesteps" not in kwargs


def test_schedules_and_normalize():
    hp = check_hyperparams("ppo", {"learning_rate": "lin_0.001", "clip_range": "lin_0.2", "gamma": 0.9}, "t")
    kwargs = build_model_kwargs("ppo", hp, 1)
    assert kwargs["learning_rate"](0.5) == pytest.approx(5e-4) and kwargs["clip_range"](1.0) == pytest.approx(
        0.2
    )
    assert normalize_kwargs(hp) is None
    assert normalize_kwargs({**hp, "normalize": True}) == {"gamma": 0.9}
    assert normalize_kwargs({"normalize": "{'norm_reward': False}"}) == {"norm_reward": False}


def test_noise_for_td3():
    hp = check_hyperparams("td3", {"noise_type": "ornstein-uhlenbeck", "noise_std": 0.3}, "t")
    noise = build_model_kwargs("td3", hp, 2)["action_noise"]
    assert type(noise).__name__ == "OrnsteinUhlenbeckActionNoise"
