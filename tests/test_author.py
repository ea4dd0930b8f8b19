"""usdsmile author / measure: rigs on real assets in any placement, and bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
import samplefaces
from conftest import SAMPLES, digest, run_cli

from usdsmile.cli import main
from usdsmile.usd import usdio

MP = json.loads((SAMPLES / "source" / "keypoints_mediapipe468.json").read_text())["keypoints"]


def test_author_with_the_mediapipe_profile_rigs_a_bare_face(bare_face, capsys):
    assert main(["author", str(bare_face), "--mesh", "/Face/Face", "--profile", "mediapipe468"]) == 0
    assert "wrote" in capsys.readouterr().out
    rig = usdio.read_rig(usdio.open_stage(bare_face))
    assert rig.path == "/Face/SmileRig" and rig.mesh == "/Face/Face"
    assert len(rig.keypoints) == 21 and rig.binding_profile == "mediapipe468"
    assert rig.keypoints["LA"].binding.vertex_indices == (336,)
    assert rig.keypoints["O"].binding.kind == "weights"
    assert np.allclose(rig.keypoints["O"].neutral, 0)
    # the frame is orthonormal, O is the midpoint of the inner eye corners
    r = rig.frame[:3, :3]
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.allclose(rig.keypoints["LD"].neutral, -rig.keypoints["RD"].neutral, atol=1e-6)
    assert rig.keypoints["LD"].neutral[0] > 0  # +X is the subject's left


def test_author_from_positions_snaps_to_the_surface_and_binds_barycentrically(bare_face, tmp_path):
    stage = usdio.open_stage(bare_face)
    mesh = usdio.read_mesh(stage, "/Face/Face")
    kp = {}
    for label, entry in MP.items():
        if entry["vertex"] is not None:
            p = mesh.points[entry["vertex"]]
            kp[label] = {"position": (p + [0.0, 0.0, 0.05]).tolist()}  # slightly off the surface
        else:
            kp[label] = {"vertex": None}
    f = tmp_path / "kp.json"
    f.write_text(json.dumps({"keypoints": kp}))
    assert main(["author", str(bare_face), "--mesh", "/Face/Face", "--keypoints", str(f)]) == 0
    rig = usdio.read_rig(usdio.open_stage(bare_face))
    b = rig.keypoints["LB"].binding
    assert b.kind == "barycentric" and len(b.vertex_indices) == 3 and b.face_index >= 0
    assert abs(sum(b.weights) - 1) < 1e-9
    snapped = b.position(mesh.points)
    assert np.linalg.norm(snapped - mesh.points[MP["LB"]["vertex"]]) < 0.1


def test_author_from_a_vertex_csv(bare_face, tmp_path):
    f = tmp_path / "kp.csv"
    f.write_text("label,vertex\n" + "".join(f"{l},{e['vertex'] if e['vertex'] is not None else ''}\n"
                                             for l, e in MP.items()))
    assert main(["author", str(bare_face), "--mesh", "/Face/Face", "--keypoints", str(f)]) == 0
    assert usdio.read_rig(usdio.open_stage(bare_face)).keypoints["K"].binding.vertex_indices == (14,)


def test_the_same_face_in_z_up_metres_on_a_moved_parent_gets_the_same_face_frame_numbers(tmp_path, canonical_face):
    a, b = tmp_path / "a.usda", tmp_path / "b.usda"
    rig_a = samplefaces.write_face_asset(a, canonical_face, name="A")
    rig_b = samplefaces.write_face_asset(b, canonical_face, name="B",
                                         placement=samplefaces.Placement("Z", 1.0, (3.0, -2.0, 1.0), 35.0))
    assert np.allclose(rig_b.neutral() * 100.0, rig_a.neutral(), atol=1e-4)


def test_author_to_a_new_layer_leaves_the_asset_untouched(bare_face, tmp_path):
    before = digest(bare_face)
    out = tmp_path / "rig.usda"
    assert main(["author", str(bare_face), "--mesh", "/Face/Face", "--profile", "mediapipe468", "-o", str(out)]) == 0
    assert digest(bare_face) == before
    assert usdio.read_rig(usdio.open_stage(out)).path == "/Face/SmileRig"


def test_re_authoring_a_rig_keeps_and_refits_its_smile_sets(hero):
    assert main(["author", str(hero), "--mesh", "/Hero/Face", "--profile", "mediapipe468"]) == 0
    rig = usdio.read_rig(usdio.open_stage(hero))
    assert set(rig.smiles) == {"knowing", "paper_table4"}


def test_measure_table4_into_a_face(hero, capsys):
    assert main(["measure", str(SAMPLES / "paper_table4.csv"), "--smile", "warm", "--into", str(hero)]) == 0
    s = usdio.read_rig(usdio.open_stage(hero)).smiles["warm"]
    assert s.provenance.method == "measured" and np.allclose(s.rotation, (-20.42, -10.82, 15.21))


def test_measure_from_two_rigged_assets_with_a_posed_head(tmp_path, canonical_face):
    from usdsmile.core import frame as ff
    from usdsmile.core import rotation

    neutral, smiling = tmp_path / "n.usda", tmp_path / "s.usda"
    rig = samplefaces.write_face_asset(neutral, canonical_face, name="F")
    pts = ff.to_face(canonical_face.points, rig.frame)
    moved = pts.copy()
    moved[14] += [0.0, -0.8, 0.1]  # lower lip (K) drops
    posed = rotation.pose(moved, (5.0, -10.0, 3.0))
    face2 = samplefaces.FaceMesh(ff.to_mesh(posed, rig.frame), canonical_face.triangles, None)
    samplefaces.write_face_asset(smiling, face2, name="F")
    assert main(["measure", str(neutral), str(smiling), "--smile", "surprised", "--into", str(neutral),
                 "--rotation", "5,-10,3", "--posed"]) == 0
    s = usdio.read_rig(usdio.open_stage(neutral)).smiles["surprised"]
    k = s.labels.index("K")
    assert np.allclose(s.smiling[k] - rig.keypoints["K"].neutral, [0, -0.8, 0.1], atol=1e-5)
    others = [i for i, l in enumerate(s.labels) if l not in ("K", "LH", "RH")]
    assert np.abs(s.parameters[others]).max() < 1e-5


# ------------------------------------------------------------------- bad input


def _one_line(err: str) -> str:
    lines = [l for l in err.strip().splitlines() if l.strip()]
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


@pytest.mark.parametrize("args, code, needle", [
    (["--mesh", "/Face/Nope", "--profile", "mediapipe468"], 1, "</Face/Nope>: no prim there"),
    (["--mesh", "/Face", "--profile", "mediapipe468"], 1, "</Face>: is a Xform, not a Mesh"),
    (["--mesh", "/Face/Face", "--profile", "bogus"], 2, "invalid choice"),
])
def test_author_bad_mesh_paths(bare_face, args, code, needle):
    before = digest(bare_face)
    proc = run_cli("author", bare_face, *args)
    assert proc.returncode == code
    assert needle in proc.stderr
    if code == 1:
        _one_line(proc.stderr)
    assert digest(bare_face) == before


@pytest.mark.parametrize("content, needle", [
    ("label,vertex\nLA,336\n", "key points missing: LB"),
    ("label,vertex\nLA,336\nLA,334\n", "line 3: key point LA is given twice"),
    ("label,x,y,z\nLA,1,nan,2\n", "line 2: 'nan' is not finite"),
    ("name,idx\nLA,336\n", "line 1: columns 'name,idx' are not"),
    ("label,vertex\nLA,99999\n", "vertex 99999 is past the mesh"),
    ("label,vertex\nZZ,1\n", "key points missing: LA"),
])
def test_author_bad_keypoint_files_name_file_and_line(bare_face, tmp_path, content, needle):
    f = tmp_path / "kp.csv"
    f.write_text(content)
    before = digest(bare_face)
    proc = run_cli("author", bare_face, "--mesh", "/Face/Face", "--keypoints", f)
    assert proc.returncode == 1, proc.stderr
    line = _one_line(proc.stderr)
    assert needle in line and "kp.csv" in line
    assert digest(bare_face) == before


def test_author_on_a_missing_or_unreadable_file(tmp_path):
    proc = run_cli("author", tmp_path / "none.usda", "--mesh", "/F", "--profile", "mediapipe468")
    assert proc.returncode == 1 and _one_line(proc.stderr).endswith("none.usda: no such file")
    junk = tmp_path / "junk.usda"
    junk.write_bytes(b"\x00\x01 not usd at all")
    proc = run_cli("author", junk, "--mesh", "/F", "--profile", "mediapipe468")
    assert proc.returncode == 1 and "cannot open as USD" in _one_line(proc.stderr)
    assert junk.read_bytes() == b"\x00\x01 not usd at all"


def test_author_refuses_coincident_key_points(bare_face, tmp_path):
    f = tmp_path / "kp.csv"
    rows = {l: e["vertex"] for l, e in MP.items()}
    rows["LB"] = rows["LA"]
    f.write_text("label,vertex\n" + "".join(f"{l},{'' if v is None else v}\n" for l, v in rows.items()))
    proc = run_cli("author", bare_face, "--mesh", "/Face/Face", "--keypoints", f)
    assert proc.returncode == 1 and "LA and LB are at the same place" in _one_line(proc.stderr)


def test_author_dry_run_and_rig_path(bare_face, capsys):
    before = digest(bare_face)
    assert main(["author", str(bare_face), "--mesh", "/Face/Face", "--profile", "mediapipe468",
                 "--rig", "/Face/Rigs/Smile", "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert "would write" in out and 'def SmileRig_1 "Smile"' in out
    assert digest(bare_face) == before
    assert main(["author", str(bare_face), "--mesh", "/Face/Face", "--profile", "mediapipe468",
                 "--rig", "/Face/Rigs/Smile", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["rig"] == "/Face/Rigs/Smile"
    assert usdio.read_rig(usdio.open_stage(bare_face)).path == "/Face/Rigs/Smile"


def test_measure_strict_paper_refuses_near_zero_denominators(hero):
    before = digest(hero)
    proc = run_cli("measure", SAMPLES / "paper_table4.csv", "--smile", "warm", "--mode", "paper",
                   "--strict-paper", "--into", hero)
    assert proc.returncode == 1 and "LD.y" in _one_line(proc.stderr)
    assert digest(hero) == before


def test_measure_dry_run_json_and_rotation_order(hero, capsys):
    before = digest(hero)
    assert main(["measure", str(SAMPLES / "paper_table4.csv"), "--smile", "warm", "--into", str(hero),
                 "--rotation", "1,2,3", "--rotation-order", "ZYX", "--dry-run", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["written"] is None and doc["rotation"] == [1.0, 2.0, 3.0]
    assert digest(hero) == before
    assert main(["measure", str(SAMPLES / "paper_table4.csv"), "--smile", "warm", "--into", str(hero),
                 "--rotation-order", "ZYX", "--notes", "from the paper"]) == 0
    s = usdio.read_rig(usdio.open_stage(hero)).smiles["warm"]
    assert s.rotation_order == "ZYX" and s.provenance.notes == "from the paper"


def test_polygon_meshes_are_fan_triangulated_as_meshops_does(tmp_path):
    from pxr import Usd, UsdGeom

    from usdsmile.mesh import topology

    stage = Usd.Stage.CreateInMemory()
    mesh = UsdGeom.Mesh.Define(stage, "/Quad")
    mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (2, 1, 0)])
    mesh.CreateFaceVertexCountsAttr([4, 4])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2, 3, 1, 4, 5, 2])
    data = usdio.read_mesh(stage, "/Quad")
    tris, faces = topology.triangulate([4, 4], [0, 1, 2, 3, 1, 4, 5, 2])
    assert data.triangles.tolist() == tris.tolist() == [[0, 1, 2], [0, 2, 3], [1, 4, 5], [1, 5, 2]]
    assert data.triangle_faces().tolist() == faces.tolist() == [0, 0, 1, 1]
    mesh.GetFaceVertexCountsAttr().Set([2, 6])
    from usdsmile.core.errors import AssetError

    with pytest.raises(AssetError, match="face 0 has fewer than 3 vertices"):
        usdio.read_mesh(stage, "/Quad")
