"""From key-point displacements to a displacement of every mesh vertex.

This is the one deformation library that transfer, bake and inspect share.  A face is a
triangle mesh in the face frame (O at the origin, +X subject's left, +Y up, +Z out of the
face) with ``k`` *handles*: each key point is bound to one vertex, to a triangle
(barycentric weights) or to any weighted sum of vertices, ``handle = (vertex_indices,
weights)``, and its bound position is ``sum(w_i * p_i)``.  The deformation is linear in the
handle displacements, so it is precomputed once per face as a basis ``W`` (n, k)::

    vertex_displacement (n, 3) = W @ handle_displacement (k, 3)

one matrix product per smile; the same ``W`` serves x, y and z.

Method: biharmonic interpolation (Jacobson et al. 2011, "Bounded biharmonic weights";
libigl's ``harmonic(..., k=2)``) with the cotangent Laplacian ``K`` and the lumped
(barycentric) mass ``M``.  Each column of ``W`` minimises the discrete Laplacian energy
``w^T K M^-1 K w`` subject to

* the handle constraints ``C w = e_j`` (C is k x n: one row of weights per handle), imposed
  exactly as linear constraints, so a weighted handle's weighted sum moves exactly;
* ``w = 0`` on the static vertices (Dirichlet) and on vertices in no triangle.

``W`` is ``X S^-1`` with ``X = Q_FF^-1 C_F^T`` and ``S = C_F X`` (k x k): one sparse
factorisation (SuperLU, ``scipy.sparse.linalg.splu``) and k solves.  A relative
``1e-10 * M`` regulariser keeps pieces without static vertices (teeth, eyeballs) solvable:
they follow their handles rigidly or stay still.

Why biharmonic: it is smooth (C1 away from the handles, no spikes at point handles, unlike
harmonic weights, whose point constraints vanish as the mesh is refined), linear precision,
and it lives on the surface: influence spreads along the mesh, so the opened mouth and eye
holes (see ``meshops.open_mediapipe_face``) stop the lower lip from dragging the upper one
and the lids from dragging each other.  RBF/TPS interpolation in 3D ignores that topology:
J and K are 0.55 cm apart in space, so moving K down 5 cm pulls J with it.  Brows are
handles as well, so lid motion cannot drag them.

Scale: a direct factorisation of the bi-Laplacian grows faster than n (measured on the
subdivided MediaPipe face: 27k vertices 0.8 s, 110k vertices 4.7 s and 0.7 GB peak; 1M would
be about a minute and several GB).  When a mesh has more than ``DIRECT_MAX_FREE`` free
vertices and is, combinatorially, a ``meshops.loop_subdivide`` result (checked exactly by
``meshops.loop_parent``, triangle by triangle), the default (``reduced="coarse"``) solves
the biharmonic problem on its finest ancestor with at most ``REDUCED_TARGET`` vertices and
prolongates the weights through the subdivision matrices (``w = S_L ... S_1 a``, Loop's
limit functions as finite elements, Cirak et al. 2000), imposing the handle constraints on
the *fine* mesh (``C S a = e``: they hold exactly) and the static set on the ancestor (a
fine vertex whose subdivision row touches only static ancestor vertices is exactly still).
On the 110k face this differs from the direct solve by at most 2.7 % of the largest
displacement (0.3 % rms); 1.75M vertices build in ~3 s.  ``reduced=True`` minimises the
fine mesh's own energy in that subspace instead (``S^T Q S`` formed level by level: closer
to the direct solve, 0.6 % at 110k, but ~20 s at 1.75M).  Other large meshes take the
direct solve (correct, slow).  ``bench/deform_scale.py`` prints the measured times.

Default static region (``default_static_mask``): the outer boundary loop of the mesh (the
face outline on a mask, the neck on a head) and a band next to it, *except below the
lowest handle* (the jaw and chin follow an opening mouth: with the chin pinned, the
paper's smile -- K down 5.2 cm on MediaPipe's face, whose chin is 4.9 cm below K -- must
fold the chin over), plus anything geodesically far from every handle (back of the head,
ears, neck).

Bases are cached on disk (``cached_basis``) keyed by a hash of everything that defines them.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import tempfile
import warnings
import struct
import zlib
import zipfile
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
from ._lazy import LazyModule
from .model import as_points

# scipy loads only when a basis is built: a cache hit needs numpy alone
sparse = LazyModule("scipy.sparse")
csgraph = LazyModule("scipy.sparse.csgraph")
splinalg = LazyModule("scipy.sparse.linalg")

from .meshops import boundary_loops, loop_parent, loop_subdivision_matrix, unique_edges

__all__ = [
    "Handle",
    "DeformationBasis",
    "build_basis",
    "cached_basis",
    "deform",
    "default_static_mask",
    "cotangent_laplacian",
    "cache_directory",
    "load_cached",
    "METHOD_VERSION",
]

Handle = tuple[Sequence[int], Sequence[float]]

#: bump when anything changes the numbers a basis holds (part of the cache key)
METHOD_VERSION = "usdsmile.deform/biharmonic/3"
#: free vertices up to which the bi-Laplacian is factorised directly
DIRECT_MAX_FREE = 60_000
#: the subdivision-Galerkin solve works on the finest ancestor with at most this many vertices
REDUCED_TARGET = 30_000
#: regulariser relative to the energy's scale (keeps the system definite)
REGULARISER = 1e-10
#: cotangents are clamped to this magnitude (degenerate triangles)
COT_MAX = 1e3
#: default static band: this fraction of the distance from the outline to the nearest handle
STATIC_BAND = 0.25
#: default "far" distance: this multiple of the handles' spread (max pairwise distance)
STATIC_FAR = 0.8

_METHODS = ("biharmonic",)


# --------------------------------------------------------------------------- inputs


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


# --------------------------------------------------------------------------- operators


def cotangent_laplacian(points: np.ndarray, triangles: np.ndarray) -> tuple[sparse.csr_matrix, np.ndarray]:
    """Cotangent stiffness matrix and lumped mass.

    points : (n, 3); triangles : (t, 3).
    Returns ``(K (n, n) csr, symmetric positive semi-definite, K @ 1 = 0, mass (n,))``:
    ``K_ij = -(cot a_ij + cot b_ij) / 2`` and the mass is a third of the adjacent triangle
    areas.  Cotangents of degenerate triangles are clamped to +-COT_MAX, never inf/NaN.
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
    cots = np.clip(np.stack([cot0, cot1, cot2], axis=1), -COT_MAX, COT_MAX)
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


