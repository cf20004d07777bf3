"""What the command-line tools share: the bad-input error, ``key:value`` parsing, did-you-mean hints.

``train.py`` and ``evaluate.py`` are argument parsing over library code; both report bad input the same
way (one line ``<tool>: error: <what was wrong, what was expected>``, exit status 2, nothing written),
and both read ``--env-kwargs`` / ``--hyperparams`` with :func:`parse_key_values`.

Nothing here imports gymnasium, torch or the policies.
"""

from __future__ import annotations

import argparse
import contextlib
import difflib
import json
import signal
import sys
from collections.abc import Iterable, Iterator, Sequence
from typing import Any, TextIO

from stressbot_gym.io import OutputDirError
from stressbot_gym.limits import LimitError, check_limit, parse_yaml, short_repr

USAGE_EXIT = 2
"""The exit status of bad input (argparse's own)."""


class UsageError(Exception):
    """Bad input: printed as one line, exit status 2, nothing written."""


def _raise_keyboard_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Inside the block SIGTERM raises ``KeyboardInterrupt`` as Ctrl-C does, so a job stopped by a
    scheduler saves what finished and exits 130 like an interrupted one; the previous handler comes back
    on the way out."""
    previous = signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def did_you_mean(word: str, options: Iterable[str]) -> str:
    """``" (did you mean 'x'?)"`` for the option closest to ``word``, or ``""`` when none is close."""
    close = difflib.get_close_matches(str(word), list(options), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def one_line(message: object) -> str:
    """``message`` with every run of whitespace (newlines of YAML / numpy errors) made one space."""
    return " ".join(str(message).split())


def report_usage_error(prog: str, error: object, stream: TextIO | None = None) -> int:
    """Print ``<prog>: error: <error>`` as one line on stderr and return :data:`USAGE_EXIT`."""
    print(f"{prog}: error: {one_line(error)}", file=sys.stderr if stream is None else stream)
    return USAGE_EXIT


class ArgumentParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose errors are one line (``<prog>: error: ...``, exit status 2).

    argparse prints the usage block before its error; a tool's bad input is one line here, like
    every :class:`UsageError`, so that scripts calling the tools can show it as it is.
    """

    def error(self, message: str) -> Any:  # argparse's hook; never returns
        report_usage_error(self.prog, message)
        raise SystemExit(USAGE_EXIT)


def parse_policy_options(items: Sequence[str] | None) -> dict[str, dict[str, Any]]:
    """``["ncca:preset=scale", "ncca:d=0.5"]`` -> ``{"ncca": {"preset": "scale", "d": 0.5}}``.

    Values are data, parsed as :func:`parse_key_values` parses them (bounded YAML, never code), and must
    be storable as JSON (they are saved in the run's ``config.json``); a malformed item is a
    :class:`UsageError`. Which options a policy takes is checked where the policy is known.
    """
    out: dict[str, dict[str, Any]] = {}
    for item in items or ():
        name, sep, rest = str(item).partition(":")
        key, eq, raw = rest.partition("=")
        if not (sep and eq and name and key):
            raise UsageError(f"--policy-options must be given as POLICY:KEY=VALUE, got {short_repr(item)}")
        value = parse_key_values([f"{key}:{raw}"], f"--policy-options {short_repr(name)}")[key]
        try:
            json.dumps(value, allow_nan=False)
        except (TypeError, ValueError):
            raise UsageError(
                f"--policy-options {short_repr(item)}: the value must be numbers, strings, true / false, "
                "null, lists or mappings (finite numbers)"
            ) from None
        out.setdefault(name, {})[key] = value
    return out


def within_limit(value: float, limit: float, what: str, name: str) -> None:
    """:func:`stressbot_gym.limits.check_limit` as the one-line :class:`UsageError` the tools print."""
    try:
        check_limit(value, limit, what, name)
    except LimitError as e:
        raise UsageError(one_line(e)) from None


def parse_key_values(items: Sequence[str] | None, what: str) -> dict[str, Any]:
    """``["a:1", "b:[1,2]"]`` -> ``{"a": 1, "b": [1, 2]}``; values are YAML (so ``1e-3`` is a float).

    ``what`` names the option in error messages (``"--env-kwargs"``). A malformed item or value is a
    :class:`UsageError`. Values are parsed with :func:`stressbot_gym.limits.parse_yaml`: data only, never
    code, and bounded in bytes, alias expansion, depth and digits like a hyperparameter file.
    """
    out: dict[str, Any] = {}
    for item in items or ():
        key, sep, raw = str(item).partition(":")
        if not sep or not key:
            raise UsageError(f"{what} must be given as key:value, got {short_repr(item)}")
        try:
            name = f"{what} {key if len(key) <= 60 else short_repr(key)}"
            value = parse_yaml(raw, name) if raw.strip() else None
        except ValueError as e:  # bad YAML or a broken limit; the message names which
            raise UsageError(f"{one_line(e)} (the value was {short_repr(raw)})") from None
        if isinstance(value, str):  # YAML reads 3e-4 as a string; numbers are meant here
            with contextlib.suppress(ValueError):
                value = float(value)
        out[key] = value
    return out


@contextlib.contextmanager
def folder_errors(doing: str) -> Iterator[None]:
    """Turn the file layer's refusals into one-line ``UsageError`` s for the CLIs.

    An :class:`~stressbot_gym.io.OutputDirError` keeps its own message; an ``OSError`` (a read-only
    file system, a full disk: the OS has the last word) becomes ``cannot <doing>: <reason>``.
    """
    try:
        yield
    except OutputDirError as e:
        raise UsageError(one_line(e)) from None
    except OSError as e:
        raise UsageError(f"cannot {doing}: {e.strerror or e}") from None
