"""Loop subdivision: the subdivided mesh, its matrix, and recognising a subdivided mesh.

Subdivision keeps the original ``n`` vertices as the first ``n`` and appends one vertex per
edge, so a key point bound to vertex ``i`` of the coarse mesh is still vertex ``i``.
"""

from __future__ import annotations

import numpy as np

from usdsmile.core.lazy import LazyModule
from usdsmile.mesh.topology import _as_points, _as_triangles, unique_edges

sparse = LazyModule("scipy.sparse")


def _loop_subdivide_once(pts: np.ndarray, tris: np.ndarray, smooth: bool) -> tuple[np.ndarray, np.ndarray]:
    n = len(pts)
    edges, tri_edge, count = unique_edges(tris)
    ne = len(edges)
    a, b = edges[:, 0], edges[:, 1]
    if smooth:
        # odd (edge) vertices: 3/8 (a + b) + 1/8 (c + d) inside, midpoint on boundary/non-manifold
        opp = np.zeros((ne, 3))
        ids = tri_edge.reshape(-1)
        corner = tris.reshape(-1)
        for d in range(3):
            opp[:, d] = np.bincount(ids, weights=pts[corner, d], minlength=ne)
        interior = (count == 2)[:, None]
        odd = np.where(interior, 0.375 * (pts[a] + pts[b]) + 0.125 * opp, 0.5 * (pts[a] + pts[b]))
        # even (original) vertices
        valence = np.bincount(a, minlength=n) + np.bincount(b, minlength=n)
        nsum = np.zeros((n, 3))
        for d in range(3):
            nsum[:, d] = (np.bincount(a, weights=pts[b, d], minlength=n)
                          + np.bincount(b, weights=pts[a, d], minlength=n))
        k = np.maximum(valence, 1).astype(np.float64)
        beta = (0.625 - (0.375 + 0.25 * np.cos(2.0 * np.pi / k)) ** 2) / k
        even = (1.0 - k * beta)[:, None] * pts + beta[:, None] * nsum
        bnd = count != 2
        ba, bb = a[bnd], b[bnd]
        bval = np.bincount(ba, minlength=n) + np.bincount(bb, minlength=n)
        bsum = np.zeros((n, 3))
        for d in range(3):
            bsum[:, d] = (np.bincount(ba, weights=pts[bb, d], minlength=n)
                          + np.bincount(bb, weights=pts[ba, d], minlength=n))
        regular_boundary = bval == 2
        even[regular_boundary] = 0.75 * pts[regular_boundary] + 0.125 * bsum[regular_boundary]
        corner_like = (bval > 2) | (valence == 0)  # non-manifold or unused: keep in place
        even[corner_like] = pts[corner_like]
    else:
        odd = 0.5 * (pts[a] + pts[b])
        even = pts
    new_pts = np.concatenate([even, odd], axis=0)
    e = tri_edge + n  # vertex id of the edge point opposite each corner
    v0, v1, v2 = tris[:, 0], tris[:, 1], tris[:, 2]
    m0, m1, m2 = e[:, 0], e[:, 1], e[:, 2]  # m0 on edge v1-v2, m1 on v2-v0, m2 on v0-v1
    new_tris = np.concatenate([
        np.stack([v0, m2, m1], axis=1),
        np.stack([v1, m0, m2], axis=1),
        np.stack([v2, m1, m0], axis=1),
        np.stack([m0, m1, m2], axis=1),
    ], axis=0)
    return new_pts, new_tris


