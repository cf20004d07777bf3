"""Limits on what a file or a setting someone hands in may ask for, and the bounded parsers that keep them.

A model zip, a hyperparameter YAML, a ``config.json`` or an ``episodes.jsonl`` line may come from anyone.
Each is data (never pickle or ``eval``), and each is also bounded here: in bytes before it is parsed, in
nesting depth while it is parsed, and in the sizes it may ask the tools to allocate once it is parsed.
Every limit is a named constant below; the Security page (``docs/security.md``) lists them all (a test keeps
the two in step), and breaking one is a :class:`LimitError` whose message names the limit, the value asked
for and what is allowed, which the command-line tools print as one ``tool: error:`` line (exit 2).

Nothing here imports gymnasium, torch or the policies.
"""

from __future__ import annotations

import itertools
import json
import reprlib
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import yaml

KiB = 1024
MiB = 1024 * KiB
GiB = 1024 * MiB

# --------------------------------------------------------------------------- files handed in
MODEL_MEMBER_BYTES = 256 * MiB
"""Largest uncompressed member of a model zip (``policy.pth`` of the shipped models: about 70 KiB)."""
MODEL_TOTAL_BYTES = 512 * MiB
"""Largest sum of a model zip's uncompressed members."""
MODEL_MEMBERS = 64
"""Most members in a model zip (SB3 writes 7)."""
JSON_BYTES = 16 * MiB
"""Largest JSON document read: a model's ``data`` / ``stressbot.json``, a run's ``config.json``, ..."""
JSON_DEPTH = 64
"""Deepest nesting of lists and objects in a JSON or YAML document (the project's own files use 6)."""
JSONL_LINE_BYTES = 1 * MiB
"""Longest line of an ``episodes.jsonl`` log (a row is about 1 KiB)."""
JSONL_BYTES = 1 * GiB
"""Largest ``episodes.jsonl`` log resumed."""
YAML_BYTES = 1 * MiB
"""Largest hyperparameter YAML file (the shipped ones are under 4 KiB)."""
YAML_NODES = 100_000
"""Most values in a YAML document once its aliases are expanded (the shipped files: under 500)."""
INT_DIGITS = 30
"""Most digits of an integer in a YAML value or file (Python's own limit is 4,300)."""
FOLDER_ENTRIES = 100_000
"""Most files and folders walked in a run folder (checking it for links, or for an overwrite)."""

# --------------------------------------------------------------------------- sizes a file may ask for
NET_WIDTH = 4096
"""Widest layer of a ``policy_kwargs`` ``net_arch`` (the shipped models use 64)."""
NET_DEPTH = 16
"""Most layers in one ``net_arch`` list."""
NET_PARAMS = 50_000_000
"""Most weights of the hidden layers that a ``net_arch`` asks for."""
N_ENVS = 65_536
"""Most training envs (``n_envs``): the batched vector env's limit, which holds 65,536 swarms in well under
1 GiB (``training.config.MAX_N_ENVS`` caps the dummy and subprocess kinds lower)."""
ROLLOUT_STEPS = 4_194_304
"""Most transitions in one on-policy rollout, ``n_envs x n_steps`` (2^22)."""
BUFFER_SIZE = 10_000_000
"""Most transitions in an off-policy replay buffer (``buffer_size``)."""
BATCH_SIZE = 1_048_576
"""Largest minibatch (``batch_size``)."""
OBSTACLES = 1024
"""Most circular obstacles in a scenario (the paper's scenarios have 2)."""
POLYGONS = 256
"""Most polygonal obstacles in a scenario."""
POLYGON_VERTICES = 256
"""Most vertices of one polygonal obstacle."""
N_CRITICS = 64
"""Most Q-networks of an off-policy policy (``n_critics``; SB3's default is 2): each is a whole network."""

