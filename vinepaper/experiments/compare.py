"""Comparing a committed result with the one derived again: one :class:`Check` per file, and the first place two
JSON-like values differ (:func:`first_difference`), exactly (``vinepaper verify``: :mod:`vinepaper.experiments.verify`,
and the agent-free controllers' tables, :mod:`vinepaper.experiments.controllercheck`)."""

from __future__ import annotations

import io
import json
import math
from dataclasses import dataclass

from vinepaper.io import jsonable

STATUSES = ("same", "differs", "missing", "refused")


@dataclass(frozen=True)
class Check:
    """The verdict on one committed file."""

    path: str
    status: str  # one of STATUSES
    detail: str = ""

    def line(self) -> str:
        return f"{self.status:8s} {self.path}" + (f": {self.detail}" if self.detail else "")


def _fmt(v) -> str:
    return repr(v) if not isinstance(v, float) else repr(float(v))


def first_difference(old, new, where: str = "") -> str | None:
    """The first place where two JSON-like values differ, as ``where: committed X, now Y`` (None if equal).
    Floats are compared exactly (NaN equals NaN)."""
    if isinstance(old, dict) and isinstance(new, dict):
        for k in list(old) + [k for k in new if k not in old]:
            if k not in new:
                return f"{where}{k}: committed {_fmt(old[k])}, now absent"
            if k not in old:
                return f"{where}{k}: absent in the committed file, now {_fmt(new[k])}"
            d = first_difference(old[k], new[k], f"{where}{k}.")
            if d:
                return d
        return None
    if isinstance(old, list) and isinstance(new, list):
        if len(old) != len(new):
            return f"{where.rstrip('.') or 'the file'}: committed {len(old)} entries, now {len(new)}"
        for i, (a, b) in enumerate(zip(old, new, strict=True)):
            d = first_difference(a, b, f"{where}[{i}].")
            if d:
                return d
        return None
    both_nan = isinstance(old, float) and isinstance(new, float) and math.isnan(old) and math.isnan(new)
    if old != new and not both_nan:
        return f"{where.rstrip('.') or 'the value'}: committed {_fmt(old)}, now {_fmt(new)}"
    return None


def normal(obj):
    """``obj`` as it reads back from JSON (numpy scalars to Python, tuples to lists)."""
    return json.loads(json.dumps(obj, default=jsonable))


def csv_roundtrip(df):
    """``df`` as it reads back from a CSV file (how a committed table compares with one derived again)."""
    import pandas as pd

    buf = io.StringIO()
    df.to_csv(buf, index=False)
    buf.seek(0)
    return pd.read_csv(buf)
