"""The large-mesh solver for meshes that are not subdivision results (issue 18): a
decimated proxy, on the ICT-FaceKit skin (built at test time from samples/source/ict) and
on renumbered, decimated and subdivided-then-renumbered copies of it.

The size limits are lowered for the small meshes (``DIRECT_MAX_FREE``, ``REDUCED_TARGET``, ``PROXY_TARGET``)
so the proxy path runs on them in a fraction of a second; the agreement with the direct
solve is checked at 56k points with the real limits' proxy size.
"""

from __future__ import annotations

import numpy as np
import pytest

from ictface import permute, skin

from usdsmile.mesh import settings, subdivision, topology
from usdsmile.mesh.cache import cached_basis
from usdsmile.mesh.deform import build_basis
from usdsmile.mesh.operators import _as_handles
from usdsmile.mesh.prolongated import ProlongatedBasis
from usdsmile.mesh.static import default_static_mask

#: the smile-like handle motion (cm on the ICT face) used for the agreement checks
SMILE = {"K": (0, -1.0, 0), "J": (0, 0.3, 0), "LI": (0.4, 0.5, 0), "RI": (-0.4, 0.5, 0),
         "LG": (0, 0.15, 0), "RG": (0, 0.15, 0), "LE": (0, -0.05, 0), "RE": (0, -0.05, 0),
         "LB": (0, 0.1, 0), "RB": (0, 0.1, 0)}


def motion(labels) -> np.ndarray:
    return np.array([SMILE.get(l, (0.0, 0.0, 0.0)) for l in labels], dtype=np.float64)


def constraint_error(basis, handles, n) -> float:
    """max |C W - I| relative: how exactly every handle moves."""
    c = _as_handles(handles, n)
    return float(np.abs(c @ np.asarray(basis.weights, dtype=np.float64) - np.eye(len(handles))).max())


@pytest.fixture
def small_limits(monkeypatch):
    """The proxy path on the 14k skin: proxy of 6000 vertices above 2000 free ones."""
    monkeypatch.setattr(settings, "DIRECT_MAX_FREE", 2000)
    monkeypatch.setattr(settings, "REDUCED_TARGET", 6000)
    monkeypatch.setattr(settings, "PROXY_TARGET", 6000)


@pytest.fixture(scope="module")
def renumbered_subdivided():
    """The skin Loop-subdivided once (56k points) and renumbered: no Loop ancestry left."""
    points, tris, labels, handles = skin()
    p, t = subdivision.loop_subdivide(points, tris, 1)
    return (p, t, handles) + permute(p, t, handles, seed=3) + (labels,)


@pytest.fixture(scope="module")
def big_bases(renumbered_subdivided):
    """(proxy basis, direct basis with the same static set) of the renumbered 56k mesh."""
    _, _, _, p2, t2, h2, _, _ = renumbered_subdivided
    saved = settings.DIRECT_MAX_FREE
    settings.DIRECT_MAX_FREE = 20_000  # 56k free points: above it, as 1M points are above 60k
    try:
        proxy = build_basis(p2, t2, h2)
    finally:
        settings.DIRECT_MAX_FREE = saved
    direct = build_basis(p2, t2, h2, proxy.static, reduced=False)
    return proxy, direct


def test_a_renumbered_subdivided_mesh_takes_the_proxy_not_the_direct_solve(renumbered_subdivided,
                                                                          big_bases, monkeypatch):
    p, t, h, p2, t2, h2, _, labels = renumbered_subdivided
    proxy, _ = big_bases
    assert "/proxy:" in proxy.method  # the case of issue 18: it used to fall to the direct solve
    monkeypatch.setattr(settings, "DIRECT_MAX_FREE", 20_000)
    assert "/coarse:" in build_basis(p, t, h).method  # in its own order: the Loop path


