"""The spatial split of the aerial map into a training region and a held-out region (:class:`Split`), the boxes
of the paper's segments and test crops, and the crops that lie wholly inside a region
(``docs/model.md#benchmark``). Pure numpy."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vinepaper.sim.scenarios import load_spec


@dataclass(frozen=True)
class Split:
    """The spatial split of the aerial map (0-based cells): held out = rows >= ``row_min`` or cols >= ``col_min``.

    The L-shaped held-out region (a southern band and an eastern band) is the simplest split that keeps segments
    A (rows 279-399, cols 399-519) and B (rows 474-574, cols 1099-1199) out of it and both test crops (rows
    698-798, cols 498-598; rows 500-620, cols 1227-1347) in it: no single band of rows or of columns separates
    them. It holds 52 % of the surveyed field (5 rows and 5 columns of margin beyond segment B).
    """

    row_min: int = 580  # [cell] first held-out row (the southern band)
    col_min: int = 1205  # [cell] first held-out column (the eastern band)

    def held_out(self, shape) -> np.ndarray:
        """``(rows, cols)`` bool mask of the held-out region."""
        rr, cc = np.indices(shape)
        return (rr >= self.row_min) | (cc >= self.col_min)

    def training(self, shape) -> np.ndarray:
        """``(rows, cols)`` bool mask of the training region (the complement)."""
        return ~self.held_out(shape)

    def to_json(self) -> dict:
        return {"row_min": self.row_min, "col_min": self.col_min}


#: The split every benchmark, pool and validation set is drawn with.
DEFAULT_SPLIT = Split()


def crop_box(corners) -> tuple[int, int, int, int]:
    """0-based half-open ``(r0, c0, r1, c1)`` of 1-based inclusive axis-aligned ``corners`` (4, 2)."""
    c = np.asarray(corners, dtype=np.int64).reshape(4, 2)
    return int(c[:, 0].min()) - 1, int(c[:, 1].min()) - 1, int(c[:, 0].max()), int(c[:, 1].max())


def box_corners(r0: int, c0: int, size: int) -> list[list[int]]:
    """1-based inclusive corners (the scenario files' convention) of the crop with 0-based top-left (r0, c0)."""
    r1, c1 = r0 + size, c0 + size
    return [[r0 + 1, c0 + 1], [r0 + 1, c1], [r1, c1], [r1, c0 + 1]]


def box_mask(shape, box) -> np.ndarray:
    m = np.zeros(shape, dtype=bool)
    r0, c0, r1, c1 = box
    m[max(r0, 0):r1, max(c0, 0):c1] = True
    return m


def overlap_cells(a, b) -> int:
    """Cells shared by two half-open boxes ``(r0, c0, r1, c1)``."""
    dr = min(a[2], b[2]) - max(a[0], b[0])
    dc = min(a[3], b[3]) - max(a[1], b[1])
    return max(dr, 0) * max(dc, 0)


def paper_boxes(path=None) -> dict[str, tuple]:
    """The boxes of the paper's training segments (``"A"``, ``"B"``) and test crops (``"test1"``, ``"test2"``)."""
    spec = load_spec(path) if path else load_spec()
    out = {name: crop_box(e["corners"]) for name, e in spec["training_segments"].items()}
    out.update({f"test{name}": crop_box(e["corners"]) for name, e in spec["test_scenarios"].items()})
    return out


def crops_within(mask, size: int, stride: int = 10) -> list[tuple[int, int]]:
    """Top-left cells ``(r0, c0)`` on a ``stride`` lattice of every ``size`` x ``size`` crop lying wholly where
    ``mask`` is True (a summed-area table: one pass over the map)."""
    sat = np.pad(np.asarray(mask, dtype=np.int64).cumsum(0).cumsum(1), ((1, 0), (1, 0)))
    rows, cols = np.shape(mask)
    return [(r0, c0) for r0 in range(0, rows - size + 1, stride) for c0 in range(0, cols - size + 1, stride)
            if sat[r0 + size, c0 + size] - sat[r0, c0 + size] - sat[r0 + size, c0] + sat[r0, c0] == size * size]
