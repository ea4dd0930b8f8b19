"""Smiles on multi-part rigs: transfer and bake on the ICT sample and on other ICT identities.

Key points land exactly on the deformed skin, surface-attached meshes follow the skin, eyes
and teeth stay rigid, and OpenUSD's own UsdSkel evaluation of the bake gives the transfer's
shapes on every mesh.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from ictfaces import ict_face

from usdsmile import bake as bk
from usdsmile.core import frame as face_frame
from usdsmile.core import rotation
from usdsmile.core.rotation import rotation_angle
from usdsmile.mesh import attach, shapes
from usdsmile.transfer import transfer
from usdsmile.usd import attachments, usdio
from usdsmile.usd import skel as skelio

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "samples"
RIGID = ("/ICTFace/UpperTeeth",)
JAW = ("/ICTFace/LowerTeeth", "/ICTFace/GumsAndTongue")
EYES = ("/ICTFace/EyeballLeft", "/ICTFace/EyeballRight")
ON_SKIN = ("EyelashesLeft", "EyelashesRight", "EyeOcclusionLeft", "EyeOcclusionRight")


@pytest.fixture(scope="module")
def smiled(tmp_path_factory):
    """hero's knowing on the ICT sample; the sample's duchenne on two other ICT identities."""
    folder = tmp_path_factory.mktemp("parts_smile")
    sample = folder / "ict_face.usda"
    shutil.copy(SAMPLES / "ict_face.usda", sample)
    shutil.copy(SAMPLES / "ict_face_arkit.usdc", folder)  # the sample's blend shapes, which it sublayers
    out = {"sample": (sample, "knowing", transfer(SAMPLES / "hero.usda", sample, "knowing"))}
    for identity in ("wide", "mixed"):
        path = ict_face(folder, identity, smile=False)
        out[identity] = (path, "duchenne", transfer(SAMPLES / "ict_face.usda", path, "duchenne"))
    # the paper's Table 4 smile opens the mouth: on the sample, and on an identity at +-3 SD
    opened = folder / "ict_open.usda"
    shutil.copy(SAMPLES / "ict_face.usda", opened)
    out["open"] = (opened, "paper_table4", transfer(SAMPLES / "hero.usda", opened, "paper_table4"))
    narrow = ict_face(folder, "narrow", smile=False)
    out["narrow open"] = (narrow, "paper_table4", transfer(SAMPLES / "hero.usda", narrow, "paper_table4"))
    return out


def _read(path):
    stage = usdio.open_stage(path)
    rig = usdio.read_rig(stage)
    return stage, rig, usdio.read_mesh(stage, rig.mesh)


@pytest.mark.parametrize("face", ["sample", "wide", "mixed"])
def test_key_points_are_exact_on_the_deformed_skin(smiled, face):
    path, smile, _ = smiled[face]
    stage, rig, skin = _read(path)
    off = skelio.read_blend_shape(stage, rig.mesh, smile, len(skin.points))
    smiling = shapes.smiling_positions(rig, rig.smiles[smile])
    size = shapes.face_size(rig)
    worst = 0.0
    for label in shapes.handle_labels(rig):
        got = face_frame.to_face(rig.keypoints[label].binding.position(skin.points + off)[None], rig.frame)[0]
        worst = max(worst, float(np.linalg.norm(got - smiling[label])) / size)
    print(face, "worst key point off its smiling position:", worst, "ES")
    assert worst <= 1e-6


@pytest.mark.parametrize("face", ["sample", "wide", "mixed"])
def test_attached_surface_meshes_follow_the_skin(smiled, face):
    path, smile, result = smiled[face]
    stage, rig, skin = _read(path)
    size = shapes.face_size(rig)
    off = skelio.read_blend_shape(stage, rig.mesh, smile, len(skin.points))
    atts = attachments.read_attachments(stage, rig)
    surface = [a for a in atts if a.mode == "surface"]
    balls = __import__("usdsmile.usd.anatomy", fromlist=["eyeballs"]).eyeballs(stage, rig)
    assert len(surface) == 6 and set(result.attached[smile]) == {a.mesh for a in surface}
    for att in surface:
        mesh, rest = attachments.skin_space_points(stage, rig, att.mesh, topology=False)
        shape = skelio.read_blend_shape(stage, att.mesh, smile, len(mesh.points))
        # the shape is the binding evaluated on the deformed skin, its points off the skin kept no
        # deeper in the eyeballs than on the neutral (tests/test_films.py; float32 offsets)
        want = attach.surface_offsets(att.binding, skin.points, off, balls, rig.frame,
                                      attach.ROOT_DISTANCE * size)
        assert np.abs(shape - want).max() <= 1e-6 * size, att.mesh
        if att.mesh.rpartition("/")[2] in ON_SKIN:  # points on the lid go with the lid
            on = attach.closest_triangles(skin.points, skin.triangles, rest)[3] <= attach.ROOT_DISTANCE * size
            foot = np.einsum("mk,mkc->mc", att.binding.barycentric, off[att.binding.vertices])
            lid = np.linalg.norm(foot[on], axis=1).max()
            assert lid > 0.01 * size  # the smile moves the lids
            assert np.linalg.norm(shape[on] - foot[on], axis=1).max() <= 0.05 * lid, att.mesh


@pytest.mark.parametrize("face", ["sample", "wide", "open"])
def test_eyes_and_upper_teeth_get_no_shape_nor_the_jaw_of_a_closed_mouth(smiled, face):
    path, smile, result = smiled[face]
    stage = usdio.open_stage(path)
    for mesh in RIGID + EYES + (JAW if face != "open" else ()):
        assert not stage.GetPrimAtPath(skelio.shape_path(mesh, smile)), mesh
        assert mesh not in result.attached[smile]


def _jaw_of(path, smile):
    """(stage, rig, the jaw's rigid motion from the face's own basis, face size, the hinge
    angle the anatomy turns the jaw by in the face's normalised frame)."""
    from usdsmile.mesh import jaw
    from usdsmile.usd import basis

    stage, rig, _ = _read(path)
    face_basis, _ = basis.asset_basis(stage, rig)
    an, hd = face_basis.anatomy, shapes.handle_displacements(rig, rig.smiles[smile])
    hinge = jaw.opening(an.keypoints, dict(zip(an.labels, hd * face_basis.scale)), an.pivot)[0]
    return stage, rig, attachments.jaw_motion(rig, rig.smiles[smile], face_basis), shapes.face_size(rig), hinge


@pytest.mark.parametrize("face", ["open", "narrow open"])
def test_an_open_mouth_turns_the_lower_teeth_rigidly_with_the_jaw(smiled, face):
    path, smile, result = smiled[face]
    stage, rig, motion, size, hinge = _jaw_of(path, smile)
    assert motion is not None and set(result.attached[smile]) >= set(JAW)
    r_jaw, _ = motion
    # the teeth: one rigid motion (float32 offsets), the jaw's, about the ear-to-ear axis
    mesh, rest = attachments.skin_space_points(stage, rig, "/ICTFace/LowerTeeth", topology=False)
    off = skelio.read_blend_shape(stage, "/ICTFace/LowerTeeth", smile, len(rest))
    a, b = face_frame.to_face(rest, rig.frame), face_frame.to_face(rest + off, rig.frame)
    r, t = attach.rigid_fit(a, b)
    residual = np.linalg.norm(a @ r.T + t - b, axis=1).max() / size
    angle = rotation_angle(r)
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    print(face, f"lower teeth: rigid residual {residual:.1e} ES, turned {np.degrees(angle):.2f} deg "
                f"(the jaw's {np.degrees(rotation_angle(r_jaw)):.2f}), moved "
                f"{np.linalg.norm(b - a, axis=1).max() / size:.3f} ES")
    assert residual <= 1e-6 and np.linalg.norm(b - a, axis=1).max() > 0.2 * size
    assert np.abs(r - r_jaw).max() <= 1e-6
    assert abs(axis[0]) / np.linalg.norm(axis) > 1 - 1e-9 and axis[0] > 0  # +X: the chin goes down
    assert np.degrees(angle) > 5 and abs(angle - hinge) <= 0.05 * hinge  # the hinge turn, in the face frame
    # the gums and tongue: the lower gums and tongue with the teeth, the upper gums still
    w = {a.mesh: a for a in attachments.read_attachments(stage, rig)}["/ICTFace/GumsAndTongue"].jaw_weights
    mesh, rest = attachments.skin_space_points(stage, rig, "/ICTFace/GumsAndTongue", topology=False)
    off = skelio.read_blend_shape(stage, "/ICTFace/GumsAndTongue", smile, len(rest))
    p = face_frame.to_face(rest, rig.frame)
    want = attach.jaw_offsets(p, motion, w)
    assert np.abs(face_frame.to_face(rest + off, rig.frame) - p - want).max() <= 1e-5 * size
    assert np.abs(off[w == 0]).max() == 0 and (w == 0).sum() > 1000 and (w >= 0.99).sum() > 1500


def test_a_closed_mouth_leaves_the_lower_teeth_where_they_are(smiled):
    for face in ("sample", "wide", "mixed"):
        path, smile, _ = smiled[face]
        assert _jaw_of(path, smile)[2] is None, face  # no jaw turn: nothing to write


def _bake(smiled, face):
    path, smile, _ = smiled[face]
    return path, smile, bk.bake(path, smile), bk.bake(path, smile, as_="points",
                                                      out=path.with_name(f"{path.stem}_pts.usda"))


@pytest.fixture(scope="module")
def baked(smiled):
    return _bake(smiled, "sample")


@pytest.fixture(scope="module")
def baked_open(smiled):
    """The open-mouth Table 4 smile baked on the sample: the jaw meshes have shapes."""
    return _bake(smiled, "open")


def _skinned(path, meshes, times):
    from pxr import Gf, Usd, UsdGeom, UsdSkel

    stage = Usd.Stage.Open(str(path))
    root = [UsdSkel.Root(p) for p in stage.Traverse() if p.IsA(UsdSkel.Root)][0]
    session = stage.GetSessionLayer()
    session.timeCodesPerSecond = stage.GetTimeCodesPerSecond()
    stage.SetEditTarget(session)
    assert UsdSkel.BakeSkinning(root, Gf.Interval(min(times), max(times)))
    return {t: {m: _world(stage, m, t) for m in meshes} for t in times}


def _world(stage, mesh_path, t):
    from pxr import UsdGeom

    prim = stage.GetPrimAtPath(mesh_path)
    p = np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get(t), dtype=np.float64)
    m = np.array(UsdGeom.XformCache(t).GetLocalToWorldTransform(prim))
    return np.c_[p, np.ones(len(p))] @ m[:, :3]


