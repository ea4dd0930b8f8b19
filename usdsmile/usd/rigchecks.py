"""What a command checks on a rig it reads strictly, beyond its attributes' types.

``usdio.read_rig`` (strict) calls :func:`check_read_rig`; ``usdio.check_bindings`` calls
:func:`check_bound`; the deformation paths (transfer, bake) and measure's neutral pose call
:func:`check_rest_pose`. validate reports the same defects as findings (its rules face-frame,
binding-indices, binding-drift, smile-*), so a command never builds on a rig validate fails,
and nothing it writes with exit 0 fails validate because of what it read.
"""

from __future__ import annotations

import numpy as np

from usdsmile.core import checks
from usdsmile.core.errors import AssetError, InputError, KeyPointError
from usdsmile.core.model import ORIGIN, FaceRig


def check_read_rig(prim, rig: FaceRig) -> FaceRig:
    """``rig`` if its face frame is authored and rigid, its key points finite with existing
    eyes, and every smile set passes :func:`usdsmile.core.checks.check_smile_set` against it."""
    from pxr import UsdGeom

    file, path = rig.file, rig.path
    attr = prim.GetAttribute("faceFrame")
    if not attr or not attr.HasAuthoredValue():
        raise AssetError("the rig has no face frame", file=file, prim=path, attribute="faceFrame",
                         hint="re-author the rig (usdsmile author)")
    checks.check_frame(rig.frame, file=file, prim=path)
    stage = prim.GetStage()
    for label, kp in rig.keypoints.items():
        where = {"file": file, "prim": f"{path}/{label}"}
        if not np.isfinite(np.asarray(kp.neutral, dtype=np.float64)).all():
            raise KeyPointError("neutral position is not finite", attribute="neutralPosition", **where)
        if not np.isfinite(np.asarray(kp.binding.weights, dtype=np.float64)).all():
            raise KeyPointError("weights are not finite", attribute="weights", **where)
        if kp.binding.kind == "eye":
            eye = stage.GetPrimAtPath(kp.binding.eye) if kp.binding.eye else None
            if not eye or not eye.IsA(UsdGeom.Xformable):
                raise KeyPointError(f"the eye binding targets no transformable prim ({kp.binding.eye or 'none'})",
                                    attribute="eye", **where)
    labels = [l for l in rig.keypoints if l != ORIGIN]
    for smile in rig.smiles.values():
        checks.check_smile_set(smile, file=file, prim=path, keypoints=labels)
    return rig


def check_bindings(rig: FaceRig, mesh) -> None:
    """Raise :class:`KeyPointError` if a binding indexes past the mesh's points (``usdio.check_bindings``),
    or fails :func:`check_bound`."""
    n = len(mesh.points)
    for label, kp in rig.keypoints.items():
        b = kp.binding
        if b.kind in ("vertex", "barycentric", "weights"):
            bad = [i for i in b.vertex_indices if not 0 <= i < n]
            if bad or not b.vertex_indices or len(b.weights) != len(b.vertex_indices):
                why = (f"vertex {bad[0]} is past the mesh's {n} points" if bad
                       else "vertexIndices and weights do not match")
                raise KeyPointError(why, file=rig.file, prim=f"{rig.path}/{label}", attribute="vertexIndices")
    check_bound(rig)


def check_bound(rig: FaceRig) -> None:
    """Bound key points have weights that sum to 1, and no two share a binding."""
    seen: dict[tuple, str] = {}
    for label, kp in rig.keypoints.items():
        b = kp.binding
        if b.kind not in ("vertex", "barycentric", "weights"):
            continue
        total = float(np.sum(b.weights))
        if abs(total - 1.0) > 1e-6:
            raise KeyPointError(f"weights add up to {total:.6g}, not 1", file=rig.file,
                                prim=f"{rig.path}/{label}", attribute="weights")
        key = tuple(sorted(zip(b.vertex_indices, np.round(b.weights, 9))))
        if label != ORIGIN and key in seen:
            raise KeyPointError(f"key points {seen[key]} and {label} are at the same place", file=rig.file,
                                prim=f"{rig.path}/{label}", attribute="vertexIndices",
                                hint="bind each key point to its own vertex or position")
        seen.setdefault(key, label)


def check_rest_pose(rig: FaceRig, mesh) -> None:
    """Raise :class:`KeyPointError` if a bound key point is off its mesh position (validate's
    binding-drift): deforming from there would move the mesh from the wrong places."""
    from usdsmile.core import params
    from usdsmile.core.frame import to_face
    from usdsmile.core.tolerances import TOLERANCES

    labels = [l for l, kp in rig.keypoints.items() if kp.binding.on_mesh]
    if not labels or not len(mesh.points):
        return
    got = to_face(np.array([rig.keypoints[l].binding.position(mesh.points) for l in labels]), rig.frame)
    want = np.array([rig.keypoints[l].neutral for l in labels], dtype=np.float64)
    try:
        units = params.face_units(rig.labels, rig.neutral())
        size = units.get("ES", max(units["EXTX"], units["EXTY"]))
    except InputError:
        return  # a degenerate face: the deformation itself says so
    dist = np.linalg.norm(got - want, axis=1)
    worst = int(np.argmax(dist))
    if dist[worst] > TOLERANCES.binding * size:
        raise KeyPointError(f"{labels[worst]} is {dist[worst] / size:.3g} ES off its bound mesh position "
                            f"(tolerance {TOLERANCES.binding:g} ES): the mesh was re-sculpted under the rig",
                            file=rig.file, prim=f"{rig.path}/{labels[worst]}", attribute="neutralPosition",
                            hint="re-author the rig on this mesh (usdsmile author)")
