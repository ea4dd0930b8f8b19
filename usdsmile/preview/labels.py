"""Where the key-point labels go: a greedy 2-D label placer (pure numpy, no VTK).

The renderer projects the key points to image pixels (x right, y down); this module
chooses a text box for every label, never dropping one:

1. **outside the face**: each label is tried along rays from its key point, fanning out
   from the direction away from the face's centre, at growing distances, and kept only
   where its box is inside the viewport, clear of the face (:class:`Silhouette`: the cells
   the projected mesh covers), of every other box (by ``gap`` pixels), of every key-point
   marker, of the obstacles (title, colour bar, legend) and of the obstacle segments
   (the projected frame axes), and where its leader line (key point to the nearest point
   of the box) crosses no other box; crossing a leader already drawn is penalised.
2. where no such place exists: the same search allowed over the face;
3. then: any free place in the viewport (a grid search), a leader allowed under a box.

Each label goes as near as it can to its ideal place, the first place off the face on
the ray from the centre of the key points through its own (so neighbours stay
neighbours and leaders rarely cross), shorter leaders preferred; labels far from the
centre are placed first. If a label still finds no free place,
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


class Silhouette:
    """Where the face covers the image, on a grid of ``cell``-pixel squares: the projected
    mesh points splatted into cells, gaps closed by ``close`` cells (a dense mesh's
    points are closer than a cell or two), with a summed-area table so that
    :meth:`hits` answers for many boxes at once."""

    def __init__(self, points, region, cell: float = 4.0, close: int = 1, triangles=None):
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        if triangles is not None and len(triangles):
            pts = np.vstack([pts, triangle_samples(pts, triangles, cell)])
        self.x0, self.y0 = float(region[0]), float(region[1])
        self.cell = float(cell)
        nx = max(1, int(math.ceil((region[2] - region[0]) / cell)))
        ny = max(1, int(math.ceil((region[3] - region[1]) / cell)))
        grid = np.zeros((ny, nx), dtype=bool)
        ix = np.floor((pts[:, 0] - self.x0) / cell).astype(int)
        iy = np.floor((pts[:, 1] - self.y0) / cell).astype(int)
        ok = (ix >= 0) & (iy >= 0) & (ix < nx) & (iy < ny)
        grid[iy[ok], ix[ok]] = True
        for _ in range(int(close)):  # dilate by one cell (8-neighbourhood)
            g = grid.copy()
            g[1:] |= grid[:-1]
            g[:-1] |= grid[1:]
            g[:, 1:] |= grid[:, :-1]
            g[:, :-1] |= grid[:, 1:]
            g[1:, 1:] |= grid[:-1, :-1]
            g[:-1, :-1] |= grid[1:, 1:]
            g[1:, :-1] |= grid[:-1, 1:]
            g[:-1, 1:] |= grid[1:, :-1]
            grid = g
        self.grid = grid
        self.table = np.pad(grid.astype(np.int64).cumsum(0).cumsum(1), ((1, 0), (1, 0)))

    def hits(self, boxes) -> np.ndarray:
        """(k,) bool: which boxes (k, 4) cover a cell of the face."""
        b = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)
        ny, nx = self.grid.shape
        c0 = np.clip(np.floor((b[:, 0] - self.x0) / self.cell).astype(int), 0, nx)
        r0 = np.clip(np.floor((b[:, 1] - self.y0) / self.cell).astype(int), 0, ny)
        c1 = np.clip(np.ceil((b[:, 2] - self.x0) / self.cell).astype(int), 0, nx)
        r1 = np.clip(np.ceil((b[:, 3] - self.y0) / self.cell).astype(int), 0, ny)
        t = self.table
        return (t[r1, c1] - t[r0, c1] - t[r1, c0] + t[r0, c0]) > 0


def triangle_samples(points, triangles, spacing: float) -> np.ndarray:
    """Points on each 2-D triangle no farther apart than about ``spacing`` (a barycentric
    grid per triangle, as fine as its longest edge needs, at most 16 steps)."""
    tri = np.asarray(points, dtype=np.float64)[np.asarray(triangles, dtype=np.int64).reshape(-1, 3)]
    edge = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)
    steps = np.clip(np.ceil(edge / spacing), 1, 16).astype(int)
    out = [tri.mean(axis=1)]
    for n in np.unique(steps[steps > 1]):
        group = tri[steps == n]
        i, j = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="ij")
        keep = i + j <= n
        w = np.stack([i[keep], j[keep], n - i[keep] - j[keep]], axis=1) / n  # (m, 3)
        out.append(np.einsum("mk,tkd->tmd", w, group).reshape(-1, 2))
    return np.vstack(out)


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
          gap: float = 3.0, marker: float = 4.0, triangles=None) -> list[Placement]:
    """Place every label (none dropped): ``anchors`` (n, 2) pixels, ``sizes`` (n, 2) box
    width and height, ``region`` (x0, y0, x1, y1) the viewport, ``outline`` the face's
    projected points and ``triangles`` its faces (the :class:`Silhouette` they cover is
    kept clear), ``obstacles`` (k, 4) boxes,
    ``segments`` (s, 2, 2) lines to keep clear, ``marker`` the radius kept clear around
    every anchor. Returns the placements in the order of ``labels``."""
    n = len(labels)
    anchors = np.asarray(anchors, dtype=np.float64).reshape(n, 2)
    sizes = np.asarray(sizes, dtype=np.float64).reshape(n, 2)
    region = tuple(float(v) for v in region)
    if isinstance(outline, Silhouette) or outline is None or not len(outline):
        face = outline
    else:
        face = Silhouette(outline, region, triangles=triangles)
    centre = (anchors.min(axis=0) + anchors.max(axis=0)) / 2 if n else np.zeros(2)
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
        if face is not None:  # the first place off the face on the ray from the centre through the key point
            u = outward / np.linalg.norm(outward)
            steps = centre + np.arange(0.0, math.hypot(region[2] - region[0], region[3] - region[1]),
                                       2.0)[:, None] * u
            clear = np.nonzero(~face.hits(_boxes_at(steps, sizes[i])))[0]
            clear = clear[np.linalg.norm(steps[clear] - centre, axis=1) >= np.linalg.norm(a - centre)]
            ideal = steps[clear[0]] if len(clear) else None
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
            if len(leaders) and stage < 3:  # the last resort may lay a box over a leader
                tests.append(lambda c: ~segments_hit_boxes(leaders, c).any(axis=0))
            if stage == 1 and face is not None:
                tests.append(lambda c: ~face.hits(c))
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
                cost = cost + 0.6 * np.linalg.norm((cand[:, :2] + cand[:, 2:]) / 2 - ideal, axis=1)
            if len(boxes):  # a leader through another box is not allowed (but in the last resort,
                # where it runs under the box); one crossing a leader costs
                clear = ~segments_hit_boxes(lines, boxes).any(axis=1)
                if stage == 3:
                    cost = cost + 1e3 * ~clear
                else:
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
