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

import os

import numpy as np

from usdsmile.core.errors import AssetError, InputError, KeyPointError, UsdSmileError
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
from usdsmile.usd import filenames
from usdsmile.usd.filenames import file_alias, original_file, stage_file  # noqa: F401 (usdio's API)
from usdsmile.usd.tokens import KeyPoint as K
from usdsmile.usd.tokens import Rig as R
from usdsmile.usd.tokens import Set as S
from usdsmile.usd.rigchecks import check_bindings, check_read_rig  # noqa: F401 (check_bindings: usdio's API)
from usdsmile.usd.rigpick import find_rigs, instance_problem, rig_prim, rigs_problem  # noqa: F401 (usdio's API)

from usdsmile.usd.meshread import MeshData, read_mesh  # noqa: E402,F401 (usdio's API)

USD_SUFFIXES = (".usd", ".usda", ".usdc", ".usdz")


def open_stage(path: str | os.PathLike, *, load_all: bool = True):
    """Open a USD stage, or raise :class:`InputError` with one clear line."""
    import stat

    file = original_file(os.fspath(path))  # messages name the asset, not a working copy
    path = os.fspath(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        if os.path.islink(path):
            raise InputError(f"dangling symbolic link (to {os.readlink(path)})", file=file) from None
        resolved = _resolve_identifier(path, file=file)
        if resolved is None:
            raise InputError("no such file", file=file) from None
        if not os.path.exists(resolved):  # a resolver identifier that is no local file: USD's to open
            return _open(path, file, load_all)
        path, st = resolved, os.stat(resolved)  # the checks below apply to the file USD will read
    except OSError as exc:
        raise InputError(f"cannot stat: {exc.strerror or exc}", file=file) from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError("is a folder, not a USD file", file=file)
    if not stat.S_ISREG(st.st_mode):
        raise InputError("is not a regular file (a FIFO, device or socket); usdsmile reads regular files only",
                         file=file)
    if not path.lower().endswith(USD_SUFFIXES):
        raise InputError(f"not a USD file (expected {', '.join(USD_SUFFIXES)})", file=file)
    if st.st_size == 0:
        raise InputError("empty file, not a USD layer", file=file)
    if not os.access(path, os.R_OK):
        raise InputError("cannot read the file (permission denied)", file=file)
    return _open(path, file, load_all)


def _resolve_identifier(path: str, *, file: str | None = None) -> str | None:
    """What USD's asset resolver makes of a name that is no file here (a search-path asset path, a
    file inside a package, a studio resolver's identifier, an open anonymous layer), or None.
    A package it would open must be a regular file (:class:`InputError` otherwise)."""
    from pxr import Ar, Sdf

    from usdsmile.usd.inputs import check_package

    check_package(path, file=file or path)
    try:
        resolved = str(Ar.GetResolver().Resolve(path))
    except Exception:  # noqa: BLE001 - a resolver's own failure: treat as "no such file"
        return None
    if not resolved and Sdf.Layer.IsAnonymousLayerIdentifier(path) and Sdf.Layer.Find(path) is not None:
        return path  # an anonymous layer held in memory (a pipeline script's): USD opens it
    return resolved or None


def local_file(path: str | os.PathLike) -> str | None:
    """The local file an asset path or resolver identifier stands for: ``path`` itself if it exists,
    else what USD's asset resolver makes of it when that is an existing file (None otherwise: a file
    inside a package, a non-file identifier, nothing)."""
    path = os.fspath(path)
    if os.path.lexists(path):
        return path
    resolved = _resolve_identifier(path)
    return resolved if resolved and os.path.exists(resolved) else None


def _open(path: str, file: str, load_all: bool):
    from pxr import Sdf, Tf, Usd

    from usdsmile.core.deadline import guarded
    from usdsmile.usd.inputs import check_layer_tree

    try:
        with guarded("opening the stage", file):  # armed by the CLI only (USDSMILE_OPEN_TIMEOUT)
            cached = Sdf.Layer.Find(path)
            if cached is not None and not cached.dirty:
                cached.Reload()  # another handle may hold a stale copy of a file changed on disk
            layers = check_layer_tree(path, file=file)  # noqa: F841 - held so the stage reuses them
            stage = Usd.Stage.Open(path, Usd.Stage.LoadAll if load_all else Usd.Stage.LoadNone)
    except UsdSmileError:
        raise
    except Tf.ErrorException as exc:
        raise InputError(f"cannot open as USD: {_first_error(exc).replace(path, file)}", file=file,
                         hint="is the file truncated or corrupt, or not USD at all?") from None
    except Exception as exc:  # noqa: BLE001 - anything else the USD bindings raise
        raise InputError(f"cannot open as USD: {type(exc).__name__}: {exc}", file=file) from None
    if stage is None:
        raise InputError("cannot open as USD", file=file)
    filenames.remember(path, file)
    return stage


def _first_error(exc: Exception) -> str:
    """The useful part of a Tf.ErrorException: the quoted commentary of its first error."""
    import re

    try:
        text = " ".join(str(exc).split())
    except UnicodeDecodeError:  # USD's message quotes the bad bytes of a non-UTF-8 text layer
        return "the text layer is not UTF-8 (USD's .usda files are UTF-8 text)"
    start = text.find(" : '")
    if start >= 0:
        end = text.find("'", start + 4)
        if end > start:
            text = text[start + 4:end]
    return re.sub(r"pxrInternal_v[0-9_]+__pxrReserved__::", "", text)[:300]


def _fail(problems: list | None, error: Exception) -> None:
    """Strict reading (``problems`` None) raises ``error``; tolerant reading records it."""
    if problems is None:
        raise error
    problems.append(error)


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
        # np.asarray(...).tolist(): a VtArray's buffer, not its elements one by one (~4 us an array)
        idx = tuple(int(i) for i in np.asarray(_get(prim, K.VERTEX_INDICES, schema)).tolist())
        w = tuple(float(x) for x in np.asarray(_get(prim, K.WEIGHTS, schema)).tolist())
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


def read_rig(stage, rig_path: str | None = None, *, editable: bool = False, flag: str = "--rig") -> FaceRig:
    """The :class:`FaceRig` of an asset (its only SmileRig, or the one ``rig_path`` names: see
    :mod:`usdsmile.usd.rigpick`), read strictly; ``editable``: the command will edit it (refuse a
    rig inside an instance); ``flag``: the option that names it, for messages."""
    prim = rig_prim(stage, rig_path, editable=editable, flag=flag)
    return read_rig_prim(prim, stage_file(stage))
