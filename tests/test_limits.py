"""The limits module: its bounded parsers, and the Security page's table (docs/security.md) kept in step."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from stressbot_gym import limits
from stressbot_gym.limits import LimitError, check_limit, parse_json, parse_yaml, short_repr

SECURITY = Path(__file__).resolve().parents[1] / "docs" / "security.md"
UNITS = {"GiB": limits.GiB, "MiB": limits.MiB, "KiB": limits.KiB}


def _public_limits() -> dict[str, int]:
    """Every limit constant of the module (upper-case ints with a docstring-style meaning)."""
    return {
        name: value
        for name, value in vars(limits).items()
        if name.isupper() and isinstance(value, int) and name not in ("KiB", "MiB", "GiB")
    }


def _security_table() -> dict[str, int]:
    section = SECURITY.read_text(encoding="utf-8")
    assert section.startswith("# Security\n")
    rows = {}
    for name, shown in re.findall(r"^\| `([A-Z_]+)` \| ([^|]+) \|", section, flags=re.M):
        number, _, unit = shown.strip().partition(" ")
        rows[name] = int(number.replace(",", "")) * UNITS.get(unit, 1)
    return rows


def test_the_security_page_table_lists_every_limit_with_its_value():
    assert _security_table() == _public_limits()


def test_the_limits_are_far_above_what_the_project_uses():
    assert limits.MODEL_MEMBER_BYTES <= limits.MODEL_TOTAL_BYTES
    assert limits.JSONL_LINE_BYTES < limits.JSONL_BYTES
    assert limits.NET_WIDTH**2 * 2 <= limits.NET_PARAMS  # two hidden layers of the widest width fit


def test_check_limit_names_the_value_the_limit_and_its_name():
    check_limit(10, 10, "x", "X")
    with pytest.raises(LimitError, match=r"^the width is 11, above the limit of 10 \(X\)$"):
        check_limit(11, 10, "the width", "X")


@pytest.mark.parametrize(
    "text, match",
    [
        ('{"a": NaN}', "NaN is not a JSON number"),
        ('{"a": Infinity}', "Infinity is not a JSON number"),
        ('{"a": 1e400}', "out of range"),
        ('{"a": ' + "9" * 5000 + "}", "Python refuses"),
        ("[" * 200_000 + "]" * 200_000, "JSON_DEPTH"),
        ("[" * 65 + "]" * 65, "nested more than 64 levels deep"),
        ('{"a": 1', "not readable JSON"),
        (b"\xff\xfe", "not UTF-8"),
    ],
)
def test_parse_json_refuses_with_one_value_error(text, match):
    with pytest.raises(ValueError, match=match) as info:
        parse_json(text, "the file")
    assert len(str(info.value)) < 300


def test_parse_json_refuses_a_document_over_its_bytes_before_parsing():
    with pytest.raises(LimitError, match="JSON_BYTES"):
        parse_json(b"[" + b"1," * 100 + b"1]", "the file", max_bytes=100)
    deepest: list = []
    for _ in range(63):
        deepest = [deepest]
    assert parse_json("[" * 64 + "]" * 64, "ok") == deepest


def test_parse_yaml_allows_bounded_aliases_and_merge_keys():
    text = "base: &b {lr: 1.0e-3, n: 8}\nppo:\n  <<: *b\n  n: 16\nuse: [*b, *b]\n"
    value = parse_yaml(text, "conf")
    assert value["ppo"] == {"lr": 1e-3, "n": 16} and value["use"] == [value["base"]] * 2


def test_parse_yaml_refuses_an_alias_bomb_by_its_expansion():
    lines = ["a0: &a0 [" + ", ".join(['"lol"'] * 9) + "]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, 9)]
    with pytest.raises(LimitError, match="expands to more than 100,000 values"):
        parse_yaml("\n".join(lines), "conf")


@pytest.mark.parametrize(
    "text, match",
    [
        ("n: " + "9" * 31, "INT_DIGITS"),
        ("n: " + "9" * 5000, "INT_DIGITS"),
        ("a: &a [*a]", "contains itself"),
        ("[" * 65 + "]" * 65, "JSON_DEPTH"),
        ("!!python/object/apply:os.system ['true']", "cannot parse conf"),
        ("a: [1, 2", "cannot parse conf"),
    ],
)
def test_parse_yaml_refuses_with_one_value_error(text, match):
    with pytest.raises(ValueError, match=match):
        parse_yaml(text, "conf")


def test_parse_yaml_refuses_a_text_over_its_bytes():
    with pytest.raises(LimitError, match="YAML_BYTES"):
        parse_yaml("a: " + "x" * 200, "conf", max_bytes=100)


def test_short_repr_is_bounded_for_huge_and_self_containing_values():
    big = ["x" * 10_000] * 10_000
    assert len(short_repr(big)) <= 120
    loop: list = []
    loop.append(loop)
    assert len(short_repr(loop)) <= 120
    assert short_repr("abc") == "'abc'"
