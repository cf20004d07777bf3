"""``policy_kwargs`` as data: a YAML mapping or a Python-literal string, read without running any code.

rl-zoo3 files write ``policy_kwargs`` as a Python expression (``"dict(net_arch=[64, 64],
activation_fn=nn.Tanh)"``) that the zoo ``eval``-uates. A hyperparameter file is something people share,
so here it is parsed with :mod:`ast` and only these forms are accepted:

- literals: numbers, strings, ``True``/``False``/``None``, lists, tuples, ``{...}`` mappings;
- ``dict(key=value, ...)`` calls (keywords only);
- the names in :data:`CLASS_NAMES` (activation functions and optimisers, e.g. ``nn.ReLU``,
  ``th.nn.Tanh``, ``torch.optim.AdamW``, ``RMSpropTFLike``), where a class is expected.

Every key is checked against the policy class's constructor and :data:`KEY_KINDS` (what value each key
takes), and the network a ``net_arch`` asks for is capped in width, depth and weights
(:data:`~stressbot_gym.limits.NET_WIDTH`, ``NET_DEPTH``, ``NET_PARAMS``) before anything is built.
Anything else is a :class:`~stressbot_gym.usage.UsageError` naming the key and the accepted forms. The
checked value is plain data (class names as their canonical strings) that goes into
``config.json``; :func:`policy_kwargs_objects` turns the names into classes when the model is built.
"""

from __future__ import annotations

import ast
import math
from collections.abc import Callable, Mapping
from typing import Any

from stressbot_gym import limits
from stressbot_gym.limits import short_repr
from stressbot_gym.usage import UsageError, did_you_mean, one_line, within_limit

ACTIVATIONS = ("ReLU", "Tanh", "ELU", "LeakyReLU", "SiLU", "GELU", "Sigmoid", "Softplus", "Mish", "SELU")
OPTIMIZERS = ("Adam", "AdamW", "RMSprop", "SGD")

CLASS_NAMES: dict[str, str] = {}
"""Accepted spellings -> canonical name (``"th.nn.ReLU"`` -> ``"nn.ReLU"``)."""
for _name in ACTIVATIONS:
    for _prefix in ("", "nn.", "th.nn.", "torch.nn."):
        CLASS_NAMES[_prefix + _name] = "nn." + _name
for _name in OPTIMIZERS:
    for _prefix in ("", "optim.", "th.optim.", "torch.optim."):
        CLASS_NAMES[_prefix + _name] = "optim." + _name
CLASS_NAMES["RMSpropTFLike"] = "RMSpropTFLike"

FORMS = (
    "a YAML mapping or a string holding a literal / dict(...) call, e.g. "
    '"dict(net_arch=[64, 64], activation_fn=nn.Tanh)"'
)


# --------------------------------------------------------------------------- the parser (no eval)
def _literal(node: ast.AST, where: str) -> Any:
    """The data value of an expression node; names are kept as their dotted spelling (checked later)."""
    if isinstance(node, ast.Constant) and (
        node.value is None or isinstance(node.value, bool | int | float | str)
    ):
        if isinstance(node.value, int) and abs(node.value) >= 10**limits.INT_DIGITS:
            raise UsageError(f"{where}: integers have at most {limits.INT_DIGITS} digits (INT_DIGITS)")
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        value = _literal(node.operand, where)
        if isinstance(value, int | float) and not isinstance(value, bool):
            return -value if isinstance(node.op, ast.USub) else value
    if isinstance(node, ast.List | ast.Tuple):
        return [_literal(e, where) for e in node.elts]
    if isinstance(node, ast.Dict):
        out = {}
        for k, v in zip(node.keys, node.values, strict=True):
            key = _literal(k, where) if k is not None else None
            if not isinstance(key, str):
                raise UsageError(f"{where}: mapping keys must be strings; policy_kwargs takes {FORMS}")
            out[key] = _literal(v, f"{where}.{key}")
        return out
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict":
        if node.args or any(k.arg is None for k in node.keywords):
            raise UsageError(f"{where}: dict(...) takes keyword arguments only; policy_kwargs takes {FORMS}")
        return {k.arg: _literal(k.value, f"{where}.{k.arg}") for k in node.keywords}
    dotted = _dotted(node)
    if dotted is not None:
        return _Name(dotted)
    try:
        shown = short_repr(ast.unparse(node))
    except (RecursionError, MemoryError):  # a very deep expression: its kind says enough
        shown = type(node).__name__
    raise UsageError(
        f"{where}: {shown} is not data (no calls, operators or expressions are run); "
        f"policy_kwargs takes {FORMS}, with class names from: {', '.join(sorted(set(CLASS_NAMES.values())))}"
    )


