"""A top-down map of an episode as an RGB image (numpy only, a few ms): what `render_mode="rgb_array"` returns.

North up, east right, equal scale on both axes; the view frames the start, the goal, every obstacle (where it is
now) and the track flown. Drawn: each obstacle's safety zone (pale) and cylinder (red), the goal circle (green), the
track (blue) and the UAV (dark disk, its heading as a line).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from uav_mj.scenario import Scenario

BACKGROUND = (255, 255, 255)
SAFETY = (255, 218, 214)
OBSTACLE = (214, 64, 51)
GOAL = (46, 160, 67)
TRACK = (40, 90, 200)
UAV = (20, 20, 30)
MARGIN = 0.08  # of the framed extent, on every side
MIN_RADIUS_PX = 3.0  # the goal and the UAV stay visible at any scale


def draw(
    scenario: Scenario, track: np.ndarray, heading: float, centres: np.ndarray, size: tuple[int, int] = (400, 600)
) -> np.ndarray:
    """(H, W, 3) uint8. `track`: (T, 2) m, the positions flown so far (the last is the UAV's); `centres`: (N, 2) m,
    the obstacles' centres now."""
    h, w = size
    radii = np.array([o.radius for o in scenario.obstacles], dtype=float)
    safety = radii + scenario.uav.safety_radius
    points = [np.asarray(track, dtype=float).reshape(-1, 2), np.array([scenario.uav.start, scenario.goal.position])]
    if len(radii):
        points += [centres - safety[:, None], centres + safety[:, None]]
    allp = np.concatenate(points)
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = max(hi[0] - lo[0], (hi[1] - lo[1]) * w / h, 1.0) * (1.0 + 2.0 * MARGIN)
    scale = w / span  # px per m
    centre = (lo + hi) / 2.0
    image = np.empty((h, w, 3), dtype=np.uint8)
    image[:] = BACKGROUND

    def px(xy: npt.ArrayLike) -> np.ndarray:  # world (m) -> (column, row) in px
        xy = np.asarray(xy, dtype=float)
        return np.stack(
            [(xy[..., 0] - centre[0]) * scale + w / 2.0, h / 2.0 - (xy[..., 1] - centre[1]) * scale], axis=-1
        )

    def disk(c: np.ndarray, r_px: float, colour: tuple[int, int, int]) -> None:
        x0, x1 = int(max(0, np.floor(c[0] - r_px))), int(min(w, np.ceil(c[0] + r_px) + 1))
        y0, y1 = int(max(0, np.floor(c[1] - r_px))), int(min(h, np.ceil(c[1] + r_px) + 1))
        if x0 >= x1 or y0 >= y1:
            return
        yy, xx = np.mgrid[y0:y1, x0:x1]
        inside = (xx + 0.5 - c[0]) ** 2 + (yy + 0.5 - c[1]) ** 2 <= r_px**2
        image[y0:y1, x0:x1][inside] = colour

    def polyline(p: np.ndarray, colour: tuple[int, int, int], width: int = 1) -> None:
        if len(p) == 1:
            p = np.concatenate([p, p])
        seg = np.diff(p, axis=0)
        n = np.maximum(1, np.ceil(np.hypot(seg[:, 0], seg[:, 1]) * 2).astype(int))  # every half pixel
        t = np.concatenate([np.arange(k) / k for k in n])
        i = np.repeat(np.arange(len(seg)), n)
        q = np.concatenate([p[i] + seg[i] * t[:, None], p[-1:]])
        for dx in range(-(width // 2), width - width // 2):
            for dy in range(-(width // 2), width - width // 2):
                c, r = np.floor(q[:, 0]).astype(int) + dx, np.floor(q[:, 1]).astype(int) + dy
                ok = (c >= 0) & (c < w) & (r >= 0) & (r < h)
                image[r[ok], c[ok]] = colour

    for c, s in zip(px(centres.reshape(-1, 2)), safety):
        disk(c, s * scale, SAFETY)
    for c, r in zip(px(centres.reshape(-1, 2)), radii):
        disk(c, r * scale, OBSTACLE)
    disk(px(scenario.goal.position), max(scenario.goal.radius * scale, MIN_RADIUS_PX), GOAL)
    track_px = px(points[0])
    if len(track_px):
        polyline(track_px, TRACK, width=2)
        here = track_px[-1]
        r_uav = max(scenario.uav.radius * scale, MIN_RADIUS_PX)
        tip = here + 3.0 * r_uav * np.array([np.cos(heading), -np.sin(heading)])
        polyline(np.stack([here, tip]), UAV, width=2)
        disk(here, r_uav, UAV)
    return image
