"""Checked inputs and the discrete operators of the deformation: cotangent Laplacian, lumped
mass, edge graph and the biharmonic system.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from usdsmile.core.lazy import LazyModule
from usdsmile.core.model import as_points
from usdsmile.mesh import settings
from usdsmile.mesh.settings import Handle
from usdsmile.mesh.topology import unique_edges

sparse = LazyModule("scipy.sparse")


def _as_points(points: np.ndarray) -> np.ndarray:
    pts = as_points(points)
    if not np.all(np.isfinite(pts)):
        raise ValueError("points hold NaN or inf")
    return np.ascontiguousarray(pts)


def _as_triangles(triangles: np.ndarray, n: int) -> np.ndarray:
    return np.ascontiguousarray(_checked_triangles(triangles, n), dtype=np.int64)


def _checked_triangles(triangles: np.ndarray, n: int) -> np.ndarray:
    """Validated triangles in their own integer dtype (a cache hit needs no int64 copy)."""
    tris = np.ascontiguousarray(triangles)
    if tris.ndim != 2 or tris.shape[1] != 3:
        raise ValueError(f"triangles must have shape (t, 3), got {tris.shape}")
    if len(tris) == 0:
        raise ValueError("triangles is empty: nothing to deform")
    if not np.issubdtype(tris.dtype, np.integer):
        raise ValueError(f"triangles must be integer vertex indices, got dtype {tris.dtype}")
    if tris.min() < 0 or tris.max() >= n:
        raise ValueError(f"triangles index vertices outside 0..{n - 1} (points has shape ({n}, 3))")
    return tris


def _as_handles(handles: Sequence[Handle], n: int) -> sparse.csr_matrix:
    """Handles -> constraint matrix C (k, n) csr."""
    rows, cols, vals, k = _handle_arrays(handles, n)
    return sparse.csr_matrix((vals, (rows, cols)), shape=(k, n))


def _handle_arrays(handles: Sequence[Handle], n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """Handles -> canonical COO (rows, cols, vals) sorted, duplicates summed, and k."""
    rows, cols, vals = [], [], []
    for j, handle in enumerate(handles):
        try:
            idx, wts = handle
        except (TypeError, ValueError):
            raise ValueError(f"handle {j} must be (vertex_indices, weights), got {handle!r}") from None
        idx = np.atleast_1d(np.asarray(idx))
        wts = np.atleast_1d(np.asarray(wts, dtype=np.float64))
        if idx.ndim != 1 or idx.shape != wts.shape or idx.size == 0:
            raise ValueError(
                f"handle {j}: vertex_indices {idx.shape} and weights {wts.shape} must be equal, non-empty 1-D")
        if not np.issubdtype(idx.dtype, np.integer):
            raise ValueError(f"handle {j}: vertex indices must be integers, got dtype {idx.dtype}")
        if idx.min() < 0 or idx.max() >= n:
            raise ValueError(f"handle {j}: vertex index outside 0..{n - 1}")
        if not np.all(np.isfinite(wts)) or not np.any(wts != 0):
            raise ValueError(f"handle {j}: weights must be finite and not all zero, got {wts}")
        rows.append(np.full(idx.size, j))
        cols.append(idx.astype(np.int64))
        vals.append(wts)
    k = len(rows)
    if k == 0:
        raise ValueError("no handles: at least one key point must be bound to the mesh")
    r, c, v = np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)
    order = np.lexsort((c, r))
    r, c, v = r[order], c[order], v[order]
    first = np.ones(len(r), bool)
    first[1:] = (r[1:] != r[:-1]) | (c[1:] != c[:-1])
    starts = np.nonzero(first)[0]
    return r[starts], c[starts], np.add.reduceat(v, starts), k


def _as_static(static: np.ndarray | None, n: int) -> np.ndarray | None:
    if static is None:
        return None
    mask = np.asarray(static)
    if mask.shape != (n,):
        raise ValueError(f"static must have shape ({n},), got {mask.shape}")
    return mask.astype(bool)


def cotangent_laplacian(points: np.ndarray, triangles: np.ndarray) -> tuple[sparse.csr_matrix, np.ndarray]:
    """Cotangent stiffness matrix and lumped mass.

    points : (n, 3); triangles : (t, 3).
    Returns ``(K (n, n) csr, symmetric positive semi-definite, K @ 1 = 0, mass (n,))``:
    ``K_ij = -(cot a_ij + cot b_ij) / 2`` and the mass is a third of the adjacent triangle
    areas.  Cotangents of degenerate triangles are clamped to +-``settings.COT_MAX``, never inf/NaN.
    """
    pts = _as_points(points)
    tris = _as_triangles(triangles, len(pts))
    n = len(pts)
    p0, p1, p2 = pts[tris[:, 0]], pts[tris[:, 1]], pts[tris[:, 2]]
    e0, e1, e2 = p2 - p1, p0 - p2, p1 - p0  # edge opposite corner c
    dbl_area = np.linalg.norm(np.cross(e1, e2), axis=1)
    scale = np.einsum("ij,ij->i", e0, e0) + np.einsum("ij,ij->i", e1, e1) + np.einsum("ij,ij->i", e2, e2)
    denom = np.maximum(dbl_area, 1e-300 + 1e-12 * scale)
    # cot of corner c = (u . v) / |u x v| with u, v the edges leaving the corner
    cot0 = -np.einsum("ij,ij->i", e1, e2) / denom
    cot1 = -np.einsum("ij,ij->i", e2, e0) / denom
    cot2 = -np.einsum("ij,ij->i", e0, e1) / denom
    cots = np.clip(np.stack([cot0, cot1, cot2], axis=1), -settings.COT_MAX, settings.COT_MAX)
    edges, tri_edge, _ = unique_edges(tris)  # tri_edge[f, c]: edge opposite corner c
    w = np.bincount(tri_edge.reshape(-1), weights=0.5 * cots.reshape(-1), minlength=len(edges))
    a, b = edges[:, 0], edges[:, 1]
    diagonal = np.bincount(a, weights=w, minlength=n) + np.bincount(b, weights=w, minlength=n)
    rows = np.concatenate([a, b, np.arange(n)])
    cols = np.concatenate([b, a, np.arange(n)])
    vals = np.concatenate([-w, -w, diagonal])
    stiffness = sparse.csr_matrix((vals, (rows, cols)), shape=(n, n))
    mass = np.bincount(tris.reshape(-1), weights=np.repeat(dbl_area / 6.0, 3), minlength=n)
    return stiffness, mass


def _edge_graph(points: np.ndarray, triangles: np.ndarray) -> sparse.csr_matrix:
    """Symmetric (n, n) csr of edge lengths (zero-length edges get a tiny positive length)."""
    n = len(points)
    edges, _, _ = unique_edges(triangles)
    length = np.linalg.norm(points[edges[:, 0]] - points[edges[:, 1]], axis=1)
    length = np.maximum(length, 1e-12 * float(length.max()) + 1e-300)
    rows = np.concatenate([edges[:, 0], edges[:, 1]])
    cols = np.concatenate([edges[:, 1], edges[:, 0]])
    return sparse.csr_matrix((np.concatenate([length, length]), (rows, cols)), shape=(n, n))


def _spatial_order(pts: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """``idx`` sorted along a Morton (Z-order) curve of the points' positions, ties by index.

    The factorisation's fill-reducing ordering (MMD) breaks ties by the order it is given:
    ordering the unknowns by position first makes its cost a property of the shape, not of
    how the mesh was numbered."""
    p = pts[idx]
    lo, span = p.min(axis=0), np.ptp(p, axis=0)
    cells = np.floor((p - lo) / np.where(span > 0, span, 1.0) * 1023.0).astype(np.int64)
    code = np.zeros(len(idx), dtype=np.int64)
    for bit in range(10):
        for axis in range(3):
            code |= ((cells[:, axis] >> bit) & 1) << (3 * bit + axis)
    return idx[np.lexsort((idx, code))]


def _biharmonic_system(pts: np.ndarray, tris: np.ndarray, free: np.ndarray
                       ) -> tuple[sparse.csc_matrix, np.ndarray]:
    """``Q + alpha R`` on the free vertices (csc) and their indices: the direct solve's matrix."""
    n = len(pts)
    stiffness, mass = cotangent_laplacian(pts, tris)
    used = np.zeros(n, dtype=bool)
    used[tris.reshape(-1)] = True
    mass_floor = 1e-12 * float(mass[used].mean())
    inv_mass = 1.0 / np.maximum(mass, mass_floor)
    half = sparse.diags(np.sqrt(inv_mass)) @ stiffness  # Q = half^T half
    idx = _spatial_order(pts, np.nonzero(free)[0])
    g = half.tocsc()[:, idx]
    q = (g.T @ g).tocsc()
    reg = mass[idx]
    alpha = settings.REGULARISER * float(q.diagonal().mean()) / max(float(reg.mean()), 1e-300)
    return (q + sparse.diags(alpha * reg)).tocsc(), idx
