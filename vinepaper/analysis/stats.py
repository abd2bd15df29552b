"""Statistics over seeds: the paper's medians and interquartile ranges, and what it says it did not do —
interquartile means with stratified bootstrap confidence intervals and probabilities of improvement
(Agarwal et al. 2021, via `rliable <https://github.com/google-research/rliable>`_).

Scores follow rliable's layout: for each algorithm a ``(num_runs, num_tasks)`` array, one row per seed and one
column per task (here a task is a test scenario). The paper's metrics are better when *lower* (path length,
impassability); functions that rank take ``lower_is_better`` and flip the sign for rliable, which assumes
higher is better.
"""

from __future__ import annotations

from collections.abc import Mapping
from contextlib import contextmanager

import numpy as np

#: The metrics of Table 1; all of them are better when lower.
METRICS = ("path_length_m", "avg_impassability_pct", "max_impassability_pct")


def median_iqr(values) -> tuple[float, float, float]:
    """``(median, q25, q75)`` of ``values`` (linear interpolation between order statistics, numpy's default)."""
    x = np.asarray(values, dtype=np.float64).ravel()
    x = x[np.isfinite(x)]
    if x.size == 0:
        return (np.nan, np.nan, np.nan)
    q25, med, q75 = np.percentile(x, [25, 50, 75])
    return float(med), float(q25), float(q75)


def median_ci(values, *, reps: int = 2000, seed: int = 0, confidence: float = 0.95,
              min_n: int = 3) -> tuple[float, float]:
    """A percentile-bootstrap interval of the median of ``values`` over seeds: the ``(1 - confidence) / 2`` and
    ``(1 + confidence) / 2`` quantiles of the medians of ``reps`` resamples with replacement (seeded: the same
    interval every time). ``(nan, nan)`` with fewer than ``min_n`` finite values, where no interval means anything.
    With few seeds the interval is coarse: it moves between the sample's order statistics."""
    x = np.asarray(values, dtype=np.float64).ravel()
    x = x[np.isfinite(x)]
    if x.size < max(1, min_n):
        return (float("nan"), float("nan"))
    rng = np.random.default_rng(seed)
    meds = np.median(x[rng.integers(0, x.size, (reps, x.size))], axis=1)
    lo, hi = np.quantile(meds, [(1 - confidence) / 2, (1 + confidence) / 2])
    return float(lo), float(hi)


def draw_counts(draws: np.ndarray, n: int) -> np.ndarray:
    """``(reps, n)``: how many times each of ``n`` items is drawn in each resample, from ``draws`` ``(reps, k)``
    of indices (a bootstrap with replacement as weights)."""
    draws = np.asarray(draws)
    out = np.zeros((draws.shape[0], n))
    np.add.at(out, (np.repeat(np.arange(draws.shape[0]), draws.shape[1]), draws.ravel()), 1.0)
    return out


def weighted_median(values: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Per row of ``weights`` ``(reps, n)``: the weighted median of ``values`` ``(n,)`` (the lower one; nan where the
    weights are all zero)."""
    if values.size == 0:
        return np.full(weights.shape[0], np.nan)
    order = np.argsort(values, kind="stable")
    cw = np.cumsum(weights[:, order], axis=1)
    half = cw[:, -1:] / 2.0
    at = np.argmax(cw >= half, axis=1)
    out = values[order][at]
    return np.where(cw[:, -1] > 0, out, np.nan)


def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a proportion ``k / n`` (``(nan, nan)`` when ``n`` is 0): it stays inside
    [0, 1] and is not empty at ``k = 0`` or ``k = n``, where the normal approximation fails (Wilson 1927; Brown,
    Cai and DasGupta 2001 recommend it for small ``n`` such as ten seeds)."""
    from statistics import NormalDist

    if n <= 0:
        return (float("nan"), float("nan"))
    if not 0 <= k <= n:
        raise ValueError(f"wilson_interval: k={k} is not a count of n={n} trials")
    z = NormalDist().inv_cdf(0.5 + confidence / 2)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))


def iqm(scores) -> float:
    """Interquartile mean of all ``scores`` pooled (the mean of the middle 50 %, rliable's ``aggregate_iqm``)."""
    from rliable import metrics

    return float(metrics.aggregate_iqm(np.asarray(scores, dtype=np.float64)))


@contextmanager
def _seeded(seed: int):
    """rliable's stratified bootstrap draws its indices from numpy's *global* generator (whatever
    ``random_state`` says), so seed that for the call and put its state back afterwards."""
    saved = np.random.get_state()  # noqa: NPY002 (rliable uses the legacy global generator)
    np.random.seed(seed)  # noqa: NPY002
    try:
        yield
    finally:
        np.random.set_state(saved)  # noqa: NPY002