def _expected(path, smile, mesh_path, weight):
    """Independent of bake: rest + w * the mesh's own BlendShape, turned about O by the set's
    rotation slerped by w (mesh-local rotation through the skin's frame), in world space."""
    from pxr import UsdGeom
    from scipy.spatial.transform import Rotation

    stage, rig, _ = _read(path)
    mesh = usdio.read_mesh(stage, mesh_path, topology=False)
    off = skelio.read_blend_shape(stage, mesh_path, smile, len(mesh.points))
    off = np.zeros_like(mesh.points) if off is None else off
    s = rig.smiles[smile]
    r_face = Rotation.from_rotvec(weight * Rotation.from_matrix(
        rotation.matrix(s.rotation, s.rotation_order)).as_rotvec()).as_matrix()
    m_skin = np.array(UsdGeom.XformCache().GetLocalToWorldTransform(stage.GetPrimAtPath(rig.mesh)))
    m = np.array(UsdGeom.XformCache().GetLocalToWorldTransform(stage.GetPrimAtPath(mesh_path)))
    skin_local = np.c_[mesh.points + weight * off, np.ones(len(mesh.points))] @ (m @ np.linalg.inv(m_skin))[:, :3]
    a = rig.frame[:3, :3]
    pivot = rig.frame[3, :3]
    turned = (skin_local - pivot) @ (a.T @ r_face.T @ a) + pivot
    return np.c_[turned, np.ones(len(turned))] @ m_skin[:, :3]


