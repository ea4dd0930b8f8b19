"""What a glTF export holds, read from a face asset's stage: a :class:`Scene` in glTF space.

Every mesh of the rig (the skin and its SmileAttachment meshes), in metres and +Y up,
split where faceVarying UVs need it; one morph target per smile: the asset's own
BlendShape offsets (``Smile_<type>`` under each mesh, as transfer and bake write them)
when the skin has one, else the offsets the bake would write (:func:`usdsmile.mesh.shapes.
mesh_offsets` on the asset's basis, :class:`usdsmile.usd.attachments.AttachedShapes` for
the attached meshes); the key points, the head rotation of each set about O, and, for
``--bake``, the clip of :func:`usdsmile.motion.motion` on the same timeline as the bake.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from usdsmile.core import frame as face_frame
from usdsmile.core import rotation as euler
from usdsmile.core.errors import AssetError, UsageError
from usdsmile.core.rotation import quat_from_matrix
from usdsmile.export import space
from usdsmile.usd import usdio


@dataclass
class Part:
    """One glTF mesh: a USD Mesh prim's triangles in glTF space."""

    prim: str
    mode: str  # "skin" or the attachment mode
    positions: np.ndarray  # (v, 3) float32, metres, +Y up
    normals: np.ndarray  # (v, 3) float32, unit
    indices: np.ndarray  # (t * 3,) uint32, counter-clockwise
    uvs: np.ndarray | None  # (v, 2) float32, glTF's top-left origin
    point_of_vertex: np.ndarray | None  # (v,) USD point of each vertex; None: vertex i is point i
    to_gltf: np.ndarray  # (4, 4) row-vector: the mesh's local space -> glTF
    targets: dict = field(default_factory=dict)  # smile -> (v, 3) float32 offsets, glTF space
    n_points: int = 0  # the USD mesh's points

    @property
    def follows_head(self) -> bool:
        return self.mode != "static"


@dataclass
class Clip:
    name: str
    times: np.ndarray  # (f,) seconds
    weights: np.ndarray  # (f, s) for Scene.smiles
    head: np.ndarray  # (f, 4) quaternions x, y, z, w (glTF)
    keypoints: np.ndarray  # (f, k, 3) glTF positions (head rotation removed: the head node turns them)
    frames: tuple[int, int] = (0, 0)
    fps: float = 24.0


@dataclass
class Scene:
    asset: str
    rig: str
    meters_per_unit: float
    up_axis: str
    smiles: list[str]
    parts: list[Part]
    pivot: np.ndarray  # (3,) glTF: O, the head rotation's centre
    head: dict  # smile -> (4,) quaternion x, y, z, w at the apex
    labels: list[str]
    neutral: np.ndarray  # (k, 3) glTF
    smiling: dict  # smile -> (k, 3) glTF
    sources: dict  # smile -> "blendshape" or "computed"
    clip: Clip | None = None
    eyes: list = field(default_factory=list)  # usdsmile.export.gaze.Eye: the gaze of each bound pupil
    front: tuple = (0.0, 0.0, 1.0)  # glTF direction the face looks (face frame +Z)
    up: tuple = (0.0, 1.0, 0.0)  # glTF direction of the face frame's +Y


def _uvs(prim, counts_total: int, n_points: int):
    """(values (m or n, 2), per_corner) of primvars:st, or (None, False) if absent or unusable."""
    from pxr import UsdGeom

    pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar("st")
    if not pv or not pv.HasAuthoredValue():
        return None, False
    values = pv.ComputeFlattened()
    if values is None:
        return None, False
    values = np.asarray(values, dtype=np.float32).reshape(-1, 2)
    interp = pv.GetInterpolation()
    if interp == UsdGeom.Tokens.faceVarying and len(values) == counts_total:
        return values, True
    if interp in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying) and len(values) == n_points:
        return values, False
    return None, False


