"""Read and write the usdSmile schema on USD stages: USD <-> :mod:`usdsmile.core.model`.

The only module (with the commands' writers) that knows attribute names.
"""

from __future__ import annotations

import contextlib
import os
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from usdsmile import __version__
from usdsmile.core.errors import AssetError, InputError, KeyPointError
from usdsmile.core.model import (
    BINDINGS,
    ORIGIN,
    Binding,
    FaceRig,
    KeyPoint,
    Provenance,
    SmileSet,
)

RIG_TYPE = "SmileRig"
KEYPOINT_TYPE = "SmileKeyPoint"
SET_API = "SmileSetAPI"
USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def set_attr(name: str, instance: str) -> str:
    """``smileSet:<instance>:<name>``."""
    return f"smileSet:{instance}:{name}"


@dataclass(frozen=True)
class MeshData:
    path: str
    points: np.ndarray  # (n, 3) float64, mesh-local
    face_vertex_counts: np.ndarray  # (f,) int
    face_vertex_indices: np.ndarray  # (m,) int

    @cached_property
    def _fan(self) -> tuple[np.ndarray, np.ndarray]:
        counts, idx = self.face_vertex_counts, self.face_vertex_indices
        if counts.size and np.all(counts == 3):  # a view of USD's own array, no copy
            return idx.reshape(-1, 3), np.arange(len(counts))
        from usdsmile.mesh.topology import triangulate

        return triangulate(counts, idx)

    @property
    def triangles(self) -> np.ndarray:
        """Fan triangulation (t, 3) of the faces (:func:`usdsmile.mesh.topology.triangulate`)."""
        return self._fan[0]

    def triangle_faces(self) -> np.ndarray:
        """For each fan triangle, the index of the face it comes from."""
        return self._fan[1]