def loop_subdivision_matrix(triangles: np.ndarray, n_vertices: int) -> sparse.csr_matrix:
    """The linear map of one Loop subdivision step, (n + e, n) csr.

    triangles : (t, 3) of a mesh with ``n_vertices`` vertices.  Row ``i < n`` is the even
    rule of vertex ``i``, row ``n + j`` the odd rule of edge ``j`` of ``unique_edges``, with
    the same boundary rules as ``loop_subdivide`` (``S @ points`` equals its points).
    """
    tris = _as_triangles(triangles, n_vertices)
    n = int(n_vertices)
    edges, tri_edge, count = unique_edges(tris)
    ne = len(edges)
    a, b = edges[:, 0], edges[:, 1]
    interior = count == 2
    # odd rows
    eid = np.arange(ne)
    rows = [n + eid, n + eid]
    cols = [a, b]
    vals = [np.where(interior, 0.375, 0.5), np.where(interior, 0.375, 0.5)]
    ids = tri_edge.reshape(-1)
    corner = tris.reshape(-1)
    inner = interior[ids]
    rows.append(n + ids[inner])
    cols.append(corner[inner])
    vals.append(np.full(int(inner.sum()), 0.125))
    # even rows
    valence = np.bincount(a, minlength=n) + np.bincount(b, minlength=n)
    k = np.maximum(valence, 1).astype(np.float64)
    beta = (0.625 - (0.375 + 0.25 * np.cos(2.0 * np.pi / k)) ** 2) / k
    bnd = ~interior
    bval = np.bincount(a[bnd], minlength=n) + np.bincount(b[bnd], minlength=n)
    kind = np.where((bval > 2) | (valence == 0), 2, np.where(bval == 2, 1, 0))  # 0 in, 1 bnd, 2 fixed
    centre = np.select([kind == 0, kind == 1], [1.0 - k * beta, 0.75], 1.0)
    rows.append(np.arange(n))
    cols.append(np.arange(n))
    vals.append(centre)
    for u, v in ((a, b), (b, a)):
        ku = kind[u]
        w_in = np.where(ku == 0, beta[u], 0.0)
        w_bd = np.where((ku == 1) & bnd, 0.125, 0.0)
        w = w_in + w_bd
        nz = w != 0
        rows.append(u[nz])
        cols.append(v[nz])
        vals.append(w[nz])
    return sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                             shape=(n + ne, n))


def loop_parent(triangles: np.ndarray, n_vertices: int) -> tuple[np.ndarray, int] | None:
    """Undo one ``loop_subdivide`` step combinatorially, or None.

    triangles : (t, 3) of a mesh with ``n_vertices`` vertices.  If the mesh is exactly what
    one ``loop_subdivide`` step makes (triangle order and vertex numbering included), returns
    ``(coarse_triangles (t/4, 3), n_coarse)``; otherwise None.  Every triangle is checked.
    """
    tris = _as_triangles(triangles, n_vertices)
    t = len(tris)
    if t == 0 or t % 4:
        return None
    tc = t // 4
    b0, b1, b2, b3 = tris[:tc], tris[tc:2 * tc], tris[2 * tc:3 * tc], tris[3 * tc:]
    coarse = np.stack([b0[:, 0], b1[:, 0], b2[:, 0]], axis=1)
    m0, m1, m2 = b3[:, 0], b3[:, 1], b3[:, 2]
    if not (np.array_equal(b0[:, 1], m2) and np.array_equal(b0[:, 2], m1)
            and np.array_equal(b1[:, 1], m0) and np.array_equal(b1[:, 2], m2)
            and np.array_equal(b2[:, 1], m1) and np.array_equal(b2[:, 2], m0)):
        return None
    if np.any(coarse[:, 0] == coarse[:, 1]) or np.any(coarse[:, 1] == coarse[:, 2]) \
            or np.any(coarse[:, 0] == coarse[:, 2]):
        return None
    edges, tri_edge, _ = unique_edges(coarse)
    n_coarse = int(n_vertices) - len(edges)
    if n_coarse <= 0 or coarse.max() >= n_coarse:
        return None
    if not np.array_equal(tri_edge + n_coarse, b3):
        return None
    return coarse, n_coarse


def loop_subdivide(points: np.ndarray, triangles: np.ndarray, levels: int = 1,
                   *, smooth: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Loop subdivision (vectorised), keeping the original vertices first.

    points : (n, 3); triangles : (t, 3); levels >= 0.
    Returns ``(points (n', 3), triangles (4**levels * t, 3))`` where each level appends one
    vertex per edge (n' = n + e per level) and vertex ``i < n`` is still the original vertex
    ``i`` (moved by Loop's even-vertex rule when ``smooth``; ``smooth=False`` is plain
    midpoint subdivision, which keeps every position).  Boundary edges and vertices use the
    boundary (curve) rules, so holes stay open and boundary loops keep their count.
    Unused and non-manifold vertices stay in place.
    """
    pts = _as_points(points)
    tris = _as_triangles(triangles, len(pts))
    if int(levels) != levels or levels < 0:
        raise ValueError(f"levels must be a non-negative integer, got {levels!r}")
    for _ in range(int(levels)):
        pts, tris = _loop_subdivide_once(pts, tris, smooth)
    return pts, tris
