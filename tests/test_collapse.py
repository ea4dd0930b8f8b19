"""The vectorised first coarsening of a large mesh (usdsmile/mesh/collapse.py) and the proxy
built through it, on the ICT-FaceKit skin (built at test time from samples/source/ict),
Loop-subdivided once (56k points) and renumbered: its openings (eyes, mouth, the cut neck)
stay open and exactly where they were, the handles survive, the coarse mesh is a sound
oriented surface, nothing depends on the numbering, and the proxy solve through it stays
close to the direct solve."""

from __future__ import annotations

import numpy as np
import pytest

from ictface import permute, skin

from usdsmile.mesh import collapse, proxy, settings, subdivision, topology
from usdsmile.mesh.deform import build_basis

from test_proxy_solver import constraint_error, motion


@pytest.fixture(scope="module")
def fine():
    """(points, triangles, handles, labels) of the skin subdivided once and renumbered."""
    points, tris, labels, handles = skin()
    p, t = subdivision.loop_subdivide(points, tris, 1)
    p2, t2, h2, _ = permute(p, np.asarray(t, dtype=np.int64), handles, seed=5)
    return p2, t2, h2, labels


def _keep(handles) -> np.ndarray:
    return np.unique(np.concatenate([np.asarray(i, dtype=np.int64) for i, _ in handles]))


@pytest.fixture(scope="module")
def coarse(fine):
    p, t, h, _ = fine
    locked = np.zeros(len(p), dtype=bool)
    locked[_keep(h)] = True
    rank = np.empty(len(p), dtype=np.int64)
    rank[proxy.canonical_order(p)] = np.arange(len(p))
    into, tc = collapse.coarsen(p, t, locked, stop=12_000, rank=rank)
    return into, tc, rank


def test_it_coarsens_several_times_and_every_vertex_goes_to_a_survivor_it_is_joined_to(fine, coarse):
    p, t, _, _ = fine
    into, tc, _ = coarse
    survivors = np.unique(tc)
    assert 12_000 <= len(survivors) < len(p) / 3  # 56k -> a quarter, not below the stop
    assert np.array_equal(into[into], into)  # survivors map to themselves
    assert np.array_equal(np.unique(into), survivors)
    # merged only along edges: a vertex and its survivor lie in one connected piece
    from scipy.sparse.csgraph import connected_components
    from usdsmile.mesh.topology import unique_edges

    import scipy.sparse as sp
    e = unique_edges(t)[0]
    g = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(len(p), len(p)))
    _, piece = connected_components(g, directed=False)
    assert np.array_equal(piece[into], piece)


def _loops(tris):
    return sorted(tuple(np.roll(lp, -int(np.argmin(lp)))) for lp in topology.boundary_loops(tris))


def test_the_boundary_stays_in_place_and_the_handles_survive(fine, coarse):
    p, t, h, _ = fine
    into, tc, _ = coarse
    assert _loops(tc) == _loops(t)  # the neck's cut, vertex for vertex
    keep = _keep(h)
    assert np.array_equal(into[keep], keep)
    boundary = collapse.boundary_vertices(t, len(p))
    assert np.array_equal(into[boundary], np.nonzero(boundary)[0])


def test_eyes_and_mouth_stay_open_and_no_lip_is_welded_to_the_other():
    """MediaPipe's opened face (eyes and mouth are holes), renumbered, coarsened twice."""
    import samplefaces

    face = samplefaces.canonical_face(3)
    p, t, _, _ = permute(face.points, np.asarray(face.triangles, dtype=np.int64), (), seed=2)
    rank = np.empty(len(p), dtype=np.int64)
    rank[proxy.canonical_order(p)] = np.arange(len(p))
    into, tc = collapse.coarsen(p, t, np.zeros(len(p), dtype=bool), stop=1_500, rank=rank)
    assert len(np.unique(tc)) < len(p) / 8
    loops = _loops(t)
    assert len(loops) == 4  # the outline, the mouth, two eyes
    assert _loops(tc) == loops  # each opening's rim kept vertex for vertex
    # no new edge joins two points of one rim (a chord across an eye or from lip to lip)
    fine_edges = {tuple(e) for e in topology.unique_edges(t)[0].tolist()}
    rim = np.full(len(p), -1)
    for k, lp in enumerate(loops):
        rim[list(lp)] = k
    e = topology.unique_edges(tc)[0]
    same = e[(rim[e[:, 0]] >= 0) & (rim[e[:, 0]] == rim[e[:, 1]])]
    assert all(tuple(x) in fine_edges for x in same.tolist())


