"""Pure triangle-mesh topology and normals (numpy/scipy only, no ``pxr``).

Everything here is a function of plain arrays:

* ``points``      : (n, 3) float64 vertex positions,
* ``triangles``   : (t, 3) int64 vertex indices, counter-clockwise seen from outside,
* ``face_vertex_counts`` / ``face_vertex_indices`` : USD-style polygon description.

Nothing here renumbers vertices (see ``holes`` and ``subdivision``, which keep them too).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from usdsmile.core.lazy import LazyModule
from usdsmile.core.model import as_points

sparse = LazyModule("scipy.sparse")
csgraph = LazyModule("scipy.sparse.csgraph")


# --------------------------------------------------------------------------- topology


def _as_points(points: np.ndarray) -> np.ndarray:
    return as_points(points)


def _as_triangles(triangles: np.ndarray, n: int | None = None) -> np.ndarray:
    tris = np.asarray(triangles)
    if tris.ndim != 2 or tris.shape[1] != 3:
        raise ValueError(f"triangles must have shape (t, 3), got {tris.shape}")
    if tris.size and not np.issubdtype(tris.dtype, np.integer):
        if not np.all(np.equal(np.mod(tris, 1), 0)):
            raise ValueError("triangles must hold integer vertex indices")
    tris = tris.astype(np.int64, copy=False)
    if tris.size and tris.min() < 0:
        raise ValueError("triangles hold a negative vertex index")
    if n is not None and tris.size and tris.max() >= n:
        raise ValueError(f"triangles index vertex {int(tris.max())} but there are {n} points")
    return tris


def triangulate(face_vertex_counts: Sequence[int],
                face_vertex_indices: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """Fan-triangulate polygons.

    face_vertex_counts : (f,) int, each >= 3
    face_vertex_indices : (m,) int, m = sum(face_vertex_counts)

    Returns ``(triangles (t, 3) int64, triangle_face (t,) int64)``: polygon ``(v0, v1, ..., vk)``
    becomes ``(v0, v1, v2), (v0, v2, v3), ...`` and ``triangle_face`` maps each triangle to
    the polygon it came from.
    """
    counts = np.asarray(face_vertex_counts, dtype=np.int64).reshape(-1)
    fvi = np.asarray(face_vertex_indices, dtype=np.int64).reshape(-1)
    if counts.size and counts.min() < 3:
        bad = int(np.argmin(counts))
        raise ValueError(f"face {bad} has {int(counts[bad])} vertices; faces need at least 3")
    if int(counts.sum()) != fvi.size:
        raise ValueError(
            f"face_vertex_indices has {fvi.size} entries but face_vertex_counts sums to {int(counts.sum())}")
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    ntri = counts - 2
    face = np.repeat(np.arange(counts.size, dtype=np.int64), ntri)
    # local fan index j = 1 .. count-2 for each triangle
    first = np.concatenate([[0], np.cumsum(ntri)[:-1]]).astype(np.int64)
    j = np.arange(face.size, dtype=np.int64) - np.repeat(first, ntri) + 1
    base = starts[face]
    tris = np.stack([fvi[base], fvi[base + j], fvi[base + j + 1]], axis=1)
    return tris, face


def unique_edges(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Undirected edges of a triangle mesh.

    Returns ``(edges (e, 2) int64 with edges[:, 0] < edges[:, 1], tri_edge (t, 3) int64,
    edge_face_count (e,) int64)``; ``tri_edge[f, c]`` is the edge opposite corner ``c`` of
    triangle ``f``, i.e. between its corners ``c + 1`` and ``c + 2``.
    """
    tris = _as_triangles(triangles)
    if tris.size == 0:
        return np.zeros((0, 2), np.int64), np.zeros((0, 3), np.int64), np.zeros(0, np.int64)
    a = tris[:, [1, 2, 0]].reshape(-1)
    b = tris[:, [2, 0, 1]].reshape(-1)
    lo = np.minimum(a, b)
    hi = np.maximum(a, b)
    n = int(tris.max()) + 1
    key = lo * n + hi
    uniq, inverse, counts = np.unique(key, return_inverse=True, return_counts=True)
    edges = np.stack([uniq // n, uniq % n], axis=1)
    return edges, inverse.reshape(-1, 3).astype(np.int64), counts.astype(np.int64)


def boundary_loops(triangles: np.ndarray) -> list[np.ndarray]:
    """Closed boundary loops of a triangle mesh, each an (l,) int64 array of vertex indices.

    A boundary edge belongs to exactly one triangle; loops follow the triangles'
    orientation.  Loops are ordered longest first (by vertex count).  Vertices where two
    loops touch are visited by each loop.
    """
    tris = _as_triangles(triangles)
    edges, tri_edge, count = unique_edges(tris)
    if tris.size == 0:
        return []
    on_boundary = count[tri_edge] == 1  # (t, 3): edge opposite corner c
    f, c = np.nonzero(on_boundary)
    start = tris[f, (c + 1) % 3]
    end = tris[f, (c + 2) % 3]
    order = np.argsort(start, kind="stable")
    start, end = start[order], end[order]
    used = np.zeros(start.size, dtype=bool)
    first_out = {}
    for i, s in enumerate(start.tolist()):
        first_out.setdefault(s, []).append(i)
    loops: list[np.ndarray] = []
    for e0 in range(start.size):
        if used[e0]:
            continue
        loop = []
        e = e0
        while not used[e]:
            used[e] = True
            loop.append(int(start[e]))
            nxt = [i for i in first_out.get(int(end[e]), ()) if not used[i]]
            if not nxt:
                break
            e = nxt[0]
        loops.append(np.asarray(loop, dtype=np.int64))
    loops.sort(key=len, reverse=True)
    return loops


# --------------------------------------------------------------------------- normals


def triangle_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Unit normals of triangles, (t, 3) float64; zero for degenerate (zero-area) triangles."""
    pts = _as_points(points)
    tris = _as_triangles(triangles, len(pts))
    cross = np.cross(pts[tris[:, 1]] - pts[tris[:, 0]], pts[tris[:, 2]] - pts[tris[:, 0]])
    norm = np.linalg.norm(cross, axis=1, keepdims=True)
    return np.divide(cross, norm, out=np.zeros_like(cross), where=norm > 0)


def vertex_normals(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals, (n, 3) float64; zero for unused vertices."""
    pts = _as_points(points)
    tris = _as_triangles(triangles, len(pts))
    cross = np.cross(pts[tris[:, 1]] - pts[tris[:, 0]], pts[tris[:, 2]] - pts[tris[:, 0]])
    acc = np.zeros_like(pts)
    for c in range(3):
        np.add.at(acc, tris[:, c], cross)
    norm = np.linalg.norm(acc, axis=1, keepdims=True)
    return np.divide(acc, norm, out=np.zeros_like(acc), where=norm > 0)


def flipped_triangles(points_before: np.ndarray, points_after: np.ndarray,
                      triangles: np.ndarray, max_angle_degrees: float = 90.0) -> np.ndarray:
    """Indices (int64) of triangles whose normal turns by more than ``max_angle_degrees``.

    points_before, points_after : (n, 3); triangles : (t, 3).  A triangle that is
    non-degenerate before and degenerate after counts as flipped (it collapsed).
    """
    before = _as_points(points_before)
    after = _as_points(points_after)
    if before.shape != after.shape:
        raise ValueError(f"points_before {before.shape} and points_after {after.shape} differ")
    tris = _as_triangles(triangles, len(before))
    if max_angle_degrees == 90.0:  # the sign of the unnormalised normals' dot product decides
        c0, c1 = _area_vectors(before, tris), _area_vectors(after, tris)
        had = (c0[0] != 0) | (c0[1] != 0) | (c0[2] != 0)
        dot = c0[0] * c1[0] + c0[1] * c1[1] + c0[2] * c1[2]
        return np.nonzero(had & (dot <= 0.0))[0]
    n0 = triangle_normals(before, tris)
    n1 = triangle_normals(after, tris)
    had = np.any(n0 != 0, axis=1)
    cosine = np.einsum("ij,ij->i", n0, n1)
    return np.nonzero(had & (cosine <= np.cos(np.radians(max_angle_degrees)) + 1e-12))[0]


def _area_vectors(pts: np.ndarray, tris: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The x, y, z columns of each triangle's (p1 - p0) x (p2 - p0), column by column (a
    quarter of np.cross's time on millions of triangles)."""
    cols = pts.T
    e = [[cols[k][tris[:, j]] - cols[k][tris[:, 0]] for k in range(3)] for j in (1, 2)]
    (ux, uy, uz), (vx, vy, vz) = e
    return uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
