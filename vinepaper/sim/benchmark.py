"""The scenario benchmark beyond the paper's two test crops (``docs/model.md#benchmark``).

The paper trains on five routes of segments A and B and tests on two crops. Two scenarios cannot tell whether
an agent has learned the task or its routes, so this module builds more, by a seeded, documented procedure,
and stores them in ``data/benchmark.json`` (regenerated bit for bit by :func:`generate`; a test checks it):

* **A spatial split of the aerial map** (:class:`vinepaper.sim.split.Split`): a held-out region (a southern row
  band and an eastern column band) holds the paper's two test crops and every benchmark crop; segments A and B
  and the ``general`` profile's routes (:func:`vinepaper.sim.tasks.training_pool`) lie in the training region.
* **Aerial crops** of 101 x 101 and 121 x 121 cells inside the held-out region and the surveyed field, sharing
  no cell with the test crops (nor segments A and B) and at most 30 % of their cells with the other
  benchmark crops together (each crop's overlap with everything else is recorded, in cells). Overlapping crops
  are not independent samples, so intervals that resample scenarios are somewhat narrow.
* **Synthetic vineyards** from :func:`vinepaper.sim.terrain.synthetic_vineyard` spanning row spacing, row
  angle, gaps, clutter density and texture, with the generator parameters recorded per scenario.
* **Waypoints by rule** (:func:`place_waypoints`): on a passable cell whose 5 x 5 hitbox holds no impassable
  cell, at least 0.5 m from the crop's edge; legs of 3-10 m, alternating along-row and cross-row moves where
  the crop has a dominant row direction (:func:`row_orientation`); every leg connected by weighted A*; 4-6 legs.

Pure numpy/scipy; no torch. Evaluation on the benchmark is :mod:`vinepaper.experiments.benchmark`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vinepaper import paths
from vinepaper.io import write_text
from vinepaper.sim import split as sp
from vinepaper.sim.scenarios import Scenario, ScenarioError, _connectivity, check_cell
from vinepaper.sim.split import DEFAULT_SPLIT, Split, box_corners, crops_within, overlap_cells, paper_boxes
from vinepaper.sim.terrain import PassabilityMap, surveyed_mask, synthetic_vineyard

BENCHMARK_FILE = paths.DATA / "benchmark.json"
FORMAT = 1
KINDS = ("aerial", "synthetic")
SIZES = (101, 121)  # [cells] crop sides
LEG_M = (3.0, 10.0)  # [m] leg lengths
N_LEGS = (4, 6)  # legs per scenario, inclusive
EDGE_CELLS = 5  # [cells] waypoints keep 0.5 m from the crop's edge
ALONG_DEG, CROSS_DEG = 30.0, 60.0  # [deg] a leg within 30 deg of the rows runs along them, beyond 60 across
MAX_SHARED = 0.3  # no crop shares more than 30 % of its cells with the other benchmark crops
AERIAL_SHAPE = (882, 1600)  # [cells] the aerial map the split is stated on
COHERENT = 0.15  # structure-tensor coherence above which a crop has a dominant row direction


# ------------------------------------------------------------------------------------------- row direction
def row_orientation(grid) -> tuple[float, float]:
    """The dominant direction of the vine rows on ``grid`` and how dominant it is.

    From the structure tensor of the smoothed grid: gradients point across the rows, so the rows run
    perpendicular to the dominant gradient direction.

    :return: ``(angle_deg, coherence)``: the rows' direction in the world frame (x = row, y = column), in
        [0, 180) degrees from +x; coherence in [0, 1] (0: no preferred direction, 1: perfectly parallel rows).
    """
    from scipy.ndimage import gaussian_filter, sobel

    g = gaussian_filter(np.asarray(grid, dtype=np.float64), 1.5)
    gx, gy = sobel(g, axis=0), sobel(g, axis=1)  # x = rows, y = columns
    jxx, jyy, jxy = float((gx * gx).sum()), float((gy * gy).sum()), float((gx * gy).sum())
    grad = 0.5 * math.atan2(2.0 * jxy, jxx - jyy)  # the dominant gradient direction
    tr = jxx + jyy
    coherence = math.hypot(jxx - jyy, 2.0 * jxy) / tr if tr > 0 else 0.0
    return float(np.degrees(grad + math.pi / 2) % 180.0), float(coherence)


def leg_kind(a, b, row_angle_deg: float | None) -> str:
    """``"along"``, ``"cross"`` or ``"oblique"`` for the leg a -> b ((row, col) cells) against the rows'
    direction; ``"any"`` where the crop has no dominant row direction (``row_angle_deg`` None)."""
    if row_angle_deg is None:
        return "any"
    d = np.asarray(b, dtype=np.float64) - np.asarray(a, dtype=np.float64)
    ang = math.degrees(math.atan2(d[1], d[0])) % 180.0
    diff = abs(ang - row_angle_deg) % 180.0
    diff = min(diff, 180.0 - diff)
    return "along" if diff <= ALONG_DEG else "cross" if diff >= CROSS_DEG else "oblique"


# --------------------------------------------------------------------------------------------- waypoints
def free_cells(grid, edge: int = EDGE_CELLS) -> np.ndarray:
    """``(k, 2)`` cells below 1.0 whose 5 x 5 hitbox holds no impassable cell, ``edge`` cells from the border."""
    from scipy.ndimage import maximum_filter

    grid = np.asarray(grid)
    clear = maximum_filter((grid >= 1.0).astype(np.uint8), size=5, mode="constant", cval=1) == 0
    clear[:edge] = clear[-edge:] = False
    clear[:, :edge] = clear[:, -edge:] = False
    return np.argwhere(clear)


def place_waypoints(grid, rng: np.random.Generator, *, n_legs: int, row_angle_deg: float | None,
                    leg_m=LEG_M, resolution: float = 0.1, tries: int = 400) -> tuple[np.ndarray, list[str]] | None:
    """A chain of ``n_legs + 1`` waypoints on ``grid`` by the benchmark's rule, or None if ``tries`` fail.

    The first waypoint is a random free cell (:func:`free_cells`). Each next one is a free cell ``leg_m``
    metres away whose leg has the wanted kind: along the rows, then across, alternating (any kind where
    ``row_angle_deg`` is None), and that weighted A* connects to the previous one (it blocks cells at 1.0 and
    moves to the 8 neighbours, so it connects exactly the pairs of one 8-connected free component; the tests
    plan every leg with :func:`vinepaper.planners.weighted_astar`). If no cell of the wanted
    kind works, the leg takes any kind; a chain with rows but without both an along-row and a cross-row leg
    is drawn again.
    """
    free = free_cells(grid)
    if len(free) < 2:
        return None
    connected = _connectivity(grid)  # exactly the cell pairs weighted A* joins (8-connected cells below 1.0)
    lo, hi = leg_m[0] / resolution, leg_m[1] / resolution
    for _ in range(tries):
        wps = [free[rng.integers(len(free))]]
        kinds: list[str] = []
        for k in range(n_legs):
            d = np.hypot(*(free - wps[-1]).T)
            ring = free[(d >= lo) & (d <= hi)]
            if not len(ring):
                break
            want = None if row_angle_deg is None else ("along", "cross")[k % 2]
            order = rng.permutation(len(ring))
            chosen = None
            for strict in ((True, False) if want else (False,)):
                for i in order[:60]:
                    cand = ring[i]
                    kind = leg_kind(wps[-1], cand, row_angle_deg)
                    if strict and kind != want:
                        continue
                    if len(wps) >= 2 and np.hypot(*(cand - wps[-2])) < lo:  # no straight back
                        continue
                    if connected(wps[-1], cand):
                        chosen = cand
                        break
                if chosen is not None:
                    break
            if chosen is None:
                break
            kinds.append(leg_kind(wps[-1], chosen, row_angle_deg))
            wps.append(chosen)
        mixed = row_angle_deg is None or {"along", "cross"} <= set(kinds)
        if len(wps) == n_legs + 1 and mixed:
            return np.asarray(wps, dtype=np.int64), kinds
    return None


# ----------------------------------------------------------------------------------------------- scenarios
@dataclass(frozen=True)
class BenchmarkScenario(Scenario):
    """A benchmark scenario: a :class:`~vinepaper.sim.scenarios.Scenario` and how it was made.

    :param kind: ``"aerial"`` or ``"synthetic"``.
    :param generator: the synthetic generator's parameters (empty for aerial crops).
    :param row_angle_deg: [deg] the rows' direction (None: no dominant direction).
    :param leg_kinds: per leg, ``"along"``, ``"cross"``, ``"oblique"`` or ``"any"``.
    :param overlap: cells shared with the test crops, the training region and the other benchmark crops.
    """

    kind: str = "aerial"
    generator: dict = field(default_factory=dict)
    row_angle_deg: float | None = None
    leg_kinds: tuple = ()
    overlap: dict = field(default_factory=dict)

    @property
    def n_legs(self) -> int:
        return len(self.waypoints) - 1


def _straight(wps, resolution: float = 0.1) -> float:
    return round(float(np.hypot(*np.diff(np.asarray(wps), axis=0).T).sum() * resolution), 2)


def _orientation(grid) -> float | None:
    angle, coherence = row_orientation(grid)
    return round(angle, 1) if coherence >= COHERENT else None


def aerial_candidates(aerial: PassabilityMap, split: Split, sizes=SIZES, stride: int = 10) -> list[tuple]:
    """Every crop ``(r0, c0, size)`` on a ``stride`` lattice inside the held-out region and the surveyed field
    that shares no cell with the paper's segments or test crops."""
    held = split.held_out(aerial.shape) & surveyed_mask(aerial.grid)
    boxes = list(paper_boxes().values())
    return [(r0, c0, size) for size in sizes for r0, c0 in crops_within(held, size, stride)
            if not any(overlap_cells((r0, c0, r0 + size, c0 + size), b) for b in boxes)]


