"""One rule for a choice made on the validation legs (``docs/model.md#validation``): of the candidates a table's
rows were driven with, the one that finishes the most legs; ties go to fewer collision steps per leg, then fewer
steps (the median over the finished legs), then the caller's own order. MPPI's settings
(:func:`vinepaper.experiments.controllers.choose`) and the fallback switch's threshold
(:func:`vinepaper.experiments.fallback.choose`) are chosen by it; the benchmark plays no part in either."""

from __future__ import annotations

from collections.abc import Callable, Hashable


def score(legs) -> tuple[float, float, float]:
    """How a candidate's validation legs (a DataFrame with ``finished``, ``collision_steps`` and ``n_steps``)
    rank, smaller first: (minus the share finished, collision steps per leg, median steps of the finished legs,
    inf if none)."""
    done = legs["finished"].astype(bool)
    return (-float(done.mean()), float(legs["collision_steps"].mean()),
            float(legs.loc[done, "n_steps"].median()) if done.any() else float("inf"))


def best(table, by: str, tiebreak: Callable[[Hashable], float]) -> Hashable:
    """The value of column ``by`` whose rows of ``table`` :func:`score` best; a tie goes to the smallest
    ``tiebreak(value)``.

    :raises ValueError: ``table`` has no rows."""
    if len(table) == 0:
        raise ValueError(f"no validation legs to choose a {by} from: drive the candidates over the validation legs")
    scores = {key: score(legs) for key, legs in table.groupby(by, sort=False)}
    return min(scores, key=lambda k: (*scores[k], tiebreak(k)))