class _Name(str):
    """A bare (dotted) name in a policy_kwargs string: valid only where a class is expected."""


def _dotted(node: ast.AST) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        base = _dotted(node.value)
        return None if base is None else f"{base}.{node.attr}"
    return None


def parse_policy_kwargs_string(text: str) -> Any:
    """The data a policy_kwargs string spells, parsed with :mod:`ast` (never evaluated)."""
    try:
        tree = ast.parse(text.strip(), mode="eval")
        return _literal(tree.body, "policy_kwargs")
    except (SyntaxError, ValueError) as e:
        why = e.msg if isinstance(e, SyntaxError) else one_line(e)[:200]
        raise UsageError(
            f"policy_kwargs {short_repr(text)} does not parse ({why}); policy_kwargs takes {FORMS}"
        ) from None
    except (RecursionError, MemoryError):  # "-" * 5000 + "1": nested beyond the parser's stack
        raise UsageError(
            f"policy_kwargs {short_repr(text)} is nested too deeply to parse; policy_kwargs takes {FORMS}"
        ) from None


# --------------------------------------------------------------------------- per-key checks
def _bool(key: str, v: Any) -> bool:
    if isinstance(v, bool):
        return v
    raise UsageError(f"policy_kwargs {key} must be true or false, got {short_repr(v)}")


def _real(key: str, v: Any) -> float:
    if (
        isinstance(v, int | float)
        and not isinstance(v, bool)
        and not isinstance(v, _Name)
        and abs(v) < 10**limits.INT_DIGITS  # beyond float range, an int makes isfinite raise
        and math.isfinite(v)
    ):
        return float(v)
    raise UsageError(f"policy_kwargs {key} must be a finite number, got {short_repr(v)}")


def _n_critics(key: str, v: Any) -> int:
    if isinstance(v, int) and not isinstance(v, bool) and v >= 1:
        # each critic is a whole network
        within_limit(v, limits.N_CRITICS, f"policy_kwargs {key}", "N_CRITICS")
        return v
    raise UsageError(f"policy_kwargs {key} must be an integer >= 1, got {short_repr(v)}")


def _embed_dim(key: str, v: Any) -> int:
    if isinstance(v, int) and not isinstance(v, bool) and v >= 1:
        # every hidden layer of the generalist (stressbot_gym.networks.SwarmNet) is this wide
        within_limit(v, limits.NET_WIDTH, f"policy_kwargs {key}", "NET_WIDTH")
        return v
    raise UsageError(f"policy_kwargs {key} must be an integer >= 1, got {short_repr(v)}")


def _layers(key: str, v: Any) -> list[int]:
    if not (
        isinstance(v, list) and all(isinstance(n, int) and not isinstance(n, bool) and n >= 1 for n in v)
    ):
        raise UsageError(
            f"policy_kwargs {key} must be a list of layer sizes (integers >= 1), got {short_repr(v)}"
        )
    # Checked here, before a policy is built: a net_arch of [40000, 40000] would allocate 6 GB.
    try:
        weights = limits.check_layers(v, f"policy_kwargs {key}")
    except limits.LimitError as e:
        raise UsageError(one_line(e)) from None
    within_limit(weights, limits.NET_PARAMS, f"policy_kwargs {key}: the hidden layers' weights", "NET_PARAMS")
    return list(v)


def _net_arch(key: str, v: Any) -> list[int] | dict[str, list[int]]:
    if isinstance(v, Mapping):
        unknown = [k for k in v if k not in ("pi", "vf", "qf")]
        if unknown:
            raise UsageError(
                f"policy_kwargs net_arch: unknown part {short_repr(unknown[0])}"
                f"{did_you_mean(str(unknown[0]), ('pi', 'vf', 'qf'))}"
                "; net_arch is a list of layer sizes or a mapping of pi / vf / qf to such lists"
            )
        return {k: _layers(f"{key}.{k}", layers) for k, layers in v.items()}
    return _layers(key, v)


