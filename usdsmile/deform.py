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
``meshops.loop_parent``, triangle by triangle), the same energy with the same exact
constraints is minimised in the space of Loop subdivision functions of its finest ancestor
with at most ``REDUCED_TARGET`` vertices (subdivision finite elements, Cirak et al. 2000):
``w = D S_L ... S_1 a``, with ``S_l`` the subdivision matrices and D zeroing static rows.
The coarse matrix ``S^T Q S`` is formed level by level.  Handle constraints hold exactly,
static vertices stay exactly still; on the 110k face the weights differ from the direct
solve by at most 0.6 % of the largest displacement.  Other large meshes take the direct
solve (correct, slow).  ``bench/deform_scale.py`` prints the measured times.

Default static region (``default_static_mask``): the outer boundary loop of the mesh (the
face outline on a mask, the neck on a head) and a band next to it, *except below the
lowest handle* (the jaw and chin follow an opening mouth: with the chin pinned, the
paper's smile -- K down 5.2 cm on MediaPipe's face, whose chin is 4.9 cm below K -- must
fold the chin over), plus anything geodesically far from every handle (back of the head,
ears, neck).

Bases are cached on disk (``cached_basis``) keyed by a hash of everything that defines them.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import warnings
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
from ._lazy import LazyModule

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
    "METHOD_VERSION",
]

Handle = tuple[Sequence[int], Sequence[float]]

