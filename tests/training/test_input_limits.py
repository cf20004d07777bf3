"""Issue 28: what a hyperparameter file, a ``key:value`` option or a scenario may ask for is bounded.

An alias bomb, a 5,000-digit integer, a 40,000-wide network, 100,000 envs or steps, a huge buffer,
100,000 obstacles or a 10^6-vertex polygon are refused at once, each in one line naming the limit of
:mod:`stressbot_gym.limits` (``train.py: error: ...``, exit 2), before anything is built. Includes a
hypothesis fuzz over YAML values: a clear ``UsageError`` / ``ValueError`` or success, nothing else.
"""

from __future__ import annotations

import string
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import train
from stressbot_gym import limits
from stressbot_gym.envs import StressBotEnv
from stressbot_gym.limits import LimitError
from stressbot_gym.scenarios import PAPER6
from stressbot_gym.training.hyperparams import check_hyperparams
from stressbot_gym.training.policy_kwargs import check_policy_kwargs
from stressbot_gym.usage import UsageError, parse_key_values

ENV = "StressBot-OneRobot-v0"


def _alias_bomb(levels: int, width: int, key: str = "learning_rate") -> str:
    """A YAML document whose ``default.<key>`` expands to ``width ** levels`` strings."""
    lines = ["a0: &a0 [" + ", ".join(['"lol"'] * width) + "]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]" for i in range(1, levels)]
    return "\n".join(lines) + f"\ndefault:\n  {key}: *a{levels - 1}\n"


def _conf(tmp_path: Path, body: str) -> str:
    conf = tmp_path / "conf.yml"
    conf.write_text(body)
    return str(conf)


def _one_line_error(capsys, argv: list[str], match: str, tmp_path: Path) -> str:
    out = tmp_path / "run"
    assert train.main(["--env", ENV, *argv, "--out", str(out), "--dry-run", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("train.py: error: ") and "Traceback" not in err, err
    assert match in err, err
    assert not out.exists()
    return err


# --------------------------------------------------------------------------- YAML
def test_an_alias_bomb_file_is_refused_by_its_expansion(tmp_path, capsys):
    body = _alias_bomb(9, 9)  # 9^9 = 387 million strings from under 500 bytes
    assert len(body) < 700
    _one_line_error(capsys, ["--conf-file", _conf(tmp_path, body)], "(YAML_NODES)", tmp_path)


def test_an_alias_bomb_in_hyperparams_is_refused(tmp_path, capsys):
    bomb = _alias_bomb(9, 9).split("\ndefault:")[0] + "\nx: *a8\n"
    _one_line_error(capsys, ["--hyperparams", f"learning_rate:{bomb}"], "(YAML_NODES)", tmp_path)


def test_a_large_value_within_the_limit_prints_a_short_message(tmp_path, capsys):
    """37,000 strings (about 300 KB of repr) as a learning rate: the message shows a few of them."""
    body = _alias_bomb(5, 8)
    err = _one_line_error(capsys, ["--conf-file", _conf(tmp_path, body)], "learning_rate", tmp_path)
    assert len(err) < 500, err


@pytest.mark.parametrize("where", ["file", "option"])
def test_a_5000_digit_integer_is_one_line(where, tmp_path, capsys):
    digits = "9" * 5000
    if where == "file":
        argv = ["--conf-file", _conf(tmp_path, f"default:\n  n_steps: {digits}\n")]
    else:
        argv = ["--hyperparams", f"n_steps:{digits}"]
    err = _one_line_error(capsys, argv, "(INT_DIGITS)", tmp_path)
    assert len(err) < 600, err


def test_a_31_digit_integer_is_refused_and_30_digits_pass_the_parser():
    with pytest.raises(UsageError, match="INT_DIGITS"):
        parse_key_values(["n:" + "9" * 31], "--hyperparams")
    assert parse_key_values(["n:" + "9" * 30], "--hyperparams") == {"n": 10**30 - 1}


def test_an_integer_beyond_float_range_from_a_config_is_a_usage_error():
    """config.json is JSON: its integers are not bounded by the YAML parser."""
    with pytest.raises(UsageError, match="n_steps must be an integer"):
        check_hyperparams("ppo", {"n_steps": 10**400}, "config.json")
    with pytest.raises(UsageError, match="log_std_init must be a finite number"):
        check_policy_kwargs({"log_std_init": 10**400}, None)


# --------------------------------------------------------------------------- sizes
@pytest.mark.parametrize(
    "body, match",
    [
        ("default:\n  policy_kwargs: {net_arch: [40000, 40000]}\n", "(NET_WIDTH)"),
        ("default:\n  policy_kwargs: 'dict(net_arch=[40000, 40000])'\n", "(NET_WIDTH)"),
        ("default:\n  policy_kwargs: {net_arch: {pi: [64], vf: [64, 40000]}}\n", "(NET_WIDTH)"),
        ("default:\n  policy_kwargs: {net_arch: [4096, 4096, 4096, 4096]}\n", "(NET_PARAMS)"),
        ("default:\n  policy_kwargs: {net_arch: [" + ", ".join(["8"] * 17) + "]}\n", "(NET_DEPTH)"),
        ("default:\n  n_envs: 100000\n", "(N_ENVS)"),
        ("default:\n  n_steps: 100000\n  n_envs: 64\n", "(ROLLOUT_STEPS)"),
        ("default:\n  n_steps: 100000000\n", "(ROLLOUT_STEPS)"),
        ("default:\n  batch_size: 100000000\n", "(BATCH_SIZE)"),
    ],
)
def test_sizes_a_file_asks_for_are_capped(body, match, tmp_path, capsys):
    _one_line_error(capsys, ["--conf-file", _conf(tmp_path, body)], match, tmp_path)


def test_the_rollout_of_n_envs_given_on_the_command_line_is_capped(tmp_path, capsys):
    conf = _conf(tmp_path, "default:\n  n_steps: 100000\n")  # 8 envs (the default): 800,000 steps
    err = _one_line_error(capsys, ["--conf-file", conf, "--n-envs", "64"], "(ROLLOUT_STEPS)", tmp_path)
    assert "64 x 100,000" in err and "--n-envs" in err


@pytest.mark.parametrize("algo", ["dqn", "sac"])
def test_a_huge_replay_buffer_is_refused(algo, tmp_path, capsys):
    conf = _conf(tmp_path, "default:\n  buffer_size: 1e12\n")
    _one_line_error(capsys, ["--algo", algo, "--conf-file", conf], "(BUFFER_SIZE)", tmp_path)


def test_a_huge_net_arch_on_the_command_line_is_refused(tmp_path, capsys):
    argv = ["--hyperparams", "policy_kwargs:dict(net_arch=[40000, 40000])"]
    _one_line_error(capsys, argv, "(NET_WIDTH)", tmp_path)


def test_network_limits_allow_what_they_name():
    width = [limits.NET_WIDTH] * 3  # 2 x 4096^2 = 33.6 million weights
    assert check_policy_kwargs({"net_arch": width}, None) == {"net_arch": width}
    assert check_policy_kwargs({"net_arch": [8] * limits.NET_DEPTH}, None)["net_arch"] == [8] * 16
    with pytest.raises(UsageError, match="N_CRITICS"):
        check_policy_kwargs("dict(n_critics=100000)", None)


@pytest.mark.parametrize(
    "text, match",
    [
        ("-" * 5000 + "1", "nested too deeply"),
        ("1+" * 50000 + "1", "nested too deeply"),
        ("dict(net_arch=[" + "9" * 5000 + "])", "does not parse"),
        ("dict(net_arch=[" + "9" * 40 + "])", "INT_DIGITS"),
    ],
)
def test_policy_kwargs_strings_beyond_the_parser_are_one_clear_error(text, match):
    with pytest.raises(UsageError, match=match) as info:
        check_policy_kwargs(text, None)
    assert len(str(info.value)) < 600


# --------------------------------------------------------------------------- scenarios
@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"obstacles": [(5.0, 5.0, 1.0)] * 100_000}, "OBSTACLES"),
        ({"obstacles": np.tile([5.0, 5.0, 1.0], (100_000, 1))}, "OBSTACLES"),
        ({"polygons": [[(1.0, 1.0), (2.0, 1.0), (2.0, 2.0)]] * 1000}, "POLYGONS"),
        ({"polygons": [[(1.0, 1.0)] * 10**6]}, "POLYGON_VERTICES"),
        ({"polygons": [np.ones((10**6, 2))]}, "POLYGON_VERTICES"),
    ],
)
def test_scenario_counts_are_refused_before_any_array_work(kwargs, match):
    with pytest.raises(LimitError, match=match):
        StressBotEnv(**{**PAPER6, **kwargs})


