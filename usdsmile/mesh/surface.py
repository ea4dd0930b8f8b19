"""Closest points on a triangle mesh, with barycentric coordinates (pure numpy/scipy)."""

from __future__ import annotations

import numpy as np

from usdsmile.core.model import as_points


def closest_on_triangles(p, a, b, c):
    """Closest points to ``p`` on triangles ``(a, b, c)`` (all (m, 3)), Ericson's method.

    Returns ``(q (m, 3), bary (m, 3))`` with ``q = bary @ [a, b, c]`` per row.
    """
    p, a, b, c = (np.asarray(x, dtype=np.float64) for x in (p, a, b, c))
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    m = len(p)
    bary = np.zeros((m, 3))
    done = np.zeros(m, bool)

    def put(mask, u, v, w):
        nonlocal done
        mask = mask & ~done
        bary[mask] = np.stack([u, v, w], axis=1)[mask]
        done |= mask

    with np.errstate(divide="ignore", invalid="ignore"):
        put((d1 <= 0) & (d2 <= 0), np.ones(m), np.zeros(m), np.zeros(m))
        put((d3 >= 0) & (d4 <= d3), np.zeros(m), np.ones(m), np.zeros(m))
        put((d6 >= 0) & (d5 <= d6), np.zeros(m), np.zeros(m), np.ones(m))
        vc = d1 * d4 - d3 * d2
        v = d1 / (d1 - d3)
        put((vc <= 0) & (d1 >= 0) & (d3 <= 0), 1 - v, v, np.zeros(m))
        vb = d5 * d2 - d1 * d6
        w = d2 / (d2 - d6)
        put((vb <= 0) & (d2 >= 0) & (d6 <= 0), 1 - w, np.zeros(m), w)
        va = d3 * d6 - d5 * d4
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        put((va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0), np.zeros(m), 1 - w, w)
        denom = 1.0 / (va + vb + vc)
        v, w = vb * denom, vc * denom
        put(np.ones(m, bool), 1 - v - w, v, w)
    bary = np.nan_to_num(bary, nan=1.0 / 3.0)
    q = bary[:, :1] * a + bary[:, 1:2] * b + bary[:, 2:] * c
    return q, bary


def snap(points, query, triangles, *, candidates: int = 32):
    """Snap each query point onto the mesh surface.

    points : (n, 3) mesh points; query : (k, 3); triangles : (t, 3) int.
    Returns ``(triangle index (k,), barycentric (k, 3), snapped (k, 3), distance (k,))``.
    """
    from scipy.spatial import cKDTree

    points = as_points(points, name="mesh points")
    query = as_points(query, name="key points")
    tris = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    if len(tris) == 0:
        raise ValueError("the mesh has no triangles to snap onto")
    centroids = points[tris].mean(axis=1)
    k = min(candidates, len(tris))
    _, cand = cKDTree(centroids).query(query, k=k)
    cand = np.asarray(cand).reshape(len(query), k)
    flat = cand.reshape(-1)
    rep = np.repeat(query, k, axis=0)
    q, bary = closest_on_triangles(rep, points[tris[flat, 0]], points[tris[flat, 1]], points[tris[flat, 2]])
    dist = np.linalg.norm(q - rep, axis=1).reshape(len(query), k)
    best = dist.argmin(axis=1)
    rows = np.arange(len(query)) * k + best
    return flat[rows], bary[rows], q[rows], dist[np.arange(len(query)), best]
