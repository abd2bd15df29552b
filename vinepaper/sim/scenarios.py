"""The paper's training segments and routes and the two test scenarios, stored as data in
``data/scenarios.json``, loaded and validated here.

A waypoint or route end must lie on its segment, on a cell below 1.0, and out of collision (fewer than five
impassable cells in its 5 x 5 hitbox); otherwise :class:`ScenarioError` names it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vinepaper import paths
from vinepaper.sim.layout import COLLISION_CELLS
from vinepaper.sim.terrain import RESOLUTION, PassabilityMap, hitbox

SCENARIO_FILE = paths.DATA / "scenarios.json"


class ScenarioError(ValueError):
    """A scenario file or one of its waypoints is invalid."""


@dataclass(frozen=True)
class Segment:
    """A segment of a map with its routes.

    :param name: e.g. ``"A"`` or ``"test1"``.
    :param map: the segment's passability grid (outside the corner polygon = 1).
    :param corners: ``(4, 2)`` 1-based inclusive [row, col] corners in the parent map (None for a whole map).
    :param routes: ``(k, 2, 2)`` start and goal cells (0-based row, col) of each route.
    """

    name: str
    map: PassabilityMap
    corners: np.ndarray | None
    routes: np.ndarray

    @property
    def routes_m(self) -> np.ndarray:
        """``(k, 2, 2)`` routes in world metres."""
        return self.routes.astype(np.float64) * self.map.resolution


@dataclass(frozen=True)
class Scenario:
    """A held-out scenario: a segment and the waypoints to visit in order.

    :param waypoints: ``(n, 2)`` 0-based (row, col) cells.
    :param straight_line_m: [m] the paper's straight-line reference length.
    """

    name: str
    map: PassabilityMap
    corners: np.ndarray | None
    waypoints: np.ndarray
    straight_line_m: float
    choice: str = ""

    @property
    def waypoints_m(self) -> np.ndarray:
        return self.waypoints.astype(np.float64) * self.map.resolution


def check_cell(grid: np.ndarray, cell, what: str) -> None:
    """Raise :class:`ScenarioError` naming ``what`` if ``cell`` is off the grid, impassable or in collision."""
    r, c = int(cell[0]), int(cell[1])
    rows, cols = grid.shape
    if not (0 <= r < rows and 0 <= c < cols):
        raise ScenarioError(f"{what} cell {(r, c)} lies off its {rows} x {cols} segment")
    if grid[r, c] >= 1.0:
        raise ScenarioError(f"{what} cell {(r, c)} is impassable (value 1.0); move it onto free ground")
    n_ones = int((hitbox(grid, r * RESOLUTION, c * RESOLUTION) >= 1.0).sum())
    if n_ones >= COLLISION_CELLS:
        raise ScenarioError(
            f"{what} cell {(r, c)} is in collision: {n_ones} of its 25 hitbox cells are impassable "
            f"(>= {COLLISION_CELLS}); move it or choose another crop"
        )


def _cells(value, what: str) -> np.ndarray:
    try:
        arr = np.asarray(value)
    except ValueError:  # ragged
        raise ScenarioError(f"{what}: expected a list of integer [row, col] cells, got a ragged list") from None
    if arr.ndim < 1 or arr.shape[-1] != 2 or not np.issubdtype(arr.dtype, np.integer):
        raise ScenarioError(f"{what}: expected integer (row, col) cells, got {value!r}")
    return arr.astype(np.int64)


def _need(entry, key: str, where: str):
    if not isinstance(entry, dict):
        raise ScenarioError(f"{where}: expected an object with {key!r}, got {type(entry).__name__}")
    if key not in entry or entry[key] is None:
        raise ScenarioError(f"{where}: missing {key!r}")
    return entry[key]


def _check_schema(spec, path) -> None:
    """Every key the loaders read, with its shape, so a broken file fails here with the key's name."""
    if not isinstance(spec, dict):
        raise ScenarioError(f"{path}: expected a JSON object at the top, got {type(spec).__name__}")
    known = {"resolution_m", "training_segments", "test_scenarios"}
    extra = sorted(k for k in spec if k not in known and not str(k).startswith("_"))
    if extra:
        raise ScenarioError(f"{path}: unknown key(s) {extra} (known: {sorted(known)}; '_'-prefixed keys are comments)")
    res = spec.get("resolution_m", RESOLUTION)
    if res != RESOLUTION:
        raise ScenarioError(f"{path}: resolution_m is {res!r}, but the model's cells are {RESOLUTION} m "
                            "(docs/model.md#frames): the scenarios must be given on that grid")
    for section in ("training_segments", "test_scenarios"):
        entries = _need(spec, section, str(path))
        if not isinstance(entries, dict) or not entries:
            raise ScenarioError(f"{path}: {section!r} must be a non-empty object of named entries")
    def no_extras(entry, allowed, where):
        bad = sorted(k for k in entry if k not in allowed and not str(k).startswith("_"))
        if bad:
            raise ScenarioError(f"{where}: unknown key(s) {bad} (known: {sorted(allowed)})")

    for name, entry in spec["training_segments"].items():
        where = f"{path}: training_segments.{name}"
        if isinstance(entry, dict):
            no_extras(entry, {"corners", "routes"}, where)
        corners = _cells(_need(entry, "corners", where), f"{where}.corners")
        if corners.shape != (4, 2):
            raise ScenarioError(f"{where}.corners: expected 4 [row, col] corners, got shape {corners.shape}")
        routes = _cells(_need(entry, "routes", where), f"{where}.routes")
        if routes.ndim != 3 or routes.shape[1:] != (2, 2) or len(routes) < 1:
            raise ScenarioError(f"{where}.routes: expected a list of [[row, col], [row, col]] start-goal pairs")
        for k, (a, b) in enumerate(routes):
            if (a == b).all():
                raise ScenarioError(f"{where}.routes[{k}]: start and goal are the same cell {tuple(a)}")
    for name, entry in spec["test_scenarios"].items():
        where = f"{path}: test_scenarios.{name}"
        if isinstance(entry, dict):
            no_extras(entry, {"corners", "waypoints", "straight_line_m", "choice"}, where)
        corners = _cells(_need(entry, "corners", where), f"{where}.corners")
        if corners.shape != (4, 2):
            raise ScenarioError(f"{where}.corners: expected 4 [row, col] corners, got shape {corners.shape}")
        wps = _cells(_need(entry, "waypoints", where), f"{where}.waypoints")
        if wps.ndim != 2 or len(wps) < 2:
            raise ScenarioError(f"{where}.waypoints: a scenario needs at least 2 waypoints (a start and a goal), "
                                f"got {len(wps) if wps.ndim == 2 else 0}")
        same = np.flatnonzero((wps[1:] == wps[:-1]).all(axis=1))
        if len(same):
            raise ScenarioError(f"{where}.waypoints[{same[0] + 1}]: repeats the waypoint before it "
                                f"{tuple(wps[same[0]])}")
        length = _need(entry, "straight_line_m", where)
        if isinstance(length, bool) or not isinstance(length, int | float) or not 0 < length < float("inf"):
            raise ScenarioError(f"{where}.straight_line_m: expected a positive length in m, got {length!r}")
        if not isinstance(entry.get("choice", ""), str):
            raise ScenarioError(f"{where}.choice: expected text")


