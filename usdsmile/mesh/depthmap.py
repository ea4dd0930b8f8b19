"""An orthographic front depth map of a triangle mesh (pure numpy): for each pixel of a
window in the face frame, the front-most surface point, its triangle and barycentric
coordinates. Used to find the lid and lip margins as the target's own geometry shows them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class DepthMap:
    x0: float  # face-frame x of pixel column 0's centre
    y0: float  # face-frame y of pixel row 0's centre (rows go up)
    step: float
    depth: np.ndarray  # (h, w) face-frame z of the front-most hit, -inf where none
    triangle: np.ndarray  # (h, w) triangle index, -1 where none
    bary: np.ndarray  # (h, w, 3)

    def xy(self, row, col):
        return self.x0 + col * self.step, self.y0 + row * self.step

    def cell(self, x, y):
        return int(round((y - self.y0) / self.step)), int(round((x - self.x0) / self.step))

    @property
    def hit(self) -> np.ndarray:
        return self.triangle >= 0


def render(face_pts: np.ndarray, triangles: np.ndarray, x0: float, x1: float, y0: float, y1: float,
           step: float, z_min: float = -np.inf) -> DepthMap:
    """Depth map of ``triangles`` over points ``face_pts`` (already in the face frame).

    Only triangles whose points lie above ``z_min`` somewhere are drawn.
    """
    w = int(np.ceil((x1 - x0) / step)) + 1
    h = int(np.ceil((y1 - y0) / step)) + 1
    depth = np.full((h, w), -np.inf)
    tri_id = np.full((h, w), -1, dtype=np.int64)
    bary = np.zeros((h, w, 3))
    p = face_pts[triangles]  # (t, 3, 3)
    lo, hi = p.min(axis=1), p.max(axis=1)
    sel = np.nonzero((hi[:, 0] >= x0) & (lo[:, 0] <= x1) & (hi[:, 1] >= y0) & (lo[:, 1] <= y1)
                     & (hi[:, 2] >= z_min))[0]
    for t in sel:
        a, b, c = p[t]
        c0 = max(int(np.ceil((lo[t, 0] - x0) / step)), 0)
        c1 = min(int(np.floor((hi[t, 0] - x0) / step)), w - 1)
        r0 = max(int(np.ceil((lo[t, 1] - y0) / step)), 0)
        r1 = min(int(np.floor((hi[t, 1] - y0) / step)), h - 1)
        if c1 < c0 or r1 < r0:
            continue
        den = (b[1] - c[1]) * (a[0] - c[0]) + (c[0] - b[0]) * (a[1] - c[1])
        if abs(den) < 1e-300:
            continue  # seen edge-on
        xs = x0 + np.arange(c0, c1 + 1) * step
        ys = y0 + np.arange(r0, r1 + 1) * step
        gx, gy = np.meshgrid(xs, ys)
        l0 = ((b[1] - c[1]) * (gx - c[0]) + (c[0] - b[0]) * (gy - c[1])) / den
        l1 = ((c[1] - a[1]) * (gx - c[0]) + (a[0] - c[0]) * (gy - c[1])) / den
        l2 = 1.0 - l0 - l1
        inside = (l0 >= -1e-12) & (l1 >= -1e-12) & (l2 >= -1e-12)
        if not inside.any():
            continue
        z = l0 * a[2] + l1 * b[2] + l2 * c[2]
        sub = depth[r0:r1 + 1, c0:c1 + 1]
        better = inside & (z > sub)
        if not better.any():
            continue
        sub[better] = z[better]
        tri_id[r0:r1 + 1, c0:c1 + 1][better] = t
        bb = bary[r0:r1 + 1, c0:c1 + 1]
        bb[better] = np.stack([l0[better], l1[better], l2[better]], axis=1)
    return DepthMap(x0, y0, step, depth, tri_id, bary)
