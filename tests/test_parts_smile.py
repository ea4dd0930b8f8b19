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
from usdsmile.mesh import attach, shapes
from usdsmile.transfer import transfer
from usdsmile.usd import attachments, usdio
from usdsmile.usd import skel as skelio

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "samples"
RIGID = ("/ICTFace/Teeth", "/ICTFace/GumsAndTongue")
EYES = ("/ICTFace/EyeballLeft", "/ICTFace/EyeballRight")
ON_SKIN = ("EyelashesLeft", "EyelashesRight", "EyeOcclusionLeft", "EyeOcclusionRight")


@pytest.fixture(scope="module")
def smiled(tmp_path_factory):
    """hero's knowing on the ICT sample; the sample's duchenne on two other ICT identities."""
    folder = tmp_path_factory.mktemp("parts_smile")
    sample = folder / "ict_face.usda"
    shutil.copy(SAMPLES / "ict_face.usda", sample)
    out = {"sample": (sample, "knowing", transfer(SAMPLES / "hero.usda", sample, "knowing"))}
    for identity in ("wide", "mixed"):
        path = ict_face(folder, identity, smile=False)
        out[identity] = (path, "duchenne", transfer(SAMPLES / "ict_face.usda", path, "duchenne"))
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
    assert len(surface) == 6 and set(result.attached[smile]) == {a.mesh for a in surface}
    for att in surface:
        mesh, rest = attachments.skin_space_points(stage, rig, att.mesh, topology=False)
        shape = skelio.read_blend_shape(stage, att.mesh, smile, len(mesh.points))
        # the shape is the binding evaluated on the deformed skin (float32 offsets)
        want = attach.evaluate_surface(att.binding, skin.points + off, skin.triangles) - rest
        assert np.abs(shape - want).max() <= 1e-6 * size, att.mesh
        if att.mesh.rpartition("/")[2] in ON_SKIN:  # points on the lid go with the lid
            on = attach.closest_triangles(skin.points, skin.triangles, rest)[3] <= attach.ROOT_DISTANCE * size
            foot = np.einsum("mk,mkc->mc", att.binding.barycentric, off[att.binding.vertices])
            lid = np.linalg.norm(foot[on], axis=1).max()
            assert lid > 0.01 * size  # the smile moves the lids
            assert np.linalg.norm(shape[on] - foot[on], axis=1).max() <= 0.05 * lid, att.mesh


@pytest.mark.parametrize("face", ["sample", "wide"])
def test_eyes_and_teeth_get_no_shape(smiled, face):
    path, smile, _ = smiled[face]
    stage = usdio.open_stage(path)
    for mesh in RIGID + EYES:
        assert not stage.GetPrimAtPath(skelio.shape_path(mesh, smile)), mesh


@pytest.fixture(scope="module")
def baked(smiled):
    path, smile, _ = smiled["sample"]
    return path, smile, bk.bake(path, smile), bk.bake(path, smile, as_="points", out=path.with_name("pts.usda"))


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


def test_usdskel_evaluates_the_bake_to_the_transfers_shapes_on_every_mesh(baked):
    path, smile, skel, _ = baked
    seg = skel.segments[0]
    apex = seg["apex"]
    meshes = ["/ICTFace/Skin", "/ICTFace/EyelashesLeft", "/ICTFace/EyeOcclusionRight", *RIGID]
    got = _skinned(Path(skel.written[0]), meshes, [1.0, float(apex)])
    size = shapes.face_size(_read(path)[1])
    for mesh in meshes:
        assert np.abs(got[float(apex)][mesh] - _expected(path, smile, mesh, 1.0)).max() <= 1e-4 * size, mesh
        assert np.abs(got[1.0][mesh] - _expected(path, smile, mesh, 0.0)).max() <= 1e-4 * size, mesh


def test_the_point_bake_gives_the_same_on_every_mesh(baked):
    from pxr import Usd

    path, smile, skel, points = baked
    stage = Usd.Stage.Open(points.written[0])
    apex = float(skel.segments[0]["apex"])
    size = shapes.face_size(_read(path)[1])
    for mesh in ["/ICTFace/Skin", "/ICTFace/EyelashesRight", "/ICTFace/LacrimalFluidLeft", *RIGID]:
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


def test_inspect_draws_the_attached_meshes_posed_like_the_skin(smiled, tmp_path):
    from usdsmile.core.frame import to_face
    from usdsmile.preview import scene

    path, smile, _ = smiled["sample"]
    face = scene.load_face(path)
    assert len(face.parts) == 12
    neutral, smiling = scene.neutral_panel(face), scene.smiling_panel(face, smile, pose=False)
    assert len(neutral.parts) == len(smiling.parts) == 12
    stage, rig, skin = _read(path)
    off = skelio.read_blend_shape(stage, rig.mesh, smile, len(skin.points))
    for part, (pts, _, _) in zip(face.parts, smiling.parts):
        name = part.attachment.mesh
        if part.mode == "surface":  # drawn where the transfer's shape puts it
            mesh = usdio.read_mesh(stage, name, topology=False)
            want = mesh.points + skelio.read_blend_shape(stage, name, smile, len(mesh.points))
            assert np.abs(pts - to_face(want, rig.frame) / face.size).max() < 1e-5, name
        elif part.mode == "eye":  # turned about its centre by the gaze: same distances to it
            c = to_face(part.centre[None], rig.frame)[0] / face.size
            base = to_face(part.points, rig.frame) / face.size
            assert np.allclose(np.linalg.norm(pts - c, axis=1), np.linalg.norm(base - c, axis=1), atol=1e-9)
            assert np.abs(pts - base).max() > 1e-3  # knowing glances sideways
    out = tmp_path / "ict.png"
    from conftest import run_cli

    proc = run_cli("inspect", path, "--smile", smile, "-o", out)
    assert proc.returncode == 0 and out.stat().st_size > 10_000, proc.stderr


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


def test_a_binding_that_no_longer_fits_its_mesh_is_refused_in_one_line(tmp_path):
    from pxr import Sdf, Vt

    from conftest import digest, run_cli

    dst = tmp_path / "ict.usda"
    shutil.copy(SAMPLES / "ict_face.usda", dst)
    layer = Sdf.Layer.FindOrOpen(str(dst))
    attr = layer.GetAttributeAtPath("/ICTFace/SmileRig/EyelashesLeft.offsets")
    attr.default = Vt.Vec3dArray(list(attr.default)[:-1])
    layer.Save()
    before = digest(dst)
    proc = run_cli("transfer", SAMPLES / "hero.usda", dst, "--smile", "knowing")
    assert proc.returncode == 1 and digest(dst) == before
    line = proc.stderr.strip()
    assert "\n" not in line and "</ICTFace/SmileRig/EyelashesLeft>.skinVertices" in line and str(dst) in line, line