# --------------------------------------------------------------------------- static mask


def default_static_mask(points: np.ndarray, triangles: np.ndarray,
                        handles: Sequence[Handle]) -> np.ndarray:
    """The vertices that do not move unless told otherwise, (n,) bool.

    points : (n, 3) in the face frame; triangles : (t, 3); handles as in ``build_basis``.
    Static are: vertices in no triangle; the outer boundary loop (longest perimeter) and a
    band next to it of ``STATIC_BAND`` x (outline-to-nearest-handle distance), where they are
    at or above the lowest handle (jaw and chin stay free to follow the mouth); and every
    vertex farther (along the mesh) than ``STATIC_FAR`` x the handles' spread from all
    handles.  Handle vertices are never static.
    """
    pts = _as_points(points)
    n = len(pts)
    tris = _as_triangles(triangles, n)
    _as_handles(handles, n)  # validate
    if n > DIRECT_MAX_FREE:
        hierarchy = _loop_hierarchy(tris, n, REDUCED_TARGET)
        used = np.zeros(n, dtype=bool)
        used[tris.reshape(-1)] = True
        if hierarchy is not None:
            return _static_via_ancestor(pts, handles, hierarchy, used, _as_handles(handles, n))[0]
        if int(used.sum()) > DIRECT_MAX_FREE:  # any other large mesh: through its proxy
            from .mesh.proxysolve import proxy_static

            return proxy_static(pts, tris, _as_handles(handles, n), used, REDUCED_TARGET)
    return _default_static(pts, tris, handles)


def _static_via_ancestor(pts: np.ndarray, handles: Sequence[Handle], hierarchy: tuple,
                         used: np.ndarray, c: sparse.csr_matrix) -> tuple[np.ndarray, np.ndarray]:
    """(fine static (n,), ancestor static (n0,)) of the default mask through the ancestor."""
    levels, tris_c, n0 = hierarchy
    c_coarse = c
    for s_mat in levels:
        c_coarse = (c_coarse @ s_mat).tocsr()
    static_c = _coarse_static(pts[:n0], tris_c, c_coarse, handles, n0)
    static = _lift_static(levels, static_c, used)
    # the fine outline above the lowest handle is static as on the mesh itself, also where it
    # crosses that height between two ancestor vertices (those few rows are zeroed)
    loops = boundary_loops(tris_c)
    if loops:
        perimeter = [np.linalg.norm(pts[lp] - pts[np.roll(lp, -1)], axis=1).sum() for lp in loops]
        on = np.zeros(n0)
        on[loops[int(np.argmax(perimeter))]] = 1.0
        for s_mat in reversed(levels):  # boundary rules: 1/2 1/2 and 1/8 3/4 1/8 sum to 1
            on = (s_mat @ on == 1.0).astype(np.float64)
        positions = np.asarray(c @ pts) / np.asarray(c.sum(axis=1)).reshape(-1, 1)
        static |= (on == 1.0) & (pts[:, 1] >= float(positions[:, 1].min()))
        static[np.unique(c.indices[c.data != 0])] = False
    return static, static_c