def _class(kind: tuple[str, ...]) -> Callable[[str, Any], str]:
    def check(key: str, v: Any) -> str:
        canonical = CLASS_NAMES.get(v) if isinstance(v, str) else None
        if canonical is None or canonical.rpartition(".")[2] not in kind:
            accepted = ", ".join(CLASS_NAMES[n] for n in kind if n in CLASS_NAMES)
            raise UsageError(
                f"policy_kwargs {key} must be one of {accepted} (with or without a th. / torch. prefix), "
                f"got {short_repr(v)}{did_you_mean(str(v), CLASS_NAMES)}"
            )
        return canonical

    return check


def _optimizer_kwargs(key: str, v: Any) -> dict[str, Any]:
    if not isinstance(v, Mapping):
        raise UsageError(f"policy_kwargs {key} must be a mapping of optimiser options, got {short_repr(v)}")
    out: dict[str, Any] = {}
    for k, value in v.items():
        if isinstance(value, bool):
            out[k] = value
        elif isinstance(value, list):
            out[k] = [_real(f"{key}.{k}", x) for x in value]
        else:
            out[k] = _real(f"{key}.{k}", value)
    return out


KEY_KINDS: dict[str, Callable[[str, Any], Any]] = {
    "net_arch": _net_arch,
    "activation_fn": _class(ACTIVATIONS),
    "optimizer_class": _class((*OPTIMIZERS, "RMSpropTFLike")),
    "optimizer_kwargs": _optimizer_kwargs,
    "ortho_init": _bool,
    "log_std_init": _real,
    "full_std": _bool,
    "use_expln": _bool,
    "squash_output": _bool,
    "share_features_extractor": _bool,
    "normalize_images": _bool,
    "clip_mean": _real,
    "n_critics": _n_critics,
    "embed_dim": _embed_dim,
}
"""What each accepted key takes (``use_sde`` is an algorithm hyperparameter, not set here)."""


def check_policy_kwargs(value: Any, policy_class: type | None) -> dict[str, Any]:
    """Validate a ``policy_kwargs`` hyperparameter (mapping or string) into plain, JSON-storable data.

    ``policy_class`` (the SB3 policy that will be built) limits the keys to those its constructor
    takes; ``None`` skips that check.
    """
    data = parse_policy_kwargs_string(value) if isinstance(value, str) else value
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise UsageError(
            f"policy_kwargs must be a mapping, got {short_repr(data)}; policy_kwargs takes {FORMS}"
        )
    accepted = list(KEY_KINDS)
    if policy_class is not None:
        import inspect

        params = inspect.signature(policy_class.__init__).parameters
        accepted = [k for k in KEY_KINDS if k in params]
    out: dict[str, Any] = {}
    for key, v in data.items():
        if key not in accepted:
            where = f" by {policy_class.__name__}" if policy_class is not None else ""
            raise UsageError(
                f"policy_kwargs key {short_repr(key)} is not accepted{where}"
                f"{did_you_mean(str(key), accepted)}; accepted keys: {', '.join(accepted)}"
            )
        if isinstance(v, _Name) and key not in ("activation_fn", "optimizer_class"):
            raise UsageError(f"policy_kwargs {key}: {short_repr(str(v))} is a name, not a value")
        out[str(key)] = KEY_KINDS[key](str(key), str(v) if isinstance(v, _Name) else v)
    return out


def policy_kwargs_objects(data: Mapping[str, Any]) -> dict[str, Any]:
    """The SB3 ``policy_kwargs`` of checked data: class names resolved to the whitelisted classes."""
    import torch

    out = dict(data)
    for key in ("activation_fn", "optimizer_class"):
        if key in out:
            name = CLASS_NAMES[out[key]]
            if name == "RMSpropTFLike":
                from stable_baselines3.common.sb2_compat.rmsprop_tf_like import RMSpropTFLike

                out[key] = RMSpropTFLike
            else:
                module, _, attr = name.partition(".")
                out[key] = getattr(torch.nn if module == "nn" else torch.optim, attr)
    if isinstance(out.get("net_arch"), dict):
        out["net_arch"] = {k: list(v) for k, v in out["net_arch"].items()}
    return out
