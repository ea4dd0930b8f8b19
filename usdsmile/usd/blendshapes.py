"""A rig's own UsdSkel BlendShapes (ARKit or any other vocabulary): write, read, evaluate.

* :func:`write_shapes` puts named shapes on a mesh as UsdSkel wants them: a BlendShape prim
  per shape under the mesh (sparse ``pointIndices`` + ``offsets``, no inbetweens),
  ``skel:blendShapes`` / ``skel:blendShapeTargets`` on the mesh; :func:`bind_to_skeleton`
  binds the meshes rigidly to a one-joint Skeleton under the SkelRoot, so UsdSkel clients
  (usdview, Maya, Houdini, Blender) find the shapes and drive them from a SkelAnimation.
* :class:`RigShapes` reads a mesh's shapes and poses it with weights through UsdSkel's own
  ``BlendShapeQuery`` (its mapping of the shapes, their point indices and the sub-shape
  weights UsdSkel computes, inbetweens included), summed in double precision.
"""

from __future__ import annotations

import numpy as np

from usdsmile.core.errors import AssetError
from usdsmile.usd.spaces import local_to_world, xform_cache

#: a point is in a shape's sparse pointIndices when it moves more than this (stage units)
MOVE_TOL = 1e-4
SKELETON = "FaceSkel"
JOINT = "head"


def write_shapes(stage, mesh_path: str, offsets: dict[str, np.ndarray], *, tol: float = MOVE_TOL) -> list[str]:
    """BlendShapes ``{name: (n, 3) mesh-local offsets}`` on the mesh, sparse (the points that move
    more than ``tol``); shapes that move no point are skipped. Returns the names written."""
    from pxr import Sdf, UsdSkel, Vt

    prim = stage.GetPrimAtPath(mesh_path)
    if not prim:
        raise AssetError("no mesh prim there", prim=mesh_path)
    binding = UsdSkel.BindingAPI.Apply(prim)
    names = list(binding.GetBlendShapesAttr().Get() or [])
    targets = list(binding.GetBlendShapeTargetsRel().GetTargets())
    written = []
    for name, off in offsets.items():
        off = np.asarray(off, dtype=np.float32)
        idx = np.flatnonzero(np.linalg.norm(off.astype(np.float64), axis=1) > tol)
        if not len(idx):
            continue
        path = f"{mesh_path}/{name}"
        shape = UsdSkel.BlendShape.Define(stage, path)
        shape.CreateOffsetsAttr().Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(off[idx])))
        shape.CreatePointIndicesAttr().Set(Vt.IntArray.FromNumpy(idx.astype(np.int32)))
        if name in names:
            targets[names.index(name)] = Sdf.Path(path)
        else:
            names.append(name)
            targets.append(Sdf.Path(path))
        written.append(name)
    if names:
        binding.CreateBlendShapesAttr().Set(Vt.TokenArray(names))
        binding.CreateBlendShapeTargetsRel().SetTargets(targets)
    return written


def bind_to_skeleton(stage, root_path: str, meshes: list[str]) -> str:
    """A one-joint Skeleton ``<root>/FaceSkel`` (joint ``head`` at the root's origin, bind = rest)
    and each mesh bound rigidly to it (what UsdSkel needs to apply the meshes' blend shapes).
    Returns the skeleton's path."""
    from usdsmile.usd import skel as skelio

    path = f"{root_path}/{SKELETON}"
    skelio.write_skeleton(stage, path, [JOINT], [np.eye(4)], [np.eye(4)])
    cache = xform_cache()
    root = local_to_world(cache, stage.GetPrimAtPath(root_path))
    for mesh in meshes:
        l2w = local_to_world(cache, stage.GetPrimAtPath(mesh))
        skelio.bind_rigidly(stage, mesh, path, l2w @ np.linalg.inv(root))
    return path


def _query(stage, mesh_path: str):
    from pxr import UsdSkel

    prim = stage.GetPrimAtPath(mesh_path)
    if not prim:
        raise AssetError("no mesh prim there", prim=mesh_path)
    binding = UsdSkel.BindingAPI(prim)
    names = list(binding.GetBlendShapesAttr().Get() or []) if prim.HasAPI(UsdSkel.BindingAPI) else []
    if not names:
        raise AssetError("the mesh has no UsdSkel blend shapes", prim=mesh_path, attribute="skel:blendShapes",
                         hint="a rig with blend shapes binds them with skel:blendShapes and skel:blendShapeTargets")
    query = UsdSkel.BlendShapeQuery(binding)
    if query.GetNumBlendShapes() != len(names):
        raise AssetError(f"skel:blendShapes names {len(names)} shapes but skel:blendShapeTargets reaches "
                         f"{query.GetNumBlendShapes()}", prim=mesh_path, attribute="skel:blendShapeTargets")
    return query, names


class RigShapes:
    """A mesh's blend shapes as UsdSkel's BlendShapeQuery reads them, packed once."""

    def __init__(self, stage, mesh_path: str, n_points: int):
        self.query, self.names = _query(stage, mesh_path)
        self.mesh_path, self.n_points = mesh_path, n_points
        self.indices = [np.asarray(i, dtype=np.int64) for i in self.query.ComputeBlendShapePointIndices()]
        self.offsets = [np.asarray(o, dtype=np.float64).reshape(-1, 3)
                        for o in self.query.ComputeSubShapePointOffsets()]
        for idx in self.indices:
            if len(idx) and (idx.min() < 0 or idx.max() >= n_points):
                raise AssetError("pointIndices reach past the mesh's points", prim=mesh_path,
                                 attribute="skel:blendShapeTargets")

    def pose(self, points: np.ndarray, weights: dict[str, float]) -> np.ndarray:
        """(n, 3) float64: ``points`` posed with ``{shape name: weight}``: UsdSkel's sub-shape
        weights (inbetweens included) and point indices, the offsets summed in double precision."""
        from pxr import Vt

        unknown = [n for n in weights if n not in self.names]
        if unknown:
            raise AssetError(f"no blend shape {', '.join(unknown)} on the mesh", prim=self.mesh_path,
                             attribute="skel:blendShapes")
        w = np.zeros(len(self.names), dtype=np.float32)
        for n, v in weights.items():
            w[self.names.index(n)] = v
        sub_w, shape_i, sub_i = self.query.ComputeSubShapeWeights(Vt.FloatArray.FromNumpy(w))
        out = np.array(points, dtype=np.float64)
        for sw, bi, si in zip(sub_w, shape_i, sub_i):
            if sw == 0.0:
                continue
            off, idx = self.offsets[si], self.indices[bi]
            if len(idx):
                out[idx] += float(sw) * off
            elif len(off) == len(out):
                out += float(sw) * off
            else:
                raise AssetError(f"{len(off)} offsets for {len(out)} points", prim=self.mesh_path,
                                 attribute="skel:blendShapeTargets")
        return out