@pytest.mark.parametrize("which", ["baked", "baked_open"])
def test_usdskel_evaluates_the_bake_to_the_transfers_shapes_on_every_mesh(request, which):
    path, smile, skel, _ = request.getfixturevalue(which)
    seg = skel.segments[0]
    apex = seg["apex"]
    meshes = ["/ICTFace/Skin", "/ICTFace/EyelashesLeft", "/ICTFace/EyeOcclusionRight", *RIGID, *JAW]
    got = _skinned(Path(skel.written[0]), meshes, [1.0, float(apex)])
    size = shapes.face_size(_read(path)[1])
    for mesh in meshes:
        assert np.abs(got[float(apex)][mesh] - _expected(path, smile, mesh, 1.0)).max() <= 1e-4 * size, mesh
        assert np.abs(got[1.0][mesh] - _expected(path, smile, mesh, 0.0)).max() <= 1e-4 * size, mesh


@pytest.mark.parametrize("which", ["baked", "baked_open"])
def test_the_point_bake_gives_the_same_on_every_mesh(request, which):
    from pxr import Usd

    path, smile, skel, points = request.getfixturevalue(which)
    stage = Usd.Stage.Open(points.written[0])
    apex = float(skel.segments[0]["apex"])
    size = shapes.face_size(_read(path)[1])
    for mesh in ["/ICTFace/Skin", "/ICTFace/EyelashesRight", "/ICTFace/LacrimalFluidLeft", *RIGID, *JAW]:
        assert np.abs(_world(stage, mesh, apex) - _expected(path, smile, mesh, 1.0)).max() <= 1e-4 * size, mesh