def open_stage(path: str | os.PathLike, *, load_all: bool = True):
    """Open a USD stage, or raise :class:`InputError` with one clear line."""
    import stat

    from pxr import Sdf, Tf, Usd

    file = original_file(os.fspath(path))  # messages name the asset, not a working copy
    path = os.fspath(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        if os.path.islink(path):
            raise InputError(f"dangling symbolic link (to {os.readlink(path)})", file=file) from None
        raise InputError("no such file", file=file) from None
    except OSError as exc:
        raise InputError(f"cannot stat: {exc.strerror or exc}", file=file) from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError("is a folder, not a USD file", file=file)
    if not path.lower().endswith(USD_SUFFIXES):
        raise InputError(f"not a USD file (expected {', '.join(USD_SUFFIXES)})", file=file)
    if st.st_size == 0:
        raise InputError("empty file, not a USD layer", file=file)
    if not os.access(path, os.R_OK):
        raise InputError("cannot read the file (permission denied)", file=file)
    try:
        cached = Sdf.Layer.Find(path)
        if cached is not None and not cached.dirty:
            cached.Reload()  # another handle may hold a stale copy of a file changed on disk
        stage = Usd.Stage.Open(path, Usd.Stage.LoadAll if load_all else Usd.Stage.LoadNone)
    except Tf.ErrorException as exc:
        raise InputError(f"cannot open as USD: {_first_error(exc).replace(path, file)}", file=file,
                         hint="is the file truncated or corrupt, or not USD at all?") from None
    except Exception as exc:  # noqa: BLE001 - anything else the USD bindings raise
        raise InputError(f"cannot open as USD: {type(exc).__name__}: {exc}", file=file) from None
    if stage is None:
        raise InputError("cannot open as USD", file=file)
    return stage


def _first_error(exc: Exception) -> str:
    """The useful part of a Tf.ErrorException: the quoted commentary of its first error."""
    import re

    text = " ".join(str(exc).split())
    start = text.find(" : '")
    if start >= 0:
        end = text.find("'", start + 4)
        if end > start:
            text = text[start + 4:end]
    return re.sub(r"pxrInternal_v[0-9_]+__pxrReserved__::", "", text)[:300]


_ALIASES: dict[str, str] = {}


@contextlib.contextmanager
def file_alias(working_copy: str | os.PathLike, shown_as: str | os.PathLike):
    """Name ``shown_as`` in messages about a stage opened from ``working_copy``."""
    key = os.path.realpath(working_copy)
    _ALIASES[key] = str(shown_as)
    try:
        yield
    finally:
        _ALIASES.pop(key, None)


def original_file(path: str) -> str:
    """The asset a working copy stands for (see :func:`file_alias`), else ``path`` itself."""
    return _ALIASES.get(os.path.realpath(path), path)


def stage_file(stage) -> str:
    """The file a stage's messages should name (the asset, not a working copy or edit layer)."""
    root = stage.GetRootLayer()
    if root.anonymous and root.subLayerPaths:
        return str(root.subLayerPaths[0])
    path = root.realPath or root.identifier
    return _ALIASES.get(os.path.realpath(path), path) if root.realPath else path


def find_rigs(stage) -> list:
    from pxr import Usd

    return [p for p in stage.Traverse(Usd.TraverseInstanceProxies()) if p.GetTypeName() == RIG_TYPE]


def rig_prim(stage, rig_path: str | None = None):
    """The SmileRig prim at ``rig_path``, or the asset's only one."""
    file = stage_file(stage)
    if rig_path:
        prim = stage.GetPrimAtPath(rig_path)
        if not prim or prim.GetTypeName() != RIG_TYPE:
            raise AssetError(f"no {RIG_TYPE} prim there", file=file, prim=rig_path)
        return prim
    rigs = find_rigs(stage)
    if not rigs:
        raise AssetError(f"no {RIG_TYPE} prim: the asset has no smile rig",
                         file=file, hint="usdsmile author adds one")
    if len(rigs) > 1:
        paths = ", ".join(str(r.GetPath()) for r in rigs)
        raise AssetError(f"several {RIG_TYPE} prims ({paths})", file=file, hint="name one with --rig")
    return rigs[0]


def _get(prim, name: str, default=None):
    attr = prim.GetAttribute(name)
    if not attr:
        return default
    value = attr.Get()
    return default if value is None else value


def _array(prim, name: str, file: str, shape_cols: int | None = None) -> np.ndarray:
    value = _get(prim, name, [])
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise AssetError("not numeric", file=file, prim=str(prim.GetPath()), attribute=name) from None
    if shape_cols is not None:
        arr = arr.reshape(-1, shape_cols)
    return arr


def read_keypoint(prim, file: str) -> KeyPoint:
    path = str(prim.GetPath())
    attr = prim.GetAttribute("neutralPosition")
    neutral = attr.Get() if attr and attr.HasAuthoredValue() else None  # the fallback is no position
    if neutral is None:
        raise KeyPointError("neutral position is missing", file=file, prim=path, attribute="neutralPosition")
    neutral = np.asarray(neutral, dtype=np.float64).reshape(3)
    kind = str(_get(prim, "binding", "none"))
    if kind not in BINDINGS:
        raise KeyPointError(f"unknown binding {kind!r}", file=file, prim=path, attribute="binding")
    idx = tuple(int(i) for i in _get(prim, "vertexIndices", []))
    w = tuple(float(x) for x in _get(prim, "weights", []))
    eye_rel = prim.GetRelationship("eye")
    targets = eye_rel.GetTargets() if eye_rel else []
    binding = Binding(kind, idx, w, int(_get(prim, "faceIndex", -1)), str(targets[0]) if targets else None)
    return KeyPoint(prim.GetName(), neutral, binding)


def read_smile_set(rig, name: str, file: str) -> SmileSet:
    path = str(rig.GetPath())
    a = lambda n: set_attr(n, name)  # noqa: E731
    labels = tuple(str(t) for t in _get(rig, a("keyPoints"), []))
    params = _array(rig, a("parameters"), file, 3)
    if len(params) != len(labels):
        raise AssetError(f"{len(params)} parameters for {len(labels)} key points",
                         file=file, prim=path, attribute=a("parameters"))
    smiling = _array(rig, a("smilingPositions"), file, 3)
    if len(smiling) not in (0, len(labels)):
        raise AssetError(f"{len(smiling)} smiling positions for {len(labels)} key points",
                         file=file, prim=path, attribute=a("smilingPositions"))
    return SmileSet(
        name=name, labels=labels, parameters=params,
        mode=str(_get(rig, a("mode"), "fapu")),
        rotation=np.asarray(_get(rig, a("rotation"), (0, 0, 0)), dtype=np.float64).reshape(3),
        rotation_order=str(_get(rig, a("rotationOrder"), "XYZ")),
        paper_fallbacks=tuple(str(t) for t in _get(rig, a("paperFallbacks"), [])),
        smiling=smiling if len(smiling) else None,
        provenance=Provenance(
            method=str(_get(rig, a("provenance:method"), "authored")),
            source=str(_get(rig, a("provenance:source"), "")),
            created=str(_get(rig, a("provenance:created"), "")),
            tool=str(_get(rig, a("provenance:tool"), "")),
            notes=str(_get(rig, a("provenance:notes"), "")),
        ),
    )


def smile_set_names(rig) -> list[str]:
    names = []
    for schema in rig.GetAppliedSchemas():
        base, _, instance = str(schema).partition(":")
        if base == SET_API and instance:
            names.append(instance)
    return names


def read_rig(stage, rig_path: str | None = None) -> FaceRig:
    """The :class:`FaceRig` of an asset (its only SmileRig, or the one at ``rig_path``)."""
    from pxr import Usd

    prim = rig_prim(stage, rig_path)
    file = stage_file(stage)
    path = str(prim.GetPath())
    frame = np.asarray(_get(prim, "faceFrame", np.eye(4)), dtype=np.float64).reshape(4, 4)
    rel = prim.GetRelationship("mesh")
    targets = rel.GetTargets() if rel else []
    keypoints: dict[str, KeyPoint] = {}
    for child in prim.GetFilteredChildren(Usd.TraverseInstanceProxies()):
        if child.GetTypeName() == KEYPOINT_TYPE:
            keypoints[child.GetName()] = read_keypoint(child, file)
    smiles = {n: read_smile_set(prim, n, file) for n in smile_set_names(prim)}
    pivot_attr = prim.GetAttribute("jawPivot")
    pivot = None
    if pivot_attr and pivot_attr.HasAuthoredValue():
        pivot = _array(prim, "jawPivot", file).reshape(-1)
        if pivot.shape != (3,):
            raise AssetError("is not a 3-vector", file=file, prim=path, attribute="jawPivot")
    return FaceRig(keypoints=keypoints, frame=frame, mesh=str(targets[0]) if targets else None,
                   path=path, profile=str(_get(prim, "profile", "paper")),
                   topology=str(_get(prim, "topology", "")), smiles=smiles, file=file, jaw_pivot=pivot)


def read_mesh(stage, mesh_path: str | None, *, time=None, topology: bool = True) -> MeshData:
    """Points and topology of the Mesh at ``mesh_path`` (mesh-local space).

    ``topology=False`` reads the points only (``face_vertex_counts``/``indices`` empty).
    """
    from pxr import Usd, UsdGeom

    file = stage_file(stage)
    if not mesh_path:
        raise AssetError("the rig names no mesh", file=file, attribute="mesh")
    prim = stage.GetPrimAtPath(mesh_path)
    if not prim:
        raise AssetError("no prim there", file=file, prim=mesh_path)
    if not prim.IsA(UsdGeom.Mesh):
        raise AssetError(f"is a {prim.GetTypeName() or 'typeless prim'}, not a Mesh", file=file, prim=mesh_path)
    mesh = UsdGeom.Mesh(prim)
    t = Usd.TimeCode.Default() if time is None else time
    points = mesh.GetPointsAttr().Get(t)
    if points is None or len(points) == 0:
        raise AssetError("mesh has no points", file=file, prim=mesh_path, attribute="points")
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(pts)):
        bad = int(np.nonzero(~np.isfinite(pts).all(axis=1))[0][0])
        raise AssetError(f"point {bad} is not finite", file=file, prim=mesh_path, attribute="points")
    if not topology:
        empty = np.zeros(0, np.int32)
        return MeshData(mesh_path, pts, empty, empty)
    # int32 views of USD's own arrays (no copy: a 1.75M-point face has 10M indices)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get() or np.zeros(0, np.int32))
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get() or np.zeros(0, np.int32))
    if counts.size and counts.min() < 3:
        raise AssetError(f"face {int(np.argmin(counts))} has fewer than 3 vertices", file=file, prim=mesh_path,
                         attribute="faceVertexCounts")
    if counts.sum() != len(indices):
        raise AssetError("faceVertexCounts do not add up to faceVertexIndices",
                         file=file, prim=mesh_path, attribute="faceVertexCounts")
    if len(indices) and (indices.min() < 0 or indices.max() >= len(pts)):
        raise AssetError("faceVertexIndices point past the points", file=file, prim=mesh_path,
                         attribute="faceVertexIndices")
    return MeshData(mesh_path, pts, counts, indices)


