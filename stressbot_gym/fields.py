"""What every options dataclass shares: documented fields, checked names, the docs tables.

Each component of the project takes one frozen, checked dataclass of options (the planners' in
:mod:`stressbot_gym.agents`, the RL options' :class:`~stressbot_gym.options.rl_options.RLOptions`).
Their fields are made by :func:`option`, which records each one's meaning, unit and accepted values;
:func:`options_table` renders those as a Markdown table, and :func:`render_options_docs` refills every
``<!-- options-table MODULE.CLASS -->`` block of a docs page with it (``tests/test_docs.py`` checks
that the pages are current).  Nothing here imports gymnasium or the simulator.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import re
from collections.abc import Iterable, Mapping
from typing import Any, TypeVar

import numpy as np

from stressbot_gym.usage import did_you_mean

__all__ = [
    "Options",
    "as_options",
    "check_flag",
    "check_option_names",
    "option",
    "options_dataclass",
    "options_table",
    "render_options_docs",
]

_O = TypeVar("_O", bound="Options")


def option(
    default: Any = dataclasses.MISSING,
    doc: str = "",
    unit: str = "",
    *,
    factory: Any = None,
    values: str = "",
) -> Any:
    """A field of an options dataclass: its default (or ``factory`` of it), its meaning ``doc``, its
    ``unit`` (``"length units"``, ``"s"``; ``""``: none) and, where the type says too little, the
    ``values`` it takes (``"one of 'a', 'b'"``); :func:`options_table` shows them."""
    metadata = {"doc": doc, "unit": unit, "values": values}
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def check_option_names(owner: str, names: Iterable[str], known: Iterable[str]) -> None:
    """``ValueError`` naming the first of ``names`` that is not in ``known``, with the nearest one."""
    known = list(known)
    for name in names:
        if name not in known:
            raise ValueError(
                f"{owner} has no option {name!r}{did_you_mean(name, known)}; its options: {', '.join(known)}"
            )


def check_flag(name: str, value: Any) -> bool:
    """``value`` if it is ``True`` or ``False`` (a numpy bool too), else a ``ValueError`` naming ``name``."""
    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def options_dataclass(cls: type[_O]) -> type[_O]:
    """Make ``cls`` (an :class:`Options` subclass) a frozen, slotted dataclass whose constructor
    refuses an unknown keyword with a ``ValueError`` naming the nearest option, and which refuses any
    assignment with ``dataclasses.FrozenInstanceError``."""
    made = dataclasses.dataclass(frozen=True, slots=True)(cls)
    init = made.__init__

    @functools.wraps(init)
    def __init__(self: Any, *args: Any, **kwargs: Any) -> None:
        check_option_names(made.__name__, kwargs, made.field_names())
        init(self, *args, **kwargs)

    def __setattr__(self: Any, name: str, value: Any) -> None:
        # The dataclass's own frozen __setattr__ reaches the class it replaced for non-fields (slots).
        what = "field" if name in made.field_names() else "new attribute"
        raise dataclasses.FrozenInstanceError(f"cannot assign to {what} {name!r} of a frozen {made.__name__}")

    made.__init__ = __init__  # type: ignore[method-assign]
    made.__setattr__ = __setattr__  # type: ignore[method-assign,assignment]
    made.__delattr__ = lambda self, name: __setattr__(self, name, None)  # type: ignore[method-assign,assignment]
    return made


class Options:
    """Base of the frozen option dataclasses: checked construction by keyword, changes, docs.

    A subclass is decorated with :func:`options_dataclass`; its fields are made by :func:`option` and its
    ``__post_init__`` checks every value (one clear ``ValueError`` per bad value) and normalises it
    (``float``, ``int``).  Checks that need more than the options (the scenario) stay with their user.
    """

    __slots__ = ()

    @classmethod
    def field_names(cls) -> list[str]:
        """Every field, in order."""
        return [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]

    def replace(self: _O, **changes: Any) -> _O:
        """A checked copy with ``changes``; an unknown key is a ``ValueError`` naming the nearest option."""
        check_option_names(type(self).__name__, changes, self.field_names())
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]

    def changes(self) -> dict[str, Any]:
        """The fields that differ from their defaults, as keywords: ``type(self)(**o.changes()) == o``."""
        out = {}
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
            value = getattr(self, f.name)
            if value is not default and value != default:
                out[f.name] = value
        return out


def as_options(cls: type[_O], options: Any) -> _O:
    """``options`` as a ``cls``: ``None`` is ``cls()``, a mapping gives its fields by keyword (checked),
    an instance of ``cls`` is itself; anything else is a ``TypeError``."""
    if options is None:
        return cls()
    if isinstance(options, cls):
        return options
    if isinstance(options, Mapping):
        return cls(**options)
    raise TypeError(f"options must be a {cls.__name__}, a mapping of its fields or None, got {options!r}")


def options_table(options: type) -> str:
    """The Markdown table of an options dataclass's fields: option, type, default, unit, meaning."""

    def cell(text: str) -> str:  # one line, Markdown's code spans, no column breaks
        return " ".join(str(text).split()).replace("``", "`").replace("|", "\\|")

    rows = ["| option | type | default | unit | meaning |", "|---|---|---|---|---|"]
    for f in dataclasses.fields(options):
        default = f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        shown = cell(getattr(default, "__name__", None) if callable(default) else repr(default))
        unit, doc = cell(f.metadata.get("unit", "")), cell(f.metadata.get("doc", ""))
        values = cell(f.metadata.get("values", ""))
        kind = values if values else f"`{cell(f.type)}`"
        rows.append(f"| `{f.name}` | {kind} | `{shown}` | {unit} | {doc} |")
    return "\n".join(rows) + "\n"


_TABLE_BLOCK = re.compile(
    r"(<!-- options-table (?P<name>[\w.]+) -->\n)(?P<body>.*?)(<!-- end options-table -->)", re.S
)


def render_options_docs(text: str) -> str:
    """``text`` (a docs page) with every ``<!-- options-table MODULE.CLASS -->`` ... ``<!-- end
    options-table -->`` block refilled by :func:`options_table` of that class."""

    def fill(m: re.Match[str]) -> str:
        module, _, cls = m.group("name").rpartition(".")
        table = options_table(getattr(importlib.import_module(module), cls))
        return f"{m.group(1)}\n{table}\n{m.group(4)}"

    return _TABLE_BLOCK.sub(fill, text)
