"""UsdSkel on a face asset: a BlendShape per smile on the face mesh.

``transfer`` writes the shape (the whole-mesh result of a smile), ``bake``
animates it; both go through here. Offsets are sparse (``pointIndices``: only
the points that move) and in the mesh's local space.
"""

from __future__ import annotations

import numpy as np

from .errors import AssetError

SHAPE_PREFIX = "Smile_"


def shape_path(mesh_path: str, smile: str) -> str:
    return f"{mesh_path}/{SHAPE_PREFIX}{smile}"


def write_blend_shape(stage, mesh_path: str, smile: str, indices, offsets) -> str:
    """Define the BlendShape of ``smile`` under the mesh and register it on the mesh's binding."""
    from pxr import Sdf, UsdSkel, Vt

    mesh = stage.GetPrimAtPath(mesh_path)
    if not mesh:
        raise AssetError("no mesh prim there", prim=mesh_path)
    path = shape_path(mesh_path, smile)
    shape = UsdSkel.BlendShape.Define(stage, path)
    shape.CreateOffsetsAttr().Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(offsets, dtype=np.float32)))
    shape.CreatePointIndicesAttr().Set(Vt.IntArray.FromNumpy(np.ascontiguousarray(indices, dtype=np.int32)))
    binding = UsdSkel.BindingAPI.Apply(mesh)
    names = list(binding.GetBlendShapesAttr().Get() or [])
    targets = list(binding.GetBlendShapeTargetsRel().GetTargets())
    if smile in names:
        i = names.index(smile)
        if i < len(targets):
            targets[i] = Sdf.Path(path)
    else:
        names.append(smile)
        targets.append(Sdf.Path(path))
    binding.CreateBlendShapesAttr().Set(Vt.TokenArray(names))
    binding.CreateBlendShapeTargetsRel().SetTargets(targets)
    return path


def read_blend_shape(stage, mesh_path: str, smile: str, n_points: int) -> np.ndarray | None:
    """Dense (n, 3) offsets of the smile's BlendShape, or None if the mesh has none."""
    from pxr import UsdSkel

    prim = stage.GetPrimAtPath(shape_path(mesh_path, smile))
    if not prim:
        return None
    shape = UsdSkel.BlendShape(prim)
    offsets = np.asarray(shape.GetOffsetsAttr().Get() or [], dtype=np.float64).reshape(-1, 3)
    indices = shape.GetPointIndicesAttr().Get()
    dense = np.zeros((n_points, 3))
    if indices is None or len(indices) == 0:
        if len(offsets) != n_points:
            raise AssetError(f"{len(offsets)} offsets for {n_points} points", prim=str(prim.GetPath()),
                             attribute="offsets")
        return offsets
    idx = np.asarray(indices, dtype=np.int64)
    if len(idx) != len(offsets) or (len(idx) and (idx.min() < 0 or idx.max() >= n_points)):
        raise AssetError("pointIndices do not match the offsets or the mesh", prim=str(prim.GetPath()),
                         attribute="pointIndices")
    dense[idx] = offsets
    return dense
