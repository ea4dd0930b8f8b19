"""meshops: OBJ reading, triangulation, opening MediaPipe's eyes and mouth, subdivision, warps."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import samplefaces

from usdsmile.mesh import holes, obj, subdivision, topology

DATA = Path(__file__).resolve().parents[1] / "samples" / "source"  # shipped with the repo
OBJ = DATA / "mediapipe_canonical_face.obj"



@pytest.fixture(scope="module")
def canonical():
    mesh = obj.read_obj(OBJ)
    tris, _ = topology.triangulate(mesh.face_vertex_counts, mesh.face_vertex_indices)
    return mesh, tris


@pytest.fixture(scope="module")
def opened(canonical):
    mesh, tris = canonical
    return mesh.points, holes.open_mediapipe_face(mesh.points, tris)


def test_read_obj_reads_the_canonical_face(canonical):
    mesh, tris = canonical
    assert mesh.points.shape == (468, 3)
    assert mesh.points.dtype == np.float64
    assert len(mesh.face_vertex_counts) == 898 and set(mesh.face_vertex_counts.tolist()) == {3}
    assert mesh.uvs is not None and mesh.uvs.shape == (3 * 898, 2)
    assert tris.shape == (898, 3)


def test_read_obj_accepts_all_corner_forms_and_negative_indices(tmp_path):
    path = tmp_path / "quad.obj"
    path.write_text("# comment\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
                    "vn 0 0 1\nf 1/1/1 2/2/1 3/3/1 4/4/1\nf -4//1 -2//1 -1//1\n")
    mesh = obj.read_obj(path)
    assert mesh.face_vertex_counts.tolist() == [4, 3]
    assert mesh.face_vertex_indices.tolist() == [0, 1, 2, 3, 0, 2, 3]
    assert mesh.uvs is None  # the second face has no vt


@pytest.mark.parametrize("text, message", [
    ("v 0 0\n", ":1: vertex needs 3"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", ":4: index 9 out of range"),
    ("v 0 0 0\nv a 0 0\n", ":2: bad vertex"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", ":4: face needs at least 3"),
])
def test_read_obj_names_file_and_line_on_garbage(tmp_path, text, message):
    path = tmp_path / "bad.obj"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        obj.read_obj(path)
    assert "bad.obj" in str(info.value)


def test_triangulate_fans_polygons_and_maps_triangles_to_faces():
    tris, face = topology.triangulate([4, 3, 5], [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11])
    assert tris.tolist() == [[0, 1, 2], [0, 2, 3], [4, 5, 6], [7, 8, 9], [7, 9, 10], [7, 10, 11]]
    assert face.tolist() == [0, 0, 1, 2, 2, 2]
    with pytest.raises(ValueError, match="at least 3"):
        topology.triangulate([2], [0, 1])
    with pytest.raises(ValueError, match="sums to"):
        topology.triangulate([3], [0, 1])


def test_canonical_face_has_only_its_outline_as_boundary(canonical):
    _, tris = canonical
    assert len(topology.boundary_loops(tris)) == 1


def test_opening_leaves_exactly_four_boundary_loops(opened):
    points, tris = opened
    loops = topology.boundary_loops(tris)
    assert len(loops) == 4
    sets = [set(lp.tolist()) for lp in loops[1:]]
    assert set(holes.MEDIAPIPE_LEFT_EYE_LOOP) in sets
    assert set(holes.MEDIAPIPE_RIGHT_EYE_LOOP) in sets
    assert set(holes.MEDIAPIPE_INNER_LIP_LOOP) in sets


def test_opening_removes_only_triangles_inside_the_openings(canonical, opened):
    mesh, tris = canonical
    _, kept = opened
    removed = {tuple(sorted(t)) for t in tris.tolist()} - {tuple(sorted(t)) for t in kept.tolist()}
    assert len(removed) == 14 + 14 + 18  # a 16-gon per eye, a 20-gon for the mouth
    rings = [set(holes.MEDIAPIPE_LEFT_EYE_LOOP), set(holes.MEDIAPIPE_RIGHT_EYE_LOOP),
             set(holes.MEDIAPIPE_INNER_LIP_LOOP)]
    assert all(any(set(t) <= r for r in rings) for t in removed)
    assert kept.max() == 467  # vertex indices unchanged


def test_after_opening_lids_and_lips_share_no_triangle(opened):
    _, tris = opened
    upper_lip = {13, 82, 81, 80, 191, 312, 311, 310, 415}
    lower_lip = {14, 87, 178, 88, 95, 317, 402, 318, 324}
    upper_lid = {386, 385, 384, 398, 387, 388, 466}
    lower_lid = {374, 380, 381, 382, 373, 390, 249}
    for a, b in ((upper_lip, lower_lip), (upper_lid, lower_lid)):
        assert not any(set(t) & a and set(t) & b for t in tris.tolist())


def test_open_loops_rejects_a_loop_that_is_not_made_of_edges(canonical):
    _, tris = canonical
    with pytest.raises(ValueError, match="not an edge"):
        holes.open_loops(tris, [(13, 374, 152)])


@pytest.mark.parametrize("levels", [1, 2])
def test_subdivision_keeps_first_vertices_counts_and_open_holes(opened, levels):
    points, tris = opened
    edges, _, _ = topology.unique_edges(tris)
    new_points, new_tris = subdivision.loop_subdivide(points, tris, levels)
    assert len(new_tris) == len(tris) * 4 ** levels
    if levels == 1:
        assert len(new_points) == len(points) + len(edges)
    loops = topology.boundary_loops(new_tris)
    assert [len(lp) for lp in loops] == [36 * 2 ** levels, 20 * 2 ** levels, 16 * 2 ** levels, 16 * 2 ** levels]
    # original vertices stay first: plain midpoint subdivision keeps them bit for bit
    flat_points, flat_tris = subdivision.loop_subdivide(points, tris, levels, smooth=False)
    np.testing.assert_array_equal(flat_points[:468], points)
    np.testing.assert_array_equal(flat_tris, new_tris)
    # and the smooth rule moves them only a little (a key point stays where it was)
    assert np.abs(new_points[:468] - points).max() < 0.5


def test_subdivision_matrix_and_parent_undo_one_step(opened):
    points, tris = opened
    fine_points, fine_tris = subdivision.loop_subdivide(points, tris, 1)
    s = subdivision.loop_subdivision_matrix(tris, len(points))
    np.testing.assert_allclose(s @ points, fine_points, atol=1e-12)
    coarse, n = subdivision.loop_parent(fine_tris, len(fine_points))
    assert n == len(points)
    np.testing.assert_array_equal(coarse, tris)
    assert subdivision.loop_parent(tris, len(points)) is None


def test_subdivision_of_a_closed_mesh_converges_towards_a_sphere():
    # octahedron: Loop subdivision must shrink towards a smooth, round surface
    pts = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    tris = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]])
    p, t = subdivision.loop_subdivide(pts, tris, 3)
    r = np.linalg.norm(p, axis=1)
    assert r.std() / r.mean() < 0.02
    assert topology.boundary_loops(t) == []


def test_normals_and_flip_detection():
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    tris = np.array([[0, 1, 2]])
    np.testing.assert_allclose(topology.triangle_normals(pts, tris), [[0, 0, 1]])
    np.testing.assert_allclose(topology.vertex_normals(pts, tris), [[0, 0, 1]] * 3)
    mirrored = pts * [1, -1, 1]
    assert topology.flipped_triangles(pts, mirrored, tris).tolist() == [0]
    assert topology.flipped_triangles(pts, pts * 2, tris).tolist() == []
    collapsed = pts.copy()
    collapsed[2] = [0.5, 0, 0]
    assert topology.flipped_triangles(pts, collapsed, tris).tolist() == [0]


@pytest.mark.parametrize("kwargs", [
    dict(jaw_width=1.3), dict(jaw_width=0.75), dict(eye_narrow=0.25),
    dict(face_length=1.25), dict(face_length=0.8),
    dict(jaw_width=1.2, eye_narrow=0.2, face_length=1.15),
])
def test_reshape_face_changes_proportions_without_flipping(opened, kwargs):
    points, tris = opened
    face = points - (points[362] + points[133]) / 2
    warped = samplefaces.reshape_face(face, **kwargs)
    assert not np.allclose(warped, face)
    assert len(topology.flipped_triangles(face, warped, tris, max_angle_degrees=60)) == 0
    np.testing.assert_allclose((warped[362] + warped[133]) / 2, 0.0, atol=1e-9)  # O stays put


def test_reshape_face_parameters_do_what_they_say(opened):
    points, _ = opened
    face = points - (points[362] + points[133]) / 2
    chin, jaw, eye = 152, 172, 263  # 172: right jaw line
    assert samplefaces.reshape_face(face, face_length=1.2)[chin, 1] < face[chin, 1] - 1.0
    assert abs(samplefaces.reshape_face(face, jaw_width=1.3)[jaw, 0]) > abs(face[jaw, 0]) + 0.5
    assert abs(samplefaces.reshape_face(face, eye_narrow=0.3)[362, 0]) < abs(face[362, 0])
    with pytest.raises(ValueError):
        samplefaces.reshape_face(face, eye_narrow=1.0)