def _authored_normals(prim, n_points: int, m) -> np.ndarray | None:
    """The mesh's own per-point normals carried to glTF space (unit, float32), or None when it
    has none per point (faceVarying ones would split vertices: the normals are computed)."""
    from pxr import UsdGeom

    mesh = UsdGeom.Mesh(prim)
    attr = mesh.GetNormalsAttr()
    if not attr.HasAuthoredValue() or mesh.GetNormalsInterpolation() not in (UsdGeom.Tokens.vertex,
                                                                           UsdGeom.Tokens.varying):
        return None
    value = attr.Get()
    if value is None or len(value) != n_points:
        return None
    n = space.transform_vectors(value, m, np.float32)
    length = np.sqrt(np.einsum("ij,ij->i", n, n))
    if not np.all(np.isfinite(length)) or length.min() < 1e-12:
        return None
    return (n / length[:, None]).astype(np.float32)


def read_part(stage, prim_path: str, mode: str, to_world: np.ndarray, world_to_gltf: np.ndarray) -> Part:
    """The glTF mesh of the Mesh at ``prim_path`` (``to_world``: its local-to-world, row-vector)."""
    from pxr import UsdGeom

    mesh = usdio.read_mesh(stage, prim_path)
    prim = stage.GetPrimAtPath(prim_path)
    m = to_world @ world_to_gltf
    file = usdio.stage_file(stage)
    if not space.is_similarity(m[:3, :3]):
        raise AssetError("its transform shears or scales unevenly; glTF morph offsets and the head "
                         "rotation cannot be carried", file=file, prim=prim_path, attribute="xformOpOrder")
    counts = mesh.face_vertex_counts
    flip = (np.linalg.det(m[:3, :3]) < 0) != (UsdGeom.Mesh(prim).GetOrientationAttr().Get() == "leftHanded")
    # triangles in order (the common case, and a million-point face's) need no corner table
    in_order = not flip and bool(counts.size) and counts.min() == 3 == counts.max()
    corners = None if in_order else space.fan_corners(counts)
    if flip:
        corners = corners[:, ::-1]
    uv, per_corner = _uvs(prim, int(counts.sum()), len(mesh.points))
    corner_points = mesh.face_vertex_indices
    vertex_of_corner, point_of_vertex = space.split_vertices(
        corner_points, space.uv_keys(uv) if per_corner else None)
    points = space.transform_points(mesh.points, m)
    point_tris = corner_points.reshape(-1, 3) if in_order else corner_points[corners]
    normals = _authored_normals(prim, len(mesh.points), m)
    if normals is None:
        normals = space.vertex_normals(points, point_tris)
    if point_of_vertex is None:
        positions, vnormals = points, normals
        uvs = uv
    else:
        positions, vnormals = points[point_of_vertex], normals[point_of_vertex]
        uvs = None
        if uv is not None:
            uvs = np.zeros((len(point_of_vertex), 2), dtype=np.float32)
            uvs[vertex_of_corner] = uv
    if uvs is not None:
        uvs = np.column_stack([uvs[:, 0], np.float32(1.0) - uvs[:, 1]])
    if point_of_vertex is None:
        indices = point_tris.reshape(-1)
    else:
        indices = vertex_of_corner if in_order else vertex_of_corner[corners].reshape(-1)
    indices = np.ascontiguousarray(indices)  # non-negative: int32 is read as uint32 without a copy
    indices = indices.view(np.uint32) if indices.dtype == np.int32 else indices.astype(np.uint32)
    return Part(prim_path, mode, positions.astype(np.float32), vnormals.astype(np.float32, copy=False),
                indices, None if uvs is None else uvs.astype(np.float32, copy=False), point_of_vertex, m,
                n_points=len(mesh.points))


def part_offsets(part: Part, offsets) -> np.ndarray:
    """(v, 3) float32 glTF-space offsets of ``part``'s vertices from (n, 3) mesh-local USD offsets."""
    off = space.transform_vectors(offsets, part.to_gltf, np.float32)
    return off if part.point_of_vertex is None else off[part.point_of_vertex]


