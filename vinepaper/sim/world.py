"""What a notebook runs on: the map, resolved once, with the training task and the held-out scenarios."""

from __future__ import annotations

import numpy as np

from vinepaper.sim.aerial import AERIAL_MAP_SHA256, load_aerial_map, resolve_map
from vinepaper.sim.env import make_task
from vinepaper.sim.passability import PassabilityMap
from vinepaper.sim.scenarios import held_out_scenarios, synthetic_held_out_scenarios


class World:
    """What a notebook runs on, resolved once: the full map (if aerial), the training task, the test scenarios,
    and a note saying which map it is (stamped on every figure).

    :param map_source: ``"auto"`` (aerial if a local copy exists, else synthetic), ``"aerial"`` or ``"synthetic"``.
    :param seed: seed of the synthetic segments.
    """

    def __init__(self, map_source: str = "auto", seed: int = 0) -> None:
        self.is_aerial = resolve_map(map_source, log=lambda _: None) == "aerial"
        if self.is_aerial:
            self.full_map: PassabilityMap | None = load_aerial_map()
            self.task = make_task(self.full_map)
            self.tests = held_out_scenarios(self.full_map)
            self.note = "map: the paper's aerial passability map (test crops chosen by vinepaper, see data/README.md)"
        else:
            self.full_map = None
            self.task = make_task("synthetic", seed=seed)
            self.tests = synthetic_held_out_scenarios(seed)
            self.note = f"map: SYNTHETIC vineyard (seed {seed}), the aerial map was not available"

    @property
    def map_name(self) -> str:
        """``"aerial"`` or ``"synthetic"``."""
        return "aerial" if self.is_aerial else "synthetic"

    @property
    def map_sha256(self) -> str:
        """What the results are computed on: the aerial map file's sha256 (checked when it is loaded), or the sha256
        of the synthetic test scenarios' grids."""
        if self.is_aerial:
            return AERIAL_MAP_SHA256
        import hashlib

        h = hashlib.sha256()
        for sc in self.tests:
            h.update(np.ascontiguousarray(sc.map.grid, dtype=np.float64).tobytes())
        return h.hexdigest()

    def __repr__(self) -> str:
        return f"World({self.task.name}, {len(self.tests)} test scenarios)"
