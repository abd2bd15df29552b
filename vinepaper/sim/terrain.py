"""The maps vinepaper drives on: fetching the paper's aerial map (pinned URL, checked hash), choosing the map of a
run, the surveyed part of the field, and synthetic vineyards. Reading and checking a grid, cutting segments and
the local window are in :mod:`.passability`, whose names this module also offers.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from vinepaper import paths
from vinepaper.sim.layout import HITBOX, RESOLUTION, WINDOW, WINDOW_CENTER  # noqa: F401  (re-exported)
from vinepaper.sim.passability import (  # noqa: F401  (re-exported)
    GRAY_WEIGHTS,
    MapError,
    MapStack,
    PassabilityMap,
    cut_segment,
    hitbox,
    hitbox_of,
    load_passability,
    local_window,
    polygon_mask,
    rgb_to_passability,
    validate_grid,
    world_to_cell,
)

#: The paper's aerial map in the authors' public repository at a pinned commit (docs/model.md#aerial-map).
AERIAL_MAP_COMMIT = "3eb9925026bf11d6c6be4a71158016930e23396a"
AERIAL_MAP_URL = f"https://raw.githubusercontent.com/XVendelin/diplomovka/{AERIAL_MAP_COMMIT}/image.jpg"
AERIAL_MAP_SHA256 = "f303e4a8987db6daa431c90651d25f6133206611b2f59593d761fbee161cf8de"
AERIAL_MAP_SHAPE = (882, 1600)


class AerialMapUnavailable(RuntimeError):
    """The aerial map is neither available locally nor downloadable."""


# --------------------------------------------------------------------------------------------------------
# The aerial map
# --------------------------------------------------------------------------------------------------------


def sha256_of(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def fetch_aerial_map(
    path: str | os.PathLike | None = None,
    *,
    url: str = AERIAL_MAP_URL,
    sha256: str = AERIAL_MAP_SHA256,
    cache: str | os.PathLike = paths.AERIAL_MAP_CACHE,
    timeout: float = 15.0,
) -> Path:
    """The path of a verified local copy of the paper's aerial map, downloading it once if needed.

    Looks in order at ``path``, ``$VINEPAPER_AERIAL_MAP`` and ``cache`` (``data/vineyard_passability.jpg``);
    otherwise downloads ``url`` (the authors' repository at a pinned commit) into ``cache`` with pooch, checking
    the sha256.

    :raises AerialMapUnavailable: when no local copy exists and the download fails (offline, say); the message
        says where to put the file.
    :raises MapError: when a local copy's sha256 does not match.
    """
    import pooch

    candidates = [Path(p) for p in (path, os.environ.get(paths.AERIAL_MAP_ENV), cache) if p]
    for cand in candidates[:-1]:
        if not cand.exists():
            raise AerialMapUnavailable(f"aerial map {str(cand)!r} does not exist")
    for cand in candidates:
        if cand.exists():
            digest = sha256_of(cand)
            if digest != sha256:
                raise MapError(
                    f"{cand}: sha256 {digest} does not match the paper's aerial map ({sha256}); "
                    "delete it and fetch again, or point to the right file"
                )
            return cand
    cache = Path(cache)
    try:
        fetched = pooch.retrieve(
            url,
            known_hash=f"sha256:{sha256}",
            fname=cache.name,
            path=cache.parent,
            downloader=pooch.HTTPDownloader(timeout=timeout, progressbar=False),
        )
    except ValueError as exc:  # pooch: a hash mismatch, or a URL it cannot fetch (an unknown scheme, say)
        if "hash" in str(exc).lower() and "match" in str(exc).lower():
            raise MapError(f"downloaded aerial map failed its sha256 check: {exc}") from exc
        raise AerialMapUnavailable(
            f"could not download the aerial map from {url!r}: {exc}.\nCopy the file (sha256 {sha256}) to {cache}, "
            f"or set ${paths.AERIAL_MAP_ENV} to a local copy.") from exc
    except Exception as exc:  # requests: connection refused, DNS failure, timeout, HTTP errors
        raise AerialMapUnavailable(
            f"could not download the aerial map from {url} ({type(exc).__name__}: {exc}).\n"
            f"Offline? Copy the file (sha256 {sha256}) to {cache}, or set ${paths.AERIAL_MAP_ENV} "
            "(or pass path=...) to a local copy. Without it, vinepaper runs on a synthetic vineyard."
        ) from exc
    return Path(fetched)


def load_aerial_map(path: str | os.PathLike | None = None) -> PassabilityMap:
    """Load the paper's 1600 x 882 aerial map (see :func:`fetch_aerial_map` for where it is looked for)."""
    return load_passability(fetch_aerial_map(path))


#: What a ``map`` argument may name, everywhere (env, notebooks, training, the pipeline).
MAP_CHOICES = ("auto", "aerial", "synthetic")


def resolve_map(prefer: str = "auto", *, download: bool = False, log=None) -> str:
    """The one map resolver: ``"aerial"`` or ``"synthetic"`` for a ``map`` argument of :data:`MAP_CHOICES`.

    ``"synthetic"`` stays synthetic. ``"aerial"`` and ``"auto"`` are aerial when a local copy exists
    (``$VINEPAPER_AERIAL_MAP`` or ``data/``); otherwise, with ``download``, :func:`fetch_aerial_map` is tried.
    Failing that, ``"aerial"`` is an error (raised here when downloading, else by the loader) and ``"auto"``
    falls back to synthetic, saying why through ``log`` (default: a warning).

    :raises ValueError: on a name that is not in :data:`MAP_CHOICES`.
    """
    if prefer not in MAP_CHOICES:
        raise ValueError(f"unknown map {prefer!r}: use one of {', '.join(MAP_CHOICES)}")
    if prefer == "synthetic":
        return "synthetic"
    local = paths.aerial_map_path()
    if local is not None and local.exists():
        return "aerial"
    why = (f"the aerial map is not available (set ${paths.AERIAL_MAP_ENV} or run "
           "vinepaper.sim.terrain.fetch_aerial_map())")
    if download:
        try:
            path = fetch_aerial_map()
        except (AerialMapUnavailable, MapError) as exc:
            if prefer == "aerial":
                raise
            why = str(exc)
        else:
            if log is not None:
                log(f"aerial map: {path}")
            return "aerial"
    if prefer == "aerial":
        return "aerial"  # the loader raises, saying where to put the file
    if log is None:
        import warnings

        warnings.warn(f"{why}; using a synthetic vineyard", stacklevel=2)
    else:
        log(f"NOTE: {why}\nNOTE: every notebook and figure of this run uses a SYNTHETIC vineyard instead.")
    return "synthetic"


def surveyed_mask(grid, *, size: int = 25, nodata: float = 3 / 255, max_share: float = 0.5) -> np.ndarray:
    """Cells inside the surveyed field: fewer than ``max_share`` of the ``size x size`` neighbourhood is
    (near-)black no-data border, which would otherwise read as perfectly passable."""
    from scipy.ndimage import uniform_filter

    grid = np.asarray(getattr(grid, "grid", grid))
    share = uniform_filter((grid <= nodata).astype(np.float64), size=size, mode="constant", cval=1.0)
    return share < max_share


# --------------------------------------------------------------------------------------------------------
# Synthetic vineyards
# --------------------------------------------------------------------------------------------------------


def synthetic_vineyard(
    shape: tuple[int, int] = (121, 121),
    *,
    seed: int = 0,
    row_spacing: float = 2.2,
    row_width: float = 0.5,
    angle_deg: float = 0.0,
    gap_fraction: float = 0.06,
    gap_length: float = 1.2,
    headland: float = 1.5,
    n_trees: int | None = None,
    tree_radius: tuple[float, float] = (0.6, 1.5),
    texture: float = 0.18,
    resolution: float = RESOLUTION,
) -> PassabilityMap:
    """A seeded vineyard-like passability map.

    Parallel vine rows (impassable cores with a soft margin) at ``row_spacing`` metres, rotated by ``angle_deg``
    (0: rows run along the columns, i.e. horizontally in an image), broken by random gaps; free headlands at both
    ends of the rows; trees and bushes as round blobs; smooth ground texture in between. Values are quantised to
    8 bits like the aerial map, so impassable cells are exactly 1.0.

    :param shape: ``(rows, cols)`` in cells.
    :param seed: the only source of randomness.
    :param row_spacing: [m] distance between vine-row centres.
    :param row_width: [m] width of the impassable vine core.
    :param angle_deg: [deg] rotation of the rows.
    :param gap_fraction: expected share of a row's length that is gaps.
    :param gap_length: [m] mean length of one gap.
    :param headland: [m] free strip at each end of the rows.
    :param n_trees: number of blobs (default: one per 60 m^2).
    :param tree_radius: [m] range of blob radii.
    :param texture: peak passability of the ground texture.
    """
    from scipy.ndimage import gaussian_filter

    rng = np.random.default_rng(seed)
    rows, cols = shape
    res = resolution
    rr, cc = np.mgrid[0:rows, 0:cols].astype(np.float64) * res
    a = np.deg2rad(angle_deg)
    # across-row coordinate u and along-row coordinate w
    u = rr * np.cos(a) - cc * np.sin(a)
    w = rr * np.sin(a) + cc * np.cos(a)
    phase = rng.uniform(0, row_spacing)
    row_index = np.floor((u - phase) / row_spacing + 0.5)
    dist = np.abs(u - phase - row_index * row_spacing)

    # ground texture: smooth noise in [0, texture]
    noise = gaussian_filter(rng.standard_normal(shape), sigma=6.0 / (res * 10))
    noise = (noise - noise.min()) / max(np.ptp(noise), 1e-12)
    grid = texture * noise ** 1.5

    # vine rows with random gaps; headlands at both ends of the rows
    w_lo, w_hi = w.min() + headland, w.max() - headland
    vine = np.clip(1.0 - (dist - row_width / 2) / 0.25, 0.0, 1.0)
    vine = np.where(dist <= row_width / 2, 1.0, vine * 0.8)
    keep = (w >= w_lo) & (w <= w_hi)
    row_len = max(w_hi - w_lo, res)
    for k in range(int(row_index.min()), int(row_index.max()) + 1):
        n_gaps = rng.poisson(gap_fraction * row_len / max(gap_length, res))
        on_row = row_index == k
        for _ in range(n_gaps):
            centre = rng.uniform(w_lo, w_hi)
            half = rng.uniform(0.5, 1.5) * gap_length / 2
            keep &= ~(on_row & (np.abs(w - centre) < half))
    grid = np.maximum(grid, np.where(keep, vine, 0.0))

    # trees and bushes
    area = rows * cols * res * res
    n = int(round(area / 60.0)) if n_trees is None else n_trees
    for _ in range(n):
        cr, cc0 = rng.uniform(0, rows * res), rng.uniform(0, cols * res)
        radius = rng.uniform(*tree_radius)
        d = np.hypot(rr - cr, cc - cc0)
        blob = np.clip((radius - d) / (0.3 * radius) + 1.0, 0.0, 1.0)  # 1 inside r*0.7, soft rim
        grid = np.maximum(grid, np.where(d <= 0.7 * radius, 1.0, blob * 0.9))

    grid = np.floor(np.clip(grid, 0, 1) * 255 + 0.5) / 255.0
    return PassabilityMap(grid.astype(np.float32), res,
                          f"synthetic_vineyard(seed={seed}, row_spacing={row_spacing:g}, angle_deg={angle_deg:g})")


