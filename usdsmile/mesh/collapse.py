"""A cheap, vectorised first coarsening of a large triangle mesh: rounds of edge collapses.

The quadric decimation behind the proxy (:mod:`usdsmile.mesh.proxy`) is single-threaded and
linear in the triangles (~7 s for the 2M triangles of a 1M-point face on the bench VM).  Its
input is first shrunk here, a few numpy passes a round:

* every vertex picks its shortest edge to another free vertex (ties: the neighbour's index;
  the vertices are in ``proxy.canonical_order``, so nothing depends on how the mesh was
  numbered); an edge both of its ends picked collapses (a matching, three picking passes a
  round), the lower index surviving at its own position: the coarse mesh's points are mesh
  points;
* vertices on the open boundary (the face outline, the eyes and the mouth) and the ``locked``
  ones (the handles) never move or merge, and a collapse only joins the two ends of an edge:
  the openings stay open exactly as they were, no lip is welded to the other;
* a collapse is undone when, with all the others, it would duplicate an oriented edge (two
  triangles on one side of an edge: a pinch, a fold-over, a tunnel closing), turn one of
  the triangles around it by more than 60 degrees (``MAX_TURN_COS``: its normal against the
  mesh triangle it came from) or make one face against the mesh's own normals at its
  corners (a fold at a crease, such as a lip corner); the check repeats until no triangle
  is bad.

Rounds stop at ``stop`` free vertices, or when a round removes less than 5 %.  Pure numpy.
"""

from __future__ import annotations

import numpy as np

#: a collapse may turn no triangle around it by more than this (cosine of the normals)
MAX_TURN_COS = 0.5
#: picking passes per round (each matches some of the vertices the previous left free)
PASSES = 3
#: check-and-undo passes per round at most (each undoes the collapses around bad triangles)
CHECKS = 50


