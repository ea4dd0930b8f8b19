"""Where the key-point labels go: a greedy 2-D label placer (pure numpy, no VTK).

The renderer projects the key points to image pixels (x right, y down); this module
chooses a text box for every label, never dropping one:

1. **outside the face**: each label is tried along rays from its key point, fanning out
   from the direction away from the face's centre, at growing distances, and kept only
   where its box is inside the viewport, clear of the face's outline (the convex hull of
   the projected mesh), of every other box (by ``gap`` pixels), of every key-point
   marker, of the obstacles (title, colour bar, legend) and of the obstacle segments
   (the projected frame axes), and where its leader line (key point to the nearest point
   of the box) crosses no other box. Among those the shortest leader wins, with a
   penalty for crossing a leader already drawn.
2. where no such place exists: the same search allowed over the face;
3. then: any free place in the viewport (a grid search).

Labels in crowded places are placed first. If a label still finds no free place,
:func:`place` reports it (``Placement.free`` False) and the caller shrinks the font and
tries again (:func:`place_with_fonts`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np


@dataclass(frozen=True)
class Placement:
    """One label's place, in image pixels (x right, y down)."""

    label: str
    anchor: tuple[float, float]  # the key point's projection
    box: tuple[float, float, float, float]  # x0, y0, x1, y1 of the text box
    leader: tuple[tuple[float, float], tuple[float, float]]  # anchor -> nearest point of the box
    stage: int  # 1 outside the face, 2 over the face, 3 anywhere free, 4 not free (overlaps)

    @property
    def free(self) -> bool:
        return self.stage < 4


def convex_hull(points) -> np.ndarray:
    """The convex hull (counter-clockwise in x-right/y-up terms, (m, 2)) of 2-D points
    (Andrew's monotone chain); fewer than 3 distinct points give them as they are."""
    pts = np.unique(np.asarray(points, dtype=np.float64).reshape(-1, 2), axis=0)
    if len(pts) < 3:
        return pts

    def half(seq):
        out: list = []
        for p in seq:
            while len(out) >= 2 and _cross(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def boxes_hit_polygon(boxes: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """(k,) bool: which boxes (k, 4: x0, y0, x1, y1) overlap a convex polygon (m, 2)
    (separating-axis test: the box's two axes and the polygon's edge normals)."""
    boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    poly = np.asarray(polygon, dtype=np.float64).reshape(-1, 2)
    if len(poly) < 3 or not len(boxes):
        return np.zeros(len(boxes), dtype=bool)
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    apart = (boxes[:, 2] <= lo[0]) | (boxes[:, 0] >= hi[0]) | (boxes[:, 3] <= lo[1]) | (boxes[:, 1] >= hi[1])
    edges = np.roll(poly, -1, axis=0) - poly
    normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1)  # (m, 2)
    proj_poly = poly @ normals.T  # (m vertices, m normals)
    pmin, pmax = proj_poly.min(axis=0), proj_poly.max(axis=0)
    corners = np.stack([boxes[:, [0, 1]], boxes[:, [2, 1]], boxes[:, [2, 3]], boxes[:, [0, 3]]], axis=1)
    proj = corners @ normals.T  # (k, 4, m)
    apart |= ((proj.max(axis=1) <= pmin) | (proj.min(axis=1) >= pmax)).any(axis=1)
    return ~apart


def boxes_overlap(a: np.ndarray, b: np.ndarray, gap: float = 0.0) -> np.ndarray:
    """(k, j) bool: box a[i] comes closer than ``gap`` to box b[j]."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)[:, None, :]
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)[None, :, :]
    return ((a[..., 0] < b[..., 2] + gap) & (b[..., 0] < a[..., 2] + gap)
            & (a[..., 1] < b[..., 3] + gap) & (b[..., 1] < a[..., 3] + gap))


def segments_hit_boxes(segments: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """(s, k) bool: segment s (s, 2, 2) passes through the inside of box k (Liang-Barsky)."""
    seg = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2)[:, None]
    box = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)[None]
    p0, d = seg[..., 0, :], seg[..., 1, :] - seg[..., 0, :]
    shape = (seg.shape[0], box.shape[1])
    t0, t1 = np.zeros(shape), np.ones(shape)
    ok = np.ones(shape, dtype=bool)
    for axis in (0, 1):
        for lo_hi, sign in ((box[..., axis], -1.0), (box[..., axis + 2], 1.0)):
            p = sign * d[..., axis]
            q = sign * (lo_hi - p0[..., axis])
            parallel = np.abs(p) < 1e-12
            ok &= ~(parallel & (q <= 0))
            with np.errstate(divide="ignore", invalid="ignore"):
                r = np.where(parallel, 0.0, q / np.where(parallel, 1.0, p))
            t0 = np.where(~parallel & (p < 0), np.maximum(t0, r), t0)
            t1 = np.where(~parallel & (p > 0), np.minimum(t1, r), t1)
    return ok & (t1 - t0 > 1e-9)


def segments_cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(k, j) bool: segment a[k] properly crosses segment b[j] (shared end points do not count)."""
    a = np.asarray(a, dtype=np.float64).reshape(-1, 2, 2)[:, None]
    b = np.asarray(b, dtype=np.float64).reshape(-1, 2, 2)[None]

    def orient(p, q, r):
        return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                       - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))

    a0, a1, b0, b1 = a[..., 0, :], a[..., 1, :], b[..., 0, :], b[..., 1, :]
    return (orient(a0, a1, b0) * orient(a0, a1, b1) < 0) & (orient(b0, b1, a0) * orient(b0, b1, a1) < 0)


