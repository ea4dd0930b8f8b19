"""Read and write the usdSmile schema on USD stages: USD <-> :mod:`usdsmile.core.model`.

The one reader of the schema: the commands read strictly (the first problem raises a
one-line error), ``usdsmile validate`` tolerantly (:func:`read_rig_prim` with
``tolerant=True`` records the same errors on ``FaceRig.problems`` and reads on), so both
accept and refuse the same assets. Names come from :mod:`usdsmile.usd.tokens`; unauthored
values are the schema's own fallbacks. Every schema version up to the current one is read
(docs/schema-versions.md: version 0's ``topology`` is read as the binding profile, its sets as
measured with unit definitions ``params.UNITS_VERSION_V0``); a newer version is refused.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from usdsmile.core.errors import AssetError, KeyPointError
from usdsmile.core.model import (
    BINDINGS,
    Binding,
    FaceRig,
    KeyPoint,
    Provenance,
    SmileSet,
)
from usdsmile.usd.tokens import (  # noqa: F401 (RIG_TYPE, KEYPOINT_TYPE, SET_API: usdio's API)
    KEYPOINT_FAMILY,
    KEYPOINT_TYPE,
    RIG_FAMILY,
    RIG_TYPE,
    SCHEMA_TYPES,
    SET_API,
    fallback,
    set_attr,
)
from usdsmile.usd.versions import (  # noqa: F401 (in_family, is_rig, smile_set_schemas: usdio's API)
    binding_profile_name,
    in_family,
    is_rig,
    read_units_version,
    schema_of,
    smile_set_schemas,
    version_problem,
)
from usdsmile.usd.tokens import KeyPoint as K
from usdsmile.usd.tokens import Rig as R
from usdsmile.usd.tokens import Set as S
from usdsmile.usd.rigchecks import check_bindings, check_read_rig  # noqa: F401 (check_bindings: usdio's API)

from usdsmile.usd.stageopen import (  # noqa: F401,E402 (usdio's API: the one reader opens stages too)
    USD_SUFFIXES,
    file_alias,
    open_stage,
    original_file,
    stage_file,
)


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


def find_rigs(stage) -> list:
    from pxr import Usd

    return [p for p in stage.Traverse(Usd.TraverseInstanceProxies()) if in_family(p, RIG_FAMILY)]


def _fail(problems: list | None, error: Exception) -> None:
    """Strict reading (``problems`` None) raises ``error``; tolerant reading records it."""
    if problems is None:
        raise error
    problems.append(error)


def rigs_problem(rigs: list, file: str) -> AssetError | None:
    """Why an asset with these SmileRig prims has no one rig to work on (None: it has one)."""
    if not rigs:
        return AssetError(f"no {RIG_FAMILY} prim: the asset has no smile rig", file=file,
                          hint="usdsmile author adds one")
    if len(rigs) > 1:
        paths = ", ".join(str(r.GetPath()) for r in rigs)
        return AssetError(f"several {RIG_FAMILY} prims ({paths})", file=file, hint="name one with --rig")
    return None


def instance_problem(prim, file: str) -> AssetError | None:
    """Why the rig at ``prim`` cannot be edited: it sits inside an instance (None: it can)."""
    if prim.IsInstanceProxy():
        return AssetError(f"the {RIG_FAMILY} is inside an instance (an instanceable reference): USD cannot "
                          "edit it there", file=file, prim=str(prim.GetPath()),
                          hint="set instanceable = false on the reference, or edit the referenced asset")
    return None


def rig_prim(stage, rig_path: str | None = None, *, editable: bool = False):
    """The SmileRig prim at ``rig_path``, or the asset's only one; ``editable``: one a command can edit."""
    file = stage_file(stage)
    if rig_path:
        prim = stage.GetPrimAtPath(rig_path)
        if not is_rig(prim):
            raise AssetError(f"no {RIG_FAMILY} prim there", file=file, prim=rig_path)
    else:
        rigs = find_rigs(stage)
        problem = rigs_problem(rigs, file)
        if problem is not None:
            raise problem
        prim = rigs[0]
    problem = instance_problem(prim, file) if editable else None
    if problem is not None:
        raise problem
    return prim


def _get(prim, name: str, schema: str, key: str | None = None):
    """The attribute's value, or the schema's fallback for it (``key``: its name in the schema)."""
    attr = prim.GetAttribute(name)
    value = attr.Get() if attr else None
    return fallback(schema, key or name) if value is None else value


def _array(prim, name: str, file: str, key: str, problems: list | None, schema: str = SET_API) -> np.ndarray:
    """A ``double3[]``/``point3d[]`` set attribute as (n, 3) float64 (tolerant: (0, 3) if unreadable)."""
    value = _get(prim, name, schema, key)
    try:
        return np.asarray(value, dtype=np.float64).reshape(-1, 3)
    except (TypeError, ValueError):
        _fail(problems, AssetError("not numeric", file=file, prim=str(prim.GetPath()), attribute=name))
        return np.zeros((0, 3))


_NAN3 = np.full(3, np.nan)
_NO_BINDING = Binding()