# --------------------------------------------------------------------------- inside a model zip
SPACE_ELEMENTS = 1_000_000
"""Most elements of a ``Box``, ``MultiDiscrete`` or ``MultiBinary`` space (the shipped models: under 100)."""
SPACE_CHOICES = 1_000_000
"""Most choices of a ``Discrete`` space, and of a ``MultiDiscrete`` space's entries together (shipped: 14)."""
SPACE_DIMS = 32
"""Most dimensions of a space's shape (numpy allows 64; the shipped models use 1)."""
META_TEXT_CHARS = 200
"""Longest ``algo``, ``env_id``, ``train_env_id`` or ``adapter`` text in ``stressbot.json``."""
TENSOR_RECORDS = 4096
"""Most records in one tensor archive (``policy.pth`` ...; the shipped optimizers hold about 40)."""
ZIP_ENTRY_BYTES = 4 * KiB
"""Most central-directory bytes per allowed member of a zip (SB3's entries take under 100 bytes)."""


class LimitError(ValueError):
    """Input that breaks one of this module's limits; the message names the limit and the value."""


def check_limit(value: float, limit: float, what: str, name: str) -> None:
    """``LimitError`` when ``value`` exceeds ``limit`` (the constant ``name`` of this module)."""
    if value > limit:
        raise LimitError(f"{what} is {value:,}, above the limit of {limit:,} ({name})")


SETTING_LIMITS: dict[str, tuple[str, int]] = {
    "n_envs": ("N_ENVS", N_ENVS),
    "buffer_size": ("BUFFER_SIZE", BUFFER_SIZE),
    "batch_size": ("BATCH_SIZE", BATCH_SIZE),
}
"""The SB3 settings that size an allocation, with their limits: ``{key: (limit name, limit)}``."""


def check_settings(settings: Mapping[str, Any], what: Callable[[str], str]) -> None:
    """``LimitError`` when an integer setting of :data:`SETTING_LIMITS` in ``settings`` (hyperparameters,
    a model file's data) is above its limit; ``what(key)`` names it in the message."""
    for key, (name, limit) in SETTING_LIMITS.items():
        value = settings.get(key)
        if isinstance(value, int) and not isinstance(value, bool):
            check_limit(value, limit, what(key), name)


def check_layers(layers: Sequence[int], what: str) -> int:
    """``LimitError`` unless the hidden layer widths ``layers`` (one ``net_arch`` list) are within
    :data:`NET_DEPTH` and :data:`NET_WIDTH`; returns their weight count, for :data:`NET_PARAMS`."""
    check_limit(len(layers), NET_DEPTH, f"{what}: the number of layers", "NET_DEPTH")
    check_limit(max(layers, default=0), NET_WIDTH, f"{what}: the widest layer", "NET_WIDTH")
    return sum(a * b for a, b in itertools.pairwise(layers))


def _depth(value: Any) -> int:
    """Nesting depth of lists / tuples / dicts in ``value``, computed without recursion."""
    deepest, stack = 0, [(value, 1)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, dict):
            deepest = max(deepest, d)
            stack.extend((x, d + 1) for x in v.values())
        elif isinstance(v, list | tuple):
            deepest = max(deepest, d)
            stack.extend((x, d + 1) for x in v)
    return deepest


def _refuse_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def _finite_float(text: str) -> float:
    value = float(text)
    if value != value or value in (float("inf"), float("-inf")):
        raise ValueError(f"the number {text[:40]} is out of range")
    return value


def parse_json(data: bytes | str, what: str, max_bytes: int = JSON_BYTES, max_depth: int = JSON_DEPTH) -> Any:
    """Parse a JSON document someone handed in, within ``max_bytes`` and ``max_depth``.

    Every failure is a ``ValueError`` (:class:`LimitError` for a broken limit) naming ``what``: bad
    UTF-8, bad JSON, too large, nested too deeply, a number out of range (``1e400``, ``NaN``, a
    5,000-digit integer) or a parser that ran out of memory.
    """
    check_limit(len(data), max_bytes, f"{what} size", "JSON_BYTES")
    try:
        text = data.decode("utf-8") if isinstance(data, bytes | bytearray) else data
    except UnicodeDecodeError as e:
        raise ValueError(f"{what} is not readable JSON: it is not UTF-8 text (byte {e.start})") from None
    try:
        value = json.loads(text, parse_constant=_refuse_constant, parse_float=_finite_float)
    except json.JSONDecodeError as e:
        raise ValueError(f"{what} is not readable JSON ({e})") from None
    except RecursionError:
        raise LimitError(f"{what} is nested too deeply to parse (JSON_DEPTH)") from None
    except MemoryError:
        raise LimitError(f"{what} does not fit in memory when parsed") from None
    except ValueError as e:  # e.g. "Exceeds the limit (4300 digits) for integer string conversion"
        raise ValueError(f"{what} holds a value Python refuses: {' '.join(str(e).split())[:200]}") from None
    if _depth(value) > max_depth:
        raise LimitError(f"{what} is nested more than {max_depth} levels deep (JSON_DEPTH)")
    return value


