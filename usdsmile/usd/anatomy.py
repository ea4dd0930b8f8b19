"""The anatomy a rig's deformation needs, read from the asset: eyeballs and the jaw pivot.

Eyeballs are the eye prims the pupils are bound to (``binding = "eye"``, the ``eye``
relationship): each eye prim's origin is the eyeball's centre (as ``bake`` turns it), and its
surface is the geometry under it -- Mesh prims (the ICT head's eyeball parts: sclera with its
corneal bulge) or Sphere prims (the hero's) -- in the rig mesh's local space, then in the face
frame.  An eye prim with nothing under it has no surface to keep the lids off, and is left out.

The jaw pivot is the rig's ``jawPivot`` (face frame) when authored, checked to lie behind the
lips and below the eyes (``usdsmile.mesh.anatomy.rig_pivot``); unauthored it is fitted from
the skin (``usdsmile.mesh.jaw``).
"""

from __future__ import annotations

import numpy as np

from usdsmile.core.errors import AssetError
from usdsmile.core.frame import to_face
from usdsmile.mesh.eyeball import Eyeball
from usdsmile.core.model import FaceRig
from usdsmile.usd.spaces import local_to_world


def _to_mesh(stage, rig: FaceRig):
    from pxr import Usd, UsdGeom

    t = Usd.TimeCode.Default()
    cache = UsdGeom.XformCache(t)
    mesh_prim = stage.GetPrimAtPath(rig.mesh)
    return cache, np.array(cache.GetLocalToWorldTransform(mesh_prim).GetInverse(), dtype=np.float64)


def eyeballs(stage, rig: FaceRig) -> list[Eyeball]:
    """One :class:`Eyeball` (face frame) per pupil bound to an eye prim that has geometry."""
    from pxr import Usd, UsdGeom

    from usdsmile.mesh.topology import triangulate

    out = []
    if rig.mesh is None or not stage.GetPrimAtPath(rig.mesh):
        return out
    cache, world_to_mesh = _to_mesh(stage, rig)
    for label in rig.labels:
        b = rig.keypoints[label].binding
        if b.kind != "eye" or not b.eye:
            continue
        prim = stage.GetPrimAtPath(b.eye)
        if not prim or not prim.IsA(UsdGeom.Xformable):
            raise AssetError(f"{label}'s eye is not a transformable prim", file=rig.file, prim=b.eye)
        eye_to_mesh = local_to_world(cache, prim) @ world_to_mesh
        centre = to_face(eye_to_mesh[3, :3][None], rig.frame)[0]
        points, tris, radius = [], [], 0.0
        for child in Usd.PrimRange(prim, Usd.TraverseInstanceProxies()):
            if child.IsA(UsdGeom.Mesh):
                geom = UsdGeom.Mesh(child)
                p = np.asarray(geom.GetPointsAttr().Get() or [], dtype=np.float64).reshape(-1, 3)
                counts = np.asarray(geom.GetFaceVertexCountsAttr().Get() or [], dtype=np.int64)
                idx = np.asarray(geom.GetFaceVertexIndicesAttr().Get() or [], dtype=np.int64)
                if len(p) == 0 or len(counts) == 0 or counts.sum() != len(idx) or counts.min() < 3:
                    continue
                m = local_to_world(cache, child) @ world_to_mesh
                local = np.c_[p, np.ones(len(p))] @ m
                offset = sum(len(q) for q in points)
                points.append(to_face(local[:, :3], rig.frame))
                tris.append(triangulate(counts, idx)[0] + offset)
            elif child.IsA(UsdGeom.Sphere):
                m = local_to_world(cache, child) @ world_to_mesh
                r = float(UsdGeom.Sphere(child).GetRadiusAttr().Get() or 1.0)
                radius = max(radius, r * float(np.linalg.norm(m[0, :3])))
                centre = to_face(m[3, :3][None], rig.frame)[0]
        if points:
            out.append(Eyeball(centre, np.concatenate(points), np.concatenate(tris)))
        elif radius > 0:
            out.append(Eyeball.sphere(centre, radius))
    return out


def jaw_pivot(rig: FaceRig) -> np.ndarray | None:
    """The rig's authored jaw pivot, checked (:func:`usdsmile.mesh.anatomy.rig_pivot`)."""
    from usdsmile.mesh.anatomy import rig_pivot

    return rig_pivot(rig)
