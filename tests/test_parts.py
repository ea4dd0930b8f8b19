"""Multi-part rigs: the ICT production sample, its attachments and their binding maths.

ICT-FaceKit's own expression shapes are the reference: in them the lashes and the eye
occlusion move with the lid skin they lie on exactly (samples/source/ict/README.md).
"""

from __future__ import annotations

import shutil
import subprocess
import sys

import numpy as np
import pytest
from ictfaces import build_ict, ict_data, ict_face, ict_points, part_range, skin_range

from usdsmile.core.frame import to_face
from usdsmile.mesh import attach, shapes
from usdsmile.usd import attachments, spaces, usdio

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "samples" / "ict_face.usda"
LID_SHAPES = ("eyeBlink_L", "eyeBlink_R", "eyeSquint_L", "eyeSquint_R", "eyeWide_L", "eyeWide_R",
              "cheekSquint_L", "cheekSquint_R")
ON_SKIN = ("EyelashesLeft", "EyelashesRight", "EyeOcclusionLeft", "EyeOcclusionRight")
#: ICT's own smiles (FACS combinations of its shapes): Duchenne (AU6 + AU12), a squinting
#: smile (AU7 + AU12), a smile with the lids half closed (AU45 at 0.5 + AU12)
SMILES = {"duchenne": {"cheekSquint_L": 1.0, "cheekSquint_R": 1.0, "mouthSmile_L": 1.0, "mouthSmile_R": 1.0},
          "squinting": {"eyeSquint_L": 1.0, "eyeSquint_R": 1.0, "mouthSmile_L": 1.0, "mouthSmile_R": 1.0},
          "half-lidded": {"eyeBlink_L": 0.5, "eyeBlink_R": 0.5, "mouthSmile_L": 1.0, "mouthSmile_R": 1.0}}