def _default_static(points: np.ndarray, triangles: np.ndarray, handles: Sequence[Handle]) -> np.ndarray:
    """``default_static_mask`` computed on this mesh itself."""
    pts = _as_points(points)
    n = len(pts)
    tris = _as_triangles(triangles, n)
    c = _as_handles(handles, n)
    handle_vertices = np.unique(c.indices[c.data != 0])
    used = np.zeros(n, dtype=bool)
    used[tris.reshape(-1)] = True
    static = ~used
    graph = _edge_graph(pts, tris)
    positions = np.asarray(c @ pts) / np.asarray(c.sum(axis=1)).reshape(-1, 1)
    spread = 0.0
    if len(positions) > 1:
        diff = positions[:, None, :] - positions[None, :, :]
        spread = float(np.sqrt((diff ** 2).sum(-1)).max())
    if spread > 0:
        far = STATIC_FAR * spread
        d_handle = csgraph.dijkstra(graph, indices=handle_vertices, min_only=True, limit=far)
        static |= used & ~np.isfinite(d_handle)
    # outline band
    loops = boundary_loops(tris)
    if loops:
        perimeter = [np.linalg.norm(pts[lp] - pts[np.roll(lp, -1)], axis=1).sum() for lp in loops]
        outer = loops[int(np.argmax(perimeter))]
        d_outline = csgraph.dijkstra(graph, indices=np.unique(outer), min_only=True)
        reach = d_outline[handle_vertices]
        reach = reach[np.isfinite(reach)]
        band = np.zeros(n, dtype=bool)
        band[outer] = True
        if reach.size:
            band |= d_outline < STATIC_BAND * float(reach.min())
        lowest = float(positions[:, 1].min())
        static |= band & (pts[:, 1] >= lowest)
    static[handle_vertices] = False
    return static


# --------------------------------------------------------------------------- basis


@dataclass(frozen=True, eq=False)
class DeformationBasis:
    """A precomputed linear deformation of one face.

    weights : (n, k) float64 (``build_basis``) or float32 (``cached_basis``: what the cache
        stores), read-only; vertex displacement = weights @ handle displacement.
    static : (n,) bool, read-only; the vertices held still (rows of zeros in ``weights``).
    method : how it was built (``METHOD_VERSION`` plus the solver used).
    key : content hash of the inputs (the cache key).
    """

    weights: np.ndarray
    static: np.ndarray
    method: str
    key: str = field(default="")

    def __post_init__(self) -> None:
        w = np.asarray(self.weights)
        w = np.ascontiguousarray(w, dtype=np.float32 if w.dtype == np.float32 else np.float64)
        s = np.asarray(self.static, dtype=bool)
        if w.ndim != 2 or s.shape != (w.shape[0],):
            raise ValueError(f"weights {w.shape} must be (n, k) and static {s.shape} (n,)")
        if not np.all(np.isfinite(w)):
            raise ValueError("deformation weights hold NaN or inf")
        self._freeze(w, s)

    def _freeze(self, w: np.ndarray, s: np.ndarray) -> None:
        w.flags.writeable = False
        s.flags.writeable = False
        object.__setattr__(self, "weights", w)
        object.__setattr__(self, "static", s)

    @classmethod
    def _trusted(cls, weights: np.ndarray, static: np.ndarray, method: str, key: str) -> "DeformationBasis":
        """Without the finiteness scan: for arrays checked before they were stored
        (a cache hit whose checksum matched)."""
        basis = cls.__new__(cls)
        object.__setattr__(basis, "method", method)
        object.__setattr__(basis, "key", key)
        basis._freeze(weights, static)
        return basis

    @property
    def n_vertices(self) -> int:
        return int(self.weights.shape[0])

    @property
    def n_handles(self) -> int:
        return int(self.weights.shape[1])

    def apply(self, handle_displacements: np.ndarray) -> np.ndarray:
        """handle_displacements (k, 3) -> vertex displacements (n, 3) float64."""
        d = np.asarray(handle_displacements, dtype=np.float64)
        if d.ndim != 2 or d.shape[0] != self.n_handles:
            raise ValueError(f"handle_displacements must have shape ({self.n_handles}, 3), got {d.shape}")
        if not np.all(np.isfinite(d)):
            raise ValueError("handle_displacements hold NaN or inf")
        if self.weights.dtype == np.float64:
            with _serial_blas():
                return self.weights @ d
        # float32 weights: one float32 product with d split into its float32 part and the
        # rest, so a handle row (exactly e_j in float32) reproduces d to float64 precision,
        # and no float64 copy of the weights is made
        hi = d.astype(np.float32)
        lo = (d - hi).astype(np.float32)
        with _serial_blas():  # memory-bound; threaded sgemm stalls on a loaded machine
            both = self.weights @ np.concatenate([hi, lo], axis=1)
        m = d.shape[1]
        return np.add(both[:, :m], both[:, m:], dtype=np.float64)