#: bump when anything changes the numbers a basis holds (part of the cache key)
METHOD_VERSION = "usdsmile.deform/biharmonic/1"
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
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must have shape (n, 3), got {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError("points hold NaN or inf")
    return np.ascontiguousarray(pts)


def _as_triangles(triangles: np.ndarray, n: int) -> np.ndarray:
    tris = np.asarray(triangles)
    if tris.ndim != 2 or tris.shape[1] != 3:
        raise ValueError(f"triangles must have shape (t, 3), got {tris.shape}")
    if len(tris) == 0:
        raise ValueError("triangles is empty: nothing to deform")
    if not np.issubdtype(tris.dtype, np.integer):
        raise ValueError(f"triangles must be integer vertex indices, got dtype {tris.dtype}")
    tris = np.ascontiguousarray(tris, dtype=np.int64)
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

    weights : (n, k) float64, read-only; vertex displacement = weights @ handle displacement.
    static : (n,) bool, read-only; the vertices held still (rows of zeros in ``weights``).
    method : how it was built (``METHOD_VERSION`` plus the solver used).
    key : content hash of the inputs (the cache key).
    """

    weights: np.ndarray
    static: np.ndarray
    method: str
    key: str = field(default="")

    def __post_init__(self) -> None:
        w = np.asarray(self.weights, dtype=np.float64)
        s = np.asarray(self.static, dtype=bool)
        if w.ndim != 2 or s.shape != (w.shape[0],):
            raise ValueError(f"weights {w.shape} must be (n, k) and static {s.shape} (n,)")
        if not np.all(np.isfinite(w)):
            raise ValueError("deformation weights hold NaN or inf")
        w.flags.writeable = False
        s.flags.writeable = False
        object.__setattr__(self, "weights", w)
        object.__setattr__(self, "static", s)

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
        return self.weights @ d


def _solve_constrained(q: sparse.spmatrix, c: sparse.spmatrix) -> np.ndarray:
    """min a^T q a subject to c a = I_k, for each of the k columns; returns (m, k)."""
    # q is symmetric positive definite: no pivoting (DiagPivotThresh=0 is 5x faster and
    # fills less than threshold pivoting, measured on a 110k-vertex face)
    lu = splinalg.splu(sparse.csc_matrix(q), permc_spec="MMD_AT_PLUS_A",
                       options={"SymmetricMode": True, "DiagPivotThresh": 0.0})
    ct = c.T.toarray()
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


def _subdivision_levels(triangles: np.ndarray, n: int, target: int) -> list[sparse.csr_matrix] | None:
    """Loop subdivision matrices from the mesh down to <= target vertices, finest first.

    Returns ``[S_L (n, n_L-1), ..., S_1 (n_1, n_0)]`` with n_0 <= target, or None when the
    mesh is not (combinatorially) a ``meshops.loop_subdivide`` result that deep.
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
    return mats or None


def build_basis(points: np.ndarray, triangles: np.ndarray, handles: Sequence[Handle],
                static: np.ndarray | None = None, *, method: str = "biharmonic",
                reduced: bool | None = None) -> DeformationBasis:
    """Precompute the deformation of a face.

    points : (n, 3) float64 in the face frame; triangles : (t, 3) int;
    handles : k pairs ``(vertex_indices, weights)``; static : (n,) bool or None for
    ``default_static_mask``.  ``reduced`` forces (True) or forbids (False) the
    Galerkin-reduced solve; None chooses it above ``DIRECT_MAX_FREE`` free vertices.
    Returns a DeformationBasis with weights (n, k).  Raises ValueError on bad shapes,
    dependent handles, or a non-finite result.
    """
    if method not in _METHODS:
        raise ValueError(f"unknown method {method!r}; choose from {_METHODS}")
    pts = _as_points(points)
    n = len(pts)
    tris = _as_triangles(triangles, n)
    c = _as_handles(handles, n)
    mask = _as_static(static, n)
    if mask is None:
        mask = default_static_mask(pts, tris, handles)
    used = np.zeros(n, dtype=bool)
    used[tris.reshape(-1)] = True
    free = used & ~mask
    for j in range(c.shape[0]):
        row = c.indices[c.indptr[j]:c.indptr[j + 1]]
        vals = c.data[c.indptr[j]:c.indptr[j + 1]]
        if not np.any(free[row] & (vals != 0)):
            raise ValueError(f"handle {j} is bound only to static or unused vertices: it cannot move")
    stiffness, mass = cotangent_laplacian(pts, tris)
    mass_floor = 1e-12 * float(mass[used].mean())
    inv_mass = 1.0 / np.maximum(mass, mass_floor)
    half = sparse.diags(np.sqrt(inv_mass)) @ stiffness  # Q = half^T half
    nfree = int(free.sum())
    levels = None
    if reduced or (reduced is None and nfree > DIRECT_MAX_FREE):
        levels = _subdivision_levels(tris, n, REDUCED_TARGET)
        if reduced and levels is None:
            raise ValueError("reduced=True needs a mesh made by meshops.loop_subdivide "
                             f"from a mesh of at most {REDUCED_TARGET} vertices")
    dfree = sparse.diags(free.astype(np.float64))
    if levels is not None:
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
        solver = f"subdivision:{len(live)}"
    else:
        idx = np.nonzero(free)[0]
        sel = sparse.csr_matrix((np.ones(nfree), (idx, np.arange(nfree))), shape=(n, nfree))
        g = (half @ sel).tocsr()
        q = (g.T @ g).tocsc()
        reg = sparse.diags(mass[idx]).tocsc()
        cq = (c @ sel).tocsr()
        solver = "direct"
    diag_q = q.diagonal()
    diag_r = reg.diagonal()
    alpha = REGULARISER * float(diag_q.mean()) / max(float(diag_r.mean()), 1e-300)
    a = _solve_constrained(q + alpha * reg, cq)
    if levels is not None:
        coarse = np.zeros((levels[-1].shape[1], a.shape[1]))
        coarse[live] = a
        for s_mat in reversed(levels):
            coarse = s_mat @ coarse
        weights = coarse * free[:, None]
    else:
        weights = np.zeros((n, c.shape[0]))
        weights[idx] = a
    if not np.all(np.isfinite(weights)):
        raise ValueError("the deformation basis is not finite (degenerate mesh?)")
    return DeformationBasis(weights, ~free, f"{METHOD_VERSION}/{solver}")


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


def _basis_key(pts: np.ndarray, tris: np.ndarray, coo: tuple, static: np.ndarray | None,
               method: str, reduced: bool | None) -> str:
    h = hashlib.blake2b(digest_size=20)
    h.update(f"{METHOD_VERSION}|{method}|{reduced}|{DIRECT_MAX_FREE}|{REDUCED_TARGET}|"
             f"{STATIC_BAND}|{STATIC_FAR}|{pts.shape}|{tris.shape}|{coo[3]}".encode())
    h.update(np.ascontiguousarray(pts, dtype="<f8").tobytes())
    h.update(np.ascontiguousarray(tris, dtype="<i8").tobytes())
    rows, cols, vals, _ = coo
    h.update(np.ascontiguousarray(rows, dtype="<i8").tobytes())
    h.update(np.ascontiguousarray(cols, dtype="<i8").tobytes())
    h.update(np.ascontiguousarray(vals, dtype="<f8").tobytes())
    h.update(b"default-static" if static is None else np.packbits(static).tobytes())
    return h.hexdigest()


def _crc(array: np.ndarray) -> int:
    return zlib.crc32(np.ascontiguousarray(array).view(np.uint8).reshape(-1)) & 0xFFFFFFFF


def _load(path: Path, key: str, n: int, k: int) -> DeformationBasis | None:
    try:
        with np.load(path, allow_pickle=False) as data:
            weights = data["weights"]
            static = data["static"]
            stored_key = str(data["key"])
            method = str(data["method"])
            crc = int(data["crc"])
    except Exception:  # noqa: BLE001 - any unreadable file is a cache miss
        return None
    if (stored_key != key or weights.shape != (n, k) or weights.dtype != np.float64
            or static.shape != (n,) or crc != (_crc(weights) ^ _crc(static))):
        return None
    try:
        return DeformationBasis(weights, static.astype(bool), method, key)
    except ValueError:
        return None


def _store(path: Path, basis: DeformationBasis) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as stream:
            np.savez(stream, weights=basis.weights, static=basis.static, key=np.str_(basis.key),
                     method=np.str_(basis.method),
                     crc=np.uint32(_crc(basis.weights) ^ _crc(basis.static)))
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def cached_basis(points: np.ndarray, triangles: np.ndarray, handles: Sequence[Handle],
                 static: np.ndarray | None = None, *, cache_dir: str | os.PathLike[str] | None = None,
                 method: str = "biharmonic", reduced: bool | None = None) -> DeformationBasis:
    """``build_basis`` through an on-disk cache (see ``cache_directory``).

    The key hashes points, triangles, handles, the static mask and the method version; a
    missing, unreadable or corrupt file is rebuilt and rewritten atomically.  An unwritable
    cache folder only warns.
    """
    if method not in _METHODS:
        raise ValueError(f"unknown method {method!r}; choose from {_METHODS}")
    pts = _as_points(points)
    n = len(pts)
    tris = _as_triangles(triangles, n)
    coo = _handle_arrays(handles, n)
    mask = _as_static(static, n)
    key = _basis_key(pts, tris, coo, mask, method, reduced)
    path = cache_directory(cache_dir) / f"basis-{key}.npz"
    hit = _load(path, key, n, coo[3]) if path.exists() else None
    if hit is not None:
        return hit
    built = build_basis(pts, tris, handles, mask, method=method, reduced=reduced)
    basis = DeformationBasis(built.weights, built.static, built.method, key)
    try:
        _store(path, basis)
    except OSError as exc:
        warnings.warn(f"could not write the deformation cache {path}: {exc}", RuntimeWarning,
                      stacklevel=2)
    return basis


def deform(points: np.ndarray, triangles: np.ndarray, handles: Sequence[Handle],
           handle_displacements: np.ndarray, static: np.ndarray | None = None,
           **kwargs) -> np.ndarray:
    """Displacement (n, 3) of every vertex for handle_displacements (k, 3).

    Convenience for ``build_basis(points, triangles, handles, static, **kwargs).apply(...)``.
    """
    return build_basis(points, triangles, handles, static, **kwargs).apply(handle_displacements)