def generate_aerial(aerial: PassabilityMap, *, seed: int = 0, n: int = 24, split: Split = DEFAULT_SPLIT) -> dict:
    """``n`` aerial crops by the benchmark's procedure (seeded): candidates from :func:`aerial_candidates` in a
    seeded order, alternating the two sizes, each kept if afterwards no kept crop (itself included) has more
    than :data:`MAX_SHARED` of its cells inside the other kept crops, and :func:`place_waypoints` succeeds on it.
    (The held-out region holds only about 21 disjoint crops of these sizes, so crops may share a margin; the
    file states each crop's overlaps in cells.)"""
    _check_full_map(aerial)
    rng = np.random.default_rng(seed)
    cands = aerial_candidates(aerial, split)
    by_size = {s: [c for c in cands if c[2] == s] for s in SIZES}
    orders = {s: list(rng.permutation(len(by_size[s]))) for s in SIZES}
    kept: list[tuple] = []
    count = np.zeros(aerial.shape, dtype=np.int64)  # how many kept crops cover each cell
    entries: dict[str, dict] = {}
    turn = 0

    def fits(box) -> bool:
        r0, c0, r1, c1 = box
        if (count[r0:r1, c0:c1] > 0).sum() > MAX_SHARED * (r1 - r0) * (c1 - c0):
            return False
        for k in kept:  # a crop kept before must not now be shared beyond the limit either
            kb = (k[0], k[1], k[0] + k[2], k[1] + k[2])
            if not overlap_cells(kb, box):
                continue
            inside = count[kb[0]:kb[2], kb[1]:kb[3]] - 1 + sp.box_mask(aerial.shape, box)[kb[0]:kb[2], kb[1]:kb[3]]
            if (inside > 0).sum() > MAX_SHARED * k[2] * k[2]:
                return False
        return True

    while len(kept) < n and any(orders.values()):
        size = SIZES[turn % len(SIZES)]
        turn += 1
        if not orders[size]:
            continue
        r0, c0, _ = by_size[size][orders[size].pop(0)]
        box = (r0, c0, r0 + size, c0 + size)
        if not fits(box):
            continue
        crop = aerial.grid[r0:r0 + size, c0:c0 + size]
        angle = _orientation(crop)
        placed = place_waypoints(crop, rng, n_legs=int(rng.integers(N_LEGS[0], N_LEGS[1] + 1)),
                                 row_angle_deg=angle)
        if placed is None:
            continue
        wps, kinds = placed
        kept.append((r0, c0, size))
        count[r0:r0 + size, c0:c0 + size] += 1
        entries[f"aerial-{len(kept):02d}"] = {
            "corners": box_corners(r0, c0, size), "waypoints": wps.tolist(), "leg_kinds": kinds,
            "row_angle_deg": angle, "straight_line_m": _straight(wps)}
    if len(kept) < n:
        raise ScenarioError(f"benchmark: found only {len(kept)} of {n} aerial crops; lower n or change the split")
    # each crop's overlap with everything else, in cells
    boxes = paper_boxes()
    train = split.training(aerial.shape)
    for name, e in entries.items():
        box = sp.crop_box(e["corners"])
        mine = sp.box_mask(aerial.shape, box)
        others = np.zeros(aerial.shape, dtype=bool)
        for k, o in entries.items():
            if k != name:
                others |= sp.box_mask(aerial.shape, sp.crop_box(o["corners"]))
        e["overlap_cells"] = {
            "test1": overlap_cells(box, boxes["test1"]), "test2": overlap_cells(box, boxes["test2"]),
            "segments_A_B": overlap_cells(box, boxes["A"]) + overlap_cells(box, boxes["B"]),
            "training_region": int((mine & train).sum()),
            "other_benchmark_crops": int((mine & others).sum())}
    return entries


