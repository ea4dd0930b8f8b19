"""What a bake authors on one prim, in the stage's spaces: row-vector 4x4 transforms (a prim's
local-to-world, points and rotations carried into another space), the head's pivot / orient /
inverse-pivot xform ops, and time-sampled points.

Shared by :mod:`usdsmile.usd.animate` (the skin and the eyes), :mod:`usdsmile.usd.attachments`
(the attached meshes) and the exporters; none of them imports another for these.
"""

from __future__ import annotations

import numpy as np

from usdsmile.core.errors import AssetError
from usdsmile.core.rotation import quat_from_matrix

PIVOT_OP, HEAD_OP, GAZE_OP = "smilePivot", "smileHead", "smileGaze"
#: how far from orthonormal a carried rotation may be
RIGID_TOL = 1e-6


def rotation_into(space, rot_row: np.ndarray, *, what: str, prim: str | None = None) -> np.ndarray:
    """(f, 3, 3) row-vector rotations in mesh-local space, expressed in ``space``
    (``space`` = the 4x4 taking mesh-local points there)."""
    x3 = np.asarray(space, dtype=np.float64)[:3, :3]
    out = np.linalg.inv(x3) @ rot_row @ x3
    err = np.abs(out @ np.swapaxes(out, 1, 2) - np.eye(3)).max() if len(out) else 0.0
    if err > RIGID_TOL:
        raise AssetError(f"the transform from the mesh to the {what} shears or scales unevenly; "
                         "a rotation cannot be carried there", prim=prim)
    return out


def quats_wxyz(rot_row: np.ndarray) -> np.ndarray:
    """(f, 3, 3) row-vector rotations -> (f, 4) quaternions (w, x, y, z) as USD wants them."""
    return quat_from_matrix(np.swapaxes(rot_row, 1, 2))


def point_into(space, p) -> np.ndarray:
    return np.append(np.asarray(p, dtype=np.float64), 1.0) @ np.asarray(space, dtype=np.float64)


def xform_cache():
    from pxr import Usd, UsdGeom

    return UsdGeom.XformCache(Usd.TimeCode.Default())


def local_to_world(cache, prim) -> np.ndarray:
    return np.array(cache.GetLocalToWorldTransform(prim), dtype=np.float64)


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


def op(prim, kind: str, suffix: str, inverse: bool = False):
    from pxr import Sdf, UsdGeom

    name = f"xformOp:{kind}:{suffix}"
    attr = prim.GetAttribute(name)
    if not attr:
        type_name = {"translate": Sdf.ValueTypeNames.Double3, "orient": Sdf.ValueTypeNames.Quatd}[kind]
        attr = prim.CreateAttribute(name, type_name, custom=False)
    return UsdGeom.XformOp(attr, inverse)


def set_order(prim, before: list, after: list) -> None:
    from pxr import UsdGeom

    xf = UsdGeom.Xformable(prim)
    ours = (PIVOT_OP, HEAD_OP, GAZE_OP)
    kept = [op for op in xf.GetOrderedXformOps() if op.GetName().rpartition(":")[2] not in ours]
    xf.SetXformOpOrder(before + kept + after, xf.GetResetXformStack())


def quat_samples(attr_op, quats, frames) -> None:
    """Double quaternions: an xformOp:orient goes through GfRotation (an arccos of the real
    part), which loses small angles held in single precision."""
    from pxr import Gf

    for q, frame in zip(quats, frames):
        attr_op.Set(Gf.Quatd(*map(float, q)), float(frame))


def head_ops(prim, pivot, quats, frames) -> list:
    """Author the head rotation about ``pivot`` as translate / orient / inverse-translate ops
    (returned in xformOpOrder order, not yet placed in it)."""
    from pxr import Gf, UsdGeom

    if UsdGeom.Xformable(prim).GetResetXformStack():
        raise AssetError("resets the transform stack; the head rotation cannot be added",
                         prim=str(prim.GetPath()))
    t = op(prim, "translate", PIVOT_OP)
    t.Set(Gf.Vec3d(*map(float, pivot)))
    r = op(prim, "orient", HEAD_OP)
    quat_samples(r, quats, frames)
    return [t, r, op(prim, "translate", PIVOT_OP, inverse=True)]
