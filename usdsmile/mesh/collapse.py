"""A cheap, vectorised first coarsening of a large triangle mesh: rounds of star collapses.

The quadric decimation behind the proxy (:mod:`usdsmile.mesh.proxy`) is single-threaded and
linear in the triangles (7-9 s for the 2M triangles of a 1M-point face on the bench VM).  Its
input is first shrunk here, a few numpy passes a round:

* centres: an independent set of free vertices (each of lower rank than all its undecided
  free neighbours, three picking passes); every other free vertex merges into its nearest
  centre neighbour (ties: the lower rank), so a round leaves about a quarter of the free
  vertices, each survivor at its own position (the coarse mesh's points are mesh points).
  The ranks are ``proxy.canonical_order``'s, so nothing depends on how the mesh was numbered;
* vertices on the open boundary (the face outline, the eyes and the mouth) and the
  ``locked`` ones (the handles) never move or merge, and a vertex only merges along one of
  its edges: the openings stay open exactly as they were, no lip is welded to the other;
* a merge is undone when, with all the others, it would duplicate an oriented edge (two
  triangles on one side of an edge: a pinch, a fold-over, a tunnel closing), turn one of
  the triangles around it by more than 60 degrees (``MAX_TURN_COS``: its normal against the
  mesh triangle it came from) or make one face against the mesh's own normals at its
  corners (a fold at a crease, such as a lip corner); the check repeats until no triangle
  is bad.

A round runs only while it cannot leave fewer than ``stop`` free vertices (``ROUND_SHRINK``)
and stops the rounds when it removes less than 5 %.  The work is done in Morton order
(neighbours near in memory).  Pure numpy.
"""

from __future__ import annotations

import numpy as np

#: a collapse may turn no triangle around it by more than this (cosine of the normals)
MAX_TURN_COS = 0.5
#: picking passes per round (each adds centres among the vertices still undecided)
PASSES = 3
#: a round leaves about a quarter of the free vertices: one runs only on this many times ``stop``
ROUND_SHRINK = 4.0


def coarsen(pts: np.ndarray, tris: np.ndarray, locked: np.ndarray, stop: int,
            rank: np.ndarray | None = None, rounds: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """(``into`` (n,): the vertex each vertex was merged into, itself for survivors;
    the coarse triangles (t', 3) on the survivors, in the mesh's own indices).

    ``locked`` (n,) bool: vertices that must survive where they are (the boundary is added).
    ``stop``: the fewest free vertices a round may leave.  ``rank`` (n,): a permutation of
    0..n-1 that breaks ties (default: the index); with ``proxy.canonical_order``'s ranks
    nothing depends on the numbering of the mesh.
    """
    n = len(pts)
    rank = np.arange(n, dtype=np.int64) if rank is None else np.asarray(rank, dtype=np.int64)
    order = _curve(np.asarray(pts, dtype=np.float64))
    where = np.empty(n, dtype=np.int64)
    where[order] = np.arange(n)
    p = np.ascontiguousarray(pts[order], dtype=np.float64)
    t = where[np.asarray(tris, dtype=np.int64)]
    t = np.take(t, np.argsort(t.min(axis=1)), axis=0)  # triangles along the curve too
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
        if n_free < ROUND_SHRINK * stop:  # a round could leave fewer than ``stop``
            break
        rows = _stars(pts, tris, free, rank, by_rank)
        if len(rows) == 0:
            break
        tris, normals, done = _collapse(pts, tris, normals, around, rows)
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


def _stars(pts, tris, free, rank, by_rank) -> np.ndarray:
    """Stars to collapse, (k, 2): centre, merged vertex (joined by an edge).  The centres are
    an independent set of free vertices (each of lower rank than every free neighbour still
    undecided, PASSES times); every other free vertex joins its nearest centre neighbour
    (ties: the lower rank).  About a quarter of the free vertices are centres."""
    n = len(pts)
    a = tris.reshape(-1)
    b = tris[:, [1, 2, 0]].reshape(-1)
    ok = free[a] & free[b] & (a < b)  # each edge once (twice when both its sides are free)
    a, b = a[ok], b[ok]
    a, b = np.concatenate([a, b]), np.concatenate([b, a])  # both ends see each other
    none = np.iinfo(np.int64).max
    centre = np.zeros(n, dtype=bool)
    open_ = free.copy()  # neither a centre nor next to one
    ea, eb = a, b
    for _ in range(PASSES):
        low = np.full(n, none, dtype=np.int64)
        np.minimum.at(low, ea, rank[eb])
        new = open_ & (rank < low)
        if not new.any():
            break
        centre |= new
        open_ &= ~new
        near = np.zeros(n, dtype=bool)
        near[eb[new[ea]]] = True  # the new centres' neighbours are decided
        open_ &= ~near
        keep = open_[ea] & open_[eb]
        ea, eb = ea[keep], eb[keep]
    to_centre = centre[b] & free[a] & ~centre[a]
    a, b = a[to_centre], b[to_centre]
    d = np.take(pts, a, axis=0) - np.take(pts, b, axis=0)
    length = np.einsum("ij,ij->i", d, d).astype(np.float32)  # >= 0: its bits sort as it does
    key = (length.view(np.int32).astype(np.int64) << 32) | rank[b]
    best = np.full(n, none, dtype=np.int64)
    np.minimum.at(best, a, key)
    v = np.nonzero(best != none)[0]
    return np.column_stack([by_rank[best[v] & 0xFFFFFFFF], v])


def _collapse(pts, tris, normals, around, rows):
    """Apply the merges ``rows`` (centre, merged) that keep the mesh sound: (triangles, their
    normals of origin, the rows applied)."""
    n = len(pts)
    use = np.ones(len(rows), dtype=bool)
    slot = np.full(n, -1, dtype=np.int64)  # merged vertex -> its row
    slot[rows[:, 1]] = np.arange(len(rows))
    changed = slot.copy()
    changed[rows[:, 0]] = len(rows)  # the centres' triangles change too
    touched = np.any(changed[tris] >= 0, axis=1)
    local = tris[touched]  # only these triangles change
    origin = np.take(normals, np.nonzero(touched)[0], axis=0)
    look = np.arange(len(local))  # the triangles to check: all, then around what was undone
    while True:  # ends: each pass undoes at least one row, or stops
        into = np.arange(n, dtype=np.int64)
        into[rows[use, 1]] = rows[use, 0]
        q = into[np.take(local, look, axis=0)]
        bad = look[_bad(pts, q, np.take(origin, look, axis=0), around)]
        hit = slot[local[bad].reshape(-1)]
        hit = np.unique(hit[(hit >= 0)])
        hit = hit[use[hit]]
        if len(hit) == 0:  # clean (or bad only where the mesh itself was)
            break
        use[hit] = False
        # a new bad triangle has a vertex of an undone row: only those triangles map
        # differently now, and only they can share an oriented edge with such a vertex
        mark = np.zeros(n, dtype=bool)
        mark[rows[hit].reshape(-1)] = True
        look = np.nonzero(np.any(mark[local], axis=1))[0]
    into = np.arange(n, dtype=np.int64)
    into[rows[use, 1]] = rows[use, 0]
    q = into[tris]  # the triangles keep their order (along the curve)
    live = (q[:, 0] != q[:, 1]) & (q[:, 1] != q[:, 2]) & (q[:, 0] != q[:, 2])
    return q[live], normals[live], rows[use]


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