@contextmanager
def _serial_blas():
    """OpenBLAS single-threaded for the duration (SuperLU's supernode kernels are tiny: on the
    2-core bench machine under load, threaded OpenBLAS made the 27k-vertex factorisation and
    solve 2.5 s instead of 1.0 s).  A no-op where the library or /proc is not found."""
    libs = []
    try:
        with open("/proc/self/maps") as maps:
            paths = {line.split()[-1] for line in maps if "openblas" in line.lower() and "/" in line}
        for path in sorted(paths):
            lib = ctypes.CDLL(path)
            for name in ("scipy_openblas{}", "scipy_openblas{}64_", "openblas{}"):
                get = getattr(lib, name.format("_get_num_threads"), None)
                put = getattr(lib, name.format("_set_num_threads"), None)
                if get is not None and put is not None:
                    get.restype = ctypes.c_int
                    put.argtypes = [ctypes.c_int]
                    libs.append((put, int(get())))
                    break
    except (OSError, ValueError, IndexError):
        pass
    for put, _ in libs:
        put(1)
    try:
        yield
    finally:
        for put, count in libs:
            put(count)


def _solve_constrained(q: sparse.spmatrix, c: sparse.spmatrix) -> np.ndarray:
    """min a^T q a subject to c a = I_k, for each of the k columns; returns (m, k)."""
    # q is symmetric positive definite: no pivoting (DiagPivotThresh=0 is 5x faster and
    # fills less than threshold pivoting, measured on a 110k-vertex face)
    ct = c.T.toarray()
    with _serial_blas():
        lu = splinalg.splu(sparse.csc_matrix(q), permc_spec="MMD_AT_PLUS_A",
                           options={"SymmetricMode": True, "DiagPivotThresh": 0.0})
        x = lu.solve(ct)
    s = c @ x
    s = 0.5 * (s + s.T)
    cond = np.linalg.cond(s)
    if not np.isfinite(cond) or cond > 1e12:
        raise ValueError(
            "handle constraints are dependent (two handles bound to the same vertices, "
            "or a handle whose vertices are all static)")
    a = np.linalg.solve(s, x.T).T  # x s^-1 (s symmetric)
    # one step of iterative refinement of the constraints
    r = np.eye(c.shape[0]) - c @ a
    a += x @ np.linalg.solve(s, r)
    return a


def _loop_hierarchy(triangles: np.ndarray, n: int, target: int
                    ) -> tuple[list[sparse.csr_matrix], np.ndarray, int] | None:
    """Loop subdivision matrices from the mesh down to its finest ancestor of <= target vertices.

    Returns ``([S_L (n, n_L-1), ..., S_1 (n_1, n_0)], ancestor triangles, n_0)``, finest first,
    or None when the mesh is not (combinatorially) a ``meshops.loop_subdivide`` result that
    deep (or is already small).
    """
    mats: list[sparse.csr_matrix] = []
    tris, count = triangles, n
    while count > target:
        parent = loop_parent(tris, count)
        if parent is None:
            return None
        tris, coarse = parent
        mats.append(loop_subdivision_matrix(tris, coarse))
        count = coarse
    if not mats:
        return None
    return mats, tris, count


def _subdivision_levels(triangles: np.ndarray, n: int, target: int) -> list[sparse.csr_matrix] | None:
    """``[S_L, ..., S_1]`` of ``_loop_hierarchy`` (finest first), or None."""
    hierarchy = _loop_hierarchy(triangles, n, target)
    return None if hierarchy is None else hierarchy[0]


def _prolongate(levels: list[sparse.csr_matrix], coarse: np.ndarray) -> np.ndarray:
    """``S_L ... S_1 @ coarse`` (levels finest first)."""
    out = coarse
    for s_mat in reversed(levels):
        out = s_mat @ out
    return out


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
    alpha = REGULARISER * float(q.diagonal().mean()) / max(float(reg.mean()), 1e-300)
    return (q + sparse.diags(alpha * reg)).tocsc(), idx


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


