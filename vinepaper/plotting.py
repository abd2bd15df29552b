"""Plot and render helpers. Every plot function takes its data and ``ax=None`` and returns the Axes."""

from __future__ import annotations

import numpy as np

from .terrain import RESOLUTION, WINDOW, WINDOW_CENTER


def render_frame(grid: np.ndarray, state: np.ndarray, goal: np.ndarray | None = None, *, scale: int = 4,
                 resolution: float = RESOLUTION) -> np.ndarray:
    """An RGB frame ``(H*scale, W*scale, 3)`` uint8: the map (white = impassable), the local window (cyan
    outline), the robot (red disc with a heading tick) and the goal (green disc)."""
    grid = np.asarray(grid)
    g = (np.clip(grid, 0, 1) * 255).astype(np.uint8)
    img = np.repeat(np.repeat(np.stack([g, g, g], axis=-1), scale, axis=0), scale, axis=1)
    h, w = img.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    px = lambda v: v / resolution * scale + scale / 2  # noqa: E731  world -> pixel centre

    r0, c0 = state[0], state[1]
    # local window outline
    rc, cc = np.floor(r0 / resolution + 0.5), np.floor(c0 / resolution + 0.5)
    top, left = (rc - WINDOW_CENTER) * scale, (cc - WINDOW_CENTER) * scale
    bottom, right = top + WINDOW * scale - 1, left + WINDOW * scale - 1
    edge = ((np.abs(yy - top) < 1) | (np.abs(yy - bottom) < 1)) & (xx >= left) & (xx <= right)
    edge |= ((np.abs(xx - left) < 1) | (np.abs(xx - right) < 1)) & (yy >= top) & (yy <= bottom)
    img[edge] = (0, 200, 255)
    if goal is not None:
        img[np.hypot(yy - px(goal[0]), xx - px(goal[1])) <= 1.5 * scale] = (40, 200, 40)
    ry, rx = px(r0), px(c0)
    img[np.hypot(yy - ry, xx - rx) <= 2.5 * scale] = (220, 30, 30)
    th = state[2]
    for s in np.linspace(0, 4.5 * scale, 4 * scale):
        y, x = int(round(ry + s * np.cos(th))), int(round(rx + s * np.sin(th)))
        if 0 <= y < h and 0 <= x < w:
            img[max(y - 1, 0) : y + 1, max(x - 1, 0) : x + 1] = (255, 230, 0)
    return img
