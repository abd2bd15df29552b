"""The maps vinepaper drives on: the surveyed part of the field and synthetic vineyards. Reading and checking a
grid, cutting segments and the local window are in :mod:`.passability`; the aerial map's file (pinned URL, checked
hash, fetching, choosing the map of a run) is in :mod:`.aerial`. This module offers the names of both.
"""

from __future__ import annotations

import numpy as np

from vinepaper.sim.aerial import (  # noqa: F401  (re-exported)
    AERIAL_MAP_COMMIT,
    AERIAL_MAP_SHA256,
    AERIAL_MAP_SHAPE,
    AERIAL_MAP_URL,
    MAP_CHOICES,
    AerialMapUnavailable,
    fetch_aerial_map,
    load_aerial_map,
    resolve_map,
    sha256_of,
)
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