def _coarse_static(pts_c: np.ndarray, tris_c: np.ndarray, c_coarse: sparse.csr_matrix,
                   handles: Sequence[Handle], n0: int) -> np.ndarray:
    """The default static mask computed on the ancestor (n0,) bool."""
    if all(np.max(np.atleast_1d(np.asarray(idx))) < n0 for idx, _ in handles):
        coarse_handles = handles  # the key points are ancestor vertices (the usual case)
    else:  # a handle on a finer vertex: bind it to the ancestor through its subdivision row
        c_coarse = c_coarse.tocsr()
        coarse_handles = [(c_coarse.indices[c_coarse.indptr[j]:c_coarse.indptr[j + 1]],
                           c_coarse.data[c_coarse.indptr[j]:c_coarse.indptr[j + 1]])
                          for j in range(c_coarse.shape[0])]
    return _default_static(pts_c, tris_c, coarse_handles)


def _lift_static(levels: list[sparse.csr_matrix], static_c: np.ndarray, used: np.ndarray) -> np.ndarray:
    """Fine static mask: unused vertices and those whose subdivision rows touch only
    static ancestor vertices (all Loop weights are positive, so a zero is exact)."""
    touch = _prolongate(levels, (~static_c).astype(np.float64))
    return ~used | (touch == 0.0)


def build_basis(points: np.ndarray, triangles: np.ndarray, handles: Sequence[Handle],
                static: np.ndarray | None = None, *, method: str = "biharmonic",
                reduced: bool | str | None = None) -> DeformationBasis:
    """Precompute the deformation of a face.

    points : (n, 3) float64 in the face frame; triangles : (t, 3) int;
    handles : k pairs ``(vertex_indices, weights)``; static : (n,) bool or None for
    ``default_static_mask``.  ``reduced`` picks the solver for a ``loop_subdivide`` mesh:
    ``"coarse"`` solves on its ancestor of at most ``REDUCED_TARGET`` vertices and
    prolongates (the default above ``DIRECT_MAX_FREE`` free vertices), True the
    subdivision-Galerkin solve with the fine mesh's energy (slow at 1M vertices), False
    the direct solve; None chooses.
    Returns a DeformationBasis with weights (n, k) float64.  Raises ValueError on bad shapes,
    dependent handles, or a non-finite result.
    """
    if method not in _METHODS:
        raise ValueError(f"unknown method {method!r}; choose from {_METHODS}")
    if reduced not in (None, True, False, "coarse", "galerkin", "proxy"):
        raise ValueError(f"reduced must be None, True, False, 'coarse' or 'proxy', got {reduced!r}")
    if reduced == "galerkin":
        reduced = True
    pts = _as_points(points)
    n = len(pts)
    tris = _as_triangles(triangles, n)
    c = _as_handles(handles, n)
    mask = _as_static(static, n)
    used = np.zeros(n, dtype=bool)
    used[tris.reshape(-1)] = True
    hierarchy = None
    if reduced == "coarse" or (reduced is None and int((used if mask is None else used & ~mask).sum())
                               > DIRECT_MAX_FREE):
        hierarchy = _loop_hierarchy(tris, n, REDUCED_TARGET)
        if reduced == "coarse" and hierarchy is None:
            raise ValueError("reduced='coarse' needs a mesh made by meshops.loop_subdivide "
                             f"from a mesh of at most {REDUCED_TARGET} vertices")
    big = int((used if mask is None else used & ~mask).sum()) > DIRECT_MAX_FREE
    if hierarchy is None and (reduced == "proxy" or (reduced is None and big)):
        from .mesh.proxysolve import proxy_solve  # any other large mesh: a decimated proxy

        weights, static, solver = proxy_solve(pts, tris, c, used, mask, REDUCED_TARGET)
        if not np.all(np.isfinite(weights)):
            raise ValueError("the deformation basis is not finite (degenerate mesh?)")
        return DeformationBasis(weights, static, f"{METHOD_VERSION}/{solver}")
    static_c = None
    if mask is None:
        if hierarchy is not None:
            mask, static_c = _static_via_ancestor(pts, handles, hierarchy, used, c)
        else:
            mask = _default_static(pts, tris, handles)
    free = used & ~mask
    _check_handles_movable(c, free)
    if hierarchy is not None:
        weights, solver = _coarse_solve(pts, c, free, hierarchy, static_c)
    else:
        weights, solver = _fine_solve(pts, tris, c, free, used, reduced)
    if not np.all(np.isfinite(weights)):
        raise ValueError("the deformation basis is not finite (degenerate mesh?)")
    return DeformationBasis(weights, ~free, f"{METHOD_VERSION}/{solver}")


