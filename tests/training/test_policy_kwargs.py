"""policy_kwargs is data: literals and whitelisted class names only, never evaluated (issue 10, item 5)."""

from __future__ import annotations

import pytest
import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.dqn.policies import DQNPolicy
from stable_baselines3.sac.policies import SACPolicy

import train
from stressbot_gym.training.policy_kwargs import check_policy_kwargs, policy_kwargs_objects
from stressbot_gym.usage import UsageError

PAYLOAD = "dict(net_arch=[64, 64]) if th.os.system('touch marker') == 0 else None"


@pytest.mark.parametrize(
    "value, data",
    [
        ("dict(net_arch=[64, 64])", {"net_arch": [64, 64]}),
        ("dict(net_arch=dict(pi=[64, 64], vf=[32]))", {"net_arch": {"pi": [64, 64], "vf": [32]}}),
        ("{'net_arch': [16], 'ortho_init': False}", {"net_arch": [16], "ortho_init": False}),
        ("dict(activation_fn=nn.Tanh, log_std_init=-0.5)",
         {"activation_fn": "nn.Tanh", "log_std_init": -0.5}),
        ("dict(activation_fn=th.nn.ReLU)", {"activation_fn": "nn.ReLU"}),
        ("dict(activation_fn=torch.nn.ELU)", {"activation_fn": "nn.ELU"}),
        ("dict(optimizer_class=th.optim.AdamW, optimizer_kwargs=dict(eps=1e-5, betas=(0.9, 0.99)))",
         {"optimizer_class": "optim.AdamW", "optimizer_kwargs": {"eps": 1e-5, "betas": [0.9, 0.99]}}),
        ({"net_arch": [8, 8], "activation_fn": "nn.SiLU"}, {"net_arch": [8, 8], "activation_fn": "nn.SiLU"}),
        (None, {}),
    ],
)  # fmt: skip
def test_accepted_forms_become_plain_data(value, data):
    assert check_policy_kwargs(value, ActorCriticPolicy) == data
    assert check_policy_kwargs(data, ActorCriticPolicy) == data  # checking is idempotent (config.json)


def test_names_resolve_to_whitelisted_classes():
    got = policy_kwargs_objects(
        check_policy_kwargs("dict(activation_fn=nn.Tanh, optimizer_class=th.optim.SGD)", None)
    )
    assert got == {"activation_fn": torch.nn.Tanh, "optimizer_class": torch.optim.SGD}
    from stable_baselines3.common.sb2_compat.rmsprop_tf_like import RMSpropTFLike

    assert policy_kwargs_objects(check_policy_kwargs("dict(optimizer_class=RMSpropTFLike)", None)) == {
        "optimizer_class": RMSpropTFLike
    }


@pytest.mark.parametrize(
    "value, match",
    [
        (PAYLOAD, "is not data"),
        ("__import__('os').system('touch marker')", "is not data"),
        ("dict(net_arch=[64] * 2)", "is not data"),
        ("(lambda: 1)()", "is not data"),
        ("dict(activation_fn=th.os.system)", "activation_fn must be one of"),
        ("dict(activation_fn=nn.Tanhh)", "did you mean 'nn.Tanh'"),
        ("dict(activation_fn=optim.Adam)", "activation_fn must be one of"),
        ("dict(optimizer_class=nn.ReLU)", "optimizer_class must be one of"),
        ("dict(net_arch=[64, -1])", "layer sizes"),
        ("dict(net_arch=dict(pi=[64], q=[3]))", "unknown part 'q'"),
        ("dict(net_arch=[th])", "layer sizes"),
        ("dict(log_std_init=th)", "is a name"),
        ("dict(ortho_init=1)", "true or false"),
        ("dict(net_arch=[64],", "does not parse"),
        ("dict(nett_arch=[64])", "did you mean 'net_arch'"),
        ("dict(features_extractor_class=nn.Flatten)", "not accepted"),
        ("dict(**x)", "keyword arguments only"),
        ("[64, 64]", "must be a mapping"),
        (12, "must be a mapping"),
    ],
)
def test_anything_else_is_a_clear_error(value, match):
    with pytest.raises(UsageError, match=match):
        check_policy_kwargs(value, ActorCriticPolicy)


def test_keys_are_those_of_the_policy_class():
    with pytest.raises(UsageError, match="not accepted by DQNPolicy"):
        check_policy_kwargs("dict(ortho_init=False)", DQNPolicy)
    assert check_policy_kwargs("dict(n_critics=3)", SACPolicy) == {"n_critics": 3}


def test_issue_payload_runs_nothing_through_the_cli(tmp_path, monkeypatch, capsys):
    """The issue's payload, on the command line and in a YAML file: exit 2, no marker, nothing written."""
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "run"
    assert train.main(["--hyperparams", f"policy_kwargs:{PAYLOAD}", "--out", str(out)]) == 2
    conf = tmp_path / "ppo.yml"
    conf.write_text(f'default:\n  policy_kwargs: "{PAYLOAD}"\n')
    assert train.main(["--conf-file", str(conf), "--out", str(out)]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2 and all(line.startswith("train.py: error: policy_kwargs") for line in err)
    assert not (tmp_path / "marker").exists() and not out.exists()