def test_eyes_and_teeth_stay_rigid_in_the_bake(baked):
    from scipy.spatial.distance import pdist

    path, smile, skel, _ = baked
    apex = float(skel.segments[0]["apex"])
    got = _skinned(Path(skel.written[0]), [*RIGID, *EYES], [1.0, apex])
    for mesh in [*RIGID, *EYES]:
        a, b = got[1.0][mesh], got[apex][mesh]
        sub = slice(None, None, max(1, len(a) // 600))
        assert np.abs(pdist(a[sub]) - pdist(b[sub])).max() < 1e-4, mesh  # rigid: distances kept
    assert any(np.abs(got[1.0][m] - got[apex][m]).max() > 0.05 for m in EYES)  # the gaze and head turn them


def test_usdskel_turns_the_lower_teeth_with_the_jaw_and_leaves_the_upper_teeth(baked_open):
    """UsdSkel's own evaluation of the open-mouth bake: the lower teeth stay rigid and turn
    against the upper teeth by the jaw's rotation; the upper teeth move with the head only."""
    path, smile, skel, _ = baked_open
    apex = float(skel.segments[0]["apex"])
    teeth = ["/ICTFace/UpperTeeth", "/ICTFace/LowerTeeth"]
    got = _skinned(Path(skel.written[0]), teeth, [1.0, apex])
    stage, rig, motion, size, _ = _jaw_of(path, smile)
    # the upper teeth: the head's motion (a rigid one); the lower teeth relative to it: the jaw's
    r_up, t_up = attach.rigid_fit(got[1.0][teeth[0]], got[apex][teeth[0]])
    up = np.linalg.norm(got[1.0][teeth[0]] @ r_up.T + t_up - got[apex][teeth[0]], axis=1).max()
    low_rest, low = got[1.0][teeth[1]], got[apex][teeth[1]]
    head_only = low_rest @ r_up.T + t_up
    r, t = attach.rigid_fit(head_only, low)
    low_res = np.linalg.norm(head_only @ r.T + t - low, axis=1).max()
    print(f"bake: upper teeth rigid to {up / size:.1e} ES, lower teeth to {low_res / size:.1e} ES, turned "
          f"{np.degrees(rotation_angle(r)):.2f} deg against the upper (the jaw: "
          f"{np.degrees(rotation_angle(motion[0])):.2f})")
    assert up <= 1e-5 * size and low_res <= 1e-5 * size
    assert abs(rotation_angle(r) - rotation_angle(motion[0])) <= 1e-4
    assert np.linalg.norm(low - head_only, axis=1).max() > 0.2 * size


def test_inspect_draws_the_attached_meshes_posed_like_the_skin(smiled, tmp_path):
    from usdsmile.core.frame import to_face
    from usdsmile.preview import scene

    for which in ("sample", "open"):
        _inspected(smiled, which)
    path, smile, _ = smiled["open"]
    out = tmp_path / "ict.png"
    from conftest import run_cli

    proc = run_cli("inspect", path, "--smile", smile, "-o", out)
    assert proc.returncode == 0 and out.stat().st_size > 10_000, proc.stderr


def _inspected(smiled, which):
    from usdsmile.core.frame import to_face
    from usdsmile.preview import scene

    path, smile, _ = smiled[which]
    face = scene.load_face(path)
    assert len(face.parts) == 13
    neutral, smiling = scene.neutral_panel(face), scene.smiling_panel(face, smile, pose=False)
    assert len(neutral.parts) == len(smiling.parts) == 13
    stage, rig, skin = _read(path)
    off = skelio.read_blend_shape(stage, rig.mesh, smile, len(skin.points))
    for part, (pts, _, _) in zip(face.parts, smiling.parts):
        name = part.attachment.mesh
        if part.mode in ("surface", "jaw", "rigid"):  # drawn where the transfer's shape puts it
            mesh = usdio.read_mesh(stage, name, topology=False)
            shape = skelio.read_blend_shape(stage, name, smile, len(mesh.points))
            assert (shape is not None) == (part.mode == "surface" or (part.mode == "jaw" and which == "open")), name
            want = mesh.points + (0 if shape is None else shape)
            m = attachments.to_skin(stage, rig.mesh, name)
            want = want @ m[:3, :3] + m[3, :3]
            assert np.abs(pts - to_face(want, rig.frame) / face.size).max() < 1e-5, name
        elif part.mode == "eye":  # turned about its centre by the gaze: same distances to it
            c = to_face(part.centre[None], rig.frame)[0] / face.size
            base = to_face(part.points, rig.frame) / face.size
            assert np.allclose(np.linalg.norm(pts - c, axis=1), np.linalg.norm(base - c, axis=1), atol=1e-9)
            if which == "sample":
                assert np.abs(pts - base).max() > 1e-3  # knowing glances sideways


def test_validate_passes_the_transfer_and_bake_and_finds_a_mesh_left_behind(smiled, baked, tmp_path):
    from pxr import Sdf, Usd

    from conftest import run_cli

    path, smile, skel, points = baked
    proc = run_cli("validate", path, skel.written[0], points.written[0], "--json")
    assert proc.returncode == 0, proc.stdout
    broken = tmp_path / "left_behind.usda"
    shutil.copy(path, broken)
    layer = Sdf.Layer.FindOrOpen(str(broken))
    Usd.Stage.Open(layer).RemovePrim(f"/ICTFace/EyelashesLeft/Smile_{smile}")
    layer.Save()
    proc = run_cli("validate", broken)
    assert proc.returncode == 1 and "[attachment-follows]" in proc.stdout
    assert f"/ICTFace/EyelashesLeft has no BlendShape for smile {smile}" in proc.stdout


def test_validate_finds_lower_teeth_left_behind_or_bent_by_an_open_mouth(baked_open, tmp_path):
    from pxr import Sdf, Usd, Vt

    from conftest import run_cli

    path, smile, skel, points = baked_open
    proc = run_cli("validate", path, skel.written[0], points.written[0])
    assert proc.returncode == 0, proc.stdout
    shape = f"/ICTFace/LowerTeeth/Smile_{smile}"
    left, bent = tmp_path / "left.usda", tmp_path / "bent.usda"
    for p in (left, bent):
        shutil.copy(path, p)
    layer = Sdf.Layer.FindOrOpen(str(left))
    Usd.Stage.Open(layer).RemovePrim(shape)
    layer.Save()
    proc = run_cli("validate", left)
    assert proc.returncode == 1 and "[attachment-follows]" in proc.stdout
    assert f"/ICTFace/LowerTeeth has no BlendShape for smile {smile}: it stays behind while the jaw opens" in proc.stdout
    layer = Sdf.Layer.FindOrOpen(str(bent))
    attr = layer.GetAttributeAtPath(f"{shape}.offsets")
    off = np.array(attr.default, dtype=np.float32)
    off[: len(off) // 2] *= 0.5  # half the teeth go half-way: no rigid motion
    attr.default = Vt.Vec3fArray.FromNumpy(off)
    layer.Save()
    proc = run_cli("validate", bent)
    assert proc.returncode == 1 and "does not ride on the jaw: it is no rigid motion" in proc.stdout, proc.stdout


def test_a_binding_that_no_longer_fits_its_mesh_is_refused_in_one_line(tmp_path):
    from pxr import Sdf, Vt

    from conftest import digest, run_cli

    dst = tmp_path / "ict.usda"
    shutil.copy(SAMPLES / "ict_face.usda", dst)
    shutil.copy(SAMPLES / "ict_face_arkit.usdc", tmp_path)
    layer = Sdf.Layer.FindOrOpen(str(dst))
    attr = layer.GetAttributeAtPath("/ICTFace/SmileRig/EyelashesLeft.offsets")
    attr.default = Vt.Vec3dArray(list(attr.default)[:-1])
    layer.Save()
    before = digest(dst)
    proc = run_cli("transfer", SAMPLES / "hero.usda", dst, "--smile", "knowing")
    assert proc.returncode == 1 and digest(dst) == before
    line = proc.stderr.strip()
    assert "\n" not in line and "</ICTFace/SmileRig/EyelashesLeft>.skinVertices" in line and str(dst) in line, line
