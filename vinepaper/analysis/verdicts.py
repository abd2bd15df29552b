"""How every claim vinepaper checks is judged: by an interval against a value, never by a point estimate alone.

One rule, used by the paper's findings (:mod:`.findings`), the benchmark's claims (:mod:`.benchmarkclaims`) and the
controllers' dominance (:mod:`.beyond`): a claim "x op ref" (op one of ``>=``, ``>``, ``<=``, ``<``) **holds** when
the whole interval ``[low, high]`` of x satisfies it, **does not hold** when none of it does, and **cannot be
judged** otherwise (it straddles, or a value is missing). A claim of several parts holds when all hold
(:func:`all_of`) or, for the paper's findings, where any part can be judged (:func:`any_of`, the rest reported as
unjudged: "partial").

Every claim, whichever question it answers, is one :class:`Claim`: its text, the verdict, the values it was judged
on and the parts that could not be judged.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Iterable
from dataclasses import dataclass, field

OPS = {">=": operator.ge, ">": operator.gt, "<=": operator.le, "<": operator.lt}
#: the words for a verdict
WORDS = {True: "holds", False: "does not hold", None: "cannot judge"}
#: The four statuses a claim can have (:attr:`Claim.status`).
STATUSES = ("holds", "partial", "does not hold", "cannot judge")


@dataclass(frozen=True)
class Claim:
    """One claim checked on vinepaper's results: the paper's findings (:mod:`.findings`), the benchmark's claims
    (:mod:`.benchmarkclaims`) and the open questions (:mod:`.ablations`) are all of this type.

    :param claim: what is claimed, in words.
    :param holds: True or False, or None where it cannot be judged (an interval straddles, a value is missing).
    :param values: the numbers (and names) it was judged on, by name.
    :param detail: the judgement in words, where the claim's table shows one.
    :param unjudged: the parts of a claim of several parts that could not be judged (``holds`` is then about the
        others: :attr:`status` "partial").
    :param id: a key for the claim where it has one (the paper's claims: :data:`vinepaper.analysis.paper.CLAIMS`).
    :param paper: where the paper makes it (its section), for the paper's claims.
    """

    claim: str
    holds: bool | None
    values: dict = field(default_factory=dict)
    detail: str = ""
    unjudged: tuple = ()
    id: str = ""
    paper: str = ""

    @property
    def status(self) -> str:
        """One of :data:`STATUSES`: ``holds``; ``partial`` (holds where it can be judged, some part cannot be);
        ``does not hold``; ``cannot judge``."""
        if self.holds is None:
            return "cannot judge"
        if not self.holds:
            return "does not hold"
        return "partial" if self.unjudged else "holds"

    def row(self) -> dict:
        """The claim as a row of the paper's findings table (``figures/findings.md``)."""
        return {"claim": self.claim, "paper": self.paper, "status": self.status, "detail": self.detail}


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


def run_checks(checks: dict, **inputs) -> list[tuple[str, Claim]]:
    """Every checker of ``checks`` (``{id: check(**inputs) -> Claim, a list of them, or None}``) on ``inputs``, in
    order: ``(id, claim)`` for each claim it returns, a checker's None (its inputs not given) left out. The one
    runner of every claim vinepaper judges: the paper's (:data:`vinepaper.analysis.findings.CHECKS`) and the
    benchmark's (:data:`vinepaper.analysis.benchmarkclaims.CHECKS`)."""
    out = []
    for cid, check in checks.items():
        got = check(**inputs)
        out += [(cid, c) for c in ([] if got is None else got if isinstance(got, list) else [got])]
    return out