def smile_offsets(stage, rig, names, cache_dir=None, *, attached=None, sizes=None) -> tuple[dict, dict]:
    """``(smile -> mesh path -> (n, 3) mesh-local offsets, smile -> source)``: the asset's
    BlendShapes where the skin has one for the smile, else the bake's computation.
    ``attached`` (the rig's attachments) and ``sizes`` (mesh path -> points): when the caller
    has read them already."""
    from usdsmile.mesh import shapes
    from usdsmile.usd import basis, skel
    from usdsmile.usd.attachments import AttachedShapes, jaw_motion, read_attachments

    attached = read_attachments(stage, rig) if attached is None else attached
    if sizes is None:  # each mesh read once, not once a smile
        sizes = {m: len(usdio.read_mesh(stage, m, topology=False).points)
                 for m in [rig.mesh] + [att.mesh for att in attached]}
    out, sources = {}, {}
    face_basis, computer = None, None
    for name in names:
        skin = skel.read_blend_shape(stage, rig.mesh, name, sizes[rig.mesh])
        if skin is not None:
            got = {rig.mesh: skin}
            for att in attached:
                shape = skel.read_blend_shape(stage, att.mesh, name, sizes[att.mesh])
                if shape is not None:
                    got[att.mesh] = shape
            out[name], sources[name] = got, "blendshape"
            continue
        if face_basis is None:
            face_basis, _ = basis.asset_basis(stage, rig, cache_dir=cache_dir)
            computer = AttachedShapes(stage, rig, attached)
        smile = rig.smiles[name]
        skin = shapes.mesh_offsets(rig, smile, face_basis)
        got = {rig.mesh: skin}
        if computer.moving:
            got.update(computer.offsets(skin, jaw_motion(rig, smile, face_basis)))
        out[name], sources[name] = got, "computed"
    return out, sources


def _head_quat(rig, rotations_face, skin_to_gltf) -> np.ndarray:
    """(f, 4) glTF quaternions (x, y, z, w) of face-frame column rotations (f, 3, 3)."""
    from usdsmile.usd.animate import mesh_rotations
    from usdsmile.usd.spaces import rotation_into

    row = rotation_into(skin_to_gltf, mesh_rotations(rig, rotations_face), what="glTF space", prim=rig.mesh)
    wxyz = quat_from_matrix(np.swapaxes(row, 1, 2))
    return np.concatenate([wxyz[:, 1:], wxyz[:, :1]], axis=1)


def _face_to_gltf(rig, pts, skin_to_gltf) -> np.ndarray:
    flat = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
    out = space.transform_points(face_frame.to_mesh(flat, rig.frame), skin_to_gltf)
    return out.reshape(np.shape(pts))


def select_smiles(rig, spec: str | None) -> list[str]:
    """The sets ``--smile`` names: one type (catalogue names resolve), ``all`` (default), or a
    bake sequence ``a:1-24,b:25-48``."""
    from usdsmile.core import catalogue, timing

    if spec is None or spec == "all":
        return sorted(rig.smiles)
    names = []
    for name, _ in timing.parse_smiles(spec):
        chosen = catalogue.select(name, rig.smiles, file=rig.file, prim=rig.path)
        if chosen not in names:
            names.append(chosen)
    return names


def bake_spec(spec: str | None, names: list[str], frames) -> str:
    """The bake's ``--smile`` spec for the clip: the user's sequence as given, else the sets one
    after another in equal parts of ``frames``."""
    from usdsmile.core import timing

    if spec not in (None, "all") and any(r is not None for _, r in timing.parse_smiles(spec)):
        return spec
    if len(names) == 1:
        return names[0]
    start, end = frames
    if end - start + 1 < 2 * len(names):
        raise UsageError(f"--bake {start}:{end} is too short for {len(names)} smiles one after another "
                         f"(each needs two frames)")
    edges = np.linspace(start, end + 1, len(names) + 1).round().astype(int)
    return ",".join(f"{n}:{a}-{b - 1}" for n, a, b in zip(names, edges[:-1], edges[1:]))