def coarsen(pts: np.ndarray, tris: np.ndarray, locked: np.ndarray, stop: int,
            rank: np.ndarray | None = None, rounds: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """(``into`` (n,): the vertex each vertex was merged into, itself for survivors;
    the coarse triangles (t', 3) on the survivors, in the mesh's own indices).

    ``locked`` (n,) bool: vertices that must survive where they are (the boundary is added).
    ``rank`` (n,): a permutation of 0..n-1 that breaks ties (default: the index); with
    ``proxy.canonical_order``'s ranks nothing depends on the numbering of the mesh.  The work
    is done in Morton order (neighbours near in memory), the results mapped back.
    """
    n = len(pts)
    rank = np.arange(n, dtype=np.int64) if rank is None else np.asarray(rank, dtype=np.int64)
    order = _curve(np.asarray(pts, dtype=np.float64))
    where = np.empty(n, dtype=np.int64)
    where[order] = np.arange(n)
    p = np.ascontiguousarray(pts[order], dtype=np.float64)
    t = where[np.asarray(tris, dtype=np.int64)]
    t = t[np.argsort(t.min(axis=1))]  # triangles along the curve too (gathers stay local)
    into, t = _coarsen(p, t, np.asarray(locked, dtype=bool)[order], stop, rank[order], rounds)
    return order[into[where]], order[t]


def _curve(pts: np.ndarray) -> np.ndarray:
    """The points' order along a Z (Morton) curve, 10 bits an axis (the order of points in
    one cell does not matter: it only places them in memory)."""
    lo, span = pts.min(axis=0), np.ptp(pts, axis=0)
    cells = ((pts - lo) * (1023.0 / np.where(span > 0, span, 1.0))).astype(np.int64)
    spread = np.zeros(1024, dtype=np.int64)  # bit b of a cell index -> bit 3 b
    for bit in range(10):
        spread |= ((np.arange(1024) >> bit) & 1) << (3 * bit)
    return np.argsort(spread[cells[:, 0]] | (spread[cells[:, 1]] << 1) | (spread[cells[:, 2]] << 2))


def _coarsen(pts, tris, locked, stop, rank, rounds):
    n = len(pts)
    by_rank = np.empty(n, dtype=np.int64)
    by_rank[rank] = np.arange(n)
    fixed = locked | boundary_vertices(tris, n)
    into = np.arange(n, dtype=np.int64)
    normals = _normals(pts, tris)
    around = np.zeros((n, 3))  # the mesh's own (area-weighted) normal at each vertex
    for k in range(3):
        for axis in range(3):
            around[:, axis] += np.bincount(tris[:, k], weights=normals[:, axis], minlength=n)
    for _ in range(rounds):
        free = np.zeros(n, dtype=bool)
        free[tris.reshape(-1)] = True
        free &= ~fixed
        n_free = int(free.sum())
        if n_free <= stop:
            break
        pair = _matching(pts, tris, free, rank, by_rank)
        if len(pair) == 0:
            break
        tris, normals, done = _collapse(pts, tris, normals, around, pair)
        if len(done) == 0:
            break
        into[done[:, 1]] = done[:, 0]
        if len(done) < 0.05 * n_free:
            break
    while True:  # pointer jumping: a survivor of one round may merge in the next
        nxt = into[into]
        if np.array_equal(nxt, into):
            break
        into = nxt
    return into, tris


def boundary_vertices(tris: np.ndarray, n: int) -> np.ndarray:
    """(n,) bool: the ends of every edge that has a triangle on one side only (or more than
    two: a non-manifold edge is held still too)."""
    a = tris.reshape(-1)
    b = tris[:, [1, 2, 0]].reshape(-1)
    key = np.minimum(a, b) * n + np.maximum(a, b)
    s = np.sort(key)
    start = np.ones(len(s), dtype=bool)
    start[1:] = s[1:] != s[:-1]
    first = np.nonzero(start)[0]
    counts = np.diff(np.append(first, len(s)))
    odd = s[first[counts != 2]]
    out = np.zeros(n, dtype=bool)
    out[odd // n] = True
    out[odd % n] = True
    return out


def _normals(pts: np.ndarray, tris: np.ndarray) -> np.ndarray:
    a = np.take(pts, tris[:, 0], axis=0)
    return np.cross(np.take(pts, tris[:, 1], axis=0) - a, np.take(pts, tris[:, 2], axis=0) - a)


def _matching(pts, tris, free, rank, by_rank) -> np.ndarray:
    """(k, 2) vertex pairs (survivor, other: the survivor of lower rank), each vertex in at
    most one: locally shortest edges between free vertices (ties: the lower rank)."""
    n = len(pts)
    a = tris.reshape(-1)
    b = tris[:, [1, 2, 0]].reshape(-1)
    ok = free[a] & free[b] & (a < b)  # each edge once (twice when both its sides are free)
    a, b = a[ok], b[ok]
    d = np.take(pts, a, axis=0) - np.take(pts, b, axis=0)
    length = np.einsum("ij,ij->i", d, d).astype(np.float32)  # >= 0: its bits sort as it does
    high = length.view(np.int32).astype(np.int64) << 32
    a, b = np.concatenate([a, b]), np.concatenate([b, a])  # both ends pick
    key = np.concatenate([high, high]) | rank[b]
    pairs = []
    avail = free.copy()
    none = np.iinfo(np.int64).max
    for _ in range(PASSES):
        best = np.full(n, none, dtype=np.int64)
        np.minimum.at(best, a, key)
        v = np.nonzero(best != none)[0]
        pick = np.full(n, -1, dtype=np.int64)
        pick[v] = by_rank[best[v] & 0xFFFFFFFF]
        mutual = v[(pick[pick[v]] == v) & (rank[v] < rank[pick[v]])]
        if len(mutual) == 0:
            break
        pairs.append(np.column_stack([mutual, pick[mutual]]))
        avail[mutual] = False
        avail[pick[mutual]] = False
        keep = avail[a] & avail[b]
        a, b, key = a[keep], b[keep], key[keep]
        if len(a) == 0:
            break
    return np.concatenate(pairs) if pairs else np.zeros((0, 2), dtype=np.int64)


def _collapse(pts, tris, normals, around, pair):
    """Apply the collapses ``pair`` that keep the mesh sound: (triangles, their normals of
    origin, the pairs applied)."""
    n = len(pts)
    use = np.ones(len(pair), dtype=bool)
    slot = np.full(n, -1, dtype=np.int64)  # vertex -> its pair
    slot[pair[:, 0]] = np.arange(len(pair))
    slot[pair[:, 1]] = np.arange(len(pair))
    touched = np.any(slot[tris] >= 0, axis=1)
    local = tris[touched]  # only these triangles change
    origin = np.take(normals, np.nonzero(touched)[0], axis=0)
    look = np.arange(len(local))  # the triangles to check: all, then around what was undone
    for _ in range(CHECKS):
        into = np.arange(n, dtype=np.int64)
        into[pair[use, 1]] = pair[use, 0]
        q = into[np.take(local, look, axis=0)]
        bad = look[_bad(pts, q, np.take(origin, look, axis=0), around)]
        hit = slot[local[bad].reshape(-1)]
        hit = np.unique(hit[(hit >= 0)])
        hit = hit[use[hit]]
        if len(hit) == 0:  # clean (or bad only where the mesh itself was)
            break
        use[hit] = False
        # a new bad triangle has a vertex of an undone pair: only those triangles map
        # differently now, and only they can share an oriented edge with an end of such a pair
        mark = np.zeros(n, dtype=bool)
        mark[pair[hit].reshape(-1)] = True
        look = np.nonzero(np.any(mark[local], axis=1))[0]
    into = np.arange(n, dtype=np.int64)
    into[pair[use, 1]] = pair[use, 0]
    q = into[tris]  # the triangles keep their order (along the curve)
    live = (q[:, 0] != q[:, 1]) & (q[:, 1] != q[:, 2]) & (q[:, 0] != q[:, 2])
    return q[live], normals[live], pair[use]


def _bad(pts, q, origin, around) -> np.ndarray:
    """(len(q),) bool: the triangles q (collapsed, degenerate ones included) that turned too
    far from the triangle they came from (normals ``origin``) or face against the mesh's
    normals at their corners (``around``: a fold at a crease, such as a lip corner), or that
    share an oriented edge with another one of q."""
    live = (q[:, 0] != q[:, 1]) & (q[:, 1] != q[:, 2]) & (q[:, 0] != q[:, 2])
    bad = np.zeros(len(q), dtype=bool)
    idx = np.nonzero(live)[0]
    t = q[idx]
    nrm = _normals(pts, t)
    o = np.take(origin, idx, axis=0)
    dot = np.einsum("ij,ij->i", nrm, o)
    size = np.sqrt(np.einsum("ij,ij->i", nrm, nrm) * np.einsum("ij,ij->i", o, o))
    corners = np.take(around, t[:, 0], axis=0) + np.take(around, t[:, 1], axis=0) + np.take(around, t[:, 2], axis=0)
    bad[idx[(dot <= MAX_TURN_COS * size) | (np.einsum("ij,ij->i", nrm, corners) <= 0)]] = True
    n = len(pts)
    key = (t * n + t[:, [1, 2, 0]]).reshape(-1)
    s = np.sort(key)
    dup = s[1:][s[1:] == s[:-1]]
    if len(dup):
        at = np.minimum(np.searchsorted(dup, key), len(dup) - 1)
        bad[idx[np.any((dup[at] == key).reshape(-1, 3), axis=1)]] = True
    return bad