def read_keypoint(prim, file: str, problems: list | None = None) -> KeyPoint:
    """One SmileKeyPoint. Strict: raise on the first problem; tolerant: record it, read on
    (an unauthored or non-numeric neutral position reads as NaN)."""
    path = str(prim.GetPath())
    schema = schema_of(prim, KEYPOINT_FAMILY)
    problem = version_problem(str(prim.GetTypeName()), file, path, "typeName")
    if problem is not None:
        _fail(problems, problem)
    attr = prim.GetAttribute(K.NEUTRAL)
    value = attr.Get() if attr else None
    if value is None or not attr.HasAuthoredValue():  # the fallback (0, 0, 0) is no position
        _fail(problems, KeyPointError("neutral position is missing", file=file, prim=path, attribute=K.NEUTRAL))
        neutral = _NAN3
    else:
        try:
            neutral = np.asarray(value, dtype=np.float64).reshape(3)
        except (TypeError, ValueError):
            _fail(problems, AssetError("not numeric", file=file, prim=path, attribute=K.NEUTRAL))
            neutral = _NAN3
    kind = str(_get(prim, K.BINDING, schema))
    if kind not in BINDINGS:
        _fail(problems, KeyPointError(f"unknown binding {kind!r}", file=file, prim=path, attribute=K.BINDING))
    if kind == "none":
        return KeyPoint(prim.GetName(), neutral, _NO_BINDING)
    try:
        idx = tuple(int(i) for i in _get(prim, K.VERTEX_INDICES, schema))
        w = tuple(float(x) for x in _get(prim, K.WEIGHTS, schema))
    except (TypeError, ValueError):
        _fail(problems, AssetError("not numeric", file=file, prim=path, attribute=K.VERTEX_INDICES))
        idx, w = (), ()
    face_index = int(_get(prim, K.FACE_INDEX, schema)) if kind == "barycentric" else -1
    eye = None
    if kind == "eye":
        rel = prim.GetRelationship(K.EYE)
        targets = rel.GetTargets() if rel else []
        eye = str(targets[0]) if targets else None
    return KeyPoint(prim.GetName(), neutral, Binding(kind, idx, w, face_index, eye))


def read_smile_set(rig, name: str, file: str, problems: list | None = None, schema: str = SET_API) -> SmileSet:
    """One SmileSetAPI instance (``schema``: the version applied, ``SmileSetAPI_1``). Strict: raise on
    the first problem; tolerant: record it, read on."""
    path = str(rig.GetPath())
    a = lambda n: set_attr(n, name)  # noqa: E731
    problem = version_problem(schema, file, path, "apiSchemas")
    if problem is not None:
        _fail(problems, problem)
    schema = schema if schema in SCHEMA_TYPES else SET_API
    get = lambda n: _get(rig, a(n), schema, n)  # noqa: E731
    units = read_units_version(rig, name, schema, file, problems)
    labels = tuple(str(t) for t in get(S.KEY_POINTS))
    params = _array(rig, a(S.PARAMETERS), file, S.PARAMETERS, problems, schema)
    if len(params) != len(labels):
        _fail(problems, AssetError(f"{len(params)} parameters for {len(labels)} key points",
                                   file=file, prim=path, attribute=a(S.PARAMETERS)))
    smiling = _array(rig, a(S.SMILING), file, S.SMILING, problems, schema)
    if len(smiling) not in (0, len(labels)):
        _fail(problems, AssetError(f"{len(smiling)} smiling positions for {len(labels)} key points",
                                   file=file, prim=path, attribute=a(S.SMILING)))
    rotation = _array(rig, a(S.ROTATION), file, S.ROTATION, problems, schema).reshape(-1)  # a string: not numeric
    return SmileSet(
        name=name, labels=labels, parameters=params,
        mode=str(get(S.MODE)),
        rotation=rotation,
        rotation_order=str(get(S.ROTATION_ORDER)),
        paper_fallbacks=tuple(str(t) for t in get(S.PAPER_FALLBACKS)),
        smiling=smiling if len(smiling) else None, units_version=units,
        provenance=Provenance(method=str(get(S.METHOD)), source=str(get(S.SOURCE)),
                              created=str(get(S.CREATED)), tool=str(get(S.TOOL)), notes=str(get(S.NOTES))),
    )


def smile_set_names(rig) -> list[str]:
    return list(smile_set_schemas(rig))


def keypoint_prims(prim) -> list:
    """The SmileKeyPoint children of a rig prim (through instance proxies)."""
    from pxr import Usd

    return [c for c in prim.GetFilteredChildren(Usd.TraverseInstanceProxies()) if in_family(c, KEYPOINT_FAMILY)]


