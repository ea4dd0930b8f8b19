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
from usdsmile.core.rotation import gaze_rotations, quat_from_matrix
from usdsmile.mesh import shapes
from usdsmile.usd import attachments
from usdsmile.usd import skel as skelio

PIVOT_OP, HEAD_OP, GAZE_OP = "smilePivot", "smileHead", "smileGaze"
#: how far from orthonormal a carried rotation may be
RIGID_TOL = 1e-6


# ---------------------------------------------------------------- space changes (row-vector 4x4)


def _rotation_into(space, rot_row: np.ndarray, *, what: str, prim: str | None = None) -> np.ndarray:
    """(f, 3, 3) row-vector rotations in mesh-local space, expressed in ``space``
    (``space`` = the 4x4 taking mesh-local points there)."""
    x3 = np.asarray(space, dtype=np.float64)[:3, :3]
    out = np.linalg.inv(x3) @ rot_row @ x3
    err = np.abs(out @ np.swapaxes(out, 1, 2) - np.eye(3)).max() if len(out) else 0.0
    if err > RIGID_TOL:
        raise AssetError(f"the transform from the mesh to the {what} shears or scales unevenly; "
                         "a rotation cannot be carried there", prim=prim)
    return out


def _quats_wxyz(rot_row: np.ndarray) -> np.ndarray:
    """(f, 3, 3) row-vector rotations -> (f, 4) quaternions (w, x, y, z) as USD wants them."""
    return quat_from_matrix(np.swapaxes(rot_row, 1, 2))


def _point_into(space, p) -> np.ndarray:
    return np.append(np.asarray(p, dtype=np.float64), 1.0) @ np.asarray(space, dtype=np.float64)


def mesh_rotations(rig: FaceRig, face_rotations: np.ndarray) -> np.ndarray:
    """Face-frame column rotations -> mesh-local row-vector rotations (f, 3, 3)."""
    a = np.asarray(rig.frame, dtype=np.float64)[:3, :3]
    return a.T @ np.swapaxes(face_rotations, 1, 2) @ a


def write_time_metadata(stage, tl: timing.Timeline) -> None:
    stage.SetTimeCodesPerSecond(tl.fps)
    stage.SetFramesPerSecond(tl.fps)
    stage.SetStartTimeCode(float(tl.start))
    stage.SetEndTimeCode(float(tl.end))


def _xform_cache():
    from pxr import Usd, UsdGeom

    return UsdGeom.XformCache(Usd.TimeCode.Default())


def _l2w(cache, prim) -> np.ndarray:
    return np.array(cache.GetLocalToWorldTransform(prim), dtype=np.float64)


def eye_centre_face(cache, rig: FaceRig, mesh_l2w: np.ndarray, eye) -> np.ndarray:
    """The eyeball's centre (the ``eye`` prim's origin) in the face frame of ``rig``, whose
    mesh's local-to-world matrix is ``mesh_l2w`` (the centre the gaze turns about)."""
    centre_mesh = _point_into(_l2w(cache, eye) @ np.linalg.inv(mesh_l2w), np.zeros(3))[:3]
    return face_frame.to_face(centre_mesh[None], rig.frame)[0]


def write_skel(stage, rig, mesh, tl, offsets, size, head_mesh, pivot_mesh, result, jaws=None) -> None:
    mesh_prim = stage.GetPrimAtPath(mesh.path)
    root = skelio.skel_root_of(stage, mesh.path)
    root_path = str(root.GetPath())
    cache = _xform_cache()
    geom_bind = _l2w(cache, mesh_prim) @ np.linalg.inv(_l2w(cache, root))  # mesh -> skel space
    skel_path = f"{root_path}/{skelio.SKELETON_NAME}"
    anim_path = f"{skel_path}/{skelio.ANIMATION_NAME}"
    for path, kind in ((skel_path, "Skeleton"), (anim_path, "SkelAnimation")):
        existing = stage.GetPrimAtPath(path)
        if existing and existing.GetTypeName() not in ("", kind):
            raise AssetError(f"a {existing.GetTypeName()} is in the way of the bake's {kind}", prim=path)
    skelio.ensure_skel_root(stage, mesh.path)
    pivot_skel = _point_into(geom_bind, pivot_mesh)[:3]
    rest = np.eye(4)
    rest[3, :3] = pivot_skel
    skelio.write_skeleton(stage, skel_path, [skelio.HEAD_JOINT], [rest], [rest])
    head_skel = _rotation_into(geom_bind, head_mesh, what="skeleton space", prim=mesh.path)
    quats = _quats_wxyz(head_skel)[:, None, :]
    for name in tl.smiles:
        _, result.moving_points[name] = skelio.write_blend_shape(stage, mesh.path, name, offsets[name], size)
    skelio.write_animation(stage, anim_path, [skelio.HEAD_JOINT], list(tl.smiles), tl.frames,
                           tl.weights, quats, [pivot_skel], [(1.0, 1.0, 1.0)])
    skelio.bind_rigidly(stage, mesh.path, skel_path, geom_bind)
    attachments.bake_skel(stage, rig, list(tl.smiles), offsets, size, skel_path, root, result, jaws)
    skelio.set_animation_source(stage, skel_path, anim_path)
    result.prims.update(skel_root=root_path, skeleton=skel_path, animation=anim_path, mesh=mesh.path,
                        **{f"blend_shape:{n}": skelio.shape_path(mesh.path, n) for n in tl.smiles})