def gather(stage, rig, spec: str | None = None, *, bake=None, fps: float = 24.0, cache_dir=None) -> Scene:
    """The :class:`Scene` of ``rig`` on ``stage``: see the module doc. ``bake``: (first, last)
    frame of the clip, or None."""
    from pxr import UsdGeom

    from usdsmile.motion import motion, timeline
    from usdsmile.mesh import shapes
    from usdsmile.usd.attachments import read_attachments
    from usdsmile.usd.spaces import local_to_world, xform_cache

    names = select_smiles(rig, spec)
    mpu, up = float(UsdGeom.GetStageMetersPerUnit(stage)), str(UsdGeom.GetStageUpAxis(stage))
    w2g = space.world_to_gltf(mpu, up)
    cache = xform_cache()
    attached = read_attachments(stage, rig)
    meshes = [(rig.mesh, "skin")] + [(a.mesh, a.mode) for a in attached]
    parts = [read_part(stage, p, mode, local_to_world(cache, stage.GetPrimAtPath(p)), w2g) for p, mode in meshes]
    skin_to_gltf = parts[0].to_gltf
    offsets, sources = smile_offsets(stage, rig, names, cache_dir, attached=attached,
                                     sizes={part.prim: part.n_points for part in parts})
    for part in parts:
        if any(part.prim in offsets[n] for n in names):
            for n in names:
                off = offsets[n].get(part.prim)
                part.targets[n] = (part_offsets(part, off) if off is not None
                                   else np.zeros_like(part.positions))
    labels = list(rig.labels)
    neutral = _face_to_gltf(rig, rig.neutral(labels), skin_to_gltf)
    smiling, head = {}, {}
    positions = {n: shapes.smiling_positions(rig, rig.smiles[n]) for n in names}
    for n in names:
        s = rig.smiles[n]
        pos = positions[n]
        smiling[n] = _face_to_gltf(rig, np.array([pos.get(l, rig.keypoints[l].neutral) for l in labels]),
                                   skin_to_gltf)
        try:
            rot = euler.matrix(s.rotation, s.rotation_order)
        except ValueError as exc:
            raise AssetError(f"smile set {n}: {exc}", file=rig.file, prim=rig.path) from exc
        head[n] = _head_quat(rig, rot[None], skin_to_gltf)[0]
    scene = Scene(usdio.stage_file(stage), rig.path, mpu, up, names, parts,
                  _face_to_gltf(rig, np.zeros((1, 3)), skin_to_gltf)[0], head, labels, neutral, smiling, sources)
    axes = space.transform_vectors(face_frame.vectors_to_mesh(np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]),
                                                              rig.frame), skin_to_gltf)
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    scene.front, scene.up = tuple(map(float, axes[0])), tuple(map(float, axes[1]))
    tl = None
    if bake is not None:
        if not names:
            raise AssetError("has no smile sets to bake", file=rig.file, prim=rig.path,
                             hint="usdsmile transfer gives it one")
        tl = timeline(rig, bake_spec(spec, names, bake), bake, fps, None, None, None)
        mo = motion(rig, tl)
        weights = np.zeros((len(tl.frames), len(names)))
        for j, n in enumerate(tl.smiles):
            weights[:, names.index(n)] = tl.weights[:, j]
        scene.clip = Clip("bake", np.asarray(tl.times, dtype=np.float64), weights,
                          _head_quat(rig, mo.head, skin_to_gltf),
                          _face_to_gltf(rig, mo.keypoints, skin_to_gltf), (tl.start, tl.end), tl.fps)
    from usdsmile.export import gaze

    scene.eyes = gaze.eyes(stage, rig, parts, names, w2g, lambda r: _head_quat(rig, r, skin_to_gltf), positions,
                           tl, cache)
    return scene
