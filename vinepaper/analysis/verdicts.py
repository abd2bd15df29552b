"""How every claim vinepaper checks is judged: by an interval against a value, never by a point estimate alone.

One rule, used by the paper's findings (:mod:`.findings`), the benchmark's claims (:mod:`.generalisation`) and the
controllers' dominance (:mod:`.beyond`): a claim "x op ref" (op one of ``>=``, ``>``, ``<=``, ``<``) **holds** when
the whole interval ``[low, high]`` of x satisfies it, **does not hold** when none of it does, and **cannot be
judged** otherwise (it straddles, or a value is missing). A claim of several parts holds when all hold
(:func:`all_of`) or, for the paper's findings, where any part can be judged (:func:`any_of`, the rest reported as
unjudged: "partial").
"""

from __future__ import annotations

import math
import operator
from collections.abc import Iterable

OPS = {">=": operator.ge, ">": operator.gt, "<=": operator.le, "<": operator.lt}
#: the words for a verdict
WORDS = {True: "holds", False: "does not hold", None: "cannot judge"}


def judge(low: float, high: float, ref: float, op) -> bool | None:
    """Whether ``[low, high] op ref`` holds (True), does not (False) or cannot be judged (None). ``op``: one of
    :data:`OPS`' keys or a callable ``op(x, ref) -> bool``."""
    f = OPS[op] if isinstance(op, str) else op
    try:
        low, high, ref = float(low), float(high), float(ref)
    except (TypeError, ValueError):  # a value that is missing (None) or not a number
        return None
    if not (math.isfinite(low) and math.isfinite(high) and math.isfinite(ref)):
        return None
    lo_ok, hi_ok = bool(f(low, ref)), bool(f(high, ref))
    return True if lo_ok and hi_ok else False if not lo_ok and not hi_ok else None


def all_of(parts: Iterable[bool | None]) -> bool | None:
    """Every part must hold: False if any does not, True if all do, else None."""
    parts = list(parts)
    return False if False in parts else True if parts and all(p is True for p in parts) else None


def any_of(parts: Iterable[bool | None]) -> bool | None:
    """The paper's findings: False if any judged part does not hold, True if one holds (the others unjudged),
    None if none can be judged."""
    parts = list(parts)
    return False if False in parts else True if True in parts else None