def check_bindings(rig: FaceRig, mesh: MeshData) -> None:
    """Raise :class:`KeyPointError` if a binding indexes past the mesh's points."""
    n = len(mesh.points)
    for label, kp in rig.keypoints.items():
        b = kp.binding
        if b.kind in ("vertex", "barycentric", "weights"):
            bad = [i for i in b.vertex_indices if not 0 <= i < n]
            if bad or not b.vertex_indices or len(b.weights) != len(b.vertex_indices):
                why = (f"vertex {bad[0]} is past the mesh's {n} points" if bad
                       else "vertexIndices and weights do not match")
                raise KeyPointError(why, file=rig.file, prim=f"{rig.path}/{label}", attribute="vertexIndices")


# ---------------------------------------------------------------- writing


def define_rig(stage, rig: FaceRig, rig_path: str):
    """Author ``rig`` (key points and smile sets) at ``rig_path`` on the stage's edit target."""
    from pxr import Gf, Sdf, Vt

    prim = stage.DefinePrim(rig_path, RIG_TYPE)
    if rig.mesh:
        prim.CreateRelationship("mesh", custom=False).SetTargets([Sdf.Path(rig.mesh)])
    prim.CreateAttribute("profile", Sdf.ValueTypeNames.Token, custom=False, variability=Sdf.VariabilityUniform).Set(rig.profile)
    prim.CreateAttribute("topology", Sdf.ValueTypeNames.String, custom=False, variability=Sdf.VariabilityUniform).Set(rig.topology)
    prim.CreateAttribute("faceFrame", Sdf.ValueTypeNames.Matrix4d, custom=False, variability=Sdf.VariabilityUniform).Set(
        Gf.Matrix4d(*np.asarray(rig.frame, dtype=float).reshape(16).tolist()))
    if rig.jaw_pivot is not None:
        prim.CreateAttribute("jawPivot", Sdf.ValueTypeNames.Point3d, custom=False,
                             variability=Sdf.VariabilityUniform).Set(Gf.Vec3d(*map(float, rig.jaw_pivot)))
    order = [ORIGIN] + list(rig.labels) if ORIGIN in rig.keypoints else list(rig.labels)
    for label in order:
        kp = rig.keypoints[label]
        child = stage.DefinePrim(f"{rig_path}/{label}", KEYPOINT_TYPE)
        child.CreateAttribute("neutralPosition", Sdf.ValueTypeNames.Point3d, custom=False).Set(Gf.Vec3d(*map(float, kp.neutral)))
        b = kp.binding
        u = Sdf.VariabilityUniform
        child.CreateAttribute("binding", Sdf.ValueTypeNames.Token, custom=False, variability=u).Set(b.kind)
        if b.vertex_indices:
            child.CreateAttribute("vertexIndices", Sdf.ValueTypeNames.IntArray, custom=False, variability=u).Set(Vt.IntArray(list(b.vertex_indices)))
            child.CreateAttribute("weights", Sdf.ValueTypeNames.DoubleArray, custom=False, variability=u).Set(Vt.DoubleArray(list(b.weights)))
        if b.face_index >= 0:
            child.CreateAttribute("faceIndex", Sdf.ValueTypeNames.Int, custom=False, variability=u).Set(int(b.face_index))
        if b.eye:
            child.CreateRelationship("eye", custom=False).SetTargets([Sdf.Path(b.eye)])
    for smile in rig.smiles.values():
        write_smile_set(prim, smile)
    return prim


