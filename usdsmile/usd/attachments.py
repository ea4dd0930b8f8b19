"""Attached meshes of a smile rig on USD stages: SmileAttachment prims <-> :class:`Attachment`.

The maths is :mod:`usdsmile.mesh.attach`; this module reads and writes the prims,
carries points between the attached mesh's and the skin's local spaces, and reports bad
input as one line naming the file, the prim and the attribute.
"""

from __future__ import annotations

import numpy as np

from usdsmile.core.errors import AssetError
from usdsmile.mesh import attach
from usdsmile.mesh.attach import MODES, Attachment, SurfaceBinding
from usdsmile.usd import usdio
from usdsmile.usd.spaces import (
    head_ops,
    local_to_world,
    point_into,
    quats_wxyz,
    rotation_into,
    sample_points,
    set_order,
    xform_cache,
)

ATTACHMENT_TYPE = "SmileAttachment"


def to_skin(stage, skin_path: str, mesh_path: str, cache=None) -> np.ndarray:
    """(4, 4) row-vector transform from ``mesh_path``'s local space to the skin mesh's (rest)."""
    cache = cache or xform_cache()
    a = local_to_world(cache, stage.GetPrimAtPath(mesh_path))
    b = local_to_world(cache, stage.GetPrimAtPath(skin_path))
    return a @ np.linalg.inv(b)


def _points_h(points: np.ndarray, m: np.ndarray) -> np.ndarray:
    return points @ m[:3, :3] + m[3, :3]


def read_attachments(stage, rig) -> list[Attachment]:
    """The SmileAttachment children of ``rig``'s prim, in prim order."""
    from pxr import Usd

    prim = stage.GetPrimAtPath(rig.path)
    file = rig.file or usdio.stage_file(stage)
    out = []
    for child in prim.GetFilteredChildren(Usd.TraverseInstanceProxies()):
        if child.GetTypeName() != ATTACHMENT_TYPE:
            continue
        path = str(child.GetPath())
        mode = str(usdio._get(child, "mode", "static"))
        if mode not in MODES:
            raise AssetError(f"unknown attachment mode {mode!r} (known: {', '.join(MODES)})",
                             file=file, prim=path, attribute="mode")
        rel = child.GetRelationship("mesh")
        targets = rel.GetTargets() if rel else []
        if not targets:
            raise AssetError("the attachment names no mesh", file=file, prim=path, attribute="mesh")
        binding, weights = None, None
        if mode == "jaw" and child.GetAttribute("jawWeights").HasAuthoredValue():
            weights = np.asarray(usdio._get(child, "jawWeights", []), dtype=np.float64).reshape(-1)
            if len(weights) and not np.all(np.isfinite(weights) & (weights >= 0) & (weights <= 1)):
                raise AssetError("jawWeights must lie in [0, 1]", file=file, prim=path, attribute="jawWeights")
        if mode == "surface":
            verts = np.asarray(usdio._get(child, "skinVertices", []), dtype=np.int64).reshape(-1, 3)
            bary = np.asarray(usdio._get(child, "barycentric", []), dtype=np.float64).reshape(-1, 3)
            offs = np.asarray(usdio._get(child, "offsets", []), dtype=np.float64).reshape(-1, 3)
            if not (len(verts) == len(bary) == len(offs)):
                raise AssetError(f"{len(verts)} skinVertices, {len(bary)} barycentric, {len(offs)} offsets",
                                 file=file, prim=path, attribute="skinVertices")
            binding = SurfaceBinding(verts, bary, offs, np.zeros(len(verts)))
        out.append(Attachment(str(targets[0]), mode, str(usdio._get(child, "keyPoint", "")), binding, path,
                              weights if weights is not None and len(weights) else None))
    return out


def attachment_name(rig, mesh_path: str) -> str:
    """The SmileAttachment prim's name: the mesh's, unless a key point has it."""
    name = mesh_path.rpartition("/")[2]
    return f"{name}_mesh" if name in rig.keypoints else name