def read_rig_prim(prim, file: str, *, keypoints: list | None = None, tolerant: bool = False) -> FaceRig:
    """The :class:`FaceRig` of one SmileRig prim (``keypoints``: its SmileKeyPoint children, if
    known). Strict (the commands): raise on the first problem. Tolerant (validate): record
    every problem on ``FaceRig.problems`` and read on, with the schema's fallbacks."""
    problems: list | None = [] if tolerant else None
    path = str(prim.GetPath())
    problem = version_problem(str(prim.GetTypeName()), file, path, "typeName")
    if problem is not None:
        _fail(problems, problem)
    schema = schema_of(prim, RIG_FAMILY)
    try:
        frame = np.asarray(_get(prim, R.FACE_FRAME, schema), dtype=np.float64).reshape(4, 4)
    except (TypeError, ValueError):
        _fail(problems, AssetError("not numeric", file=file, prim=path, attribute=R.FACE_FRAME))
        frame = np.eye(4)
    rel = prim.GetRelationship(R.MESH)
    targets = rel.GetTargets() if rel else []
    kps: dict[str, KeyPoint] = {}
    for child in keypoint_prims(prim) if keypoints is None else keypoints:
        kps[child.GetName()] = read_keypoint(child, file, problems)
    smiles = {n: read_smile_set(prim, n, file, problems, api) for n, api in smile_set_schemas(prim).items()}
    pivot = None
    pivot_attr = prim.GetAttribute(R.JAW_PIVOT)
    if pivot_attr and pivot_attr.HasAuthoredValue():
        try:
            pivot = np.asarray(pivot_attr.Get(), dtype=np.float64).reshape(3)
        except (TypeError, ValueError):
            _fail(problems, AssetError("is not a 3-vector", file=file, prim=path, attribute=R.JAW_PIVOT))
    rig = FaceRig(keypoints=kps, frame=frame, mesh=str(targets[0]) if targets else None,
                  path=path, profile=str(_get(prim, R.PROFILE, schema)),
                  binding_profile=str(_get(prim, binding_profile_name(schema), schema)), smiles=smiles, file=file,
                  problems=tuple(problems or ()), jaw_pivot=pivot)
    return rig if tolerant else check_read_rig(prim, rig)  # strict: refuse what validate would fail


def read_rig(stage, rig_path: str | None = None, *, editable: bool = False) -> FaceRig:
    """The :class:`FaceRig` of an asset (its only SmileRig, or the one at ``rig_path``), read
    strictly; ``editable``: the command will edit it (refuse a rig inside an instance)."""
    prim = rig_prim(stage, rig_path, editable=editable)
    return read_rig_prim(prim, stage_file(stage))


def read_mesh(stage, mesh_path: str | None, *, time=None, topology: bool = True,
              problems: list | None = None) -> MeshData | None:
    """Points and topology of the Mesh at ``mesh_path`` (mesh-local space).

    ``topology=False`` reads the points only (``face_vertex_counts``/``indices`` empty).
    Strict (``problems`` None, the commands): the first problem raises. Tolerant (validate):
    problems are appended to ``problems``; None when there is no usable mesh at all, else the
    mesh as read (its defects recorded).
    """
    from pxr import Usd, UsdGeom

    file = stage_file(stage)
    if not mesh_path:
        return _fail(problems, AssetError("the rig names no mesh", file=file, attribute=R.MESH))
    prim = stage.GetPrimAtPath(mesh_path)
    if not prim:
        return _fail(problems, AssetError("no prim there", file=file, prim=mesh_path))
    if not prim.IsA(UsdGeom.Mesh):
        return _fail(problems, AssetError(f"is a {prim.GetTypeName() or 'typeless prim'}, not a Mesh", file=file,
                                          prim=mesh_path))
    mesh = UsdGeom.Mesh(prim)
    t = Usd.TimeCode.Default() if time is None else time
    points = mesh.GetPointsAttr().Get(t)
    if points is None or len(points) == 0:
        return _fail(problems, AssetError("mesh has no points", file=file, prim=mesh_path, attribute="points"))
    if isinstance(points, str):  # points authored as another type
        return _fail(problems, AssetError("not numeric", file=file, prim=mesh_path, attribute="points"))
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    finite = np.isfinite(pts).all(axis=1)
    if not finite.all():
        bad = np.nonzero(~finite)[0]
        _fail(problems, AssetError(f"point {int(bad[0])} is not finite ({len(bad)} of {len(pts)} points are not)",
                                   file=file, prim=mesh_path, attribute="points"))
    if not topology:
        empty = np.zeros(0, np.int32)
        return MeshData(mesh_path, pts, empty, empty)
    # int32 views of USD's own arrays (no copy: a 1.75M-point face has 10M indices)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get() or np.zeros(0, np.int32))
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get() or np.zeros(0, np.int32))
    if counts.size and counts.min() < 3:
        _fail(problems, AssetError(f"face {int(np.argmin(counts))} has fewer than 3 vertices", file=file,
                                   prim=mesh_path, attribute="faceVertexCounts"))
    if counts.sum() != len(indices):
        _fail(problems, AssetError(f"faceVertexCounts add up to {int(counts.sum())}, but there are {len(indices)} "
                                   "faceVertexIndices", file=file, prim=mesh_path, attribute="faceVertexCounts"))
    elif len(indices) and (indices.min() < 0 or indices.max() >= len(pts)):
        _fail(problems, AssetError(f"faceVertexIndices reach {int(indices.max())}, past the {len(pts)} points",
                                   file=file, prim=mesh_path, attribute="faceVertexIndices"))
    return MeshData(mesh_path, pts, counts, indices)
