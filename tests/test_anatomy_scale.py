"""The anatomy at scale (issue 18): its fields on the solver's coarse mesh, and a fold check
that tests only the triangles a smile might turn over.

* On a large mesh the jaw weights and the jaw line's geodesic distances are computed on the
  coarse mesh the deformation solves on (the decimated proxy, or the Loop ancestor) and
  carried back: checked against the same fields computed on the mesh itself, on the
  ICT-FaceKit skin (14k, proxy path with lowered limits) and the skin Loop-subdivided (56k).
* The fold bound (usdsmile.mesh.folds) is a proof that the triangles it leaves out keep their
  side: checked on random residuals and jaw turns, and the deformation with it is exactly the
  one that tests every triangle, on the samples' smiles.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from ictface import permute, rig_for, skin

from usdsmile.core.frame import to_face
from usdsmile.mesh import anatomy, folds, jaw, settings, shapes, subdivision
from usdsmile.mesh.coarse import coarse_mesh
from usdsmile.mesh.topology import flipped_triangles
from usdsmile.usd import usdio
from usdsmile.usd.basis import asset_basis


def _fields(points, tris, labels, handles):
    rig = rig_for(points, labels, handles)
    pts = to_face(points, rig.frame)
    kp = {l: rig.keypoints[l].neutral for l in labels}
    hv = {l: np.asarray(h[0]) for l, h in zip(labels, handles)}
    coarse = coarse_mesh(pts, tris, handles)
    return jaw.jaw_weights(pts, tris, kp, hv, coarse), jaw.jaw_static(pts, tris, kp, hv, coarse), coarse


@pytest.mark.parametrize("kind, limits, solver", [("skin", (2000, 6000), "proxy"),
                                                  ("loop1", (20000, 20000), "loop")])
def test_the_jaw_fields_on_the_coarse_mesh_match_the_fine_ones(monkeypatch, kind, limits, solver):
    points, tris, labels, handles = skin()
    n_skin = len(points)
    if kind == "loop1":
        points, tris = subdivision.loop_subdivide(points, tris, 1)
    fine_w, fine_static, none = _fields(points, tris, labels, handles)
    assert none is None  # the real limits: this mesh is its own
    monkeypatch.setattr(settings, "DIRECT_MAX_FREE", limits[0])
    monkeypatch.setattr(settings, "REDUCED_TARGET", limits[1])
    monkeypatch.setattr(settings, "PROXY_TARGET", limits[1])
    w, static, coarse = _fields(points, tris, labels, handles)
    assert coarse is not None and len(coarse.points) < 0.5 * len(points)
    assert (len(coarse.points) == n_skin) == (solver == "loop")  # the Loop ancestor is the skin itself
    err = np.abs(w - fine_w)
    assert err.mean() < 0.01 and err.max() < 0.2, (err.mean(), err.max())  # measured 0.2-0.5 %, 9-14 %
    k = np.asarray(dict(zip(labels, handles))["K"][0])
    assert np.all(w[k] == 1.0)  # the lower lip rides on the jaw exactly
    assert np.mean(static != fine_static) < 0.005  # measured 0.03-0.26 %
    assert abs(static.mean() - fine_static.mean()) < 0.002
    # a renumbered copy: the same fields up to the numbering
    p2, t2, h2, perm = permute(points, tris, handles, seed=1)
    w2, static2, _ = _fields(p2, t2, labels, h2)
    assert np.abs(w2 - fine_w[perm]).mean() < 0.01
    assert np.mean(static2 != fine_static[perm]) < 0.005


@pytest.fixture
def hero_basis(hero, tmp_path):
    stage = usdio.open_stage(hero)
    rig = usdio.read_rig(stage)
    basis, _ = asset_basis(stage, rig, cache_dir=tmp_path / "cache")
    return rig, basis


def test_the_fold_bound_leaves_out_only_triangles_that_keep_their_side(hero_basis):
    _, basis = hero_basis
    face, w = basis.anatomy, basis.basis.weights
    pts, tris = basis.points, face.triangles
    rng = np.random.default_rng(7)
    left_out_total, turned, folded = 0, 0, 0
    for trial in range(12):
        drop = [0.0, 1.0, 4.0][trial % 3]  # K down: no jaw, a small and a wide opening
        angle, glide = jaw.opening(face.keypoints, {"K": np.array([0.0, -drop, 0.0])}, face.pivot)
        residual = rng.normal(size=(w.shape[1], 3)) * (0.2 + trial * 0.3)
        disp = np.asarray(w, dtype=np.float64) @ residual
        if angle:
            turned += 1
            disp = disp + jaw.jaw_motion(pts, face.weights, face.pivot, angle, glide)
        check = folds.candidates(face.bounds, angle, residual)
        flipped = flipped_triangles(pts, pts + disp, tris)
        assert np.isin(flipped, check).all(), trial
        folded += len(flipped)
        left_out_total += len(tris) - len(check)
    # the bound leaves something out, the jaw turned, and there were folds to find
    assert left_out_total > 0 and turned >= 4 and folded > 0


def test_the_bounded_fold_check_deforms_exactly_as_testing_every_triangle(hero_basis):
    rig, basis = hero_basis
    seen = []
    real = folds.candidates

    def spy(bounds, angle, residual):
        out = real(bounds, angle, residual)
        seen.append(len(out) / len(bounds[0]))
        return out

    full = anatomy.AnatomicalBasis(basis.basis, replace(basis.anatomy, bounds=None), basis.points, basis.scale)
    for name in ("knowing", "paper_table4"):
        hd = shapes.handle_displacements(rig, rig.smiles[name])
        seen.clear()
        folds.candidates = spy
        try:
            bounded = basis.apply(hd)
        finally:
            folds.candidates = real
        assert np.array_equal(bounded, full.apply(hd)), name
        assert seen, name
        if name == "knowing":  # a closed-mouth smile: most triangles provably keep their side
            assert max(seen) < 0.4, seen


def test_each_watched_triangle_starts_at_its_largest_sine_and_keeps_its_orientation(hero_basis):
    _, basis = hero_basis
    face = basis.anatomy
    pts, tris = basis.points, face.triangles.astype(np.int64)
    turned = folds.best_corner_first(pts, tris)
    assert np.array_equal(turned, tris)  # the anatomy stores them so already

    def sines(t):
        out = []
        for j in range(3):
            a, b, c = pts[t[:, j]], pts[t[:, (j + 1) % 3]], pts[t[:, (j + 2) % 3]]
            u, v = b - a, c - a
            out.append(np.linalg.norm(np.cross(u, v), axis=1) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1)))
        return np.stack(out, axis=1)

    # from any rotation of the corners, the same turned triangles (same orientation: a cyclic turn)
    rng = np.random.default_rng(3)
    shift = rng.integers(0, 3, len(tris))
    scrambled = np.stack([tris[np.arange(len(tris)), (shift + j) % 3] for j in range(3)], axis=1)
    again = folds.best_corner_first(pts, scrambled)
    assert np.array_equal(again, turned)
    s = sines(turned)
    assert np.all(s[:, 0] >= s.max(axis=1) - 1e-6)  # (which edge is longest: decided in float32)
    n_before = np.cross(pts[scrambled[:, 1]] - pts[scrambled[:, 0]], pts[scrambled[:, 2]] - pts[scrambled[:, 0]])
    n_after = np.cross(pts[again[:, 1]] - pts[again[:, 0]], pts[again[:, 2]] - pts[again[:, 0]])
    assert np.allclose(n_before, n_after, rtol=1e-9, atol=1e-12)
    # and the bound clears at least as many triangles as from the scrambled corners
    w = basis.basis.weights
    from_turned = folds.fold_bounds(pts, turned, w, face.weights, face.pivot, 0.0)
    from_scrambled = folds.fold_bounds(pts, scrambled, w, face.weights, face.pivot, 0.0)
    counts = []
    for scale in (0.01, 0.03, 0.1):
        residual = rng.normal(size=(w.shape[1], 3)) * scale
        counts.append((len(folds.candidates(from_turned, 0.0, residual)),
                       len(folds.candidates(from_scrambled, 0.0, residual))))
    assert all(a <= b for a, b in counts) and any(a < 0.8 * b for a, b in counts), counts


def test_a_warm_anatomy_is_the_cold_one_and_a_damaged_record_is_rebuilt(hero, tmp_path):
    stage = usdio.open_stage(hero)
    rig = usdio.read_rig(stage)
    cache = tmp_path / "cache"
    cold, _ = asset_basis(stage, rig, cache_dir=cache)
    warm, mesh = asset_basis(stage, rig, cache_dir=cache)
    assert len(mesh.face_vertex_counts) == 0  # the fast path: no topology read
    for name in ("static", "triangles", "used", "weights"):
        assert np.array_equal(getattr(warm.anatomy, name), getattr(cold.anatomy, name)), name
    assert all(np.array_equal(a, b) for a, b in zip(warm.anatomy.bounds, cold.anatomy.bounds))
    hd = shapes.handle_displacements(rig, rig.smiles["knowing"])
    assert np.array_equal(warm.apply(hd), cold.apply(hd))
    # the key points land on their targets through the last correction (their own rows only)
    from usdsmile.mesh.anatomy import handle_matrix

    moved = warm.apply(hd)
    c = handle_matrix(shapes.handles(rig, shapes.handle_labels(rig)), len(moved))
    assert np.abs(c @ moved - hd).max() <= 1e-9 * np.abs(hd).max()
    # a flipped byte inside the watched triangles: that record is a miss, rebuilt and equal
    for record in cache.glob("anatomy-*.npz"):
        raw = bytearray(record.read_bytes())
        raw[raw.find(b"watch.npy") + 300] ^= 0x55
        record.unlink()  # (the two records are one file, hard-linked)
        record.write_bytes(bytes(raw))
    again, mesh = asset_basis(stage, rig, cache_dir=cache)
    assert len(mesh.face_vertex_counts) > 0  # not taken from the damaged record: built again
    assert np.array_equal(again.apply(hd), cold.apply(hd))
    assert np.array_equal(again.anatomy.triangles, cold.anatomy.triangles)