def sample_points(geom, base: np.ndarray, dense: np.ndarray, tl) -> None:
    """Time samples of ``points`` and ``extent`` on ``geom``: ``base`` (n, 3) plus the smiles'
    offsets ``dense`` (s, n, 3) weighted by the timeline, one sample per frame (float32)."""
    from pxr import Gf, Vt

    from usdsmile.core.progress import bar

    points_attr, extent_attr = geom.GetPointsAttr(), geom.CreateExtentAttr()
    with bar(len(tl.frames), f"bake {geom.GetPath().name}") as frames:  # a 1M-point face: seconds a frame
        for i, frame in enumerate(tl.frames):
            w = tl.weights[i].astype(np.float32)
            pts = base + np.tensordot(w, dense, axes=1) if np.any(w) else base
            points_attr.Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(pts)), float(frame))
            lo, hi = pts.min(axis=0), pts.max(axis=0)
            extent_attr.Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]), float(frame))
            frames.advance()


def write_points(stage, rig, mesh, tl, offsets, size, head_mesh, pivot_mesh, result, jaws=None) -> None:
    from pxr import UsdGeom

    geom = UsdGeom.Mesh(stage.GetPrimAtPath(mesh.path))
    base = mesh.points.astype(np.float32)
    dense = np.stack([offsets[n] for n in tl.smiles]).astype(np.float32)  # (s, n, 3)
    sample_points(geom, base, dense, tl)
    for name in tl.smiles:
        result.moving_points[name] = int(len(shapes.moving_points(offsets[name], size)))
    prim = geom.GetPrim()
    _set_order(prim, [], _head_ops(prim, pivot_mesh, _quats_wxyz(head_mesh), tl.frames))
    result.prims.update(mesh=mesh.path, head=mesh.path)
    attachments.bake_points(stage, rig, tl, offsets, head_mesh, pivot_mesh, result, jaws)


def _op(prim, kind: str, suffix: str, inverse: bool = False):
    from pxr import Sdf, UsdGeom

    name = f"xformOp:{kind}:{suffix}"
    attr = prim.GetAttribute(name)
    if not attr:
        type_name = {"translate": Sdf.ValueTypeNames.Double3, "orient": Sdf.ValueTypeNames.Quatd}[kind]
        attr = prim.CreateAttribute(name, type_name, custom=False)
    return UsdGeom.XformOp(attr, inverse)


def _set_order(prim, before: list, after: list) -> None:
    from pxr import UsdGeom

    xf = UsdGeom.Xformable(prim)
    ours = (PIVOT_OP, HEAD_OP, GAZE_OP)
    kept = [op for op in xf.GetOrderedXformOps() if op.GetName().rpartition(":")[2] not in ours]
    xf.SetXformOpOrder(before + kept + after, xf.GetResetXformStack())


def _quat_samples(op, quats, frames) -> None:
    """Double quaternions: an xformOp:orient goes through GfRotation (an arccos of the real
    part), which loses small angles held in single precision."""
    from pxr import Gf

    for q, frame in zip(quats, frames):
        op.Set(Gf.Quatd(*map(float, q)), float(frame))


def _head_ops(prim, pivot, quats, frames) -> list:
    """Author the head rotation about ``pivot`` as translate / orient / inverse-translate ops
    (returned in xformOpOrder order, not yet placed in it)."""
    from pxr import Gf, UsdGeom

    if UsdGeom.Xformable(prim).GetResetXformStack():
        raise AssetError("resets the transform stack; the head rotation cannot be added",
                         prim=str(prim.GetPath()))
    t = _op(prim, "translate", PIVOT_OP)
    t.Set(Gf.Vec3d(*map(float, pivot)))
    r = _op(prim, "orient", HEAD_OP)
    _quat_samples(r, quats, frames)
    return [t, r, _op(prim, "translate", PIVOT_OP, inverse=True)]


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
    cache = _xform_cache()
    mesh_l2w = _l2w(cache, stage.GetPrimAtPath(rig.mesh))
    for label, prim in eyes:
        to_eye = mesh_l2w @ np.linalg.inv(_l2w(cache, prim))  # mesh-local -> eye-local
        centre_face = eye_centre_face(cache, rig, mesh_l2w, prim)
        smiling = {n: mo.smiling[n][label] for n in tl.smiles if label in mo.smiling[n]}
        gaze_face = gaze_rotations(tl, centre_face, rig.keypoints[label].neutral, smiling)
        gaze_eye = _rotation_into(to_eye, mesh_rotations(rig, gaze_face), what="eye", prim=str(prim.GetPath()))
        parent = prim.GetParent()
        to_parent = mesh_l2w @ np.linalg.inv(_l2w(cache, parent)) if parent.GetPath().pathElementCount else mesh_l2w
        head_parent = _rotation_into(to_parent, head_mesh, what="eye's parent", prim=str(prim.GetPath()))
        head = _head_ops(prim, _point_into(to_parent, pivot_mesh)[:3], _quats_wxyz(head_parent), tl.frames)
        gaze = _op(prim, "orient", GAZE_OP)
        _quat_samples(gaze, _quats_wxyz(gaze_eye), tl.frames)
        _set_order(prim, head, [gaze])
        result.eyes.append(str(prim.GetPath()))
