"""stressbot_gym.usage: key:value parsing as data, one-line errors, did-you-mean hints."""

from __future__ import annotations

import io

import pytest

from stressbot_gym.usage import UsageError, did_you_mean, parse_key_values, report_usage_error


def test_parse_key_values_reads_yaml_values():
    got = parse_key_values(["a:1", "b:[1,2]", "c:3e-4", "d:text", "e:", "f:{x: 1}"], "--x")
    assert got == {"a": 1, "b": [1, 2], "c": 3e-4, "d": "text", "e": None, "f": {"x": 1}}
    assert parse_key_values(None, "--x") == {}


@pytest.mark.parametrize("item", ["novalue", ":1"])
def test_parse_key_values_needs_key_and_colon(item):
    with pytest.raises(UsageError, match="key:value"):
        parse_key_values([item], "--env-kwargs")


def test_parse_key_values_never_builds_objects():
    with pytest.raises(UsageError, match="cannot parse"):
        parse_key_values(["a:!!python/object/apply:os.system ['true']"], "--hyperparams")
    with pytest.raises(UsageError, match="cannot parse"):
        parse_key_values(["a:[1,"], "--hyperparams")


def test_errors_are_one_line():
    out = io.StringIO()
    assert report_usage_error("tool.py", "first\n  second", out) == 2
    assert out.getvalue() == "tool.py: error: first second\n"
    assert did_you_mean("learnig_rate", ["learning_rate", "gamma"]) == " (did you mean 'learning_rate'?)"
    assert did_you_mean("zzz", ["gamma"]) == ""