def test_the_ict_sample_is_what_build_ict_makes(tmp_path):
    out = tmp_path / "ict_face.usda"
    proc = subprocess.run([sys.executable, str(ROOT / "samples" / "build_ict.py"), "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    strip = lambda p: [l for l in p.read_text().splitlines() if "provenance:created" not in l]  # noqa: E731
    assert strip(out) == strip(SAMPLE), "samples/ict_face.usda is stale: run python samples/build_ict.py"
    shapes = "ict_face_arkit.usdc"  # its blend shapes (a binary sublayer): byte for byte
    assert (tmp_path / shapes).read_bytes() == (SAMPLE.parent / shapes).read_bytes(), f"samples/{shapes} is stale"


@pytest.fixture(scope="module")
def sample():
    stage = usdio.open_stage(SAMPLE)
    rig = usdio.read_rig(stage)
    return stage, rig, usdio.read_mesh(stage, rig.mesh), attachments.read_attachments(stage, rig)


def test_the_sample_is_a_studio_asset_y_up_cm_component_with_every_part_and_uvs(sample):
    from pxr import Kind, Usd, UsdGeom

    stage, rig, skin, atts = sample
    assert UsdGeom.GetStageUpAxis(stage) == "Y" and UsdGeom.GetStageMetersPerUnit(stage) == 0.01
    root = stage.GetDefaultPrim()
    assert Usd.ModelAPI(root).GetKind() == Kind.Tokens.component
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    subsets = [p for p in stage.Traverse() if p.IsA(UsdGeom.Subset)]
    names = {p.GetName() for p in meshes} | {p.GetName() for p in subsets}
    # every ICT part by its name, but Teeth, which is two meshes: the upper row and the lower (jaw) row
    parts = {build_ict().prim_name(n) for n in ict_data()["part_names"]} - {"Teeth"} | {"UpperTeeth", "LowerTeeth"}
    assert names >= parts and len(meshes) == 14
    data = ict_data()
    for prim in meshes:
        mesh = UsdGeom.Mesh(prim)
        st = UsdGeom.PrimvarsAPI(prim).GetPrimvar("st")
        assert st.GetInterpolation() == UsdGeom.Tokens.faceVarying
        assert len(st.ComputeFlattened()) == len(mesh.GetFaceVertexIndicesAttr().Get())
    counts = np.asarray(UsdGeom.Mesh(stage.GetPrimAtPath(rig.mesh)).GetFaceVertexCountsAttr().Get())
    assert (counts == 4).sum() == (data["face_vertex_counts"][: len(counts)] == 4).sum() > 0  # quads kept
    assert np.allclose(skin.points, data["neutral"][skin_range().start:skin_range().stop], atol=1e-6)
    assert {a.mesh.rpartition("/")[2]: a.mode for a in atts} == {
        "GumsAndTongue": "jaw", "UpperTeeth": "rigid", "LowerTeeth": "jaw", "EyeballLeft": "eye", "EyeballRight": "eye",
        "EyeBlendLeft": "rigid", "EyeBlendRight": "rigid",
        **{f"{p}{s}": "surface" for p in ("LacrimalFluid", "EyeOcclusion", "Eyelashes")
           for s in ("Left", "Right")}}


def test_the_sample_key_points_are_the_landmarks_with_the_subjects_left_at_plus_x(sample):
    stage, rig, skin, _ = sample
    lm = ict_data()["landmarks68"]
    pts = skin.points
    for label, marks in build_ict().KEYPOINT_LANDMARKS.items():
        b = rig.keypoints[label].binding
        want = pts[[int(lm[i]) for i in marks]].mean(axis=0)
        assert np.linalg.norm(b.position(pts) - want) < 0.05 * shapes.face_size(rig), label
    for l, r in (("LA", "RA"), ("LD", "RD"), ("LF", "RF"), ("LI", "RI"), ("LH", "RH")):
        assert rig.keypoints[l].neutral[0] > 0 > rig.keypoints[r].neutral[0]
    # pupils: bound to the eyeball prims, at the iris centres, in front of the eyeball's centre
    cache = spaces.xform_cache()
    for label, prim in (("LH", "/ICTFace/EyeballLeft"), ("RH", "/ICTFace/EyeballRight")):
        assert rig.keypoints[label].binding.kind == "eye" and rig.keypoints[label].binding.eye == prim
        centre = to_face(attachments.to_skin(stage, rig.mesh, prim, cache)[3:, :3], rig.frame)[0]
        assert rig.keypoints[label].neutral[2] > centre[2] + 0.3  # the iris: 4.6 mm in front of it


def test_the_sample_duchenne_set_is_measured_from_icts_au6_au12(sample, tmp_path):
    _, rig, _, _ = sample
    smile = rig.smiles["duchenne"]
    assert smile.provenance.method == "measured" and "cheekSquint" in smile.provenance.source
    # lip corners up and out, lower lids up (cheek raiser), nothing turns the head
    p = dict(zip(smile.labels, smile.parameters))
    assert p["LI"][1] > 0.05 and p["RI"][1] > 0.05 and p["LI"][0] > 0 > p["RI"][0]
    assert p["LG"][1] > 0 and p["RG"][1] > 0
    assert np.allclose(smile.rotation, 0)


def test_surface_bindings_give_back_the_attached_points_on_the_neutral_skin(sample):
    stage, rig, skin, atts = sample
    size = shapes.face_size(rig)
    for att in atts:
        if att.mode != "surface":
            continue
        _, pts = attachments.skin_space_points(stage, rig, att.mesh, topology=False)
        back = attach.evaluate_surface(att.binding, skin.points)
        assert np.abs(back - pts).max() < 1e-6 * size, att.mesh


def _follow_errors(path, identity):
    """For each on-skin part and ICT lid shape: (max error of the on-skin points against ICT's
    own shape, the lid's motion there)."""
    stage = usdio.open_stage(path)
    rig = usdio.read_rig(stage)
    skin = usdio.read_mesh(stage, rig.mesh)
    size = shapes.face_size(rig)
    atts = {a.mesh.rpartition("/")[2]: a for a in attachments.read_attachments(stage, rig)}
    s = skin_range()
    out = {}
    rests = {name: attachments.skin_space_points(stage, rig, atts[name].mesh, topology=False)[1] for name in ON_SKIN}
    on_skin = {name: att_distance(rests[name], skin) <= attach.ROOT_DISTANCE * size for name in ON_SKIN}
    from usdsmile.usd.anatomy import eyeballs

    balls = eyeballs(stage, rig)
    for shape in (*LID_SHAPES, *SMILES):
        moved = ict_points(identity, SMILES.get(shape, {shape: 1.0}))
        delta = moved - ict_points(identity)
        for name in ON_SKIN:
            att, r, rest, on = atts[name], part_range(name), rests[name], on_skin[name]
            # what transfer writes: films kept no deeper in the eyeballs than on the neutral
            ours = attach.surface_offsets(att.binding, skin.points, moved[s.start:s.stop] - skin.points, balls,
                                          rig.frame, attach.ROOT_DISTANCE * size)
            foot = np.einsum("mk,mkc->mc", att.binding.barycentric, delta[s.start:s.stop][att.binding.vertices])
            lid = np.linalg.norm(foot[on], axis=1).max()
            err = np.linalg.norm(ours[on] - delta[r.start:r.stop][on], axis=1).max()
            out[name, shape] = (err, lid, int(on.sum()))
    print(identity, "worst on-skin follow error / lid motion:",
          max(e / l for e, l, _ in out.values() if l > 0.01))
    return out


def att_distance(points, skin):
    return attach.closest_triangles(skin.points, skin.triangles, points)[3]


@pytest.mark.parametrize("identity", ["neutral", "wide", "narrow", "mixed"])
def test_lashes_and_occlusion_follow_the_lids_as_icts_own_shapes_do(tmp_path, identity):
    """On ICT's own lid shapes and smiles, on the sample's identity and three at +-3 SD: the
    lash roots and the occlusion's rim on the lid land where ICT's own shapes put them, to
    5 % of the lid's motion there (docs/transfer.md: the points off the skin, which ICT's
    artists turned by hand, are measured by bench/parts.py --follow)."""
    path = ict_face(tmp_path, identity, smile=False)
    for (name, shape), (err, lid, count) in _follow_errors(path, identity).items():
        assert count > 20, (name, count)
        if lid > 0.01:  # the other eye's shapes leave this lid where it is (float32 residue ~1e-5 cm)
            assert err <= 0.05 * lid, f"{identity} {name} {shape}: {err:.4f} cm off for a lid motion of {lid:.4f}"


def test_icts_own_lid_shapes_leave_the_eye_blend_where_it_is_so_the_sample_keeps_it_rigid():
    d = ict_data()
    names = list(d["expression_names"])
    for side in ("Left", "Right"):
        blend = part_range(f"EyeBlend{side}")
        lid = ict_points(None, None)  # the lid skin next to it: the closest skin points
        from scipy.spatial import cKDTree

        s = skin_range()
        near = cKDTree(lid[s.start:s.stop]).query(lid[blend.start:blend.stop])[1]
        for shape in ("eyeBlink", "eyeSquint", "eyeWide"):
            delta = d["expressions"][names.index(f"{shape}_{side[0]}")].astype(float)
            skin_motion = np.linalg.norm(delta[s.start:s.stop][near], axis=1).max()
            own = np.linalg.norm(delta[blend.start:blend.stop], axis=1).max()
            assert skin_motion > 0.1 and own < 0.01 * skin_motion, (side, shape, own, skin_motion)


def test_binding_a_mesh_far_from_every_surface_is_refused():
    skin = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    with pytest.raises(ValueError, match="point 1 is .* from the skin"):
        attach.bind_surface(skin, [[0, 1, 2]], [[0.2, 0.2, 0.01], [0.2, 0.2, 5.0]], None,
                            root_distance=0.001, max_distance=0.5)


def test_a_lash_on_a_turning_card_turns_with_it():
    # a square card turned 30 degrees about its edge: a point standing off it follows rigidly
    skin = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    tris = np.array([[0, 1, 2], [0, 2, 3]])
    lash = np.array([[0.5, 0.5, 0.0], [0.5, 0.5, 0.3], [0.5, 0.6, 0.6]])
    b = attach.bind_surface(skin, tris, lash, np.array([[0, 1, 2]]), root_distance=1e-6, max_distance=1.0)
    a = np.radians(30)
    r = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    assert np.allclose(attach.evaluate_surface(b, skin @ r.T), lash @ r.T, atol=1e-12)


def test_closest_triangles_is_exact_against_brute_force():
    from usdsmile.mesh.surface import closest_on_triangles

    rng = np.random.default_rng(7)
    pts = rng.normal(size=(300, 3))
    tris = rng.integers(0, 300, (500, 3))
    tris = tris[(tris[:, 0] != tris[:, 1]) & (tris[:, 1] != tris[:, 2]) & (tris[:, 0] != tris[:, 2])]
    q = rng.normal(size=(200, 3)) * 1.5
    _, _, _, dist = attach.closest_triangles(pts, tris, q, candidates=4)
    rep = np.repeat(q, len(tris), axis=0)
    f, _ = closest_on_triangles(rep, *(np.tile(pts[tris[:, i]], (len(q), 1)) for i in range(3)))
    assert np.allclose(dist, np.linalg.norm(f - rep, axis=1).reshape(len(q), -1).min(axis=1), atol=1e-12)


def test_proposals_by_name_and_geometry():
    ball = np.random.default_rng(1).normal(size=(200, 3))
    ball = 1.2 * ball / np.linalg.norm(ball, axis=1, keepdims=True) + [3.2, 3.5, 0]
    assert attach.propose("L_eye", ball, eye_separation=6.5, lip_y=-3.4)[:2] == ("eye", "LH")
    assert attach.propose("EyeballRight", ball - [6.4, 0, 0], eye_separation=6.5, lip_y=-3.4)[:2] == ("eye", "RH")
    low = np.array([[0, -5.0, 0], [1, -4.5, 0]])
    assert attach.propose("teeth", low, eye_separation=6.5, lip_y=-3.4)[0] == "jaw"
    assert attach.propose("upperTeeth", low, eye_separation=6.5, lip_y=-3.4)[0] == "rigid"
    assert attach.propose("Eyelashes_L", low, eye_separation=6.5, lip_y=-3.4)[0] == "surface"
    assert attach.propose("Hat", ball, eye_separation=6.5, lip_y=-3.4)[0] == "static"


@pytest.mark.parametrize("defect, expected", [
    (("/ICTFace/SmileRig/EyeballLeft.keyPoint", "LA"), "an eye attachment needs a pupil key point bound to an eye prim"),
    (("/ICTFace/SmileRig/LH.eye", "/ICTFace/Skin/Face"), "LH's eye prim /ICTFace/Skin/Face is not Xformable"),
    (("/ICTFace/SmileRig/UpperTeeth.mesh", "/ICTFace/NoSuchMesh"), "the attached mesh /ICTFace/NoSuchMesh does not exist"),
    (("/ICTFace/SmileRig/UpperTeeth.mesh", "/ICTFace/Skin"), "attaches the rig's own skin mesh to itself"),
    (("/ICTFace/SmileRig/EyelashesLeft.mode", "glued"), "unknown attachment mode 'glued'"),
])
def test_validate_reports_a_broken_attachment(tmp_path, defect, expected):
    from conftest import run_cli
    from pxr import Sdf

    asset = tmp_path / "ict.usda"
    shutil.copy(SAMPLE, asset)
    shutil.copy(SAMPLE.parent / "ict_face_arkit.usdc", tmp_path)  # its blend shapes, which it sublayers
    layer = Sdf.Layer.FindOrOpen(str(asset))
    where, value = defect
    spec = layer.GetObjectAtPath(where)
    if isinstance(spec, Sdf.RelationshipSpec):
        spec.targetPathList.explicitItems = [Sdf.Path(value)]
    else:
        spec.default = value
    layer.Save()
    proc = run_cli("validate", asset)
    assert proc.returncode == 1 and "[attachment-valid]" in proc.stdout and expected in proc.stdout, proc.stdout