def test_too_many_obstacles_in_env_kwargs_is_one_line(tmp_path, capsys):
    circles = "[" + ",".join(["[5,5,1]"] * (limits.OBSTACLES + 1)) + "]"
    _one_line_error(capsys, ["--env-kwargs", f"obstacles:{circles}"], "(OBSTACLES)", tmp_path)


# --------------------------------------------------------------------------- fuzz
SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**1000), 10**1000),  # beyond float range, and beyond INT_DIGITS
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=20),
)
STRUCTURES = st.recursive(
    SCALARS,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=8), inner, max_size=5)
    ),
    max_leaves=30,
)
YAML_TEXT = st.text(alphabet=string.printable + "&*!|>%@`{}[]é∞\x00\ufeff", max_size=200)


@st.composite
def yaml_values(draw: st.DrawFn) -> str:
    kind = draw(st.sampled_from(["text", "flow", "block", "anchored"]))
    if kind == "text":
        return draw(YAML_TEXT)
    value = draw(STRUCTURES)
    if kind == "anchored":  # a shared value, repeated through aliases
        inner = yaml.safe_dump(value, default_flow_style=True).strip().removesuffix("...").strip()
        return f"{{a: &x {inner}, b: [*x, *x, *x]}}"
    return yaml.safe_dump(value, default_flow_style=kind == "flow")


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(raw=yaml_values(), key=st.sampled_from(["learning_rate", "n_steps", "policy_kwargs", "normalize"]))
def test_fuzz_yaml_values_are_a_clear_error_or_success(raw, key):
    try:
        limits.parse_yaml(raw, "value")
    except ValueError:
        pass
    try:
        parsed = parse_key_values([f"{key}:{raw}"], "--hyperparams")
    except UsageError:
        return
    try:  # what the option's value goes on to: the hyperparameter checks
        check_hyperparams("ppo", parsed, "--hyperparams")
    except UsageError:
        pass
