"""Frames of the robot on its map as RGB arrays: the env's ``rgb_array`` rendering and the GIFs' frames."""

from __future__ import annotations

import numpy as np

from vinepaper.sim.terrain import RESOLUTION, WINDOW, WINDOW_CENTER


def _disc(img: np.ndarray, cy: float, cx: float, radius: float, color) -> None:
    """Paint a filled disc in place, touching only its bounding box."""
    h, w = img.shape[:2]
    y0, y1 = max(int(cy - radius) - 1, 0), min(int(cy + radius) + 2, h)
    x0, x1 = max(int(cx - radius) - 1, 0), min(int(cx + radius) + 2, w)
    if y0 >= y1 or x0 >= x1:
        return
    yy, xx = np.mgrid[y0:y1, x0:x1]
    img[y0:y1, x0:x1][np.hypot(yy - cy, xx - cx) <= radius] = color


def map_image(grid: np.ndarray, scale: int = 4) -> np.ndarray:
    """The map as an RGB image ``(H*scale, W*scale, 3)`` uint8 (white = impassable)."""
    g = (np.clip(np.asarray(grid), 0, 1) * 255).astype(np.uint8)
    return np.repeat(np.repeat(np.stack([g, g, g], axis=-1), scale, axis=0), scale, axis=1)


def render_frame(grid: np.ndarray, state: np.ndarray, goal: np.ndarray | None = None, *, scale: int = 4,
                 resolution: float = RESOLUTION, background: np.ndarray | None = None) -> np.ndarray:
    """An RGB frame ``(H*scale, W*scale, 3)`` uint8: the map (white = impassable), the local window (cyan
    outline), the robot (red disc with a heading tick) and the goal (green disc).

    :param background: :func:`map_image` of ``grid`` at ``scale``, to reuse across the frames of a rollout.
    """
    img = (map_image(grid, scale) if background is None else background).copy()
    h, w = img.shape[:2]
    px = lambda v: v / resolution * scale + scale / 2  # noqa: E731  world -> pixel centre

    r0, c0 = state[0], state[1]
    # local window outline
    rc, cc = np.floor(r0 / resolution + 0.5), np.floor(c0 / resolution + 0.5)
    top, left = int((rc - WINDOW_CENTER) * scale), int((cc - WINDOW_CENTER) * scale)
    bottom, right = top + WINDOW * scale - 1, left + WINDOW * scale - 1
    cyan = (0, 200, 255)
    cl, cr = max(left, 0), min(right + 1, w)
    rt, rb = max(top, 0), min(bottom + 1, h)
    for y in (top, bottom):
        if 0 <= y < h and cl < cr:
            img[y, cl:cr] = cyan
    for x in (left, right):
        if 0 <= x < w and rt < rb:
            img[rt:rb, x] = cyan
    if goal is not None:
        _disc(img, px(goal[0]), px(goal[1]), 1.5 * scale, (40, 200, 40))
    ry, rx = px(r0), px(c0)
    _disc(img, ry, rx, 2.5 * scale, (220, 30, 30))
    th = state[2]
    for s in np.linspace(0, 4.5 * scale, 4 * scale):
        y, x = int(round(ry + s * np.cos(th))), int(round(rx + s * np.sin(th)))
        if 0 <= y < h and 0 <= x < w:
            img[max(y - 1, 0) : y + 1, max(x - 1, 0) : x + 1] = (255, 230, 0)
    return img
