"""A passability grid: reading and checking one, cutting segments, and the robot's local window and hitbox
looked up in it (:mod:`.terrain` fetches the paper's aerial map and makes synthetic vineyards).

Conventions (docs/model.md#frames, #local-window, #hitbox)
----------------------------------------
* A passability grid holds values in ``[0, 1]``; 1.0 (white) is impassable, 0 (black) free. The aerial map
  is 8-bit, so its values are ``k / 255``.
* Cells are 0-based ``(row, col)``; the world frame is ``x = row * res``, ``y = col * res`` with
  ``res = 0.1`` m. A point reads its nearest cell ``(round(x / res), round(y / res))`` (halves round up);
  anything off the map reads 1.0.
* The local window is 20 x 20 cells in the global frame (not rotated with the heading): index ``[i, j]`` is
  the cell at ``(x + (i - 10) res, y + (j - 10) res)``, so the robot sits at ``[10, 10]``. The hitbox is the
  5 x 5 block centred on the robot's cell, window ``[8:13, 8:13]``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vinepaper import paths
from vinepaper.sim.layout import HITBOX, RESOLUTION, WINDOW, WINDOW_CENTER  # noqa: F401  (re-exported)

#: MATLAB rgb2gray weights (docs/model.md#aerial-map).
GRAY_WEIGHTS = (0.2989, 0.5870, 0.1140)

class MapError(ValueError):
    """A passability map could not be read or is not a valid grid of values in [0, 1]."""


@dataclass(frozen=True, eq=False)
class PassabilityMap:
    """A passability grid and where it came from.

    :param grid: ``(rows, cols)`` float32 values in [0, 1], read-only; 1.0 is impassable.
    :param resolution: [m] cell size.
    :param source: a human-readable origin (file name, ``synthetic(seed=...)``, ``segment of ...``).
    :param offset: ``(row, col)`` of this grid's cell (0, 0) in the map it was cut from (0-based).
    """

    grid: np.ndarray
    resolution: float = RESOLUTION
    source: str = ""
    offset: tuple[int, int] = (0, 0)

    def __post_init__(self) -> None:
        if isinstance(self.resolution, bool) or not (isinstance(self.resolution, int | float)
                                                     and math.isfinite(self.resolution) and self.resolution > 0):
            raise MapError(f"resolution must be a positive cell size in m, got {self.resolution!r}")
        try:
            np.asarray(self.grid, dtype=np.float32)
        except (ValueError, TypeError):
            raise MapError(f"{self.source or 'passability grid'}: not a rectangular 2-D array of numbers") from None
        grid = validate_grid(self.grid, what=self.source or "passability grid")
        grid.setflags(write=False)
        object.__setattr__(self, "grid", grid)

    @property
    def shape(self) -> tuple[int, int]:
        return self.grid.shape  # type: ignore[return-value]

    @property
    def extent_m(self) -> tuple[float, float]:
        """[m] size along x (rows) and y (columns)."""
        return self.shape[0] * self.resolution, self.shape[1] * self.resolution

    def segment(self, corners, name: str = "") -> PassabilityMap:
        """Cut a segment by four 1-based inclusive ``[row, col]`` corners (see :func:`cut_segment`)."""
        grid, (r0, c0) = cut_segment(self.grid, corners)
        label = f"segment {name} of {self.source}" if name else f"segment of {self.source}"
        return PassabilityMap(grid, self.resolution, label, (self.offset[0] + r0, self.offset[1] + c0))

    def __repr__(self) -> str:
        return f"PassabilityMap(shape={self.shape}, resolution={self.resolution}, source={self.source!r})"


def validate_grid(grid, *, what: str = "passability grid") -> np.ndarray:
    """Check ``grid`` is a non-empty 2-D finite array in [0, 1]; return it as float32 (a copy)."""
    arr = np.asarray(grid)
    if arr.dtype == np.uint8:
        arr = arr / np.float32(255.0)
    if arr.ndim != 2 or arr.size == 0:
        raise MapError(f"{what}: expected a non-empty 2-D grid, got shape {arr.shape}")
    if not np.issubdtype(arr.dtype, np.number) or np.issubdtype(arr.dtype, np.complexfloating):
        raise MapError(f"{what}: expected real numbers, got dtype {arr.dtype}")
    arr = np.array(arr, dtype=np.float32)
    if not np.isfinite(arr).all():
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise MapError(
            f"{what}: {int((~np.isfinite(arr)).sum())} non-finite values (NaN or inf), first at cell "
            f"{tuple(int(i) for i in bad)}; a passability grid must be finite"
        )
    lo, hi = float(arr.min()), float(arr.max())
    if lo < 0.0 or hi > 1.0:
        raise MapError(
            f"{what}: values must lie in [0, 1] (1 = impassable), found [{lo:g}, {hi:g}]; "
            "divide 8-bit images by 255"
        )
    return arr


def rgb_to_passability(rgb: np.ndarray) -> np.ndarray:
    """MATLAB-style ``rgb2gray`` rounded to 8 bits, divided by 255: ``(H, W, 3) uint8 -> (H, W) float32``."""
    rgb = np.asarray(rgb, dtype=np.float64)
    w = np.asarray(GRAY_WEIGHTS)
    gray = np.clip(np.floor(rgb[..., :3] @ w + 0.5), 0, 255)
    return (gray / 255.0).astype(np.float32)


def _image_grid(im, path) -> np.ndarray:
    """The passability grid of an opened PIL image (see :func:`load_passability`)."""
    if "A" in im.getbands() or (im.mode == "P" and "transparency" in im.info):
        alpha = np.asarray(im.convert("RGBA").getchannel("A"))
        if (alpha < 255).any():
            raise MapError(f"{path}: {int((alpha < 255).sum())} pixels are transparent (an alpha channel), and "
                           "passability is read from the gray values alone, so transparent black would read as "
                           "free ground: flatten the image onto the colour its transparent parts mean (white: "
                           "impassable, black: free) and save it without alpha")
        im = im.convert("RGB") if im.mode != "LA" else im.convert("L")
    if im.mode == "P":
        im = im.convert("RGB")
    if im.mode in ("L", "I;16", "I", "F", "1"):
        if im.mode == "1":
            im = im.convert("L")
        arr = np.asarray(im)
        if arr.dtype == np.uint8:
            return arr / np.float32(255.0)
        if arr.dtype == np.uint16 or im.mode == "I;16":
            return arr / np.float32(65535.0)
        if im.mode == "I":  # PIL opens 16-bit PNGs as 32-bit integers
            lo, hi = int(arr.min()), int(arr.max())
            if lo >= 0 and hi <= 65535:
                return arr / np.float32(65535.0)
            raise MapError(f"{path}: a 32-bit integer image with values {lo}..{hi}: save the map as 8-bit "
                           "grayscale (0 free .. 255 impassable) or 16-bit (0..65535), or as a .npy of floats "
                           "in [0, 1]")
        return arr.astype(np.float32)
    return rgb_to_passability(np.asarray(im.convert("RGB")))


def load_passability(path: str | os.PathLike) -> PassabilityMap:
    """Load a passability grid from an image (JPEG, PNG, ...) or a ``.npy`` array.

    Colour images are converted with MATLAB's grayscale weights and rounded to 8 bits; grayscale images are
    taken as they are; 8-bit values are divided by 255. A ``.npy`` file holds a 2-D array, either ``uint8``
    or floats in [0, 1].

    :raises FileNotFoundError: when ``path`` does not exist.
    :raises MapError: on an empty, corrupt or non-image file, a transparent one (alpha below 255 anywhere), an
        image too large for PIL's decompression-bomb limit, NaNs, or values outside [0, 1].
    """
    if not isinstance(path, str | os.PathLike):
        raise TypeError(f"the passability map must be a file path (str or Path), got {type(path).__name__}")
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(
            f"passability map {str(path)!r} does not exist. For the paper's aerial map call "
            f"vinepaper.sim.aerial.fetch_aerial_map() or set ${paths.AERIAL_MAP_ENV} to a local copy."
        )
    if path.stat().st_size == 0:
        raise MapError(f"{path}: the file is empty; expected an image (PNG/JPEG) or a .npy passability grid")
    if path.suffix.lower() == ".npy":
        try:
            arr = np.load(path, allow_pickle=False)
        except Exception as exc:  # numpy raises ValueError/OSError/EOFError for corrupt files
            raise MapError(f"{path}: not a readable .npy array ({exc})") from exc
        return PassabilityMap(validate_grid(arr, what=str(path)), source=path.name)

    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(path) as im:
            im.load()
            grid = _image_grid(im, path)
    except Image.DecompressionBombError as exc:
        raise MapError(f"{path}: {exc}. A passability map is about 1600 x 882 pixels; if this one really is that "
                       "large, raise PIL.Image.MAX_IMAGE_PIXELS before loading it") from None
    except UnidentifiedImageError as exc:
        raise MapError(
            f"{path}: not an image file PIL can read; expected a PNG/JPEG or a .npy passability grid"
        ) from exc
    except (OSError, SyntaxError, ValueError) as exc:
        if isinstance(exc, MapError):
            raise
        raise MapError(f"{path}: the image is corrupt or truncated ({exc})") from exc
    return PassabilityMap(validate_grid(grid, what=str(path)), source=path.name)


# --------------------------------------------------------------------------------------------------------
# Segments
# --------------------------------------------------------------------------------------------------------


def polygon_mask(shape: tuple[int, int], vertices: np.ndarray) -> np.ndarray:
    """Cells of a ``shape`` grid whose centres lie inside or on the polygon ``vertices`` ``(k, 2)`` (row, col).

    Even-odd crossing test plus an on-edge test, vectorised over cells.
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    rr, cc = np.mgrid[0 : shape[0], 0 : shape[1]]
    r, c = rr.astype(np.float64)[..., None], cc.astype(np.float64)[..., None]
    a, b = vertices, np.roll(vertices, -1, axis=0)
    ar, ac, br, bc = a[:, 0], a[:, 1], b[:, 0], b[:, 1]
    crosses = (ar > r) != (br > r)
    with np.errstate(divide="ignore", invalid="ignore"):
        c_at = ac + (r - ar) * (bc - ac) / (br - ar)
    inside = (np.count_nonzero(crosses & (c < c_at), axis=-1) % 2) == 1
    # on an edge: collinear and within the segment's bounding box
    cross = (br - ar) * (c - ac) - (bc - ac) * (r - ar)
    within = (
        (np.minimum(ar, br) - 1e-9 <= r)
        & (r <= np.maximum(ar, br) + 1e-9)
        & (np.minimum(ac, bc) - 1e-9 <= c)
        & (c <= np.maximum(ac, bc) + 1e-9)
    )
    on_edge = ((np.abs(cross) < 1e-9) & within).any(axis=-1)
    return inside | on_edge