def load_spec(path: str | Path = SCENARIO_FILE) -> dict:
    """The raw scenario specification (JSON, UTF-8), checked against the schema the loaders read."""
    try:
        spec = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read the scenario file ({exc})") from exc
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text (byte {exc.start}); save the scenario file as UTF-8 "
                            "JSON") from None
    _check_schema(spec, path)
    return spec


def _need_map(aerial) -> None:
    if not isinstance(aerial, PassabilityMap):
        raise TypeError(f"expected the aerial PassabilityMap (vinepaper.sim.aerial.load_aerial_map()), got "
                        f"{type(aerial).__name__}")


def training_segments(aerial: PassabilityMap, path: str | Path = SCENARIO_FILE) -> list[Segment]:
    """The paper's training segments A and B cut from ``aerial``, with their routes, validated."""
    _need_map(aerial)
    out = []
    for name, entry in load_spec(path)["training_segments"].items():
        seg_map = aerial.segment(entry["corners"], name=name)
        routes = _cells(entry["routes"], f"segment {name} routes").reshape(-1, 2, 2)
        for k, (a, b) in enumerate(routes):
            check_cell(seg_map.grid, a, f"segment {name} route {k} start")
            check_cell(seg_map.grid, b, f"segment {name} route {k} goal")
        out.append(Segment(name, seg_map, np.asarray(entry["corners"]), routes))
    return out


def held_out_scenarios(aerial: PassabilityMap, path: str | Path = SCENARIO_FILE) -> list[Scenario]:
    """The two held-out test scenarios cut from ``aerial``, validated."""
    _need_map(aerial)
    out = []
    for name, entry in load_spec(path)["test_scenarios"].items():
        seg_map = aerial.segment(entry["corners"], name=f"test{name}")
        wps = _cells(entry["waypoints"], f"scenario {name} waypoints")
        for k, w in enumerate(wps):
            check_cell(seg_map.grid, w, f"scenario {name} waypoint {k}")
        out.append(Scenario(name, seg_map, np.asarray(entry["corners"]), wps,
                                float(entry["straight_line_m"]), entry.get("choice", "")))
    return out