def _check_handles_movable(c: sparse.csr_matrix, free: np.ndarray) -> None:
    for j in range(c.shape[0]):
        row = c.indices[c.indptr[j]:c.indptr[j + 1]]
        vals = c.data[c.indptr[j]:c.indptr[j + 1]]
        if not np.any(free[row] & (vals != 0)):
            raise ValueError(f"handle {j} is bound only to static or unused vertices: it cannot move")


def _coarse_solve(pts: np.ndarray, c: sparse.csr_matrix, free: np.ndarray, hierarchy: tuple,
                  static_c: np.ndarray | None) -> tuple[np.ndarray, str]:
    """Biharmonic weights on the ancestor, prolongated: ``w = D S_L ... S_1 a``.

    The ancestor's geometry is the mesh's own first n0 vertices (they are the ancestor's
    vertices, moved by subdivision or by later edits: they sample the fine surface).  The
    handle constraints are the fine ones, ``C D S_L ... S_1 a = I``, so they hold exactly on
    the fine mesh; ancestor vertices static on the fine mesh (or, for the default mask, the
    ancestor's own default mask) are Dirichlet zeros, and D zeroes the fine static rows.
    """
    levels, tris_c, n0 = hierarchy
    if static_c is None:
        static_c = ~free[:n0]
    used_c = np.zeros(n0, dtype=bool)
    used_c[tris_c.reshape(-1)] = True
    free_c = used_c & ~static_c
    c_coarse = (c @ sparse.diags(free.astype(np.float64))).tocsr()
    for s_mat in levels:
        c_coarse = (c_coarse @ s_mat).tocsr()
    _check_handles_movable(c_coarse, free_c)
    q, idx = _biharmonic_system(pts[:n0], tris_c, free_c)
    a = _solve_constrained(q, c_coarse[:, idx])
    coarse = np.zeros((n0, a.shape[1]))
    coarse[idx] = a
    weights = _prolongate(levels, coarse)
    weights[~free] = 0.0
    return weights, f"coarse:{len(idx)}"


def _fine_solve(pts: np.ndarray, tris: np.ndarray, c: sparse.csr_matrix, free: np.ndarray,
                used: np.ndarray, reduced: bool | None) -> tuple[np.ndarray, str]:
    """The direct solve, or (``reduced``) the subdivision-Galerkin one, on the mesh itself."""
    n = len(pts)
    nfree = int(free.sum())
    levels = None
    if reduced or (reduced is None and nfree > DIRECT_MAX_FREE):
        levels = _subdivision_levels(tris, n, REDUCED_TARGET)
        if reduced and levels is None:
            raise ValueError("reduced=True needs a mesh made by meshops.loop_subdivide "
                             f"from a mesh of at most {REDUCED_TARGET} vertices")
    if levels is None:
        q, idx = _biharmonic_system(pts, tris, free)
        a = _solve_constrained(q, c[:, idx])
        weights = np.zeros((n, c.shape[0]))
        weights[idx] = a
        return weights, "direct"
    stiffness, mass = cotangent_laplacian(pts, tris)
    mass_floor = 1e-12 * float(mass[used].mean())
    inv_mass = 1.0 / np.maximum(mass, mass_floor)
    half = sparse.diags(np.sqrt(inv_mass)) @ stiffness  # Q = half^T half
    dfree = sparse.diags(free.astype(np.float64))
    # Galerkin in the space of subdivision functions: w = D S_L ... S_1 a
    g = (half @ dfree).tocsr()
    q = (g.T @ g).tocsr()
    reg = sparse.diags(mass * free).tocsr()
    cq = (c @ dfree).tocsr()
    for s_mat in levels:
        st = s_mat.T.tocsr()
        q = (st @ q @ s_mat).tocsr()
        reg = (st @ reg @ s_mat).tocsr()
        cq = (cq @ s_mat).tocsr()
    live = np.nonzero(reg.diagonal() > 0)[0]
    q = q[live][:, live]
    reg = reg[live][:, live]
    cq = cq[:, live]
    alpha = REGULARISER * float(q.diagonal().mean()) / max(float(reg.diagonal().mean()), 1e-300)
    a = _solve_constrained(q + alpha * reg, cq)
    coarse = np.zeros((levels[-1].shape[1], a.shape[1]))
    coarse[live] = a
    weights = _prolongate(levels, coarse) * free[:, None]
    return weights, f"subdivision:{len(live)}"