def test_the_proxy_solve_is_exact_at_the_handles_still_where_static_and_close_to_direct(
        renumbered_subdivided, big_bases):
    _, _, _, p2, t2, h2, _, labels = renumbered_subdivided
    proxy, direct = big_bases
    assert constraint_error(proxy, h2, len(p2)) <= 1e-9
    d = motion(labels)
    moved = proxy.apply(d)
    assert proxy.static.sum() > 0.1 * len(p2)
    assert np.all(moved[proxy.static] == 0.0)
    ref = direct.apply(d)
    peak = np.abs(ref).max()
    # measured 2.6 % of the peak (0.5 % rms) on this mesh; MediaPipe's face at 110k: 0.9-1.8 %
    assert np.abs(moved - ref).max() <= 0.035 * peak
    assert np.sqrt(((moved - ref) ** 2).sum(axis=1).mean()) <= 0.01 * peak


def test_the_skin_itself_on_the_proxy_path(small_limits):
    points, tris, labels, handles = skin()
    basis = build_basis(points, tris, handles)
    assert "/proxy:" in basis.method
    assert constraint_error(basis, handles, len(points)) <= 1e-9
    assert np.all(basis.apply(motion(labels))[basis.static] == 0.0)
    # the default mask, asked for on its own, is the one the solve used
    assert np.array_equal(default_static_mask(points, tris, handles), basis.static)
    # the neck's cut edge is still, and more than the handles move
    outline = max(topology.boundary_loops(tris), key=len)
    assert basis.static[outline].all()
    assert (np.abs(basis.apply(motion(labels))).max(axis=1) > 1e-3).sum() > 0.05 * len(points)


def test_a_renumbered_copy_gets_the_same_basis_up_to_the_numbering(small_limits):
    points, tris, labels, handles = skin()
    a = build_basis(points, tris, handles)
    p2, t2, h2, perm = permute(points, tris, handles, seed=7)
    b = build_basis(p2, t2, h2)
    assert a.method == b.method
    assert np.array_equal(b.static, a.static[perm])
    assert np.abs(b.weights - a.weights[perm]).max() <= 1e-10


def test_a_decimated_copy_keeps_its_handles_exact_and_its_static_region_still(small_limits):
    import fast_simplification
    from scipy.spatial import cKDTree

    points, tris, labels, handles = skin()
    pc, tc = fast_simplification.simplify(points, tris.astype(np.int32), target_reduction=0.35)
    bound = np.array([np.asarray(w) @ points[list(i)] for i, w in handles])
    _, near = cKDTree(pc).query(bound)
    assert len(set(near.tolist())) == len(handles)
    hd = tuple(((int(v),), (1.0,)) for v in near)
    basis = build_basis(pc, tc, hd)
    assert "/proxy:" in basis.method and basis.weights.shape == (len(pc), len(hd))
    assert constraint_error(basis, hd, len(pc)) <= 1e-9
    assert np.all(basis.apply(motion(labels))[basis.static] == 0.0)
    assert 0 < basis.static.sum() < len(pc)


def test_the_cache_round_trip_of_a_proxy_basis(small_limits, tmp_path):
    points, tris, labels, handles = skin()
    cold = cached_basis(points, tris, handles, cache_dir=tmp_path)
    assert "/proxy:" in cold.method and len(list(tmp_path.glob("basis-*.npz"))) == 1
    warm = cached_basis(points, tris, handles, cache_dir=tmp_path)
    assert warm.method == cold.method and warm.key == cold.key
    assert np.array_equal(warm.weights, cold.weights) and np.array_equal(warm.static, cold.static)
    # the cache keeps the factors D P A, float32 (~3x smaller than the dense weights)
    assert isinstance(warm, ProlongatedBasis) and warm.coarse.dtype == np.float32 == warm.bary.dtype
    d = motion(labels)
    assert np.abs(warm.apply(d) - warm.weights @ d).max() <= 1e-12 * np.abs(d).max()  # one basis, two orders
    d = motion(labels)
    moved = warm.apply(d)
    c = _as_handles(handles, len(points))
    assert np.abs(c @ moved - d).max() <= 1e-6 * np.abs(d).max()  # float32 weights
    assert np.all(moved[warm.static] == 0.0)