def _check(scores: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
    out = {}
    for name, s in scores.items():
        s = np.asarray(s, dtype=np.float64)
        if s.ndim != 2 or s.shape[0] < 1:
            raise ValueError(f"scores[{name!r}] must be (num_runs, num_tasks), got shape {s.shape}")
        if not np.isfinite(s).all():
            raise ValueError(f"scores[{name!r}] has non-finite entries (a failed run?): drop or fill them first")
        out[name] = s
    return out


def iqm_with_ci(scores: Mapping[str, np.ndarray], *, reps: int = 2000, seed: int = 0,
                confidence: float = 0.95) -> dict[str, tuple[float, float, float]]:
    """IQM over runs and tasks per algorithm with a stratified bootstrap CI (runs resampled within each task).

    :return: ``{algo: (iqm, lo, hi)}``.
    """
    from rliable import library, metrics

    scores = _check(scores)
    with _seeded(seed):
        point, ci = library.get_interval_estimates(scores, lambda s: np.array([metrics.aggregate_iqm(s)]),
                                                   reps=reps, confidence_interval_size=confidence)
    return {k: (float(point[k][0]), float(ci[k][0, 0]), float(ci[k][1, 0])) for k in scores}


def probability_of_improvement(x, y, *, lower_is_better: bool = True) -> float:
    """P(a run of X beats a run of Y on a task), averaged over tasks (Mann-Whitney U / (n_x n_y); ties 1/2)."""
    from rliable import metrics

    x, y = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    sign = -1.0 if lower_is_better else 1.0
    return float(metrics.probability_of_improvement(sign * x, sign * y))


def _beats(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Per task, the pairwise matrix ``[x_i > y_j] + [x_i == y_j] / 2``: ``(num_tasks, n_x, n_y)``."""
    xt, yt = x.T[:, :, None], y.T[:, None, :]
    return (xt > yt) + 0.5 * (xt == yt)


def poi_with_ci(x, y, *, lower_is_better: bool = True, reps: int = 2000, seed: int = 0,
                confidence: float = 0.95) -> tuple[float, float, float]:
    """``(p, lo, hi)``: P(a run of X beats a run of Y on a task), averaged over tasks — the Mann-Whitney U over
    ``n_x n_y`` as :func:`probability_of_improvement` (rliable's statistic) — with a stratified percentile
    bootstrap interval: each rep resamples X's and Y's runs with replacement within each task, as rliable's
    ``StratifiedBootstrap`` does. Vectorised: a resample's statistic is ``w_x^T B w_y / (n_x n_y)`` with ``B``
    the pairwise matrix and ``w`` the resample's counts, so ``reps`` resamples cost one ``einsum`` instead of
    ``reps x tasks`` calls of SciPy's test (about 500x faster at 2000 reps; ``benchmarks/bench_stats.py``)."""
    sign = -1.0 if lower_is_better else 1.0
    x, y = sign * np.asarray(x, dtype=np.float64), sign * np.asarray(y, dtype=np.float64)
    (nx, tasks), ny = x.shape, y.shape[0]
    b = _beats(x, y)
    point = float(b.mean(axis=(1, 2)).mean())
    rng = np.random.default_rng(seed)
    wx = rng.multinomial(nx, np.full(nx, 1 / nx), size=(reps, tasks)).astype(np.float64)
    wy = rng.multinomial(ny, np.full(ny, 1 / ny), size=(reps, tasks)).astype(np.float64)
    boot = np.einsum("rti,tij,rtj->rt", wx, b, wy).mean(axis=1) / (nx * ny)
    lo, hi = np.percentile(boot, [50 * (1 - confidence), 50 * (1 + confidence)])
    return point, float(lo), float(hi)


def improvement_matrix(scores: Mapping[str, np.ndarray], *, lower_is_better: bool = True, reps: int = 2000,
                       seed: int = 0, confidence: float = 0.95) -> list[dict]:
    """P(X beats Y) for every ordered pair of algorithms with a stratified bootstrap CI (:func:`poi_with_ci`,
    each pair with its own seeded stream).

    :return: rows ``{"x", "y", "p", "lo", "hi"}``.
    """
    scores = _check(scores)
    names = list(scores)
    rows = []
    for k, (a, b) in enumerate((a, b) for a in names for b in names if a != b):
        p, lo, hi = poi_with_ci(scores[a], scores[b], lower_is_better=lower_is_better, reps=reps, seed=seed + k,
                                confidence=confidence)
        rows.append({"x": a, "y": b, "p": p, "lo": lo, "hi": hi})
    return rows