def _check_full_map(aerial: PassabilityMap) -> None:
    """The split is stated in the whole aerial map's cells: refuse a crop or another map."""
    if tuple(aerial.shape) != AERIAL_SHAPE or tuple(getattr(aerial, "offset", (0, 0))) != (0, 0):
        raise ScenarioError(f"the benchmark's split is defined on the whole {AERIAL_SHAPE[0]} x {AERIAL_SHAPE[1]} "
                            f"aerial map, got a {aerial.shape[0]} x {aerial.shape[1]} map at offset "
                            f"{tuple(getattr(aerial, 'offset', (0, 0)))}: pass vinepaper.sim.aerial.load_aerial_map()")


def synthetic_parameters(rng: np.random.Generator) -> dict:
    """One draw of the synthetic generator's parameters spanning the benchmark's range (rounded, so the file
    states them exactly)."""
    return {
        "row_spacing": round(float(rng.uniform(1.8, 3.2)), 2),  # [m]
        "row_width": round(float(rng.uniform(0.35, 0.7)), 2),  # [m]
        "angle_deg": round(float(rng.uniform(0.0, 180.0)), 1),  # [deg]
        "gap_fraction": round(float(rng.uniform(0.0, 0.25)), 3),
        "gap_length": round(float(rng.uniform(0.8, 2.0)), 2),  # [m]
        "headland": round(float(rng.uniform(1.0, 2.5)), 2),  # [m]
        "n_trees": int(rng.integers(0, 9)),  # clutter: 0-8 blobs per crop
        "texture": round(float(rng.uniform(0.05, 0.4)), 3),
    }


