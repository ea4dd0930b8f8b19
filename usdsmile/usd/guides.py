"""Guide-purpose preview prims that show a rig in a viewport (usdview with guides on, a DCC).

``usdsmile author --guides`` adds, under the SmileRig, an Xform ``Guides`` of ``purpose =
"guide"`` placed on the face frame (its transform is ``faceFrame`` times the mesh's
local-to-world, over the rig's parent) with two children in face-frame coordinates:

* ``KeyPoints``, a Points prim: one point per key point (O first), at its neutral position;
* ``FaceFrame``, linear BasisCurves: the three axes from O, one eye separation (ES) long,
  red (+X, the subject's left), green (+Y, up) and blue (+Z, out of the face).

They are preview only: no rule, reader or deformation reads them (validate ignores them, bake
and transfer leave them alone), renders without guides do not show them, and they are
rewritten from the key points whenever the rig is re-authored or upgraded. The Guides prim
carries ``customData = {bool usdsmileGuides = 1}`` so it is found again.
"""

from __future__ import annotations

import numpy as np

from usdsmile.core.model import ORIGIN, FaceRig

GUIDES = "Guides"
MARK = "usdsmileGuides"
AXIS_COLOURS = ((0.9, 0.15, 0.1), (0.1, 0.75, 0.2), (0.15, 0.35, 0.95))


def path_of(rig_path: str) -> str:
    return f"{rig_path}/{GUIDES}"


def is_guide(prim) -> bool:
    """Whether ``prim`` is a rig's Guides prim or lies under one."""
    while prim and not prim.IsPseudoRoot():
        if prim.GetName() == GUIDES and prim.GetCustomDataByKey(MARK):
            return True
        prim = prim.GetParent()
    return False


def present(stage, rig_path: str) -> bool:
    prim = stage.GetPrimAtPath(path_of(rig_path))
    return bool(prim) and bool(prim.GetCustomDataByKey(MARK))


def _size(rig: FaceRig) -> float:
    from usdsmile.core import params
    from usdsmile.core.errors import InputError

    try:
        units = params.face_units(rig.labels, rig.neutral())
        return float(units.get("ES", max(units["EXTX"], units["EXTY"])))
    except (InputError, KeyError):
        pts = rig.neutral()
        return float(np.ptp(pts, axis=0).max()) if len(pts) else 1.0


def placement(stage, rig: FaceRig) -> np.ndarray:
    """The Guides Xform's local transform (row vectors): face frame -> mesh local -> world -> the rig's parent."""
    from pxr import Usd, UsdGeom

    cache = UsdGeom.XformCache(Usd.TimeCode.Default())
    mesh = stage.GetPrimAtPath(rig.mesh) if rig.mesh else None
    mesh_world = np.asarray(cache.GetLocalToWorldTransform(mesh)) if mesh else np.eye(4)
    parent = np.asarray(cache.GetLocalToWorldTransform(stage.GetPrimAtPath(rig.path)))
    return np.asarray(rig.frame, float) @ mesh_world @ np.linalg.inv(parent)


def write(stage, rig: FaceRig) -> str:
    """Author (or refresh) the guides of ``rig`` (read from this stage) on the edit target; return
    the Guides prim's path."""
    from pxr import Gf, Sdf, UsdGeom, Vt

    path = path_of(rig.path)
    xf = UsdGeom.Xform.Define(stage, path)
    xf.GetPrim().SetCustomDataByKey(MARK, True)
    xf.CreatePurposeAttr(UsdGeom.Tokens.guide)
    op = next((o for o in xf.GetOrderedXformOps() if o.GetOpType() == UsdGeom.XformOp.TypeTransform), None)
    if op is None:
        xf.ClearXformOpOrder()
        op = xf.AddTransformOp()
    op.Set(Gf.Matrix4d(*placement(stage, rig).reshape(16).tolist()))
    labels = ([ORIGIN] if ORIGIN in rig.keypoints else []) + list(rig.labels)
    pts = np.array([rig.keypoints[l].neutral for l in labels], dtype=np.float64).reshape(-1, 3)
    pts = np.where(np.isfinite(pts), pts, 0.0)
    size = _size(rig)
    points = UsdGeom.Points.Define(stage, f"{path}/KeyPoints")
    points.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(pts.astype(np.float32)))
    points.CreateWidthsAttr(Vt.FloatArray([0.06 * size]))
    points.SetWidthsInterpolation(UsdGeom.Tokens.constant)
    points.CreateDisplayColorAttr(Vt.Vec3fArray([Gf.Vec3f(1.0, 0.8, 0.1)]))
    points.GetPrim().CreateAttribute("usdsmile:labels", Sdf.ValueTypeNames.TokenArray).Set(Vt.TokenArray(labels))
    o = pts[0] if labels and labels[0] == ORIGIN else np.zeros(3)
    ends = [o, o + size * np.eye(3)[0], o, o + size * np.eye(3)[1], o, o + size * np.eye(3)[2]]
    curves = UsdGeom.BasisCurves.Define(stage, f"{path}/FaceFrame")
    curves.CreateTypeAttr(UsdGeom.Tokens.linear)
    curves.CreateCurveVertexCountsAttr(Vt.IntArray([2, 2, 2]))
    curves.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(np.array(ends, dtype=np.float32)))
    curves.CreateWidthsAttr(Vt.FloatArray([0.02 * size]))
    curves.SetWidthsInterpolation(UsdGeom.Tokens.constant)
    colours = curves.CreateDisplayColorPrimvar(UsdGeom.Tokens.uniform)
    colours.Set(Vt.Vec3fArray([Gf.Vec3f(*c) for c in AXIS_COLOURS]))
    for prim in (points, curves):
        arr = np.asarray(prim.GetPointsAttr().Get(), dtype=np.float64)
        lo, hi = arr.min(axis=0) - 0.05 * size, arr.max(axis=0) + 0.05 * size
        prim.CreateExtentAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, lo)), Gf.Vec3f(*map(float, hi))]))
    return path