def write_attachment(stage, rig_path: str, name: str, att: Attachment):
    from pxr import Sdf, Vt

    prim = stage.DefinePrim(f"{rig_path}/{name}", ATTACHMENT_TYPE)
    u, T = Sdf.VariabilityUniform, Sdf.ValueTypeNames
    prim.CreateRelationship("mesh", custom=False).SetTargets([Sdf.Path(att.mesh)])
    prim.CreateAttribute("mode", T.Token, custom=False, variability=u).Set(att.mode)
    if att.key_point:
        prim.CreateAttribute("keyPoint", T.Token, custom=False, variability=u).Set(att.key_point)
    if att.jaw_weights is not None:
        prim.CreateAttribute("jawWeights", T.FloatArray, custom=False, variability=u).Set(
            Vt.FloatArray.FromNumpy(np.ascontiguousarray(att.jaw_weights, dtype=np.float32)))
    if att.binding is not None:
        b = att.binding
        prim.CreateAttribute("skinVertices", T.Int3Array, custom=False, variability=u).Set(
            Vt.Vec3iArray.FromNumpy(np.ascontiguousarray(b.vertices, dtype=np.int32)))
        prim.CreateAttribute("barycentric", T.Double3Array, custom=False, variability=u).Set(
            Vt.Vec3dArray.FromNumpy(np.ascontiguousarray(b.barycentric, dtype=np.float64)))
        prim.CreateAttribute("offsets", T.Double3Array, custom=False, variability=u).Set(
            Vt.Vec3dArray.FromNumpy(np.ascontiguousarray(b.offsets, dtype=np.float64)))
    return prim


def skin_space_points(stage, rig, mesh_path: str, *, topology: bool = True, cache=None):
    """``(MeshData, points in skin space (m, 3))`` of an attached mesh."""
    mesh = usdio.read_mesh(stage, mesh_path, topology=topology)
    return mesh, _points_h(mesh.points, to_skin(stage, rig.mesh, mesh_path, cache))


def bind(stage, rig, mesh_path: str, mode: str, key_point: str = "", *, skin=None, face_size: float,
         cache=None, jaw_weights=None) -> Attachment:
    """An :class:`Attachment` of ``mesh_path`` in ``mode``, bound to the rig's skin (``skin``:
    its MeshData, read if not given); ``jaw_weights`` (m,) for a jaw-mode mesh. Bad input
    raises AssetError naming the prim."""
    from pxr import UsdGeom

    file = rig.file or usdio.stage_file(stage)
    if mode not in MODES:
        raise AssetError(f"unknown attachment mode {mode!r} (known: {', '.join(MODES)})", file=file,
                         prim=mesh_path)
    if mesh_path == rig.mesh:
        raise AssetError("is the rig's skin mesh; it cannot be attached to itself", file=file, prim=mesh_path)
    if mode == "eye":
        kp = rig.keypoints.get(key_point)
        eye = kp.binding.eye if kp is not None and kp.binding.kind == "eye" else None
        if not eye:
            raise AssetError(f"an eye attachment needs a pupil key point bound to an eye prim, "
                             f"{key_point or 'none'} is not", file=file, prim=mesh_path, attribute="keyPoint",
                             hint="author --eyes LEFT,RIGHT binds the pupils")
        eye_prim = stage.GetPrimAtPath(eye)
        if not eye_prim or not eye_prim.IsA(UsdGeom.Xformable):
            raise AssetError("the eye prim is not Xformable", file=file, prim=eye, attribute="xformOpOrder")
        if not (mesh_path == eye or mesh_path.startswith(eye + "/")):
            raise AssetError(f"an eye-mode mesh must be the eye prim {eye} or lie under it (so the gaze "
                             "turns it)", file=file, prim=mesh_path, attribute="mesh")
        return Attachment(mesh_path, mode, key_point)
    mesh = usdio.read_mesh(stage, mesh_path, topology=False)  # a Mesh with finite points, or a clear error
    if mode != "surface":
        if jaw_weights is not None:
            jaw_weights = np.asarray(jaw_weights, dtype=np.float64).reshape(-1)
            if mode != "jaw" or len(jaw_weights) != len(mesh.points):
                raise AssetError(f"jaw weights need a jaw-mode mesh and one weight per point "
                                 f"({len(jaw_weights)} for {len(mesh.points)} points, mode {mode})",
                                 file=file, prim=mesh_path, attribute="points")
        return Attachment(mesh_path, mode, jaw_weights=jaw_weights)
    skin = skin or usdio.read_mesh(stage, rig.mesh)
    mesh, pts = skin_space_points(stage, rig, mesh_path, cache=cache)
    try:
        binding = attach.bind_surface(skin.points, skin.triangles, pts, mesh.triangles,
                                      root_distance=attach.ROOT_DISTANCE * face_size,
                                      max_distance=attach.MAX_DISTANCE * face_size)
    except ValueError as exc:
        raise AssetError(f"no skin surface near it: {exc}", file=file, prim=mesh_path, attribute="points",
                         hint="attach it as rigid or static, or move it onto the skin") from None
    return Attachment(mesh_path, mode, binding=binding)


