"""glTF's space and vertices from a USD mesh: pure numpy, no ``pxr``.

glTF 2.0 wants metres, +Y up, right-handed, counter-clockwise front faces, one value of
every attribute per vertex and UVs with their origin at the top left. A USD mesh has
its stage's units (``metersPerUnit``) and up axis, per-corner (``faceVarying``) UVs on
seams, polygons of any size and an ``orientation``. This module builds the row-vector
linear maps between the two spaces, splits points where their corners' UVs differ (a
vertex remembers its USD point, so morph offsets map back), fan-triangulates corners and
computes area-weighted vertex normals.
"""

from __future__ import annotations

import numpy as np

#: row-vector rotation taking a Z-up world to glTF's Y-up one: (x, y, z) -> (x, z, -y)
Z_UP_TO_Y_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def world_to_gltf(meters_per_unit: float, up_axis: str) -> np.ndarray:
    """(4, 4) row-vector transform from a stage's world space to glTF's (metres, +Y up)."""
    m = np.eye(4)
    axes = Z_UP_TO_Y_UP if str(up_axis).upper() == "Z" else np.eye(3)
    m[:3, :3] = axes * float(meters_per_unit)
    return m


def transform_points(points, m) -> np.ndarray:
    """(n, 3) points through the row-vector (4, 4) transform ``m`` (float64)."""
    m = np.asarray(m, dtype=np.float64)
    out = np.dot(np.asarray(points, dtype=np.float64), m[:3, :3])  # BLAS: matmul's (n, 3) @ (3, 3) is slow
    out += m[3, :3]
    return out


def transform_vectors(vectors, m, dtype=np.float64) -> np.ndarray:
    """(..., 3) offsets through the linear part of ``m`` (translation does not move an offset),
    computed in ``dtype`` (float32: what glTF stores, from USD's float32 offsets and normals, a
    few ulp from the float64 product at a fraction of its time on a million points)."""
    v = np.asarray(vectors, dtype=dtype)
    return np.dot(v.reshape(-1, 3), np.asarray(m, dtype=dtype)[:3, :3]).reshape(v.shape)


def fan_corners(counts) -> np.ndarray:
    """(t, 3) corner (face-vertex) indices of the fan triangulation of polygons of ``counts``
    corners: face f with corners s..s+c-1 gives (s, s+k, s+k+1), k = 1..c-2."""
    counts = np.asarray(counts, dtype=np.int64)
    if len(counts) and counts.min() == 3 and counts.max() == 3:  # all triangles: the corners in order
        return np.arange(3 * len(counts), dtype=np.int64).reshape(-1, 3)
    keep = counts >= 3
    starts = (np.cumsum(counts) - counts)[keep]
    n_tri = counts[keep] - 2
    if not len(n_tri):
        return np.zeros((0, 3), dtype=np.int64)
    first = np.repeat(starts, n_tri)
    k = np.arange(int(n_tri.sum())) - np.repeat(np.cumsum(n_tri) - n_tri, n_tri) + 1
    return np.stack([first, first + k, first + k + 1], axis=1)


def split_vertices(corner_points, corner_uv_keys=None):
    """glTF vertices of a mesh whose corners carry per-corner UVs.

    corner_points : (m,) the USD point of each corner. corner_uv_keys : (m,) an integer key
    of each corner's UV value (None: UVs per point, nothing to split). Returns
    ``(vertex_of_corner (m,), point_of_vertex (v,))``; with no split, vertices are points.
    """
    if corner_uv_keys is None:
        return np.asarray(corner_points), None
    corner_points = np.asarray(corner_points, dtype=np.int64)
    pairs = np.stack([corner_points, np.asarray(corner_uv_keys, dtype=np.int64)], axis=1)
    unique, vertex_of_corner = np.unique(pairs, axis=0, return_inverse=True)
    return vertex_of_corner.reshape(-1), unique[:, 0]


def uv_keys(values) -> np.ndarray:
    """(m,) integer keys equal where the (m, 2) UV values are bit-for-bit equal."""
    v = np.ascontiguousarray(np.asarray(values, dtype=np.float32))
    _, keys = np.unique(v.view(np.uint64).reshape(-1), return_inverse=True)
    return keys.reshape(-1)


def vertex_normals(points, triangles) -> np.ndarray:
    """(n, 3) unit area-weighted normals (float32) of ``points`` over counter-clockwise
    ``triangles``; a point on no triangle (or only degenerate ones) gets +Y, so every normal
    is unit length. Column by column in float32: a million-point face takes a fraction of a
    second, where row gathers and ``np.cross`` in float64 took seconds."""
    p = np.asarray(points, dtype=np.float32)
    t = np.asarray(triangles)
    x, y, z = (np.ascontiguousarray(p[:, c]) for c in range(3))
    i0, i1, i2 = (np.ascontiguousarray(t[:, k]) for k in range(3))
    ux, uy, uz = x[i1] - x[i0], y[i1] - y[i0], z[i1] - z[i0]
    vx, vy, vz = x[i2] - x[i0], y[i2] - y[i0], z[i2] - z[i0]
    face = (uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx)
    n = np.empty((len(p), 3), dtype=np.float64)
    for c in range(3):
        n[:, c] = sum(np.bincount(i, weights=face[c], minlength=len(p)) for i in (i0, i1, i2))
    length = np.sqrt(np.einsum("ij,ij->i", n, n))
    ok = length > 1e-30
    n[ok] /= length[ok, None]
    n[~ok] = (0.0, 1.0, 0.0)
    return n.astype(np.float32)


def is_similarity(m3, tol: float = 1e-6) -> bool:
    """Whether the (3, 3) linear map is a rotation times a uniform scale (a rotation stays one)."""
    m3 = np.asarray(m3, dtype=np.float64)
    s = abs(np.linalg.det(m3)) ** (1.0 / 3.0)
    if s == 0 or not np.isfinite(s):
        return False
    r = m3 / s
    return bool(np.abs(r @ r.T - np.eye(3)).max() <= tol)