def synthetic_map(entry: dict) -> PassabilityMap:
    """The synthetic vineyard of a benchmark entry (its ``shape``, ``map_seed`` and ``generator``)."""
    return synthetic_vineyard(tuple(entry["shape"]), seed=int(entry["map_seed"]), **entry["generator"])


def generate_synthetic(*, seed: int = 0, n: int = 24) -> dict:
    """``n`` synthetic scenarios: generator parameters drawn by :func:`synthetic_parameters`, sizes alternating
    101 and 121, waypoints by :func:`place_waypoints` (the rows' direction is known from ``angle_deg``)."""
    rng = np.random.default_rng(1_000_003 + seed)
    entries: dict[str, dict] = {}
    for _attempt in range(20 * n):
        if len(entries) == n:
            break
        size = SIZES[len(entries) % len(SIZES)]
        entry = {"shape": [size, size], "map_seed": int(rng.integers(2**31)), "generator": synthetic_parameters(rng)}
        grid = synthetic_map(entry).grid
        # angle_deg rotates the rows: along-row direction (sin a, cos a) in (row, col)
        a = math.radians(entry["generator"]["angle_deg"])
        angle = round(math.degrees(math.atan2(math.cos(a), math.sin(a))) % 180.0, 1)
        placed = place_waypoints(grid, rng, n_legs=int(rng.integers(N_LEGS[0], N_LEGS[1] + 1)),
                                 row_angle_deg=angle)
        if placed is None:
            continue
        wps, kinds = placed
        entries[f"synthetic-{len(entries) + 1:02d}"] = {
            **entry, "waypoints": wps.tolist(), "leg_kinds": kinds, "row_angle_deg": angle,
            "straight_line_m": _straight(wps)}
    if len(entries) < n:
        raise ScenarioError(f"benchmark: placed waypoints on only {len(entries)} of {n} synthetic vineyards")
    return entries