def surface_offsets(stage, rig, att: Attachment, skin, skin_offsets, *, cache=None, eyeballs=None) -> np.ndarray:
    """(m, 3) offsets of a surface-attached mesh, in its own local space, for skin offsets
    ``skin_offsets`` (n, 3, skin-local), kept no deeper in the rig's eyeballs than on the
    neutral (``eyeballs``: :func:`usdsmile.usd.anatomy.eyeballs`, read if not given)."""
    if eyeballs is None:
        from usdsmile.usd import anatomy

        eyeballs = anatomy.eyeballs(stage, rig)
    from usdsmile.mesh.shapes import face_size

    moved = attach.surface_offsets(att.binding, skin.points, skin_offsets, eyeballs, rig.frame,
                                   attach.ROOT_DISTANCE * face_size(rig))
    m = to_skin(stage, rig.mesh, att.mesh, cache)
    return moved @ np.linalg.inv(m[:3, :3])


def jaw_offsets(stage, rig, att: Attachment, motion, *, cache=None) -> np.ndarray:
    """(m, 3) offsets of a jaw-attached mesh, in its own local space, for the jaw's rigid
    ``motion`` (face frame, :func:`usdsmile.mesh.attach.jaw_transform`)."""
    from usdsmile.core.frame import to_face, vectors_to_mesh

    _, pts = skin_space_points(stage, rig, att.mesh, topology=False, cache=cache)
    moved = vectors_to_mesh(attach.jaw_offsets(to_face(pts, rig.frame), motion, att.jaw_weights), rig.frame)
    return moved @ np.linalg.inv(to_skin(stage, rig.mesh, att.mesh, cache)[:3, :3])


def jaw_motion(rig, smile, face_basis):
    """The jaw's rigid motion (face frame) for ``smile`` on ``rig``, or None (no jaw, closed)."""
    from usdsmile.mesh import shapes

    return attach.jaw_transform(face_basis, shapes.handle_displacements(rig, smile))


class AttachedShapes:
    """The smile offsets of a rig's attached meshes that get shapes of their own: surface
    meshes from the skin's offsets, jaw meshes from the jaw's motion (one read of the
    attachments and the skin for every smile)."""

    def __init__(self, stage, rig, attachments=None):
        self.stage, self.rig = stage, rig
        self.attachments = read_attachments(stage, rig) if attachments is None else attachments
        self.surface = [a for a in self.attachments if a.mode == "surface"]
        self.jaw = [a for a in self.attachments if a.mode == "jaw"]
        self.skin = usdio.read_mesh(stage, rig.mesh) if self.surface else None
        if self.surface:
            from usdsmile.usd import anatomy

            self.eyeballs = anatomy.eyeballs(stage, rig)
        self._cache = xform_cache()
        file = rig.file or usdio.stage_file(stage)
        for att in self.surface + self.jaw:
            n = len(usdio.read_mesh(stage, att.mesh, topology=False).points)
            if att.mode == "jaw":
                if att.jaw_weights is not None and len(att.jaw_weights) != n:
                    raise AssetError(f"{len(att.jaw_weights)} jawWeights for the mesh's {n} points: re-author "
                                     "the rig", file=file, prim=att.path, attribute="jawWeights")
                continue
            b = att.binding
            if len(b) != n:
                raise AssetError(f"the binding has {len(b)} points for the mesh's {n}: re-author the rig",
                                 file=file, prim=att.path, attribute="skinVertices")
            if len(b) and (b.vertices.min() < 0 or b.vertices.max() >= len(self.skin.points)):
                raise AssetError(f"skinVertices reach past the skin's {len(self.skin.points)} points",
                                 file=file, prim=att.path, attribute="skinVertices")

    @property
    def moving(self) -> list[Attachment]:
        return self.surface + self.jaw

    def offsets(self, skin_offsets, jaw=None) -> dict[str, np.ndarray]:
        """mesh path -> (m, 3) offsets in that mesh's local space: every surface mesh, and
        every jaw mesh when the jaw moves (``jaw``: its rigid motion, None: it does not)."""
        out = {a.mesh: surface_offsets(self.stage, self.rig, a, self.skin, skin_offsets, cache=self._cache,
                                           eyeballs=self.eyeballs)
               for a in self.surface}
        if jaw is not None:
            out.update({a.mesh: jaw_offsets(self.stage, self.rig, a, jaw, cache=self._cache) for a in self.jaw})
        return out

    def write(self, smile: str, skin_offsets, face_size: float, jaw=None) -> dict[str, int]:
        """Write ``<mesh>/Smile_<smile>`` on every surface-attached mesh and, when the jaw moves,
        every jaw-attached one (a closed jaw's stale shape is removed); mesh -> moving points."""
        from usdsmile.usd import skel as skelio

        out = {}
        for mesh, off in self.offsets(skin_offsets, jaw).items():
            out[mesh] = skelio.write_blend_shape(self.stage, mesh, smile, off, face_size)[1]
        if jaw is None:
            for att in self.jaw:
                remove_blend_shape(self.stage, att.mesh, smile)
        return out


