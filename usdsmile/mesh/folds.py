"""Folded triangles of a smile, found without testing every triangle, and their repair.

The anatomy (:mod:`usdsmile.mesh.anatomy`) checks every smile for triangles that turn over.
Testing all of them is a pass over every triangle per round (seconds per smile at millions
of points), yet a smile folds only where the displacement changes fast across a triangle:
at the commissure, not on the forehead.  :func:`fold_bounds` precomputes, per triangle that
can turn over, how fast the deformation can change across it; :func:`candidates` turns that
into the triangles a given smile *might* turn over -- a proof that the others do not -- and
only those are tested.  The result is the same as testing every triangle.

The bound.  A triangle (corners 0, 1, 2; edges e_i = p_i - p_0; n = e_1 x e_2) moves by the
jaw's turn (angle ``theta w`` about the hinge at the pivot c, glide ``gamma w``) plus the
residual basis ``W r`` (r: the (k, 3) handle residual), so its deformed edges are
``R(theta w_0) e_i + eta_i`` with

    |eta_i| <= theta |w_i - w_0| (|p_i - c| + G) + |W_i - W_0|_2 |r|_F,

(|R(a) - R(b)| <= |a - b|; the glide is at most G theta, G = |K - c|; Cauchy-Schwarz on the
basis rows).  With eps = max_i |eta_i| / |e_i| and s = |n| / (|e_1| |e_2|) (the sine of the
angle at corner 0), ``n . n' >= |n|^2 (s cos(theta) - 2 eps - eps^2) / s``, so the triangle
keeps its side when ``eps (2 + eps) < s cos(theta)``.  The basis term is bounded column by
column instead (``sum_j |W_ij - W_0j| |r_j|``: Cauchy-Schwarz over all columns marked half
of a 110k face, this 8 %), with the rates ``|W_ij - W_0j| / |e_i|`` kept per block of
:data:`BLOCK` triangles (the largest in the block; the triangles are stored in Morton order
of their centroids, so a block is a small patch) and per column: (t / 32, k) float32.
Each triangle is stored with its largest-sine corner first (:func:`best_corner_first`).  Per
triangle two float32 numbers are stored (s and the jaw rate
``max_i |w_i - w_0| (|p_i - c| + G) / |e_i|``).  A smile's test is one small matrix-vector
product and one pass over those (no gathers).  Points the lids or a fold repair moved are
not covered by the bound: their triangles are tested.
Pure numpy.
"""

from __future__ import annotations

import numpy as np

#: the bound's safety factor against float32 rounding of the stored rates
MARGIN = 0.9
#: triangles per block of the basis rates (the triangles are stored in Morton order)
BLOCK = 32
#: triangles per chunk when the rates are computed (bounded temporaries; a multiple of BLOCK)
CHUNK = 1 << 15


