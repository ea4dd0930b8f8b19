"""The coarse mesh a large face's anatomy is computed on, and the map back to every point.

On a mesh above ``DIRECT_MAX_FREE`` used points the deformation already solves on a coarse
mesh (``deform``): the Loop ancestor of a ``meshops.loop_subdivide`` result, else the
decimated proxy (:mod:`usdsmile.mesh.proxy`, the same one: ``build_proxy`` keeps its last
result).  The anatomy's fields (:mod:`usdsmile.mesh.jaw`: the harmonic jaw weights and the
geodesic distances behind the jaw line's static region) are smooth functions on the skin,
so they are computed there too and carried back the way the deformation's weights are
(subdivision matrices, or the proxy's barycentric rows): linear in the number of points
instead of a factorisation and Dijkstra runs on millions of them.  Every key-point vertex
is a coarse vertex (the sources and constraints of those fields).  Pure numpy/scipy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdsmile.mesh import settings

#: what an unreachable geodesic distance becomes before it is carried back (x the limit)
FAR = 1e6


@dataclass(frozen=True)
class Coarse:
    """points (m, 3), triangles (t, 3) of the coarse mesh; ``index`` (n,): the coarse vertex a
    fine vertex is (-1 for the others); ``prolong(values (m, ...)) -> (n, ...)``."""

    points: np.ndarray
    triangles: np.ndarray
    index: np.ndarray
    prolong: object

    def vertices(self, fine: np.ndarray) -> np.ndarray:
        """The coarse vertices of fine vertices that are coarse ones (all key-point vertices)."""
        out = self.index[np.asarray(fine, dtype=np.int64)]
        if np.any(out < 0):
            raise ValueError("a key-point vertex is not a vertex of the coarse mesh")
        return out

    def distances(self, coarse_distances: np.ndarray) -> np.ndarray:
        """Geodesic distances on the coarse mesh (inf: unreachable) carried to every point."""
        d = np.asarray(coarse_distances, dtype=np.float64)
        finite = np.isfinite(d)
        big = FAR * (float(d[finite].max()) if finite.any() else 1.0) + FAR
        out = np.asarray(self.prolong(np.where(finite, d, big)), dtype=np.float64)
        return np.where(out >= 0.5 * big, np.inf, out)


def coarse_mesh(points: np.ndarray, triangles: np.ndarray, handles) -> Coarse | None:
    """The coarse mesh of a large face (None when the mesh is small enough to be its own)."""
    from usdsmile.mesh.operators import _as_handles
    from usdsmile.mesh.solvers import _loop_hierarchy, _prolongate

    pts = np.asarray(points, dtype=np.float64)
    tris = np.asarray(triangles, dtype=np.int64)
    n = len(pts)
    used = np.zeros(n, dtype=bool)
    used[tris.reshape(-1)] = True
    if int(used.sum()) <= settings.DIRECT_MAX_FREE:
        return None
    c = _as_handles(handles, n)
    keep = np.unique(c.indices[c.data != 0])
    hierarchy = _loop_hierarchy(tris, n, settings.REDUCED_TARGET)
    if hierarchy is not None and (len(keep) == 0 or keep.max() < hierarchy[2]):
        levels, tris_c, n0 = hierarchy
        index = np.full(n, -1, dtype=np.int64)
        index[:n0] = np.arange(n0)
        return Coarse(pts[:n0], tris_c, index, lambda x: _prolongate(levels, x))
    from usdsmile.mesh.proxy import build_proxy

    px = build_proxy(pts, tris, settings.PROXY_TARGET, keep=keep)
    index = np.full(n, -1, dtype=np.int64)
    index[px.fine_index] = np.arange(len(px.fine_index))
    p_mat = px.prolongation
    return Coarse(px.points, px.triangles, index, lambda x: p_mat @ x)
