"""UsdSkel on a face asset: a BlendShape per smile on the face mesh.

``transfer`` writes the shape (the whole-mesh result of a smile), ``bake``
animates it; both go through here. Offsets are in the mesh's local space, sparse
(``pointIndices``: only the points that move) unless most points move.
"""

from __future__ import annotations

import numpy as np

from usdsmile.core.errors import AssetError

SHAPE_PREFIX = "Smile_"


def shape_path(mesh_path: str, smile: str) -> str:
    return f"{mesh_path}/{SHAPE_PREFIX}{smile}"


def skel_root_of(stage, mesh_path: str):
    """The prim that is (or will be) the mesh's SkelRoot.

    An existing SkelRoot above the mesh; else the mesh's model root (its nearest ancestor
    of kind ``component``: the character, so two characters in one shot get a SkelRoot
    each, never a shared ``/World``); else its top-level ancestor.
    """
    from pxr import Sdf, Usd

    path = Sdf.Path(mesh_path)
    ancestors = [stage.GetPrimAtPath(p) for p in path.GetPrefixes() if p != path]
    if not ancestors:
        raise AssetError("the mesh is a root prim; UsdSkel needs a SkelRoot above it "
                         "(bake --as points does not)", prim=mesh_path)
    for prim in reversed(ancestors):
        if prim.GetTypeName() == "SkelRoot":
            return prim
    for prim in reversed(ancestors):
        if Usd.ModelAPI(prim).GetKind() == "component":
            return prim
    return ancestors[0]


def ensure_skel_root(stage, mesh_path: str):
    """Make :func:`skel_root_of` a SkelRoot (UsdSkel reads bindings only below one); return it.

    A root-level mesh has no ancestor to retype and is left as it is.
    """
    try:
        root = skel_root_of(stage, mesh_path)
    except AssetError:
        return None
    if root.GetTypeName() != "SkelRoot":
        root.SetTypeName("SkelRoot")  # a SkelRoot is Xformable: the root's transform is kept
    return root


def write_blend_shape(stage, mesh_path: str, smile: str, offsets, face_size: float) -> tuple[str, int]:
    """Define the BlendShape of ``smile`` under the mesh and register it on the mesh's binding.

    offsets : (n, 3) mesh-local offsets of every point. Written sparse (``pointIndices``: only
    the points that move more than 1e-7 of ``face_size``) when that is smaller, else dense
    (an empty ``pointIndices``: one offset per point), as UsdSkel allows both.
    Returns the shape's path and how many points move.
    """
    from pxr import Sdf, UsdSkel, Vt

    from usdsmile.mesh.shapes import moving_points

    mesh = stage.GetPrimAtPath(mesh_path)
    if not mesh:
        raise AssetError("no mesh prim there", prim=mesh_path)
    offsets = np.asarray(offsets)
    indices = moving_points(offsets, face_size)
    path = shape_path(mesh_path, smile)
    shape = UsdSkel.BlendShape.Define(stage, path)
    if len(indices) * 16 < len(offsets) * 12:  # 12 bytes an offset, 4 an index
        moving = offsets[indices]
        shape.CreateOffsetsAttr().Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(moving, dtype=np.float32)))
        shape.CreatePointIndicesAttr().Set(Vt.IntArray.FromNumpy(np.ascontiguousarray(indices, dtype=np.int32)))
    else:
        shape.CreateOffsetsAttr().Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(offsets, dtype=np.float32)))
        shape.CreatePointIndicesAttr().Set(Vt.IntArray())
    binding = UsdSkel.BindingAPI.Apply(mesh)
    ensure_skel_root(stage, mesh_path)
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
    return path, int(len(indices))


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


# ---------------------------------------------------------------- skeleton + animation (bake)

SKELETON_NAME = "SmileSkel"
ANIMATION_NAME = "SmileAnim"
HEAD_JOINT = "head"


def _matrix4d(m):
    from pxr import Gf

    return Gf.Matrix4d(*np.asarray(m, dtype=np.float64).reshape(16).tolist())