def spatial_order(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """The triangles' order along a Morton curve of their first corners (10 bits an axis,
    ties by index): the triangles of one block of :data:`BLOCK` lie together."""
    tris = np.asarray(triangles, dtype=np.int64)
    if len(tris) == 0:
        return np.zeros(0, np.int64)
    p = np.take(np.asarray(points, dtype=np.float64), tris[:, 0], axis=0)
    lo, span = p.min(axis=0), np.ptp(p, axis=0)
    cells = np.floor((p - lo) / np.where(span > 0, span, 1.0) * 1023.0).astype(np.int64)
    spread = np.zeros(1024, dtype=np.int64)  # bit b of a cell index -> bit 3 b
    for bit in range(10):
        spread |= ((np.arange(1024) >> bit) & 1) << (3 * bit)
    code = spread[cells[:, 0]] | (spread[cells[:, 1]] << 1) | (spread[cells[:, 2]] << 2)
    bits = max(int(len(tris) - 1).bit_length(), 1)
    if bits <= 33:  # ties by index in one key (30 + 33 bits): the plain sort is ~2x faster
        return np.argsort((code << bits) | np.arange(len(tris), dtype=np.int64))
    return np.argsort(code, kind="stable")


def best_corner_first(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """The triangles with their corners turned (cyclically: the orientation is kept) so that
    corner 0 is the one with the largest sine, the corner facing the longest edge (law of
    sines): the bound's ``s`` is then as large as it can be for each triangle (a needle's
    sharp corner no longer decides; on a 1M-point decimated face 2.3x fewer triangles are
    left to test for a smile).  Ties keep the lowest corner as stored."""
    tris = np.asarray(triangles)
    if len(tris) == 0:
        return tris
    pts = np.asarray(points, dtype=np.float32)  # which edge is longest: float32 is plenty
    corner = [np.take(pts, np.ascontiguousarray(tris[:, j]), axis=0) for j in range(3)]
    facing = np.empty((len(tris), 3), dtype=np.float32)
    for j in range(3):  # the squared length of the edge facing corner j
        d = corner[(j + 2) % 3] - corner[(j + 1) % 3]
        facing[:, j] = np.einsum("ij,ij->i", d, d)
    first = np.argmax(facing, axis=1)
    return np.take_along_axis(tris, (first[:, None] + np.arange(3)) % 3, axis=1)


def fold_bounds(points: np.ndarray, triangles: np.ndarray, weights, jaw_weights, pivot,
                glide_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """``(per triangle (t, 2) float32 [s, jaw rate], per block (ceil(t / BLOCK), k) float32
    basis rates)`` (see the module doc: a block's rate of column j is the largest
    ``|W_ij - W_0j| / |e_i|`` of its triangles).

    points (n, 3) and pivot (3,) in the anatomy's frame; weights (n, k) the residual basis;
    jaw_weights (n,) or None; glide_radius G.  A degenerate triangle gets s = 0 (always tested).
    float32 weights (a cached dense basis) are differenced exactly in float32; float64 ones (a
    prolongated basis's products) in float64, rounded up to float32.
    """
    pts = np.asarray(points, dtype=np.float64)
    tris = np.asarray(triangles, dtype=np.int64)
    k = int(np.shape(weights)[1])
    per_tri = np.zeros((len(tris), 2), dtype=np.float32)
    blocks = np.zeros(((len(tris) + BLOCK - 1) // BLOCK, k), dtype=np.float32)
    up, down = np.float32(np.inf), np.float32(0)
    for lo in range(0, len(tris), CHUNK):
        t = tris[lo:lo + CHUNK]
        p0 = np.take(pts, t[:, 0], axis=0)
        e1, e2 = np.take(pts, t[:, 1], axis=0) - p0, np.take(pts, t[:, 2], axis=0) - p0
        l1, l2 = np.linalg.norm(e1, axis=1), np.linalg.norm(e2, axis=1)
        area = np.linalg.norm(np.cross(e1, e2), axis=1)
        ok = (l1 > 0) & (l2 > 0)
        safe1, safe2 = np.where(ok, l1, 1.0), np.where(ok, l2, 1.0)
        s = np.where(ok, area / (safe1 * safe2), 0.0)
        jaw_rate = np.zeros(len(t))
        if jaw_weights is not None and pivot is not None:
            w = np.asarray(jaw_weights, dtype=np.float64)
            c = np.asarray(pivot, dtype=np.float64)
            for i, li in ((1, safe1), (2, safe2)):
                reach = np.linalg.norm(np.take(pts, t[:, i], axis=0) - c, axis=1) + glide_radius
                jaw_rate = np.maximum(jaw_rate, np.abs(np.take(w, t[:, i]) - np.take(w, t[:, 0])) * reach / li)
        w0 = np.take(weights, t[:, 0], axis=0)
        wide = w0.dtype != np.float32  # float64 rows (a prolongated basis): rounded up to float32
        w0 = w0.astype(np.float64 if wide else np.float32, copy=False)
        rate = None
        for i, li in ((1, safe1), (2, safe2)):
            diff = np.take(weights, t[:, i], axis=0).astype(w0.dtype, copy=False)
            diff -= w0
            np.abs(diff, out=diff)
            diff *= (1.0 / li).astype(w0.dtype)[:, None]
            if wide:  # rounded to nearest: the final relative 1e-6 covers it
                diff = diff.astype(np.float32)
            rate = diff if rate is None else np.maximum(rate, diff, out=rate)
        pad = (-len(t)) % BLOCK
        rate = np.concatenate([rate, np.zeros((pad, k), np.float32)]) if pad else rate
        blocks[lo // BLOCK:lo // BLOCK + len(rate) // BLOCK] = rate.reshape(-1, BLOCK, k).max(axis=1)
        # rates rounded up, s down: the stored bound stays a bound
        per_tri[lo:lo + len(t), 0] = np.nextafter(s.astype(np.float32), down)
        per_tri[lo:lo + len(t), 1] = np.nextafter(jaw_rate.astype(np.float32), up)
    per_tri[~(per_tri[:, 0] > 0), 0] = 0.0
    # float32 products above were rounded to nearest: a relative 1e-6 covers them
    return per_tri, np.nextafter(blocks * np.float32(1 + 1e-6), up)


def candidates(bounds, angle: float, residual: np.ndarray) -> np.ndarray:
    """Indices of the triangles that a jaw turn ``angle`` and the basis applied to the (k, 3)
    ``residual`` might turn over (every other one provably keeps its side)."""
    per_tri, blocks = bounds
    r = np.linalg.norm(np.asarray(residual, dtype=np.float64), axis=1)
    eps = np.repeat((blocks.astype(np.float64) @ r).astype(np.float32), BLOCK)[:len(per_tri)]
    if angle:
        eps = eps + np.float32(abs(angle)) * per_tri[:, 1]
    slack = per_tri[:, 0] * np.float32(MARGIN * np.cos(min(abs(angle), np.pi / 2)))
    return np.nonzero(eps * (2.0 + eps) >= slack)[0]


def flipped(pts: np.ndarray, disp: np.ndarray, triangles: np.ndarray, which: np.ndarray,
            memo: dict | None = None) -> np.ndarray:
    """``topology.flipped_triangles(pts, pts + disp, triangles[which])`` (the same numbers)
    gathering only the corners of those triangles, not forming ``pts + disp`` for every
    point; ``memo`` keeps their neutral corners for a next call on the same ``which``."""
    def area(p: list) -> tuple:
        u, v = p[1] - p[0], p[2] - p[0]
        (ux, uy, uz), (vx, vy, vz) = u.T, v.T
        return uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx

    last = None if memo is None else memo.get("which")
    if last is not None and last.shape == which.shape and np.array_equal(last, which):
        corners, before, c0 = memo["corners"], memo["before"], memo["c0"]
    else:
        tris = triangles[which]
        corners = [np.ascontiguousarray(tris[:, j]) for j in range(3)]
        before = [np.take(pts, c, axis=0) for c in corners]  # row gathers (take: 3x fancy indexing)
        c0 = area(before)
        if memo is not None:
            memo.update(which=which, corners=corners, before=before, c0=c0)
    c1 = area([b + np.take(disp, c, axis=0) for b, c in zip(before, corners)])
    had = (c0[0] != 0) | (c0[1] != 0) | (c0[2] != 0)
    dot = c0[0] * c1[0] + c0[1] * c1[1] + c0[2] * c1[2]
    return np.nonzero(had & (dot <= 0.0))[0]


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def clusters(tris: np.ndarray, bad: np.ndarray) -> list[np.ndarray]:
    """The flipped triangles ``bad`` grouped into pieces that share corners (label propagation
    over the few flipped triangles; numpy only)."""
    corners = np.asarray(tris[bad], dtype=np.int64)
    verts, local = np.unique(corners.reshape(-1), return_inverse=True)
    local = local.reshape(-1, 3)
    label = np.arange(len(bad))
    while True:  # each corner takes the smallest label of its triangles, each triangle its corners'
        best = np.full(len(verts), len(bad))
        np.minimum.at(best, local.reshape(-1), np.repeat(label, 3))
        new = best[local].min(axis=1)
        if np.array_equal(new, label):
            break
        label = new
    return [bad[label == i] for i in np.unique(label)]


def repair(tris: np.ndarray, bad: np.ndarray, pts: np.ndarray, disp: np.ndarray, used: np.ndarray,
           handle_pos: np.ndarray, hd: np.ndarray, scale: float, margin: float, handle_weight: float,
           touched: np.ndarray | None = None) -> np.ndarray:
    """``disp`` with the displacement around each cluster of the flipped triangles ``bad``
    replaced by one affine map (see ``anatomy.unfold``); ``touched`` (n,) bool, when given,
    is set where a point changed."""
    out = disp.copy()
    pieces = clusters(tris, bad)
    by_x = xs = None
    if len(pieces) > 8:  # a cheap first cut, a window in x: sorted once for many clusters
        by_x = np.argsort(pts[:, 0], kind="stable")
        xs = pts[by_x, 0]
    for cluster in pieces:
        cen = pts[tris[cluster]].mean(axis=1)
        c0 = cen.mean(axis=0)
        rho = float(np.linalg.norm(cen - c0, axis=1).max()) + margin * scale
        if by_x is None:
            near_x = np.nonzero(np.abs(pts[:, 0] - c0[0]) < 1.5 * rho)[0]
        else:
            lo, hi = np.searchsorted(xs, [c0[0] - 1.5 * rho, c0[0] + 1.5 * rho], side="left")
            near_x = np.sort(by_x[max(lo - 1, 0):hi + 1])
        dist_all = np.linalg.norm(pts[near_x] - c0, axis=1)
        sel = dist_all < 1.5 * rho
        idx, dist = near_x[sel], dist_all[sel]
        shell = idx[(dist >= rho) & used[idx]]
        near = np.nonzero(np.linalg.norm(handle_pos - c0, axis=1) < 1.5 * rho)[0]
        if len(shell) + len(near) < 4:
            continue
        x = np.c_[np.r_[pts[shell], handle_pos[near]] - c0, np.ones(len(shell) + len(near))]
        y = np.r_[out[shell], hd[near]]
        wt = np.r_[np.ones(len(shell)), np.full(len(near), handle_weight * max(len(shell), 1))]
        sw = np.sqrt(wt)[:, None]
        m = np.linalg.lstsq(x * sw, y * sw, rcond=None)[0]
        w = (1.0 - _smoothstep((dist - rho) / (0.5 * rho)))[:, None]
        w[~used[idx]] = 0.0
        keep = w[:, 0] > 0
        live, w = idx[keep], w[keep]
        out[live] = out[live] * (1.0 - w) + (np.c_[pts[live] - c0, np.ones(len(live))] @ m) * w
        if touched is not None:
            touched[live] = True
    return out