def test_the_coarse_mesh_is_a_sound_oriented_surface_facing_as_the_mesh_did(fine, coarse):
    p, t, _, _ = fine
    _, tc, _ = coarse
    assert np.all((tc[:, 0] != tc[:, 1]) & (tc[:, 1] != tc[:, 2]) & (tc[:, 0] != tc[:, 2]))
    n = len(p)
    directed = (tc * n + tc[:, [1, 2, 0]]).reshape(-1)
    assert len(np.unique(directed)) == len(directed)  # each oriented edge once: manifold edges
    # every coarse triangle faces the way the fine surface under its corners does
    fine_n = np.zeros_like(p)
    fn = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
    for k in range(3):
        np.add.at(fine_n, t[:, k], fn)
    cn = np.cross(p[tc[:, 1]] - p[tc[:, 0]], p[tc[:, 2]] - p[tc[:, 0]])
    assert np.all(np.einsum("ij,ij->i", cn, fine_n[tc].sum(axis=1)) > 0)


def test_nothing_depends_on_the_numbering(fine, coarse):
    p, t, h, _ = fine
    into, tc, rank = coarse
    rng = np.random.default_rng(11)
    perm = rng.permutation(len(p))  # new vertex k = old perm[k]
    inv = np.empty_like(perm)
    inv[perm] = np.arange(len(p))
    t2 = inv[t][rng.permutation(len(t))]
    locked = np.zeros(len(p), dtype=bool)
    locked[inv[_keep(h)]] = True
    into2, tc2 = collapse.coarsen(p[perm], t2, locked, stop=12_000, rank=rank[perm])
    assert np.array_equal(perm[into2], into[perm])

    def canon(tr):
        tr = np.take_along_axis(tr, (np.argmin(tr, axis=1)[:, None] + np.arange(3)) % 3, axis=1)
        return tr[np.lexsort(tr.T[::-1])]
    assert np.array_equal(canon(perm[tc2]), canon(tc))


@pytest.fixture
def through_collapses(monkeypatch):
    """The proxy of the 56k mesh built through the coarsening (one round, to ~15k): 12k."""
    monkeypatch.setattr(settings, "DIRECT_MAX_FREE", 10_000)
    monkeypatch.setattr(settings, "PROXY_TARGET", 12_000)
    monkeypatch.setattr(settings, "PREPASS_FROM", 1.0)
    monkeypatch.setattr(settings, "PREPASS_TO", 1.0)
    proxy._LAST.clear()
    yield
    proxy._LAST.clear()


def test_the_proxy_through_the_collapses_maps_back_convexly_and_keeps_its_loops(fine, through_collapses):
    p, t, h, _ = fine
    px = proxy.build_proxy(p, t, settings.PROXY_TARGET, keep=_keep(h))
    assert 11_000 < len(px.points) < 13_500
    P = px.prolongation
    assert np.abs(np.asarray(P.sum(axis=1)).ravel() - 1.0).max() <= 1e-12
    assert P.min() >= 0.0
    # linear functions come back up to the clip of the projection (measured: 1.7 % of the
    # range at two points by the ear, 0.4 % without the collapses)
    f = p @ np.array([0.3, -0.2, 0.5])
    err = np.abs(P @ (px.points @ np.array([0.3, -0.2, 0.5])) - f)
    assert err.max() <= 0.025 * np.ptp(f) and err.mean() <= 0.001 * np.ptp(f)
    # the open boundary is whole on the proxy (the outline's static rule relies on it)
    fine_loops = {len(lp) for lp in topology.boundary_loops(t)}
    assert {len(lp) for lp in topology.boundary_loops(px.triangles)} == fine_loops


def test_the_proxy_solve_through_the_collapses_is_exact_at_the_handles_and_close_to_direct(
        fine, through_collapses):
    p, t, h, labels = fine
    basis = build_basis(p, t, h)
    assert "/proxy:" in basis.method
    assert constraint_error(basis, h, len(p)) <= 1e-9
    d = motion(labels)
    moved = basis.apply(d)
    assert np.all(moved[basis.static] == 0.0)
    ref = build_basis(p, t, h, basis.static, reduced=False).apply(d)
    peak = np.abs(ref).max()
    diff = np.linalg.norm(moved - ref, axis=1)
    print(f"through collapses vs direct: max {diff.max() / peak:.2%}, "
          f"rms {np.sqrt((diff ** 2).mean()) / peak:.2%}")
    # measured 7.4 % max (at the lip corners), 0.34 % rms; a 12k proxy decimated from the
    # mesh itself: 9.7 %, 1.4 % (10k: 11.6 % / 0.60 % and 18.6 % / 1.7 %)
    assert diff.max() <= 0.085 * peak
    assert np.sqrt((diff ** 2).mean()) <= 0.005 * peak
