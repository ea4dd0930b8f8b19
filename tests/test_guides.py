"""Guide-purpose preview prims (``author --guides``): the key points and the face frame in a viewport."""

from __future__ import annotations

import os

import numpy as np

from usdsmile.cli import main
from usdsmile.usd import guides, usdio
from usdsmile.validate import runner as validation


def _world(prim) -> np.ndarray:
    from pxr import Usd, UsdGeom

    return np.asarray(UsdGeom.XformCache(Usd.TimeCode.Default()).GetLocalToWorldTransform(prim))


def _check_guides(path) -> None:
    """The guides of the asset's rig are guide-purpose prims at its key points and on its face frame."""
    from pxr import UsdGeom

    stage = usdio.open_stage(path)
    rig = usdio.read_rig(stage)
    root = stage.GetPrimAtPath(f"{rig.path}/Guides")
    assert root and root.IsA(UsdGeom.Xform)
    points = UsdGeom.Points(stage.GetPrimAtPath(f"{rig.path}/Guides/KeyPoints"))
    curves = UsdGeom.BasisCurves(stage.GetPrimAtPath(f"{rig.path}/Guides/FaceFrame"))
    for gprim in (points, curves):
        assert UsdGeom.Imageable(gprim).ComputePurpose() == UsdGeom.Tokens.guide
    labels = list(points.GetPrim().GetAttribute("usdsmile:labels").Get())
    assert labels == ["O", *rig.labels]
    local = np.asarray(points.GetPointsAttr().Get(), dtype=np.float64)
    neutral = np.array([rig.keypoints[l].neutral for l in labels])
    size = float(np.ptp(neutral, axis=0).max())
    assert np.abs(local - neutral).max() <= 1e-6 * size  # float32 of the face-frame positions
    # in the world, each marker sits on the mesh where the key point is bound
    mesh = usdio.read_mesh(stage, rig.mesh)
    to_world = _world(points.GetPrim())
    world = np.c_[local, np.ones(len(local))] @ to_world
    bound = [i for i, l in enumerate(labels) if rig.keypoints[l].binding.on_mesh]
    mesh_world = _world(stage.GetPrimAtPath(rig.mesh))
    on_mesh = np.array([np.r_[rig.keypoints[labels[i]].binding.position(mesh.points), 1.0] for i in bound]) @ mesh_world
    scale = float(np.linalg.norm(to_world[0, :3]))  # the mesh's units in the world's
    assert np.abs(world[bound, :3] - on_mesh[:, :3]).max() <= 1e-4 * size * scale
    # the face frame: three curves from O along the frame's axes, one ES long
    ends = np.asarray(curves.GetPointsAttr().Get(), dtype=np.float64)
    assert list(curves.GetCurveVertexCountsAttr().Get()) == [2, 2, 2]
    axes = ends[1::2] - ends[0::2]
    assert np.allclose(ends[0::2], 0.0) and np.allclose(axes / np.linalg.norm(axes[0]), np.eye(3))


def test_author_guides_mark_the_key_points_and_the_face_frame_on_a_moved_z_up_asset(villain):
    before = {(f.rule, f.message) for f in validation.validate_file(os.fspath(villain)).findings}
    assert main(["author", str(villain), "--mesh", "/Villain/Face", "--profile", "mediapipe468", "--guides"]) == 0
    _check_guides(villain)
    stage = usdio.open_stage(villain)
    assert guides.present(stage, "/Villain/SmileRig")
    # preview only: validate sees the same asset as without them
    assert {(f.rule, f.message) for f in validation.validate_file(os.fspath(villain)).findings} == before


def test_guides_follow_the_key_points_when_the_rig_is_re_authored(villain, tmp_path):
    from pxr import Vt

    assert main(["author", str(villain), "--mesh", "/Villain/Face", "--profile", "mediapipe468", "--guides"]) == 0
    stage = usdio.open_stage(villain)
    was = np.asarray(stage.GetPrimAtPath("/Villain/SmileRig/Guides/KeyPoints").GetAttribute("points").Get())
    mesh = stage.GetPrimAtPath("/Villain/Face")
    pts = np.asarray(mesh.GetAttribute("points").Get(), dtype=np.float32)
    centre = pts.mean(axis=0)
    sculpted = (pts - centre) * np.array([1.15, 0.9, 1.0], np.float32) + centre  # a wider, shorter face
    mesh.GetAttribute("points").Set(Vt.Vec3fArray.FromNumpy(sculpted))
    stage.GetRootLayer().Save()
    assert main(["author", str(villain), "--mesh", "/Villain/Face", "--profile", "mediapipe468"]) == 0  # no --guides
    _check_guides(villain)
    stage = usdio.open_stage(villain)
    now = np.asarray(stage.GetPrimAtPath("/Villain/SmileRig/Guides/KeyPoints").GetAttribute("points").Get())
    assert np.abs(now - was).max() > 0.05 * np.ptp(was, axis=0).max()  # they moved with the key points


def test_commands_ignore_the_guides(hero, villain, tmp_path):
    assert main(["author", str(villain), "--mesh", "/Villain/Face", "--profile", "mediapipe468", "--guides"]) == 0
    assert main(["transfer", str(hero), str(villain), "--smile", "knowing"]) == 0
    assert main(["bake", str(villain), "--smile", "knowing", "-o", str(tmp_path / "baked.usda")]) == 0
    assert validation.validate_file(os.fspath(tmp_path / "baked.usda")).findings == []
    assert main(["upgrade", str(villain)]) == 0  # already current: the guides are not schema
    _check_guides(villain)