# --------------------------------------------------------------------------- cache


def cache_directory(cache_dir: str | os.PathLike[str] | None = None) -> Path:
    """The basis cache folder: ``cache_dir``, else $USDSMILE_CACHE_DIR, else
    $XDG_CACHE_HOME/usdsmile, else ~/.cache/usdsmile."""
    if cache_dir is not None:
        return Path(cache_dir)
    env = os.environ.get("USDSMILE_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "usdsmile"


def _digests(buffers: list) -> list[bytes]:
    """SHA-256 digests of large buffers in two threads (hashlib releases the GIL; SHA-256 has
    CPU instructions on x86 and ARM: 2x blake2b's speed on the bench machine)."""
    def one(buf) -> bytes:
        return hashlib.sha256(buf).digest()
    if sum(memoryview(b).nbytes for b in buffers) < (8 << 20):
        return [one(b) for b in buffers]
    with ThreadPoolExecutor(2) as pool:
        return list(pool.map(one, buffers))


def _halves(array: np.ndarray) -> list[memoryview]:
    """The bytes of a C-contiguous array in two halves (for two threads)."""
    raw = memoryview(np.ascontiguousarray(array)).cast("B")
    half = raw.nbytes // 2
    return [raw[:half], raw[half:]]


def _basis_key(pts: np.ndarray, tris: np.ndarray, coo: tuple, static: np.ndarray | None,
               method: str, reduced: bool | str | None) -> str:
    # points as float32 (what USD stores; a basis is smooth in them, and float32 halves the
    # bytes to hash) and triangles as int32: ~60 MB instead of ~130 MB at 1.75M vertices
    h = hashlib.blake2b(digest_size=20)
    h.update(f"{METHOD_VERSION}|{method}|{reduced}|{DIRECT_MAX_FREE}|{REDUCED_TARGET}|"
             f"{STATIC_BAND}|{STATIC_FAR}|{pts.shape}|{tris.shape}|{coo[3]}".encode())
    p32 = np.ascontiguousarray(pts, dtype="<f4")
    t32 = np.ascontiguousarray(tris, dtype="<i4" if len(pts) < 2 ** 31 else "<i8")
    for d in _digests([*_halves(p32), *_halves(t32)]):
        h.update(d)
    rows, cols, vals, _ = coo
    h.update(np.ascontiguousarray(rows, dtype="<i8").tobytes())
    h.update(np.ascontiguousarray(cols, dtype="<i8").tobytes())
    h.update(np.ascontiguousarray(vals, dtype="<f8").tobytes())
    h.update(b"default-static" if static is None else np.packbits(static).tobytes())
    return h.hexdigest()


def _checksum(weights: np.ndarray, static: np.ndarray) -> np.ndarray:
    """Two CRC32s of the weights' halves (two threads) and one of the static mask, (3,) uint32."""
    parts = [*_halves(weights), memoryview(np.ascontiguousarray(static, dtype=np.uint8)).cast("B")]
    if weights.nbytes < (8 << 20):
        crcs = [zlib.crc32(p) for p in parts]
    else:
        with ThreadPoolExecutor(2) as pool:
            crcs = list(pool.map(zlib.crc32, parts))
    return np.array(crcs, dtype=np.uint32)


def _read_stored_npy(stream, info: zipfile.ZipInfo) -> np.ndarray | None:
    """A stored (uncompressed) ``.npy`` member of an ``.npz``, read straight into an array
    (zipfile would CRC it serially as it reads; ``_checksum`` covers it instead)."""
    if info.compress_type != zipfile.ZIP_STORED:
        return None
    stream.seek(info.header_offset)
    local = stream.read(30)
    if len(local) != 30 or local[:4] != b"PK\x03\x04":
        return None
    name_len, extra_len = struct.unpack("<HH", local[26:30])
    stream.seek(info.header_offset + 30 + name_len + extra_len)
    version = np.lib.format.read_magic(stream)
    if version == (1, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_1_0(stream)
    elif version == (2, 0):
        shape, fortran, dtype = np.lib.format.read_array_header_2_0(stream)
    else:
        return None
    if fortran or dtype.hasobject:
        return None
    array = np.empty(shape, dtype=dtype)
    view = memoryview(array).cast("B")
    if stream.readinto(view) != view.nbytes:
        return None
    return array


def _load(path: Path, key: str, n: int, k: int) -> DeformationBasis | None:
    try:
        with open(path, "rb") as stream, np.load(stream, allow_pickle=False) as data:
            stored_key = str(data["key"])
            if stored_key != key:
                return None
            static = data["static"]
            method = str(data["method"])
            crc = np.asarray(data["crc"])
            weights = _read_stored_npy(stream, data.zip.getinfo("weights.npy"))
    except Exception:  # noqa: BLE001 - any unreadable file is a cache miss
        return None
    if (weights is None or weights.shape != (n, k) or weights.dtype != np.float32
            or static.shape != (n,) or static.dtype != bool or crc.shape != (3,)
            or not np.array_equal(crc, _checksum(weights, static))):
        return None
    # the weights were checked finite before they were stored, and the checksum matched
    return DeformationBasis._trusted(weights, static, method, key)


def _store(path: Path, basis: DeformationBasis) -> None:
    # no fsync: this is a cache; a file torn by a crash fails its checksum and is rebuilt
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as stream:
            np.savez(stream, weights=basis.weights, static=basis.static, key=np.str_(basis.key),
                     method=np.str_(basis.method), crc=_checksum(basis.weights, basis.static))
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _as_stored(basis: DeformationBasis, key: str, c_rows: tuple) -> DeformationBasis:
    """The basis as the cache keeps it: float32 weights (4 bytes a weight: 140 MB instead of
    280 MB at 1.75M vertices and 20 handles), with each single-vertex handle's row set to its
    exact value e_j / w (the solve meets it to ~1e-15), so that handle still moves exactly."""
    w = np.array(basis.weights, dtype=np.float32)
    rows, cols, vals, k = c_rows
    single = np.bincount(rows, minlength=k) == 1
    for j in np.nonzero(single)[0]:
        at = int(np.searchsorted(rows, j))
        row = np.zeros(k, dtype=np.float32)
        row[j] = np.float32(1.0 / vals[at])
        if np.float32(vals[at]) * row[j] == 1.0 and np.abs(w[cols[at]] - row).max() < 1e-6:
            w[cols[at]] = row
    return DeformationBasis(w, basis.static, basis.method, key)


def cached_basis(points: np.ndarray, triangles: np.ndarray, handles: Sequence[Handle],
                 static: np.ndarray | None = None, *, cache_dir: str | os.PathLike[str] | None = None,
                 method: str = "biharmonic", reduced: bool | None = None) -> DeformationBasis:
    """``build_basis`` through an on-disk cache (see ``cache_directory``).

    The key hashes points (as float32), triangles, handles, the static mask and the method
    version; a missing, unreadable or corrupt file (CRC32 of the weights) is rebuilt and
    rewritten atomically.  An unwritable cache folder only warns.  The weights are float32
    (a built basis is rounded the same way, so a cold and a warm run agree exactly).
    """
    if method not in _METHODS:
        raise ValueError(f"unknown method {method!r}; choose from {_METHODS}")
    pts = _as_points(points)
    n = len(pts)
    tris = _checked_triangles(triangles, n)
    coo = _handle_arrays(handles, n)
    mask = _as_static(static, n)
    key = _basis_key(pts, tris, coo, mask, method, reduced)
    path = cache_directory(cache_dir) / f"basis-{key}.npz"
    hit = _load(path, key, n, coo[3]) if path.exists() else None
    if hit is not None:
        return hit
    built = build_basis(pts, tris, handles, mask, method=method, reduced=reduced)
    basis = _as_stored(built, key, coo)
    try:
        _store(path, basis)
    except OSError as exc:
        warnings.warn(f"could not write the deformation cache {path}: {exc}", RuntimeWarning,
                      stacklevel=2)
    return basis


def load_cached(key: str, n: int, k: int, *, cache_dir: str | os.PathLike[str] | None = None
                ) -> DeformationBasis | None:
    """The cached basis stored under ``key`` (``DeformationBasis.key``) for n points and k
    handles, or None when it is missing, corrupt or of another shape."""
    if not key or not all(c in "0123456789abcdef" for c in key):
        return None
    path = cache_directory(cache_dir) / f"basis-{key}.npz"
    return _load(path, key, n, k) if path.exists() else None


def deform(points: np.ndarray, triangles: np.ndarray, handles: Sequence[Handle],
           handle_displacements: np.ndarray, static: np.ndarray | None = None,
           **kwargs) -> np.ndarray:
    """Displacement (n, 3) of every vertex for handle_displacements (k, 3).

    Convenience for ``build_basis(points, triangles, handles, static, **kwargs).apply(...)``.
    """
    return build_basis(points, triangles, handles, static, **kwargs).apply(handle_displacements)