def _quats(q):
    """(j, 4) w, x, y, z -> Vt.QuatfArray."""
    from pxr import Gf, Vt

    return Vt.QuatfArray([Gf.Quatf(float(w), float(x), float(y), float(z)) for w, x, y, z in np.asarray(q)])


def write_skeleton(stage, path: str, joints, bind_transforms, rest_transforms):
    """A Skeleton at ``path``: joint paths, bind (skeleton space) and rest (joint-local)
    transforms, each (j, 4, 4) in USD's row-vector convention."""
    from pxr import UsdSkel, Vt

    skel = UsdSkel.Skeleton.Define(stage, path)
    skel.CreateJointsAttr().Set(Vt.TokenArray(list(joints)))
    skel.CreateJointNamesAttr().Set(Vt.TokenArray([j.rpartition("/")[2] for j in joints]))
    skel.CreateBindTransformsAttr().Set(Vt.Matrix4dArray([_matrix4d(m) for m in bind_transforms]))
    skel.CreateRestTransformsAttr().Set(Vt.Matrix4dArray([_matrix4d(m) for m in rest_transforms]))
    return skel


def write_animation(stage, path: str, joints, blend_shapes, times, weights, rotations,
                    translations, scales):
    """A SkelAnimation at ``path``.

    weights : (f, s) blendShapeWeights at ``times``; rotations : (f, j, 4) joint-local
    quaternions (w, x, y, z) at ``times``; translations, scales : (j, 3), constant.
    Rotations, translations and scales are always authored: a SkelAnimation without
    joint transforms is not drawn by Hydra 2 (OpenUSD issue 3873).
    """
    from pxr import Gf, UsdSkel, Vt

    anim = UsdSkel.Animation.Define(stage, path)
    anim.CreateJointsAttr().Set(Vt.TokenArray(list(joints)))
    anim.CreateBlendShapesAttr().Set(Vt.TokenArray(list(blend_shapes)))
    anim.CreateTranslationsAttr().Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, t)) for t in np.asarray(translations)]))
    anim.CreateScalesAttr().Set(Vt.Vec3hArray([Gf.Vec3h(*map(float, s)) for s in np.asarray(scales)]))
    w_attr = anim.CreateBlendShapeWeightsAttr()
    r_attr = anim.CreateRotationsAttr()
    weights = np.asarray(weights, dtype=np.float32)
    for i, t in enumerate(times):
        w_attr.Set(Vt.FloatArray.FromNumpy(np.ascontiguousarray(weights[i])), float(t))
        r_attr.Set(_quats(rotations[i]), float(t))
    return anim


def bind_rigidly(stage, mesh_path: str, skeleton_path: str, geom_bind, joint_index: int = 0) -> None:
    """Bind the whole mesh to one joint (constant jointIndices/jointWeights: rigid
    skinning, one value for all points) with the mesh-to-skeleton-space ``geom_bind``."""
    from pxr import Sdf, UsdSkel, Vt

    prim = stage.GetPrimAtPath(mesh_path)
    if not prim:
        raise AssetError("no mesh prim there", prim=mesh_path)
    binding = UsdSkel.BindingAPI.Apply(prim)
    binding.CreateSkeletonRel().SetTargets([Sdf.Path(skeleton_path)])
    binding.CreateJointIndicesPrimvar(True, 1).Set(Vt.IntArray([int(joint_index)]))
    binding.CreateJointWeightsPrimvar(True, 1).Set(Vt.FloatArray([1.0]))
    binding.CreateGeomBindTransformAttr().Set(_matrix4d(geom_bind))


def set_animation_source(stage, skeleton_path: str, animation_path: str) -> None:
    from pxr import Sdf, UsdSkel

    binding = UsdSkel.BindingAPI.Apply(stage.GetPrimAtPath(skeleton_path))
    binding.CreateAnimationSourceRel().SetTargets([Sdf.Path(animation_path)])