def _expanded_size(value: Any, what: str, max_nodes: int, max_depth: int) -> None:
    """``LimitError`` unless ``value``, fully expanded, has at most ``max_nodes`` values and ``max_depth``
    levels, and no integer of more than :data:`INT_DIGITS` digits.

    YAML aliases make a document a graph whose expansion (a ``repr``, a ``json.dumps``, a copy) can be
    exponentially larger than its text: an alias bomb of 700 bytes expands to gigabytes. Each shared
    value is measured once (memoised by identity), so this costs time linear in the text; a value that
    contains itself (``&a [*a]``) is refused.
    """
    size: dict[int, int] = {}
    depth: dict[int, int] = {}
    on_path: set[int] = set()
    stack: list[tuple[Any, bool]] = [(value, False)]
    while stack:
        v, done = stack.pop()
        if isinstance(v, int) and not isinstance(v, bool) and abs(v) >= 10**INT_DIGITS:
            raise LimitError(f"{what} holds an integer of more than {INT_DIGITS} digits (INT_DIGITS)")
        if not isinstance(v, dict | list | tuple):
            continue
        children = [*v.keys(), *v.values()] if isinstance(v, dict) else list(v)
        key = id(v)
        if done:
            on_path.discard(key)
            kids = [c for c in children if isinstance(c, dict | list | tuple)]
            size[key] = 1 + len(children) - len(kids) + sum(size[id(c)] for c in kids)
            depth[key] = 1 + max((depth[id(c)] for c in kids), default=0)
            if size[key] > max_nodes:
                raise LimitError(f"{what} expands to more than {max_nodes:,} values (YAML_NODES)")
            if depth[key] > max_depth:
                raise LimitError(f"{what} is nested more than {max_depth} levels deep (JSON_DEPTH)")
            continue
        if key in size:
            continue
        if key in on_path:
            raise LimitError(f"{what} contains itself (a recursive YAML alias)")
        on_path.add(key)
        stack.append((v, True))
        stack.extend(
            (c, False) for c in children if not isinstance(c, dict | list | tuple) or id(c) not in size
        )


def parse_yaml(text: str, what: str, max_bytes: int = YAML_BYTES, max_depth: int = JSON_DEPTH) -> Any:
    """``yaml.safe_load`` of a text someone handed in, bounded in size, expansion, depth and digits.

    Aliases and merge keys (rl-zoo3 files use ``<<: *default``) are allowed as long as the document,
    expanded, stays within :data:`YAML_NODES` values. Every failure is a ``ValueError``
    (:class:`LimitError` for a broken limit) naming ``what``.
    """
    size = len(text.encode("utf-8", errors="replace"))
    check_limit(size, max_bytes, f"{what} size", "YAML_BYTES")
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise ValueError(f"cannot parse {what}: {' '.join(str(e).split())[:300]}") from None
    except RecursionError:
        raise LimitError(f"{what} is nested too deeply to parse (JSON_DEPTH)") from None
    except MemoryError:
        raise LimitError(f"{what} does not fit in memory when parsed") from None
    except ValueError as e:  # int("9" * 5000): Python's digit limit
        raise LimitError(
            f"{what} holds a value Python refuses ({' '.join(str(e).split())[:120]}); "
            f"integers have at most {INT_DIGITS} digits (INT_DIGITS)"
        ) from None
    _expanded_size(value, what, YAML_NODES, max_depth)
    return value


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxstring, _REPR.maxother = 3, 60, 60


def short_repr(value: Any, limit: int = 120) -> str:
    """``repr(value)`` bounded in depth, items and length, for error messages about values handed in.

    The full repr of a value from a file can itself be the attack (an alias bomb printed in an error
    message expands to gigabytes); :mod:`reprlib` looks at a few items of a few levels only.
    """
    try:
        text = _REPR.repr(value)
    except (RecursionError, MemoryError, ValueError):
        return f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."