def _connectivity(grid):
    """``connected(a, b)``: whether a path of 8-connected cells below 1.0 joins cells ``a`` and ``b``, the
    routes weighted A* can find (it blocks cells at 1.0 and moves to any of the 8 neighbours)."""
    from scipy.ndimage import label

    labels, _ = label(np.asarray(grid) < 1.0, structure=np.ones((3, 3), dtype=bool))

    def connected(a, b) -> bool:
        la, lb = labels[a[0], a[1]], labels[b[0], b[1]]
        return bool(la and la == lb)

    return connected


def synthetic_segments(seed: int = 0, n_segments: int = 2, shape=(121, 121), n_routes: int = 3,
                       min_length_m: float = 6.0) -> list[Segment]:
    """Training segments on synthetic vineyards: each with ``n_routes`` routes along free inter-row lanes.

    Starts and goals are drawn (seeded) among cells whose whole hitbox is free of impassable cells, with the
    goal at least ``min_length_m`` away; used when the aerial map is not available and for extra training maps.
    """
    from vinepaper.sim.terrain import synthetic_vineyard

    for name, v, lo in (("seed", seed, 0), ("n_segments", n_segments, 1), ("n_routes", n_routes, 1)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < lo:
            raise ScenarioError(f"synthetic segments: {name} must be a whole number >= {lo}, got {v!r}")
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n_segments):
        seg_map = synthetic_vineyard(shape, seed=int(rng.integers(2**31)), angle_deg=float(rng.choice([0, 90])))
        grid = seg_map.grid
        # free cells: no impassable cell within the 5 x 5 hitbox, and low passability around
        from scipy.ndimage import maximum_filter

        free = np.argwhere(maximum_filter(grid, size=7, mode="constant", cval=1.0) < 0.6)
        if len(free) < 2:
            raise ScenarioError(f"synthetic segment {k}: no free cells for routes; change the seed")
        connected = _connectivity(grid)
        routes = []
        for _ in range(200 * n_routes):
            a, b = free[rng.integers(len(free), size=2)]
            if np.hypot(*(a - b)) * seg_map.resolution < min_length_m:
                continue
            if not connected(a, b):  # keep only routes that a path connects
                continue
            routes.append((a, b))
            if len(routes) == n_routes:
                break
        if len(routes) < n_routes:
            raise ScenarioError(f"synthetic segment {k}: found only {len(routes)} connected routes; change the seed")
        seg = Segment(f"syn{k}", seg_map, None, np.asarray(routes, dtype=np.int64).reshape(-1, 2, 2))
        out.append(seg)
    return out


def synthetic_held_out_scenarios(seed: int = 0, shape=(121, 121), n_waypoints=(6, 10), leg_m: tuple = (3.0, 9.0)
                             ) -> list[Scenario]:
    """Two held-out scenarios on synthetic vineyards (for running without the aerial map): waypoint chains
    on free cells, each leg ``leg_m`` metres long and connected by weighted A*."""
    from scipy.ndimage import maximum_filter

    from vinepaper.sim.terrain import synthetic_vineyard

    rng = np.random.default_rng(10_000 + seed)
    out = []
    for k, n in enumerate(n_waypoints):
        seg_map = synthetic_vineyard(shape, seed=int(rng.integers(2**31)), angle_deg=90.0 * k)
        grid = seg_map.grid
        free = np.argwhere(maximum_filter(grid, size=7, mode="constant", cval=1.0) < 0.6)
        connected = _connectivity(grid)
        wps = [free[rng.integers(len(free))]]
        for _ in range(5000):
            if len(wps) == n:
                break
            cand = free[rng.integers(len(free))]
            dist = np.hypot(*(cand - wps[-1])) * seg_map.resolution
            if not (leg_m[0] <= dist <= leg_m[1]):
                continue
            if not connected(wps[-1], cand):
                continue
            wps.append(cand)
        if len(wps) < n:
            raise ScenarioError(f"synthetic held-out scenario {k + 1}: could not place {n} waypoints; change the seed")
        wps = np.asarray(wps, dtype=np.int64)
        straight = float(np.hypot(*np.diff(wps, axis=0).T).sum() * seg_map.resolution)
        out.append(Scenario(str(k + 1), seg_map, None, wps, round(straight, 2),
                                "synthetic stand-in for the paper's test scenario"))
    return out
