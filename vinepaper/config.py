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


def from_dict(cls: type[T], data: dict[str, Any] | T | None, *, where: str | None = None) -> T:
    """Build dataclass ``cls`` from ``data``, recursing into nested dataclass fields.

    :param cls: a dataclass type.
    :param data: a mapping of field names to values, an instance of ``cls`` (returned as is), or None
        (all defaults).
    :param where: a dotted prefix used in error messages for nested configs.
    :raises ConfigError: on a key that is not a field of ``cls`` (the message suggests the closest name).
    """
    if data is None:
        return cls()
    if isinstance(data, cls):
        return data
    if not isinstance(data, dict):
        raise ConfigError(f"{where or cls.__name__}: expected a mapping of settings, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = [k for k in data if k not in fields]
    if unknown:
        key = unknown[0]
        close = difflib.get_close_matches(key, list(fields), n=1)
        hint = f" Did you mean {close[0]!r}?" if close else ""
        raise ConfigError(
            f"{where or cls.__name__}: unknown setting {key!r}.{hint} Known settings: {', '.join(sorted(fields))}."
        )
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for key, value in data.items():
        ftype = hints.get(key)
        if dataclasses.is_dataclass(ftype) and isinstance(value, dict | type(None)):
            value = from_dict(ftype, value, where=f"{where or cls.__name__}.{key}")
        kwargs[key] = value
    return cls(**kwargs)

