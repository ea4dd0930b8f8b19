"""The deformation basis of any large mesh through a decimated proxy (see ``proxy``).

``proxy_solve`` is ``usdsmile.deform``'s solver for meshes above ``DIRECT_MAX_FREE`` free
vertices that are not ``meshops.loop_subdivide`` results.  The biharmonic problem is solved
on the proxy (``w = D P a``, D zeroing the fine static rows) with the handle constraints of
the *fine* mesh, ``C D P a = I``, so every key point still moves exactly; the static set
comes from the proxy (the default mask computed there and lifted: a fine vertex whose row of
P touches only static proxy vertices is still, and so is the fine outline above the lowest
handle) or, when given, is the fine mask itself (a proxy vertex is static when the mesh vertex
it survived as is).

Measured on MediaPipe's face Loop-subdivided to 109,758 points and renumbered at random,
largest difference from the direct solve (same static set) in % of the largest
displacement, with the hero's ``knowing`` through ``bench/transfer.py`` (the anatomy's static
set: the jaw line and the chin held): 1.2 % max (0.19 % rms) with a 30k proxy, 0.63 %
(0.17 %) with ``PROXY_TARGET`` = 40k, 0.62 % with 50k; the largest on the cheek, 4 cm from
the nearest key point (a smooth error: a bigger proxy, not fine-level smoothing, reduces it).
Before the anatomy (free chin outline): 1.8 %, 0.24 % rms at 30k; 0.89 % with
``bench/deform_scale.py``'s smile; the ICT skin at 225k: 3.0 %, 0.74 %.
Tried and dropped on the way: Jacobi-preconditioned projected-CG steps on the fine energy
from the prolonged weights (the error was smooth, not interpolation noise), a two-level
preconditioner with the proxy's factorisation (diverged), pyamg smoothed aggregation on the
fine bi-Laplacian (3 s a step at 110k: slower than the direct solve), Delaunay edge flips of
the proxy (better cotangent weights, but 2x the error: flipped edges leave the surface).
What mattered: mapping the survivors the decimation moved barycentrically rather than onto
"their" proxy vertex (they slide by up to several edges), the static set of the proxy taken
from the fine one, and a scrambled canonical vertex order for the decimation.
"""

from __future__ import annotations

import numpy as np

from usdsmile.core.lazy import LazyModule
from usdsmile.mesh.operators import _biharmonic_system
from usdsmile.mesh.proxy import build_proxy
from usdsmile.mesh.solvers import _check_handles_movable, _solve_constrained
from usdsmile.mesh.static import _default_static
from usdsmile.mesh.topology import boundary_loops

sparse = LazyModule("scipy.sparse")


def proxy_solve(pts: np.ndarray, tris: np.ndarray, c, used: np.ndarray, mask: np.ndarray | None,
                target: int):
    """(p_mat (n, m) csr, coarse weights (m, k), free (n,) bool, static (n,) bool, solver label)
    of the proxy solve: the basis is ``D P A`` (D zeroing the rows that are not free; see
    :class:`usdsmile.mesh.prolongated.ProlongatedBasis`)."""
    px = build_proxy(pts, tris, target, keep=np.unique(c.indices[c.data != 0]))
    p_mat = px.prolongation
    n, m = p_mat.shape
    used_c = np.zeros(m, dtype=bool)
    used_c[px.triangles.reshape(-1)] = True
    if mask is None:
        static = _lifted_static(pts, px, c, used, _proxy_default_static(px, c))
    else:
        static = mask | ~used
    # a proxy vertex is static when the mesh vertex it survived as is
    static_c = static[px.fine_index]
    free = used & ~static
    _check_handles_movable(c, free)
    c_coarse = (c @ sparse.diags(free.astype(np.float64)) @ p_mat).tocsr()
    free_c = used_c & ~static_c
    _check_handles_movable(c_coarse, free_c)
    q, idx = _biharmonic_system(px.points, px.triangles, free_c)
    a = _solve_constrained(q, c_coarse[:, idx])
    coarse = np.zeros((m, a.shape[1]))
    coarse[idx] = a
    return p_mat, coarse, free, static, f"proxy:{len(idx)}"


def proxy_static(pts: np.ndarray, tris: np.ndarray, c, used: np.ndarray, target: int) -> np.ndarray:
    """The default static mask of a large mesh as ``proxy_solve`` makes it, (n,) bool."""
    px = build_proxy(pts, tris, target, keep=np.unique(c.indices[c.data != 0]))
    return _lifted_static(pts, px, c, used, _proxy_default_static(px, c))


def _lifted_static(pts, px, c, used, static_c) -> np.ndarray:
    """Fine static: unused vertices, those whose row of P touches only static proxy
    vertices, and the outline above the lowest handle; never a handle vertex."""
    touch = px.prolongation @ (~static_c).astype(np.float64)
    static = ~used | (touch == 0.0)
    static |= _outline_above_lowest(pts, px, c)
    static[np.unique(c.indices[c.data != 0])] = False
    return static


def _proxy_default_static(px, c) -> np.ndarray:
    """The default static mask computed on the proxy, (m,) bool."""
    cc = (c @ px.prolongation).tocsr()
    handles = [(cc.indices[cc.indptr[j]:cc.indptr[j + 1]], cc.data[cc.indptr[j]:cc.indptr[j + 1]])
               for j in range(cc.shape[0])]
    return _default_static(px.points, px.triangles, handles)


def _outline_above_lowest(pts: np.ndarray, px, c) -> np.ndarray:
    """The fine mesh's outer boundary loop at or above the lowest handle, (n,) bool.

    The decimation keeps the open boundary whole, so the proxy's loops are the fine loops."""
    out = np.zeros(len(pts), dtype=bool)
    loops = boundary_loops(px.triangles)
    if not loops:
        return out
    perimeter = [np.linalg.norm(px.points[lp] - px.points[np.roll(lp, -1)], axis=1).sum() for lp in loops]
    outer = loops[int(np.argmax(perimeter))]
    outer = px.fine_index[outer[outer < len(px.fine_index)]]
    positions = np.asarray(c @ pts) / np.asarray(c.sum(axis=1)).reshape(-1, 1)
    out[outer[pts[outer, 1] >= float(positions[:, 1].min())]] = True
    return out