def cut_segment(grid: np.ndarray, corners) -> tuple[np.ndarray, tuple[int, int]]:
    """Cut a segment by four ``[row, col]`` corners (1-based, inclusive, as in the authors' code).

    The grid is cropped to the corners' bounding box and every cell outside the polygon is set to 1.

    :return: ``(segment, (row0, col0))``, the 0-based offset of the segment's cell (0, 0) in ``grid``.
    :raises MapError: when the corners are not four (row, col) pairs inside the grid.
    """
    corners = np.asarray(corners)
    if corners.shape != (4, 2) or not np.issubdtype(corners.dtype, np.integer):
        raise MapError(f"segment corners must be four integer [row, col] pairs (1-based), got {corners.tolist()}")
    grid = np.asarray(grid)
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    if (lo < 1).any() or hi[0] > grid.shape[0] or hi[1] > grid.shape[1]:
        raise MapError(
            f"segment corners {corners.tolist()} reach outside the {grid.shape[0]} x {grid.shape[1]} map "
            "(corners are 1-based)"
        )
    r0, c0 = int(lo[0]) - 1, int(lo[1]) - 1
    crop = np.array(grid[r0 : int(hi[0]), c0 : int(hi[1])], dtype=np.float32)
    mask = polygon_mask(crop.shape, corners - 1 - np.array([r0, c0]))
    crop[~mask] = 1.0
    return crop, (r0, c0)


