"""Writing a bake into a stage: UsdSkel blend shapes and joints, point samples, xform ops.

The motion itself (offsets, head and gaze turns over the timeline) is computed by
:mod:`usdsmile.bake`; this module carries it into the stage's spaces (row-vector 4x4
transforms) and authors the prims and time samples.
"""

from __future__ import annotations

import numpy as np

from usdsmile.core import frame as face_frame
from usdsmile.core import timing
from usdsmile.core.errors import AssetError
from usdsmile.core.model import FaceRig
from usdsmile.core.rotation import gaze_rotations
from usdsmile.mesh import shapes
from usdsmile.usd import attachments
from usdsmile.usd import skel as skelio
from usdsmile.usd.spaces import (
    GAZE_OP,
    head_ops,
    local_to_world,
    op,
    point_into,
    quat_samples,
    quats_wxyz,
    rotation_into,
    sample_points,
    set_order,
    xform_cache,
)



def eye_centre_face(cache, rig: FaceRig, mesh_l2w: np.ndarray, eye) -> np.ndarray:
    """The eyeball's centre (the ``eye`` prim's origin) in the face frame of ``rig``, whose
    mesh's local-to-world matrix is ``mesh_l2w`` (the centre the gaze turns about)."""
    centre_mesh = point_into(local_to_world(cache, eye) @ np.linalg.inv(mesh_l2w), np.zeros(3))[:3]
    return face_frame.to_face(centre_mesh[None], rig.frame)[0]


def mesh_rotations(rig: FaceRig, face_rotations: np.ndarray) -> np.ndarray:
    """Face-frame column rotations -> mesh-local row-vector rotations (f, 3, 3)."""
    a = np.asarray(rig.frame, dtype=np.float64)[:3, :3]
    return a.T @ np.swapaxes(face_rotations, 1, 2) @ a


def write_time_metadata(stage, tl: timing.Timeline) -> None:
    stage.SetTimeCodesPerSecond(tl.fps)
    stage.SetFramesPerSecond(tl.fps)
    stage.SetStartTimeCode(float(tl.start))
    stage.SetEndTimeCode(float(tl.end))


def write_skel(stage, rig, mesh, tl, offsets, size, head_mesh, pivot_mesh, result, jaws=None) -> None:
    mesh_prim = stage.GetPrimAtPath(mesh.path)
    root = skelio.skel_root_of(stage, mesh.path)
    root_path = str(root.GetPath())
    cache = xform_cache()
    geom_bind = local_to_world(cache, mesh_prim) @ np.linalg.inv(local_to_world(cache, root))  # mesh -> skel space
    skel_path = f"{root_path}/{skelio.SKELETON_NAME}"
    anim_path = f"{skel_path}/{skelio.ANIMATION_NAME}"
    for path, kind in ((skel_path, "Skeleton"), (anim_path, "SkelAnimation")):
        existing = stage.GetPrimAtPath(path)
        if existing and existing.GetTypeName() not in ("", kind):
            raise AssetError(f"a {existing.GetTypeName()} is in the way of the bake's {kind}", prim=path)
    skelio.ensure_skel_root(stage, mesh.path)
    pivot_skel = point_into(geom_bind, pivot_mesh)[:3]
    rest = np.eye(4)
    rest[3, :3] = pivot_skel
    skelio.write_skeleton(stage, skel_path, [skelio.HEAD_JOINT], [rest], [rest])
    head_skel = rotation_into(geom_bind, head_mesh, what="skeleton space", prim=mesh.path)
    quats = quats_wxyz(head_skel)[:, None, :]
    for name in tl.smiles:
        _, result.moving_points[name] = skelio.write_blend_shape(stage, mesh.path, name, offsets[name], size)
    skelio.write_animation(stage, anim_path, [skelio.HEAD_JOINT], list(tl.smiles), tl.frames,
                           tl.weights, quats, [pivot_skel], [(1.0, 1.0, 1.0)])
    skelio.bind_rigidly(stage, mesh.path, skel_path, geom_bind)
    attachments.bake_skel(stage, rig, list(tl.smiles), offsets, size, skel_path, root, result, jaws)
    skelio.set_animation_source(stage, skel_path, anim_path)
    result.prims.update(skel_root=root_path, skeleton=skel_path, animation=anim_path, mesh=mesh.path,
                        **{f"blend_shape:{n}": skelio.shape_path(mesh.path, n) for n in tl.smiles})


def write_points(stage, rig, mesh, tl, offsets, size, head_mesh, pivot_mesh, result, jaws=None) -> None:
    from pxr import UsdGeom

    geom = UsdGeom.Mesh(stage.GetPrimAtPath(mesh.path))
    base = mesh.points.astype(np.float32)
    dense = np.stack([offsets[n] for n in tl.smiles]).astype(np.float32)  # (s, n, 3)
    sample_points(geom, base, dense, tl)
    for name in tl.smiles:
        result.moving_points[name] = int(len(shapes.moving_points(offsets[name], size)))
    prim = geom.GetPrim()
    set_order(prim, [], head_ops(prim, pivot_mesh, quats_wxyz(head_mesh), tl.frames))
    result.prims.update(mesh=mesh.path, head=mesh.path)
    attachments.bake_points(stage, rig, tl, offsets, head_mesh, pivot_mesh, result, jaws)


def eye_prims(stage, rig: FaceRig) -> list[tuple[str, object]]:
    """(pupil label, eye prim) for key points bound ``eye`` to an Xformable prim."""
    from pxr import UsdGeom

    out = []
    for label in rig.labels:
        b = rig.keypoints[label].binding
        if b.kind == "eye" and b.eye:
            prim = stage.GetPrimAtPath(b.eye)
            if not prim or not prim.IsA(UsdGeom.Xformable):
                raise AssetError(f"{label}'s eye is not a transformable prim", file=rig.file,
                                 prim=b.eye)
            out.append((label, prim))
    return out


def write_eyes(stage, rig, mo, tl, head_mesh, pivot_mesh, result) -> None:
    """Eyes: the head rotation (parent space, prepended) and the gaze (own space, appended)."""
    eyes = eye_prims(stage, rig)
    if not eyes:
        return
    cache = xform_cache()
    mesh_l2w = local_to_world(cache, stage.GetPrimAtPath(rig.mesh))
    for label, prim in eyes:
        to_eye = mesh_l2w @ np.linalg.inv(local_to_world(cache, prim))  # mesh-local -> eye-local
        centre_face = eye_centre_face(cache, rig, mesh_l2w, prim)
        smiling = {n: mo.smiling[n][label] for n in tl.smiles if label in mo.smiling[n]}
        gaze_face = gaze_rotations(tl, centre_face, rig.keypoints[label].neutral, smiling)
        gaze_eye = rotation_into(to_eye, mesh_rotations(rig, gaze_face), what="eye", prim=str(prim.GetPath()))
        parent = prim.GetParent()
        to_parent = mesh_l2w @ np.linalg.inv(local_to_world(cache, parent)) if parent.GetPath().pathElementCount else mesh_l2w
        head_parent = rotation_into(to_parent, head_mesh, what="eye's parent", prim=str(prim.GetPath()))
        head = head_ops(prim, point_into(to_parent, pivot_mesh)[:3], quats_wxyz(head_parent), tl.frames)
        gaze = op(prim, "orient", GAZE_OP)
        quat_samples(gaze, quats_wxyz(gaze_eye), tl.frames)
        set_order(prim, head, [gaze])
        result.eyes.append(str(prim.GetPath()))