def write_smile_set(rig, smile: SmileSet):
    """Apply SmileSetAPI:<name> to the rig prim and author every attribute of the set."""
    from pxr import Gf, Sdf, Vt

    if not Sdf.Path.IsValidIdentifier(smile.name):
        raise AssetError(f"smile set name {smile.name!r} is not a USD identifier", prim=str(rig.GetPath()))
    rig.ApplyAPI(SET_API, smile.name)
    u = Sdf.VariabilityUniform
    T = Sdf.ValueTypeNames

    def put(name, type_name, value):
        rig.CreateAttribute(set_attr(name, smile.name), type_name, custom=False, variability=u).Set(value)

    put("mode", T.Token, smile.mode)
    put("keyPoints", T.TokenArray, Vt.TokenArray(list(smile.labels)))
    put("parameters", T.Double3Array, Vt.Vec3dArray.FromNumpy(np.ascontiguousarray(smile.parameters, dtype=np.float64)))
    put("paperFallbacks", T.TokenArray, Vt.TokenArray(list(smile.paper_fallbacks)))
    put("rotation", T.Double3, Gf.Vec3d(*map(float, smile.rotation)))
    put("rotationOrder", T.Token, smile.rotation_order)
    if smile.smiling is not None:
        put("smilingPositions", T.Point3dArray, Vt.Vec3dArray.FromNumpy(np.ascontiguousarray(smile.smiling, dtype=np.float64)))
    p = smile.provenance
    put("provenance:method", T.Token, p.method)
    put("provenance:source", T.String, p.source)
    put("provenance:created", T.String, p.created)
    put("provenance:tool", T.String, p.tool or f"usdsmile {__version__}")
    put("provenance:notes", T.String, p.notes)


def remove_smile_set(rig, name: str) -> None:
    rig.RemoveAPI(SET_API, name)
    for prop in list(rig.GetAuthoredPropertyNames()):
        if prop.startswith(f"smileSet:{name}:"):
            rig.RemoveProperty(prop)