# --------------------------------------------------------------------------------------------------------
# Local window and hitbox
# --------------------------------------------------------------------------------------------------------


def world_to_cell(x, y, resolution: float = RESOLUTION) -> tuple[np.ndarray, np.ndarray]:
    """Nearest cell ``(row, col)`` of world points, halves rounding up: ``floor(x / res + 0.5)``."""
    row = np.floor(np.asarray(x, dtype=np.float64) / resolution + 0.5).astype(np.int64)
    col = np.floor(np.asarray(y, dtype=np.float64) / resolution + 0.5).astype(np.int64)
    return row, col


class MapStack:
    """Several grids padded into one array so that many robots' windows are gathered by one numpy call.

    Each grid is surrounded by ``PAD`` cells of 1.0 (and smaller grids are filled up to the largest one with
    1.0), so a window of any robot, on or off its map, is a contiguous 20 x 20 block of the stack: robots
    farther off the map than the window reaches are clamped to a block that lies wholly in the padding, which
    reads 1.0 everywhere, as the true window would.

    :param grids: 2-D arrays or :class:`PassabilityMap` objects.
    """

    PAD = WINDOW  # >= 20 cells keeps every clamped window inside the padding

    def __init__(self, grids) -> None:
        arrays = [np.asarray(g.grid if isinstance(g, PassabilityMap) else g, dtype=np.float32) for g in grids]
        if not arrays:
            raise ValueError("MapStack needs at least one grid")
        self.shapes = np.array([a.shape for a in arrays], dtype=np.int64)  # (M, 2)
        h, w = self.shapes.max(axis=0)
        p = self.PAD
        stack = np.ones((len(arrays), h + 2 * p, w + 2 * p), dtype=np.float32)
        for k, a in enumerate(arrays):
            stack[k, p : p + a.shape[0], p : p + a.shape[1]] = a
        stack.setflags(write=False)
        self.stack = stack
        self._windows = np.lib.stride_tricks.sliding_window_view(stack, (WINDOW, WINDOW), axis=(1, 2))
        self._lo = -WINDOW_CENTER
        self._hi = self.shapes + WINDOW_CENTER  # (M, 2)

    def __len__(self) -> int:
        return len(self.shapes)

    def grid(self, k: int) -> np.ndarray:
        """Grid ``k`` without its padding (float32, read-only)."""
        if not 0 <= k < len(self):
            raise IndexError(f"map_id {k} out of range: this stack holds {len(self)} grid(s), ids 0-{len(self) - 1}")
        h, w = self.shapes[k]
        return self.stack[k, self.PAD : self.PAD + h, self.PAD : self.PAD + w]

    def cell_windows(self, map_id: np.ndarray, row: np.ndarray, col: np.ndarray) -> np.ndarray:
        """``(N, 20, 20)`` windows centred (at index 10) on cells ``(row, col)`` of grids ``map_id`` ``(N,)``."""
        hi = self._hi[map_id]
        r = np.minimum(np.maximum(row, self._lo), hi[..., 0])
        c = np.minimum(np.maximum(col, self._lo), hi[..., 1])
        off = self.PAD - WINDOW_CENTER
        return self._windows[map_id, r + off, c + off]

    def windows(self, map_id, x, y, resolution: float = RESOLUTION) -> np.ndarray:
        """``(..., 20, 20)`` local windows of robots at world ``(x, y)`` [m] on grids ``map_id``."""
        row, col = world_to_cell(x, y, resolution)
        map_id, row, col = np.broadcast_arrays(np.asarray(map_id, dtype=np.int64), row, col)
        shape = row.shape
        out = self.cell_windows(map_id.ravel(), row.ravel(), col.ravel())
        return out.reshape(shape + (WINDOW, WINDOW))


def local_window(grid, x, y, resolution: float = RESOLUTION) -> np.ndarray:
    """The robot's 20 x 20 local window, batched over ``x`` and ``y``.

    :param grid: a 2-D passability grid or :class:`PassabilityMap`.
    :param x: [m] robot position(s) along the rows; any shape, broadcast with ``y``.
    :param y: [m] robot position(s) along the columns.
    :return: ``(..., 20, 20)`` float32; ``[i, j]`` is the cell nearest ``(x + (i - 10) res, y + (j - 10) res)``,
        1.0 off the map.
    """
    return MapStack([grid]).windows(0, x, y, resolution)


def hitbox_of(window: np.ndarray) -> np.ndarray:
    """The 5 x 5 hitbox ``(..., 5, 5)`` centred on the robot's cell, from its window ``(..., 20, 20)``."""
    lo = WINDOW_CENTER - HITBOX // 2
    return window[..., lo : lo + HITBOX, lo : lo + HITBOX]


def hitbox(grid, x, y, resolution: float = RESOLUTION) -> np.ndarray:
    """The 5 x 5 cells ``(..., 5, 5)`` centred on the robot's cell (off-map = 1.0)."""
    return hitbox_of(local_window(grid, x, y, resolution))