def remove_blend_shape(stage, mesh_path: str, smile: str) -> None:
    """Take ``smile``'s BlendShape off ``mesh_path`` (prim and binding entry), if it has one."""
    from pxr import UsdSkel

    from usdsmile.usd import skel as skelio

    path = skelio.shape_path(mesh_path, smile)
    if not stage.GetPrimAtPath(path):
        return
    stage.RemovePrim(path)
    binding = UsdSkel.BindingAPI(stage.GetPrimAtPath(mesh_path))
    names = list(binding.GetBlendShapesAttr().Get() or [])
    targets = list(binding.GetBlendShapeTargetsRel().GetTargets())
    if smile in names:
        i = names.index(smile)
        names.pop(i)
        if i < len(targets):
            targets.pop(i)
        binding.GetBlendShapesAttr().Set(names)
        binding.GetBlendShapeTargetsRel().SetTargets(targets)


# ---------------------------------------------------------------- bake


def bake_skel(stage, rig, smiles, skin_offsets: dict, face_size: float, skel_path: str, root_prim,
              result, jaws: dict | None = None) -> None:
    """UsdSkel bake of the attached meshes: a BlendShape per smile on each surface-attached
    mesh and, per smile that opens the jaw (``jaws``: smile -> the jaw's rigid motion or
    None), on each jaw-attached one; every mesh that moves with the head (surface, rigid,
    jaw) bound rigidly to the head joint; eyes turn through their eye prims' xform ops,
    static meshes are left alone."""
    from usdsmile.usd import skel as skelio

    shapes = AttachedShapes(stage, rig)
    jaws = jaws or {}
    offsets = {name: shapes.offsets(skin_offsets[name], jaws.get(name)) for name in smiles} if shapes.moving else {}
    cache = xform_cache()
    root_l2w = local_to_world(cache, root_prim)
    for att in shapes.attachments:
        if att.mode in ("eye", "static"):
            continue
        for name in smiles:
            if att.mesh in offsets.get(name, {}):
                skelio.write_blend_shape(stage, att.mesh, name, offsets[name][att.mesh], face_size)
        l2w = local_to_world(cache, stage.GetPrimAtPath(att.mesh))
        skelio.bind_rigidly(stage, att.mesh, skel_path, l2w @ np.linalg.inv(root_l2w))
        result.prims[f"attached:{att.mesh}"] = att.mode


def bake_points(stage, rig, tl, skin_offsets: dict, head_mesh, pivot_mesh, result,
                jaws: dict | None = None) -> None:
    """Point-sample bake of the attached meshes: time-sampled points on surface-attached ones
    and on jaw-attached ones the smiles open the jaw for, the head rotation (about the pivot)
    on every one that moves with the head."""
    from pxr import UsdGeom

    shapes = AttachedShapes(stage, rig)
    jaws = jaws or {}
    offsets = {name: shapes.offsets(skin_offsets[name], jaws.get(name)) for name in tl.smiles} if shapes.moving else {}
    cache = xform_cache()
    for att in shapes.attachments:
        if att.mode in ("eye", "static"):
            continue
        geom = UsdGeom.Mesh(stage.GetPrimAtPath(att.mesh))
        if any(att.mesh in offsets.get(n, {}) for n in tl.smiles):
            base = usdio.read_mesh(stage, att.mesh, topology=False).points.astype(np.float32)
            dense = np.stack([offsets[n].get(att.mesh, np.zeros_like(base)) for n in tl.smiles]).astype(np.float32)
            sample_points(geom, base, dense, tl)
        into = np.linalg.inv(to_skin(stage, rig.mesh, att.mesh, cache))  # skin-local -> this mesh's
        head = rotation_into(into, head_mesh, what="attached mesh", prim=att.mesh)
        prim = geom.GetPrim()
        set_order(prim, [], head_ops(prim, point_into(into, pivot_mesh)[:3], quats_wxyz(head), tl.frames))
        result.prims[f"attached:{att.mesh}"] = att.mode
