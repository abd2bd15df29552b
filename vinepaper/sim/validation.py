"""The validation scenarios: where free choices (the hybrid's look-ahead k, a controller's settings) are made,
apart from the benchmark and the test crops they are reported on (``docs/model.md#validation``).

Drawn by the benchmark's own rules (:mod:`vinepaper.sim.benchmark`: crop sizes, waypoint placement, leg lengths)
but elsewhere: aerial crops inside the aerial map's **training region** that share no cell with the held-out
region (the benchmark's and the test crops' side of the split), with the paper's training segments A and B (where
the ``quick`` agents trained), or with any crop of the ``general`` profile's training pool (where the ``general``
agents trained); and synthetic vineyards of the benchmark's generator family from a seed stream of their own.
Nothing here is read by the benchmark's or the test protocol's steps.

The ``general`` pool's 40 crops cover most of the training region: what it leaves clear holds only two disjoint
crops of 101 cells (three of 81, five of 71), so the set is two aerial crops and, for the rest, synthetic
vineyards, which no agent has seen (the pool's are drawn from another seed stream).
"""

from __future__ import annotations

import math

import numpy as np

from vinepaper.sim import benchmark as sb
from vinepaper.sim import split as sp
from vinepaper.sim.tasks import training_pool
from vinepaper.sim.terrain import PassabilityMap, surveyed_mask

VALIDATION_SEED = 9_100_003  # the seed stream of the validation draws (the benchmark's is 0, the pool's 7,000,001)
SIZE = 101  # [cells] crop side: the benchmark's smaller size (the training region left free holds more of them)


def excluded_mask(aerial: PassabilityMap, split: sp.Split | None = None, pool=None) -> np.ndarray:
    """``(rows, cols)`` bool: the cells a validation crop may not touch — the held-out region, segments A and B,
    the test crops, and every aerial crop of the ``general`` training pool (``pool``: its segments; default: drawn
    as the profile draws them)."""
    split = split or sp.Split()
    shape = aerial.shape
    out = split.held_out(shape).copy()
    for box in sp.paper_boxes().values():
        out |= sp.box_mask(shape, box)
    pool = training_pool(aerial, n_synthetic=0, split=split) if pool is None else pool
    for seg in pool:
        if seg.corners is not None:
            out |= sp.box_mask(shape, sp.crop_box(seg.corners))
    return out


def validation_scenarios(aerial: PassabilityMap | None, *, n_aerial: int = 2, n_synthetic: int = 16,
                         seed: int = 0, split: sp.Split | None = None, pool=None) -> list[sb.BenchmarkScenario]:
    """``n_aerial`` aerial crops (none when ``aerial`` is None) and ``n_synthetic`` synthetic vineyards, each with
    waypoints by the benchmark's rule, no two aerial crops sharing a cell. The synthetic vineyards are drawn from
    a stream of their own: the same whether the aerial map is there or not.

    :raises ScenarioError: too few free crops for ``n_aerial``.
    """
    split = split or sp.Split()
    rng = np.random.default_rng(VALIDATION_SEED + seed)
    out: list[sb.BenchmarkScenario] = []
    if aerial is not None and n_aerial:
        sb._check_full_map(aerial)
        blocked = excluded_mask(aerial, split, pool)
        allowed = ~blocked & surveyed_mask(aerial.grid)
        cands = sp.crops_within(allowed, SIZE)
        taken = np.zeros(aerial.shape, dtype=bool)
        for i in rng.permutation(len(cands)):
            if sum(s.kind == "aerial" for s in out) == n_aerial:
                break
            r0, c0 = cands[i]
            box = (r0, c0, r0 + SIZE, c0 + SIZE)
            if taken[r0:r0 + SIZE, c0:c0 + SIZE].any():
                continue
            crop = aerial.grid[r0:r0 + SIZE, c0:c0 + SIZE]
            angle = sb._orientation(crop)
            placed = sb.place_waypoints(crop, rng, n_legs=int(rng.integers(sb.N_LEGS[0], sb.N_LEGS[1] + 1)),
                                        row_angle_deg=angle)
            if placed is None:
                continue
            wps, kinds = placed
            taken |= sp.box_mask(aerial.shape, box)
            corners = sp.box_corners(r0, c0, SIZE)
            name = f"validation-aerial-{sum(s.kind == 'aerial' for s in out) + 1:02d}"
            out.append(sb.BenchmarkScenario(name, aerial.segment(corners, name=name), np.asarray(corners), wps,
                                            sb._straight(wps), "validation", kind="aerial", row_angle_deg=angle,
                                            leg_kinds=tuple(kinds)))
        if sum(s.kind == "aerial" for s in out) < n_aerial:
            from vinepaper.sim.scenarios import ScenarioError

            raise ScenarioError(f"validation: found only {len(out)} of {n_aerial} aerial crops clear of the "
                                "benchmark, the tests, segments A and B and the general pool")
    k = 0
    rng = np.random.default_rng((VALIDATION_SEED, seed, 1))  # the synthetic draws' own stream: the same vineyards
    while sum(s.kind == "synthetic" for s in out) < n_synthetic:  # with the aerial map and without it
        entry = {"shape": [SIZE, SIZE], "map_seed": int(rng.integers(2**31)), "generator": sb.synthetic_parameters(rng)}
        seg_map = sb.synthetic_map(entry)
        a = math.radians(entry["generator"]["angle_deg"])  # the rows' direction, as the benchmark states it
        angle = round(math.degrees(math.atan2(math.cos(a), math.sin(a))) % 180.0, 1)
        placed = sb.place_waypoints(seg_map.grid, rng, n_legs=int(rng.integers(sb.N_LEGS[0], sb.N_LEGS[1] + 1)),
                                    row_angle_deg=angle)
        k += 1
        if placed is None:
            if k > 20 * n_synthetic:
                raise RuntimeError("validation: the synthetic generator keeps failing the waypoint rule")
            continue
        wps, kinds = placed
        name = f"validation-synthetic-{sum(s.kind == 'synthetic' for s in out) + 1:02d}"
        out.append(sb.BenchmarkScenario(name, seg_map, None, wps, sb._straight(wps), "validation", kind="synthetic",
                                        generator={**entry["generator"], "map_seed": entry["map_seed"]},
                                        row_angle_deg=angle, leg_kinds=tuple(kinds)))
    return out
