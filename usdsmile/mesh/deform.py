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
to the direct solve, 0.6 % at 110k, but ~20 s at 1.75M).  Every other large mesh (scans,
sculpts, retopologised quads, renumbered copies) takes the same route through a proxy the
solver builds itself (:mod:`usdsmile.mesh.proxy`: quadric decimation to about
``PROXY_TARGET`` vertices, barycentric prolongation; :mod:`usdsmile.mesh.proxysolve`):
handle constraints exact on the fine mesh, static vertices exactly still, the same basis
for any numbering of the mesh, 0.63 % of the largest displacement off the direct solve
on the 110k face renumbered (0.17 % rms; see ``proxysolve``).  The direct solve orders its unknowns along a Morton curve
first, so its cost does not depend on the numbering either.  ``bench/deform_scale.py``
and ``bench/transfer.py`` print the measured times.

Default static region (``default_static_mask``): the outer boundary loop of the mesh (the
face outline on a mask, the neck on a head) and a band next to it, *except below the
lowest handle* (the jaw and chin follow an opening mouth: with the chin pinned, the
paper's smile -- K down 5.2 cm on MediaPipe's face, whose chin is 4.9 cm below K -- must
fold the chin over), plus anything geodesically far from every handle (back of the head,
ears, neck).

Bases are cached on disk (``cached_basis``) keyed by a hash of everything that defines them.
"""


from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from usdsmile.mesh import settings
from usdsmile.mesh.operators import _as_handles, _as_points, _as_static, _as_triangles
from usdsmile.mesh.settings import Handle
from usdsmile.mesh.solvers import (
    _check_handles_movable,
    _coarse_solve,
    _fine_solve,
    _loop_hierarchy,
    _serial_blas,
)
from usdsmile.mesh.static import _default_static, _static_via_ancestor

__all__ = ["Handle", "DeformationBasis", "build_basis", "deform"]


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
        return int(self.static.shape[0])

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
        return self._product(d)

    def take(self, rows) -> np.ndarray:
        """Rows ``rows`` of ``weights``, (len(rows), k) float64."""
        return np.asarray(self.weights[np.asarray(rows, dtype=np.int64)], dtype=np.float64)

    def _product(self, d: np.ndarray) -> np.ndarray:
        """``weights @ d`` for checked (k, 3) float64 ``d``."""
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


def exact_handle_rows(take, c_rows: tuple) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices (r,) sorted, rows (r, k) float32)``: each single-vertex handle's row set to
    its exact value ``e_j / w`` where the basis meets it (``take(vertex)``: its row now, to
    1e-6) and float32 represents it exactly, so that handle still moves exactly through float32
    storage.  ``c_rows``: the handles' ``(rows, cols, vals, k)`` arrays."""
    rows, cols, vals, k = c_rows
    single = np.bincount(rows, minlength=k) == 1
    found: dict[int, np.ndarray] = {}
    for j in np.nonzero(single)[0]:
        at = int(np.searchsorted(rows, j))
        row = np.zeros(k, dtype=np.float32)
        row[j] = np.float32(1.0 / vals[at])
        if np.float32(vals[at]) * row[j] == 1.0 and np.abs(np.asarray(take(cols[at])).reshape(k) - row).max() < 1e-6:
            found[int(cols[at])] = row
    order = sorted(found)
    return np.asarray(order, dtype=np.int64), np.asarray([found[v] for v in order], dtype=np.float32).reshape(-1, k)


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
    the direct solve, ``"proxy"`` the decimated-proxy solve of any mesh
    (:mod:`usdsmile.mesh.proxysolve`: the default above ``DIRECT_MAX_FREE`` free vertices
    for a mesh that is not a Loop result); None chooses.
    Returns a DeformationBasis with weights (n, k) float64 (the proxy path: a
    :class:`usdsmile.mesh.prolongated.ProlongatedBasis`, the same deformation kept as its
    factors).  Raises ValueError on bad shapes,
    dependent handles, or a non-finite result.
    """
    if method not in settings.METHODS:
        raise ValueError(f"unknown method {method!r}; choose from {settings.METHODS}")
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
                               > settings.DIRECT_MAX_FREE):
        hierarchy = _loop_hierarchy(tris, n, settings.REDUCED_TARGET)
        if reduced == "coarse" and hierarchy is None:
            raise ValueError("reduced='coarse' needs a mesh made by meshops.loop_subdivide "
                             f"from a mesh of at most {settings.REDUCED_TARGET} vertices")
    big = int((used if mask is None else used & ~mask).sum()) > settings.DIRECT_MAX_FREE
    if hierarchy is None and (reduced == "proxy" or (reduced is None and big)):
        from usdsmile.mesh.proxysolve import proxy_solve  # any other large mesh: a proxy

        from usdsmile.mesh.prolongated import ProlongatedBasis

        p_mat, coarse, free, static, solver = proxy_solve(pts, tris, c, used, mask, settings.PROXY_TARGET)
        if not np.all(np.isfinite(coarse)):
            raise ValueError("the deformation basis is not finite (degenerate mesh?)")
        return ProlongatedBasis.from_prolongation(p_mat, coarse, free, static, f"{settings.METHOD_VERSION}/{solver}")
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
    return DeformationBasis(weights, ~free, f"{settings.METHOD_VERSION}/{solver}")


def deform(points: np.ndarray, triangles: np.ndarray, handles: Sequence[Handle],
           handle_displacements: np.ndarray, static: np.ndarray | None = None,
           **kwargs) -> np.ndarray:
    """Displacement (n, 3) of every vertex for handle_displacements (k, 3).

    Convenience for ``build_basis(points, triangles, handles, static, **kwargs).apply(...)``.
    """
    return build_basis(points, triangles, handles, static, **kwargs).apply(handle_displacements)
