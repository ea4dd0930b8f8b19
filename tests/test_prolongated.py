"""The proxy basis kept as its factors D P A (usdsmile.mesh.prolongated), on the ICT skin:
the same deformation as the dense matrix it stands for, a cache entry ~3x smaller that is
checked on load, exact single-vertex handles, and fold bounds formed from its rows."""

from __future__ import annotations

import numpy as np
import pytest

from ictface import skin
from test_proxy_solver import motion

from usdsmile.mesh import folds, settings
from usdsmile.mesh.cache import cached_basis, load_cached
from usdsmile.mesh.deform import build_basis
from usdsmile.mesh.operators import _as_handles
from usdsmile.mesh.prolongated import ProlongatedBasis


@pytest.fixture
def proxy_path(monkeypatch):
    monkeypatch.setattr(settings, "DIRECT_MAX_FREE", 2000)
    monkeypatch.setattr(settings, "REDUCED_TARGET", 6000)
    monkeypatch.setattr(settings, "PROXY_TARGET", 6000)
    points, tris, labels, handles = skin()
    # one handle bound to a single vertex (its row is stored exactly), the rest barycentric
    handles = ((tuple(handles[0][0])[:1], (1.0,)),) + tuple(handles[1:])
    return points, tris, labels, handles


def test_the_factors_are_the_dense_basis(proxy_path):
    points, tris, labels, handles = proxy_path
    basis = build_basis(points, tris, handles)
    assert isinstance(basis, ProlongatedBasis) and "/proxy:" in basis.method
    assert basis.n_vertices == len(points) and basis.n_handles == len(handles)
    assert len(basis.coarse) < len(points) / 2  # the proxy, not the mesh
    d = motion(labels)
    dense = basis.weights
    assert dense.shape == (len(points), len(handles))
    assert np.abs(basis.apply(d) - dense @ d).max() <= 1e-12 * np.abs(d).max()
    rows = np.array([5, 0, len(points) - 1, 77, 5])
    assert np.array_equal(basis.take(rows), dense[rows])
    assert np.all(dense[basis.static] == 0.0)
    c = _as_handles(handles, len(points))
    assert np.abs(c @ dense - np.eye(len(handles))).max() <= 1e-9  # the solve meets the handles


def test_the_cache_stores_the_factors_and_the_exact_handle_row(proxy_path, tmp_path):
    points, tris, labels, handles = proxy_path
    cold = cached_basis(points, tris, handles, cache_dir=tmp_path)
    entry, = tmp_path.glob("basis-*.npz")
    # 24 bytes a point and the proxy's weights (here a 6k proxy of 14k points; at 1M points
    # and 18 handles the factors are ~27 MB against 72 MB of dense float32 weights)
    factors = 24 * len(points) + 4 * cold.coarse.size
    assert entry.stat().st_size < min(factors + 65536, 4 * len(points) * len(handles))
    warm = load_cached(cold.key, len(points), len(handles), handles=handles, cache_dir=tmp_path)
    assert isinstance(warm, ProlongatedBasis)
    d = motion(labels)
    assert np.array_equal(warm.apply(d), cold.apply(d))  # a cold and a warm run agree exactly
    # every single-vertex handle moves exactly as asked, through float32 storage
    single = {j: int(idx[0]) for j, (idx, w) in enumerate(handles) if len(idx) == 1 and w[0] == 1.0}
    assert handles[0][0][0] in single.values() and sorted(single.values()) == list(warm.exact_rows)
    moved = warm.apply(d)
    assert all(np.array_equal(moved[v], d[j]) for j, v in single.items())


def test_a_damaged_entry_is_rejected_and_rebuilt(proxy_path, tmp_path, caplog):
    points, tris, labels, handles = proxy_path
    cold = cached_basis(points, tris, handles, cache_dir=tmp_path)
    entry, = tmp_path.glob("basis-*.npz")
    raw = bytearray(entry.read_bytes())
    at = raw.find(b"bary.npy")  # inside the bary member's data: past its local header and .npy header
    raw[at + 400] ^= 0xFF
    entry.write_bytes(bytes(raw))
    assert load_cached(cold.key, len(points), len(handles), cache_dir=tmp_path) is None
    assert "fails its checksum" in caplog.text
    again = cached_basis(points, tris, handles, cache_dir=tmp_path)
    assert np.array_equal(again.apply(motion(labels)), cold.apply(motion(labels)))


def test_bad_factors_are_refused():
    index = np.zeros((3, 4), np.int32)
    bary = np.full((3, 4), 1 / 3, np.float32)
    coarse = np.ones((2, 1), np.float32)
    static = np.zeros(4, bool)
    ProlongatedBasis(index, bary, coarse, [], np.zeros((0, 1)), static, "m")
    with pytest.raises(ValueError, match="index/bary"):
        ProlongatedBasis(index + 2, bary, coarse, [], np.zeros((0, 1)), static, "m")  # out of range
    with pytest.raises(ValueError, match="NaN"):
        ProlongatedBasis(index, bary * np.nan, coarse, [], np.zeros((0, 1)), static, "m")


def test_fold_bounds_from_the_factors_bound_the_same_deformation(proxy_path):
    points, tris, labels, handles = proxy_path
    basis = build_basis(points, tris, handles)
    from_rows = folds.fold_bounds(points, tris, basis.weights, None, None, 0.0)  # float64
    from_dense = folds.fold_bounds(points, tris, basis.weights.astype(np.float32), None, None, 0.0)
    assert np.array_equal(from_rows[0], from_dense[0])
    # the rows' float64 differences rounded up: never below the dense float32 ones' bound by
    # more than the float32 rounding of the weights themselves
    assert np.all(from_rows[1] >= from_dense[1] * (1 - 1e-5) - 1e-6)
    # and still a proof: no triangle outside the candidates turns over
    d = 4.0 * motion(labels)
    check = folds.candidates(from_rows, 0.0, d)
    moved = points + basis.apply(d)
    from usdsmile.mesh.topology import flipped_triangles

    assert set(flipped_triangles(points, moved, tris).tolist()) <= set(check.tolist())
