"""Alternative test crops: how much of Table 1 is vinepaper's choice of the two crops (``docs/model.md#crops``).

The paper's test maps were never published, and vinepaper chose its own two crops (``data/README.md``). An
alternative crop of a test scenario keeps everything the paper states — its size and its waypoints in the crop's
cells, so the straight-line length is the paper's exactly — and moves the crop elsewhere, under the rules the
chosen crops were picked by: inside the surveyed field and the aerial map's held-out region (where both chosen
crops lie), sharing no cell with the paper's training segments, no waypoint in collision (at most four impassable
cells in its hitbox, none under it), and every leg connected by weighted A*. :func:`alternative_crops` draws them
on a lattice in a seeded order.
"""

from __future__ import annotations

import numpy as np

from vinepaper.sim import split as sp
from vinepaper.sim.scenarios import Scenario, ScenarioError, check_cell
from vinepaper.sim.terrain import PassabilityMap, surveyed_mask

CROP_SEED = 5_300_007  # the seed stream of the crops' order
STRIDE = 10  # [cells] the lattice candidate crops are taken on


def _connected(grid, waypoints) -> bool:
    """Whether weighted A* joins every consecutive pair: the same 8-connected component of cells below 1.0
    (:func:`vinepaper.sim.scenarios._connectivity`, exactly the pairs it can join)."""
    from vinepaper.sim.scenarios import _connectivity

    connected = _connectivity(grid)
    return all(connected(a, b) for a, b in zip(waypoints[:-1], waypoints[1:], strict=True))


def alternative_crops(aerial: PassabilityMap, scenario: Scenario, *, n: int = 20, seed: int = 0,
                      split: sp.Split | None = None) -> list[Scenario]:
    """``n`` alternative crops of ``scenario`` (a test scenario cut from ``aerial``): the same size and waypoints,
    elsewhere, by the rules of this module's docstring; named ``<scenario>@<r0>-<c0>``.

    :raises ScenarioError: fewer than ``n`` crops qualify.
    """
    split = split or sp.Split()
    size_r, size_c = scenario.map.grid.shape
    box0 = sp.crop_box(scenario.corners)
    allowed = split.held_out(aerial.shape) & surveyed_mask(aerial.grid)
    boxes = sp.paper_boxes()
    cands = []
    for r0 in range(0, aerial.shape[0] - size_r + 1, STRIDE):
        for c0 in range(0, aerial.shape[1] - size_c + 1, STRIDE):
            box = (r0, c0, r0 + size_r, c0 + size_c)
            if box[:2] == box0[:2] or not allowed[r0:r0 + size_r, c0:c0 + size_c].all():
                continue
            if any(sp.overlap_cells(box, boxes[k]) for k in ("A", "B")):
                continue
            cands.append((r0, c0))
    rng = np.random.default_rng([CROP_SEED, int(seed), int(scenario.name) if scenario.name.isdigit() else 0])
    out = []
    for i in rng.permutation(len(cands)):
        if len(out) == n:
            break
        r0, c0 = cands[i]
        # 1-based inclusive corners (the scenario files' and cut_segment's convention) of the 0-based box
        corners = [[r0 + 1, c0 + 1], [r0 + 1, c0 + size_c], [r0 + size_r, c0 + size_c], [r0 + size_r, c0 + 1]]
        seg = aerial.segment(corners, name=f"{scenario.name}@{r0}-{c0}")
        try:
            for k, w in enumerate(scenario.waypoints):
                check_cell(seg.grid, w, f"waypoint {k}")
        except ScenarioError:
            continue
        if not _connected(seg.grid, scenario.waypoints):
            continue
        out.append(Scenario(f"{scenario.name}@{r0}-{c0}", seg, np.asarray(corners), scenario.waypoints.copy(),
                            scenario.straight_line_m, f"an alternative crop of scenario {scenario.name}"))
    if len(out) < n:
        raise ScenarioError(f"only {len(out)} alternative crops of scenario {scenario.name} qualify (of {n} asked)")
    return out
