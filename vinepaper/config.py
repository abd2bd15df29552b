"""Typed configuration helpers: frozen dataclasses built from dicts that reject unknown keys.

Every parameter set in vinepaper (robot, reward, MDP, ...) is a frozen dataclass. ``from_dict`` builds one
from plain data (JSON, YAML, a papermill parameter) and fails loudly on a typo instead of silently keeping a
default; ``dataclasses.asdict`` dumps the resolved values next to a run.
"""

from __future__ import annotations

import dataclasses
import difflib
import typing
from typing import Any, TypeVar

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration names an unknown key or holds a value of the wrong kind."""


def did_you_mean(name, choices) -> str:
    """`` Did you mean 'x'?`` for the closest of ``choices`` to ``name`` (difflib's), or ``""``: the one hint every
    "unknown ..." message of vinepaper ends its first sentence with."""
    close = difflib.get_close_matches(str(name), [str(c) for c in choices], n=1)
    return f" Did you mean {close[0]!r}?" if close else ""


class CheckpointError(RuntimeError):
    """A run's checkpoint cannot be resumed (the message names what is wrong and how to restore it or start over);
    nothing of the run was changed."""


def from_dict(cls: type[T], data: dict[str, Any] | T | None, *, where: str | None = None) -> T:
    """Build dataclass ``cls`` from ``data``, recursing into nested dataclass fields.

    :param cls: a dataclass type.
    :param data: a mapping of field names to values, an instance of ``cls`` (returned as is), or None
        (all defaults).
    :param where: a dotted prefix used in error messages for nested configs.
    :raises ConfigError: on a key that is not a field of ``cls`` (the message suggests the closest name), or a
        value of the wrong type for its field (:func:`check_value`).
    """
    if data is None:
        return cls()
    if isinstance(data, cls):
        return data
    if not isinstance(data, dict):
        raise ConfigError(f"{where or cls.__name__}: expected a mapping of settings, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    bad_keys = [k for k in data if not isinstance(k, str)]
    if bad_keys:
        raise ConfigError(f"{where or cls.__name__}: setting names must be strings, got {bad_keys[0]!r}")
    unknown = [k for k in data if k not in fields]
    if unknown:
        key = unknown[0]
        raise ConfigError(
            f"{where or cls.__name__}: unknown setting {key!r}.{did_you_mean(key, fields)} Known settings: "
            f"{', '.join(sorted(fields))}."
        )
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for key, value in data.items():
        ftype = hints.get(key)
        if dataclasses.is_dataclass(ftype) and isinstance(value, dict | type(None)):
            value = from_dict(ftype, value, where=f"{where or cls.__name__}.{key}")
        else:
            check_value(f"{where or cls.__name__}.{key}", value, ftype)
        kwargs[key] = value
    return cls(**kwargs)


_KINDS = {int: "an integer", float: "a number", str: "a string", bool: "true or false"}


def _matches(value: Any, hint: Any) -> bool | None:
    """Whether ``value`` is of type ``hint``; None where the hint is beyond these simple checks."""
    import numbers
    import types

    if hint is Any or hint is None:
        return True if hint is Any else value is None
    if hint is type(None):
        return value is None
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        results = [_matches(value, h) for h in typing.get_args(hint)]
        return True if any(r is True for r in results) else (None if None in results else False)
    if hint is bool:
        return isinstance(value, bool)
    if hint is int:
        return isinstance(value, numbers.Integral) and not isinstance(value, bool)
    if hint is float:
        return isinstance(value, numbers.Real) and not isinstance(value, bool)
    if hint is str:
        return isinstance(value, str)
    if origin in (tuple, list) or hint in (tuple, list):
        if not isinstance(value, tuple | list):
            return False
        args = typing.get_args(hint)
        if not args or (len(args) == 2 and args[1] is Ellipsis) or origin is list:
            inner = args[0] if args else Any
            results = [_matches(v, inner) for v in value]
        elif len(args) == len(value):
            results = [_matches(v, h) for v, h in zip(value, args, strict=True)]
        else:
            return False
        return False if False in results else (None if None in results else True)
    if origin is dict or hint is dict:
        return isinstance(value, dict) or None
    if dataclasses.is_dataclass(hint):  # a nested config: an instance (a dict is built by from_dict)
        return isinstance(value, hint)
    if isinstance(hint, type):
        return isinstance(value, hint) or None
    return None


def _describe(hint: Any) -> str:
    import types

    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        return " or ".join(_describe(h) for h in typing.get_args(hint))
    if hint is type(None):
        return "null (None)"
    if hint in _KINDS:
        return _KINDS[hint]
    return getattr(hint, "__name__", str(hint))


def check_value(name: str, value: Any, hint: Any) -> None:
    """Raise :class:`ConfigError` if ``value`` is not of the type ``hint`` (ints, floats, strings, booleans,
    ``None``, unions, tuples and lists of them; other hints pass). A bool is not a number here, nor a number a
    bool: ``seed=True`` or ``resume=1`` is a mistake, not a value."""
    if hint is None:
        return
    if _matches(value, hint) is False:
        raise ConfigError(f"{name}: expected {_describe(hint)}, got {value!r} ({type(value).__name__})")


def check_fields(obj: Any) -> None:
    """:func:`check_value` on every field of the dataclass instance ``obj`` (for ``__post_init__``)."""
    hints = typing.get_type_hints(type(obj))
    for f in dataclasses.fields(obj):
        check_value(f"{type(obj).__name__}.{f.name}", getattr(obj, f.name), hints.get(f.name))


def key_values(items, flag: str) -> dict | None:
    """Repeated ``KEY=VALUE`` flags, ``["lr=1e-4", "net=[64, 64]"]``, as ``{"lr": 0.0001, "net": [64, 64]}``
    (each value read as JSON, else as text); ``flag`` names the flag in the error."""
    import json

    if not items:
        return None
    out = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise ValueError(f"{flag} takes KEY=VALUE, got {item!r}")
        try:
            out[key] = json.loads(value)
        except RecursionError:
            raise ValueError(f"{flag} {key}: the value is nested too deeply") from None
        except ValueError:
            out[key] = value
    return out
