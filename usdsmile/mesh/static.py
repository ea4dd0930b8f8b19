"""The default static region of a face: vertices the deformation holds still.

The outer boundary loop of the mesh and a band next to it, except below the lowest
handle, plus anything geodesically far from every handle (see ``default_static_mask``).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from usdsmile.core.lazy import LazyModule
from usdsmile.mesh import settings
from usdsmile.mesh.operators import _as_handles, _as_points, _as_triangles, _edge_graph
from usdsmile.mesh.settings import Handle
from usdsmile.mesh.solvers import _loop_hierarchy, _prolongate
from usdsmile.mesh.topology import boundary_loops

sparse = LazyModule("scipy.sparse")
csgraph = LazyModule("scipy.sparse.csgraph")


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
    if n > settings.DIRECT_MAX_FREE:
        hierarchy = _loop_hierarchy(tris, n, settings.REDUCED_TARGET)
        used = np.zeros(n, dtype=bool)
        used[tris.reshape(-1)] = True
        if hierarchy is not None:
            return _static_via_ancestor(pts, handles, hierarchy, used, _as_handles(handles, n))[0]
        if int(used.sum()) > settings.DIRECT_MAX_FREE:  # any other large mesh: via its proxy
            from usdsmile.mesh.proxysolve import proxy_static

            return proxy_static(pts, tris, _as_handles(handles, n), used, settings.PROXY_TARGET)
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
        far = settings.STATIC_FAR * spread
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
            band |= d_outline < settings.STATIC_BAND * float(reach.min())
        lowest = float(positions[:, 1].min())
        static |= band & (pts[:, 1] >= lowest)
    static[handle_vertices] = False
    return static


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