def nearest_on_boxes(points: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """(k, 2): the point of box k nearest to points[k]."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
    return np.stack([np.clip(p[:, 0], b[:, 0], b[:, 2]), np.clip(p[:, 1], b[:, 1], b[:, 3])], axis=1)


def _boxes_at(centres: np.ndarray, size) -> np.ndarray:
    w, h = size
    return np.concatenate([centres - (w / 2, h / 2), centres + (w / 2, h / 2)], axis=1)


def _candidates(anchor, outward, size, region, stage: int) -> np.ndarray:
    """Candidate box centres for one label: rays from the anchor fanning out from
    ``outward`` (stages 1-2), or a grid over the whole region (stage 3)."""
    w, h = size
    x0, y0, x1, y1 = region
    if stage == 3:
        xs = np.arange(x0 + w / 2, x1 - w / 2 + 1e-9, max(2.0, h / 3))
        ys = np.arange(y0 + h / 2, y1 - h / 2 + 1e-9, max(2.0, h / 3))
        grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
        return grid
    base = math.atan2(outward[1], outward[0])
    fan = np.radians(np.concatenate([[0.0], np.repeat(np.arange(7.5, 181.0, 7.5), 2) * np.tile([1, -1], 24)]))
    step = max(2.0, min(w, h) / 2)
    far = math.hypot(x1 - x0, y1 - y0)
    first = 0.5 * math.hypot(w, h) + 2.0
    radii = np.arange(first, far, step)
    angles = base + fan
    dirs = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (a, 2)
    return (np.asarray(anchor)[None, None, :] + radii[None, :, None] * dirs[:, None, :]).reshape(-1, 2)


def place(labels: Sequence[str], anchors, sizes, region, *, outline=None, obstacles=(), segments=(),
          gap: float = 3.0, marker: float = 4.0) -> list[Placement]:
    """Place every label (none dropped): ``anchors`` (n, 2) pixels, ``sizes`` (n, 2) box
    width and height, ``region`` (x0, y0, x1, y1) the viewport, ``outline`` the face's
    projected points (their convex hull is kept clear), ``obstacles`` (k, 4) boxes,
    ``segments`` (s, 2, 2) lines to keep clear, ``marker`` the radius kept clear around
    every anchor. Returns the placements in the order of ``labels``."""
    n = len(labels)
    anchors = np.asarray(anchors, dtype=np.float64).reshape(n, 2)
    sizes = np.asarray(sizes, dtype=np.float64).reshape(n, 2)
    region = tuple(float(v) for v in region)
    hull = convex_hull(outline) if outline is not None and len(outline) else np.zeros((0, 2))
    centre = hull.mean(axis=0) if len(hull) >= 3 else anchors.mean(axis=0) if n else np.zeros(2)
    fixed = np.asarray(obstacles, dtype=np.float64).reshape(-1, 4)
    walls = np.asarray(segments, dtype=np.float64).reshape(-1, 2, 2)
    markers = np.concatenate([anchors - marker, anchors + marker], axis=1)
    # crowded labels first: the number of anchors within three box heights
    spread = np.linalg.norm(anchors[:, None] - anchors[None], axis=-1)
    crowd = (spread < 3 * sizes[:, 1].max(initial=1.0)).sum(axis=1)
    order = sorted(range(n), key=lambda i: (-np.linalg.norm(anchors[i] - centre), -crowd[i], labels[i]))
    boxes = np.zeros((0, 4))
    leaders = np.zeros((0, 2, 2))
    out: dict[int, Placement] = {}
    for i in order:
        a = anchors[i]
        outward = a - centre
        if np.linalg.norm(outward) < 1e-6:
            outward = np.array([-1.0, 1.0])  # a point at the centre: down-left
        ideal = None
        if len(hull) >= 3:  # just outside the outline, on the ray from the centre through the key point
            u = outward / np.linalg.norm(outward)
            reach = float(np.max((hull - centre) @ u)) + 0.5 * abs(sizes[i] @ np.abs(u)) + 2 * gap
            ideal = centre + u * max(reach, float(np.linalg.norm(a - centre)))
        others = np.delete(markers, i, axis=0)
        own = markers[i:i + 1]
        chosen = None
        for stage in (1, 2, 3):
            cand = _boxes_at(_candidates(a, outward, sizes[i], region, stage), sizes[i])
            inside = ((cand[:, 0] >= region[0]) & (cand[:, 1] >= region[1])
                      & (cand[:, 2] <= region[2]) & (cand[:, 3] <= region[3]))
            cand = cand[inside]
            if not len(cand):
                continue
            tests = [lambda c: ~boxes_overlap(c, boxes, gap).any(axis=1),
                     lambda c: ~boxes_overlap(c, np.vstack([others, own, fixed]), 1.0).any(axis=1)]
            if len(walls):
                tests.append(lambda c: ~segments_hit_boxes(walls, c).any(axis=0))
            if len(leaders):
                tests.append(lambda c: ~segments_hit_boxes(leaders, c).any(axis=0))
            if stage == 1 and len(hull) >= 3:
                tests.append(lambda c: ~boxes_hit_polygon(c, hull))
            for test in tests:  # cheap tests first, each on what the last one kept
                if not len(cand):
                    break
                cand = cand[test(cand)]
            if not len(cand):
                continue
            ends = nearest_on_boxes(np.repeat(a[None], len(cand), axis=0), cand)
            lines = np.stack([np.repeat(a[None], len(cand), axis=0), ends], axis=1)
            cost = np.linalg.norm(ends - a, axis=1)
            if ideal is not None:  # keep to the label's own side of the face: neighbours stay neighbours
                cost = 0.35 * cost + np.linalg.norm((cand[:, :2] + cand[:, 2:]) / 2 - ideal, axis=1)
            if len(boxes):  # a leader through another box is not allowed; one crossing a leader costs
                clear = ~segments_hit_boxes(lines, boxes).any(axis=1)
                cand, lines, cost = cand[clear], lines[clear], cost[clear]
                if len(leaders) and len(cand):
                    cost = cost + 12 * sizes[i, 1] * segments_cross(lines, leaders).sum(axis=1)
            if len(cand):
                k = int(np.argmin(cost))
                chosen = (cand[k], lines[k], stage)
                break
        if chosen is None:  # nowhere free: as close as possible, flagged so the caller shrinks the font
            box = _boxes_at(a[None] + (sizes[i, 0] / 2 + marker + 1, 0), sizes[i])[0]
            box = _clamp(box, region)
            chosen = (box, np.array([a, nearest_on_boxes(a[None], box[None])[0]]), 4)
        box, line, stage = chosen
        boxes = np.vstack([boxes, box[None]])
        leaders = np.concatenate([leaders, line[None]])
        out[i] = Placement(labels[i], (float(a[0]), float(a[1])), tuple(float(v) for v in box),
                           ((float(line[0, 0]), float(line[0, 1])), (float(line[1, 0]), float(line[1, 1]))),
                           stage)
    return [out[i] for i in range(n)]


def _clamp(box: np.ndarray, region) -> np.ndarray:
    w, h = box[2] - box[0], box[3] - box[1]
    x0 = min(max(box[0], region[0]), region[2] - w)
    y0 = min(max(box[1], region[1]), region[3] - h)
    return np.array([x0, y0, x0 + w, y0 + h])


def place_with_fonts(labels: Sequence[str], anchors, measure: Callable[[int], np.ndarray],
                     fonts: Sequence[int], region, **kw) -> tuple[int, list[Placement]]:
    """:func:`place` at the first font size (largest first) at which every label finds a
    free place; ``measure(font)`` gives the (n, 2) box sizes. At the smallest size the
    placement is returned as it is (a label not free is flagged, never dropped)."""
    result: list[Placement] = []
    font = fonts[-1]
    for font in fonts:
        result = place(labels, anchors, measure(font), region, **kw)
        if all(p.free for p in result):
            return font, result
    return font, result


def min_gap(placements: Sequence[Placement]) -> float:
    """The smallest distance between two of the boxes (negative: they overlap), inf for < 2."""
    boxes = np.array([p.box for p in placements]).reshape(-1, 4)
    best = math.inf
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            a, b = boxes[i], boxes[j]
            dx = max(b[0] - a[2], a[0] - b[2])
            dy = max(b[1] - a[3], a[1] - b[3])
            gap = max(dx, dy) if dx < 0 or dy < 0 else math.hypot(dx, dy)
            best = min(best, gap)
    return best
