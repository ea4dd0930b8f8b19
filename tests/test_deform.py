"""deform: biharmonic key-point deformation on MediaPipe's opened canonical face."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from usdsmile.mesh import cache, deform, holes, obj, settings, subdivision, topology
from usdsmile.mesh.static import default_static_mask

DATA = Path(__file__).resolve().parents[1] / "samples" / "source"  # shipped with the repo
OBJ = DATA / "mediapipe_canonical_face.obj"
KEYPOINTS = DATA / "keypoints_mediapipe468.json"

# cm on the canonical face: the paper's Table 4 smile scaled by face size (~0.25).  The lids
# are scaled so they close without crossing: the canonical eye opening is 0.67 cm, and the
# brief's LG +1.0 / LE -0.3 would put the lower lid above the upper one (flips at the corners).
SMILE = {
    "K": (0.0, -5.2, 0.0), "J": (0.0, 1.2, 0.0),
    "LI": (-1.9, 0.7, 0.0), "RI": (1.9, 0.7, 0.0),
    "LG": (0.0, 0.45, 0.0), "RG": (0.0, 0.45, 0.0),
    "LE": (0.0, -0.15, 0.0), "RE": (0.0, -0.15, 0.0),
    "LA": (0.0, 0.1, 0.0), "RA": (0.0, 0.1, 0.0), "LB": (0.0, 0.15, 0.0), "RB": (0.0, 0.15, 0.0),
    "LC": (0.0, 0.1, 0.0), "RC": (0.0, 0.1, 0.0),
}


@pytest.fixture(scope="module")
def face():
    """(points in the face frame, opened triangles, handles, labels) of the 468 face."""
    mesh = obj.read_obj(OBJ)
    tris, _ = topology.triangulate(mesh.face_vertex_counts, mesh.face_vertex_indices)
    points = mesh.points - (mesh.points[362] + mesh.points[133]) / 2
    tris = holes.open_mediapipe_face(points, tris)
    kp = json.loads(KEYPOINTS.read_text())["keypoints"]
    labels = [k for k, v in kp.items() if v["vertex"] is not None]
    handles = [([kp[k]["vertex"]], [1.0]) for k in labels]
    # pupils: no vertex in the 468 topology -> the mean of the lid-margin ring (a weighted handle)
    for label, ring in (("LH", holes.MEDIAPIPE_LEFT_EYE_LOOP), ("RH", holes.MEDIAPIPE_RIGHT_EYE_LOOP)):
        handles.append((list(ring), [1.0 / len(ring)] * len(ring)))
        labels.append(label)
    return points, tris, handles, labels


def smile(labels, table=SMILE):
    return np.array([table.get(k, (0.0, 0.0, 0.0)) for k in labels], dtype=np.float64)


def constraint(handles, n):
    c = np.zeros((len(handles), n))
    for j, (idx, w) in enumerate(handles):
        np.add.at(c[j], idx, w)
    return c


@pytest.fixture(scope="module")
def subdivided(face):
    points, tris, handles, labels = face
    p, t = subdivision.loop_subdivide(points, tris, 2)
    return p, t, handles, labels


def test_handles_move_exactly_and_static_region_is_still(face):
    points, tris, handles, labels = face
    d = smile(labels)
    basis = deform.build_basis(points, tris, handles)
    moved = basis.apply(d)
    reached = constraint(handles, len(points)) @ moved
    assert np.abs(reached - d).max() <= 1e-9 * np.abs(d).max()
    assert basis.static.any()
    assert np.all(moved[basis.static] == 0.0)
    assert np.all(np.isfinite(basis.weights))


def test_weighted_handle_is_a_linear_constraint(face):
    points, tris, handles, labels = face
    # bind K to a triangle with barycentric weights instead of its vertex
    tri = next(t for t in tris.tolist() if 14 in t)
    bary = [0.6, 0.25, 0.15]
    custom = list(handles)
    custom[labels.index("K")] = (tri, bary)
    d = smile(labels)
    moved = deform.deform(points, tris, custom, d)
    reached = constraint(custom, len(points)) @ moved
    assert np.abs(reached - d).max() <= 1e-9 * np.abs(d).max()


@pytest.mark.parametrize("levels", [0, 1, 2])
def test_paper_like_smile_flips_no_triangle(face, levels):
    points, tris, handles, labels = face
    p, t = subdivision.loop_subdivide(points, tris, levels)
    moved = deform.deform(p, t, handles, smile(labels))
    assert len(topology.flipped_triangles(p, p + moved, t)) == 0


def test_lips_part_lower_lip_follows_k_upper_lip_follows_j(subdivided):
    points, tris, handles, labels = subdivided
    moved = deform.deform(points, tris, handles, smile(labels))
    lower = [87, 317, 178, 402]  # inner lower lip beside K
    upper = [82, 312, 81, 311]  # inner upper lip beside J
    assert np.all(moved[lower, 1] < -0.5 * 5.2)
    assert np.all(moved[upper, 1] > 0.5 * 1.2)


def test_without_the_opening_the_lower_lip_drags_the_upper_one(face):
    # the reason the mouth must be opened: on the closed mesh moving K alone pulls J's lip
    points, _, handles, labels = face
    mesh = obj.read_obj(OBJ)
    closed, _ = topology.triangulate(mesh.face_vertex_counts, mesh.face_vertex_indices)
    only_k = smile(labels, {"K": (0.0, -5.2, 0.0)})
    upper = [82, 312]
    opened_move = deform.deform(points, face[1], handles, only_k)[upper, 1]
    closed_move = deform.deform(points, closed, handles, only_k)[upper, 1]
    assert np.all(np.abs(opened_move) < np.abs(closed_move))


def test_brows_barely_move_when_only_lids_move(subdivided):
    points, tris, handles, labels = subdivided
    lids = smile(labels, {"LG": (0.0, 0.45, 0.0), "RG": (0.0, 0.45, 0.0),
                          "LE": (0.0, -0.15, 0.0), "RE": (0.0, -0.15, 0.0)})
    moved = deform.deform(points, tris, handles, lids)
    brow = [336, 296, 334, 293, 300, 107, 66, 105, 63, 70]  # upper brow contour, both sides
    assert np.linalg.norm(moved[brow], axis=1).max() < 0.1 * 0.45
    lid = [386, 385, 387, 159, 158, 160]
    assert np.linalg.norm(moved[lid], axis=1).min() > 0.5 * 0.15


def test_basis_reuse_matches_direct_deform(face):
    points, tris, handles, labels = face
    basis = deform.build_basis(points, tris, handles)
    for scale in (1.0, -0.5):
        d = scale * smile(labels)
        np.testing.assert_array_equal(basis.apply(d), deform.deform(points, tris, handles, d))
    assert basis.weights.shape == (len(points), len(handles))
    with pytest.raises(ValueError):
        basis.weights[0, 0] = 1.0


def test_cache_hit_returns_the_same_basis_and_a_corrupt_file_is_rebuilt(face, tmp_path):
    points, tris, handles, labels = face
    first = cache.cached_basis(points, tris, handles, cache_dir=tmp_path)
    files = list(tmp_path.glob("basis-*.npz"))
    assert len(files) == 1 and not list(tmp_path.glob("*.tmp"))
    stamp = files[0].stat().st_mtime_ns
    second = cache.cached_basis(points, tris, handles, cache_dir=tmp_path)
    assert files[0].stat().st_mtime_ns == stamp  # served from the file, not rewritten
    np.testing.assert_array_equal(first.weights, second.weights)
    # flip bytes in the middle of the weights: the checksum catches it
    raw = bytearray(files[0].read_bytes())
    middle = len(raw) // 2
    raw[middle:middle + 64] = bytes(64)
    files[0].write_bytes(bytes(raw))
    third = cache.cached_basis(points, tris, handles, cache_dir=tmp_path)
    np.testing.assert_array_equal(first.weights, third.weights)
    # a truncated file too
    files[0].write_bytes(b"not a cache file")
    fourth = cache.cached_basis(points, tris, handles, cache_dir=tmp_path)
    np.testing.assert_array_equal(first.weights, fourth.weights)
    # a different mesh is a different key
    cache.cached_basis(points * 1.01, tris, handles, cache_dir=tmp_path)
    assert len(list(tmp_path.glob("basis-*.npz"))) == 2


def test_cache_directory_follows_argument_env_and_xdg(monkeypatch, tmp_path):
    monkeypatch.setenv("USDSMILE_CACHE_DIR", str(tmp_path / "env"))
    assert cache.cache_directory(tmp_path / "arg") == tmp_path / "arg"
    assert cache.cache_directory() == tmp_path / "env"
    monkeypatch.delenv("USDSMILE_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.cache_directory() == tmp_path / "xdg" / "usdsmile"


def test_explicit_static_mask_holds_and_unused_vertices_stay(face):
    points, tris, handles, labels = face
    extra = np.vstack([points, [[0.0, 0.0, 20.0]]])  # a vertex in no triangle
    static = np.zeros(len(extra), dtype=bool)
    static[topology.boundary_loops(tris)[0]] = True
    moved = deform.deform(extra, tris, handles, smile(labels), static)
    assert np.all(moved[static] == 0.0)
    assert np.all(moved[-1] == 0.0)


def test_subdivision_galerkin_solve_is_close_to_the_direct_one(face):
    points, tris, handles, labels = face
    points, tris = subdivision.loop_subdivide(points, tris, 3)
    d = smile(labels)
    static = default_static_mask(points, tris, handles)
    direct = deform.build_basis(points, tris, handles, static, reduced=False)
    saved = settings.REDUCED_TARGET
    try:
        settings.REDUCED_TARGET = 8000  # 27614-vertex face solved on its 6990-vertex parent
        reduced = deform.build_basis(points, tris, handles, static, reduced=True)
    finally:
        settings.REDUCED_TARGET = saved
    assert "subdivision" in reduced.method and "subdivision" not in direct.method
    a, b = direct.apply(d), reduced.apply(d)
    reached = constraint(handles, len(points)) @ b
    assert np.abs(reached - d).max() <= 1e-9 * np.abs(d).max()
    assert np.all(b[static] == 0.0)
    assert np.abs(a - b).max() < 0.075 * np.abs(a).max()  # measured 4.8 %; 0.6 % one level finer


def test_degenerate_triangles_do_not_produce_nan(face):
    points, tris, handles, labels = face
    squashed = points.copy()
    squashed[tris[0, 2]] = (squashed[tris[0, 0]] + squashed[tris[0, 1]]) / 2  # zero-area triangle
    moved = deform.deform(squashed, tris, handles, smile(labels))
    assert np.all(np.isfinite(moved))


@pytest.mark.parametrize("bad, message", [
    (lambda p, t, h: (p[:, :2], t, h), "points must have shape"),
    (lambda p, t, h: (p, t[:, :2], h), "triangles must have shape"),
    (lambda p, t, h: (p, t, [([99999], [1.0])]), "vertex index outside"),
    (lambda p, t, h: (p, t, [([1, 2], [1.0])]), "must be equal"),
    (lambda p, t, h: (p, t, h + [h[0]]), "dependent"),
    (lambda p, t, h: (np.where(np.arange(len(p))[:, None] == 5, np.nan, p), t, h), "NaN"),
])
def test_bad_inputs_raise_value_error_naming_the_problem(face, bad, message):
    points, tris, handles, _ = face
    p, t, h = bad(points, tris, handles)
    with pytest.raises(ValueError, match=message):
        deform.build_basis(p, t, h)


def test_apply_rejects_wrong_shapes(face):
    points, tris, handles, _ = face
    basis = deform.build_basis(points, tris, handles)
    with pytest.raises(ValueError, match=rf"\({len(handles)}, 3\)"):
        basis.apply(np.zeros((3, 3)))


@pytest.fixture(scope="module")
def level3(face):
    points, tris, handles, labels = face
    p, t = subdivision.loop_subdivide(points, tris, 3)
    return p, t, handles, labels


def test_coarse_solve_is_exact_on_the_fine_mesh(level3, monkeypatch):
    # 27614-vertex face solved on its 6990-vertex ancestor and prolongated
    points, tris, handles, labels = level3
    monkeypatch.setattr(settings, "REDUCED_TARGET", 8000)
    monkeypatch.setattr(settings, "DIRECT_MAX_FREE", 20000)
    basis = deform.build_basis(points, tris, handles)  # auto: the coarse path, default mask
    assert "coarse" in basis.method
    d = smile(labels)
    moved = basis.apply(d)
    reached = constraint(handles, len(points)) @ moved  # pupils are weighted handles
    assert np.abs(reached - d).max() <= 1e-9 * np.abs(d).max()
    # the default mask is the ancestor's, lifted; its vertices are exactly still
    static = default_static_mask(points, tris, handles)
    np.testing.assert_array_equal(basis.static, static)
    assert static.any() and np.all(moved[static] == 0.0)
    outline = topology.boundary_loops(tris)[0]
    lowest = min(points[idx, 1].min() for idx, _ in handles)
    assert np.all(static[outline[points[outline, 1] >= lowest]])
    # lips part
    assert np.all(moved[[87, 317, 178, 402], 1] < -0.5 * 5.2)
    assert np.all(moved[[82, 312, 81, 311], 1] > 0.5 * 1.2)
    # an explicit mask holds too
    explicit = np.zeros(len(points), dtype=bool)
    explicit[outline] = True
    explicit[np.nonzero(points[:, 1] > 4.0)[0]] = True
    held = deform.build_basis(points, tris, handles, explicit, reduced="coarse")
    moved = held.apply(d)
    assert np.all(moved[explicit] == 0.0)
    assert np.abs(constraint(handles, len(points)) @ moved - d).max() <= 1e-9 * np.abs(d).max()


def test_coarse_solve_refuses_a_mesh_without_loop_ancestry(face):
    points, tris, handles, _ = face
    with pytest.raises(ValueError, match="loop_subdivide"):
        deform.build_basis(points, tris[::-1], handles, reduced="coarse")


def test_cache_stores_float32_weights_and_keeps_handles_exact(face, tmp_path):
    points, tris, handles, labels = face
    built = deform.build_basis(points, tris, handles)
    first = cache.cached_basis(points, tris, handles, cache_dir=tmp_path)
    second = cache.cached_basis(points, tris, handles, cache_dir=tmp_path)
    assert first.weights.dtype == second.weights.dtype == np.float32
    np.testing.assert_array_equal(first.weights, second.weights)  # cold == warm
    np.testing.assert_array_equal(first.static, built.static)
    assert np.abs(second.weights - built.weights).max() <= 1e-6 * np.abs(built.weights).max()
    d = smile(labels)
    moved = second.apply(d)
    assert moved.dtype == np.float64 and np.all(moved[second.static] == 0.0)
    single = [j for j, (idx, _) in enumerate(handles) if len(idx) == 1]
    reached = constraint(handles, len(points)) @ moved
    assert np.abs(reached[single] - d[single]).max() <= 1e-12 * np.abs(d).max()  # exact rows
    assert np.abs(reached - d).max() <= 1e-6 * np.abs(d).max()  # weighted: float32 rounding
    with pytest.raises(ValueError):
        second.weights[0, 0] = 1.0
    # still a plain .npz
    (path,) = tmp_path.glob("basis-*.npz")
    with np.load(path) as data:
        np.testing.assert_array_equal(data["weights"], second.weights)