def generate(aerial: PassabilityMap | None, *, seed: int = 0, n_aerial: int = 24, n_synthetic: int = 24,
             split: Split = DEFAULT_SPLIT) -> dict:
    """The whole benchmark specification (what ``data/benchmark.json`` holds). Without the aerial map only the
    synthetic part is generated (``"aerial"`` is then empty)."""
    spec = {
        "_comment": "The scenario benchmark (vinepaper.sim.benchmark; docs/model.md#benchmark). Regenerate with "
                    "`python -m vinepaper.sim.benchmark`. Corners are 1-based inclusive [row, col] of the aerial map;"
                    " waypoints 0-based (row, col) cells of the crop; angles in degrees from +x (the row axis).",
        "format": FORMAT, "seed": seed, "split": split.to_json(),
        "rules": {"sizes": list(SIZES), "leg_m": list(LEG_M), "legs": list(N_LEGS), "edge_cells": EDGE_CELLS,
                  "along_deg": ALONG_DEG, "cross_deg": CROSS_DEG, "coherent": COHERENT},
        "aerial": generate_aerial(aerial, seed=seed, n=n_aerial, split=split) if aerial is not None else {},
        "synthetic": generate_synthetic(seed=seed, n=n_synthetic),
    }
    return spec


def dumps(spec: dict) -> str:
    """The benchmark file's text: JSON with one waypoint list per line, so diffs stay readable."""
    return json.dumps(spec, indent=1, sort_keys=False) + "\n"


def write_benchmark(spec: dict, path: str | Path = BENCHMARK_FILE) -> Path:
    path = Path(path)
    write_text(path, dumps(spec))
    return path


def read_spec(path: str | Path = BENCHMARK_FILE) -> dict:
    path = Path(path)
    try:
        spec = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ScenarioError(f"{path}: cannot read the benchmark file ({exc}); regenerate it with "
                            "`python -m vinepaper.sim.benchmark`") from exc
    if not isinstance(spec, dict) or spec.get("format") != FORMAT:
        raise ScenarioError(f"{path}: not a vinepaper benchmark file of format {FORMAT}; regenerate it with "
                            "`python -m vinepaper.sim.benchmark`")
    return spec


def load_benchmark(aerial: PassabilityMap | None = None, *, kinds=KINDS, path: str | Path = BENCHMARK_FILE
                   ) -> list[BenchmarkScenario]:
    """The benchmark's scenarios of ``kinds``, each waypoint checked (:func:`vinepaper.sim.scenarios.check_cell`).

    :param aerial: the aerial map (needed for ``"aerial"``; without it pass ``kinds=("synthetic",)``).
    """
    kinds = (kinds,) if isinstance(kinds, str) else tuple(kinds)
    bad = [k for k in kinds if k not in KINDS]
    if bad:
        raise ValueError(f"unknown benchmark kind(s) {bad}: use {', '.join(KINDS)}")
    if "aerial" in kinds and not isinstance(aerial, PassabilityMap):
        raise ScenarioError("the benchmark's aerial scenarios need the aerial map (vinepaper.sim.terrain."
                            "load_aerial_map()); without it load kinds=('synthetic',)")
    spec = read_spec(path)
    out = []
    for kind in kinds:
        for name, e in spec[kind].items():
            seg = aerial.segment(e["corners"], name=name) if kind == "aerial" else synthetic_map(e)
            wps = np.asarray(e["waypoints"], dtype=np.int64)
            for k, w in enumerate(wps):
                check_cell(seg.grid, w, f"benchmark {name} waypoint {k}")
            out.append(BenchmarkScenario(
                name, seg, np.asarray(e["corners"]) if kind == "aerial" else None, wps, float(e["straight_line_m"]),
                "benchmark", kind=kind, generator=dict(e.get("generator", {})), row_angle_deg=e["row_angle_deg"],
                leg_kinds=tuple(e["leg_kinds"]), overlap=dict(e.get("overlap_cells", {}))))
    return out


def main(argv=None) -> int:
    """Regenerate ``data/benchmark.json`` (needs the aerial map: ``VINEPAPER_AERIAL_MAP`` or ``data/``)."""
    import argparse

    from vinepaper.sim.aerial import load_aerial_map

    p = argparse.ArgumentParser(prog="python -m vinepaper.sim.benchmark", description=main.__doc__)
    p.add_argument("--out", default=str(BENCHMARK_FILE))
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    path = write_benchmark(generate(load_aerial_map(), seed=a.seed), a.out)
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
