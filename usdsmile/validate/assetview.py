"""The asset model validation rules share: a stage, its rigs, their sets and mesh, read once,
tolerantly (defects become findings, not exceptions)."""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from usdsmile.core import params
from usdsmile.core.errors import DegenerateFaceError, UsdSmileError
from usdsmile.core.model import (
    MODES,
    ORIGIN,
    PAPER_LABELS,
    Binding,
    KeyPoint,
    Provenance,
    SmileSet,
)
from usdsmile.core.tolerances import TOLERANCES, Tolerances
from usdsmile.usd.usdio import KEYPOINT_TYPE, RIG_TYPE, SET_API

# --------------------------------------------------------------------------- the asset model


def _f(x: float) -> str:
    return f"{x:.3g}"


class _Binding:
    """:class:`usdsmile.core.model.Binding`'s attributes and methods, without a frozen dataclass's cost
    (a rig builds one per key point per asset)."""

    __slots__ = ("kind", "vertex_indices", "weights", "face_index", "eye")

    def __init__(self, kind: str = "none", vertex_indices: tuple = (), weights: tuple = (),
                 face_index: int = -1, eye: str | None = None):
        self.kind = kind
        self.vertex_indices = vertex_indices
        self.weights = weights
        self.face_index = face_index
        self.eye = eye

    on_mesh = Binding.on_mesh
    position = Binding.position

    def __repr__(self) -> str:
        return (f"Binding(kind={self.kind!r}, vertex_indices={self.vertex_indices!r}, weights={self.weights!r}, "
                f"face_index={self.face_index!r}, eye={self.eye!r})")


_NO_BINDING = _Binding()


class _KeyPoint:
    """:class:`usdsmile.core.model.KeyPoint`'s attributes (label, neutral, binding), lighter."""

    __slots__ = ("label", "neutral", "binding")

    def __init__(self, label: str, neutral: np.ndarray, binding: _Binding = _NO_BINDING):
        self.label = label
        self.neutral = neutral
        self.binding = binding

    def __repr__(self) -> str:
        return f"KeyPoint(label={self.label!r}, neutral={self.neutral!r}, binding={self.binding!r})"


_NAN3 = (np.nan, np.nan, np.nan)


def _positions(values: list) -> np.ndarray | None:
    """The neutral positions (None: NaN) as one (n, 3) float64 array, or None if some value is not a 3-vector."""
    if not values:
        return np.zeros((0, 3))
    try:
        arr = np.array([_NAN3 if v is None else v for v in values], dtype=np.float64)
    except (TypeError, ValueError):
        return None
    return arr if arr.ndim == 2 and arr.shape[1] == 3 else None


class RigView:
    """One SmileRig prim, read once (tolerantly: defects become findings, not exceptions)."""

    def __init__(self, asset: "Asset", prim, keypoint_prims: list):
        self.asset = asset
        self.prim = prim
        self.path = str(prim.GetPath())
        self.tol = asset.tol
        get = _getter(prim)
        self.profile = str(get("profile") or "paper")
        frame = get("faceFrame")
        self.frame = np.array(frame, dtype=np.float64).reshape(4, 4) if frame is not None else np.eye(4)
        rel = prim.GetRelationship("mesh")
        targets = rel.GetTargets() if rel else []
        self.mesh_path = str(targets[0]) if targets else None
        self._children = None
        self.keypoints: dict[str, KeyPoint] = {}
        self.unauthored: list[str] = []
        labels, values, attrs, bindings = [], [], [], []
        for kp in keypoint_prims:
            labels.append(kp.GetName())
            attr = kp.GetAttribute("neutralPosition")
            attrs.append(attr)
            values.append(attr.Get())
            kind = kp.GetAttribute("binding").Get()
            kind = "none" if kind is None else str(kind)
            if kind == "none":
                bindings.append(_NO_BINDING)
                continue
            v = kp.GetAttribute("vertexIndices").Get()
            idx = tuple(np.asarray(v, dtype=np.int64).tolist()) if v else ()
            v = kp.GetAttribute("weights").Get()
            w = tuple(np.asarray(v, dtype=np.float64).tolist()) if v else ()
            face_index, eye = -1, None
            if kind == "barycentric":
                fi = kp.GetAttribute("faceIndex").Get()
                face_index = -1 if fi is None else int(fi)
            elif kind == "eye":
                r = kp.GetRelationship("eye")
                t = r.GetTargets() if r else []
                eye = str(t[0]) if t else ""
            bindings.append(_Binding(kind, idx, w, face_index, eye))
        allpos = _positions(values)
        if allpos is not None:  # one conversion for every key point (the usual case)
            neutrals = list(allpos)
            nonzero = allpos.any(axis=1).tolist()
        else:  # an oddly typed neutralPosition somewhere: convert one by one, as ever
            nan3 = np.full(3, np.nan)
            neutrals = [nan3 if v is None else np.array(v, dtype=np.float64) for v in values]
            nonzero = [bool(n.any()) for n in neutrals]
        keypoints = self.keypoints
        for label, value, attr, neutral, nz, b in zip(labels, values, attrs, neutrals, nonzero, bindings):
            if value is None or (not nz and not attr.HasAuthoredValue()):
                self.unauthored.append(label)
            keypoints[label] = _KeyPoint(label, neutral, b)
        order = [l for l in PAPER_LABELS if l in keypoints]
        order += sorted(l for l in keypoints if l not in PAPER_LABELS and l != ORIGIN)
        self.labels = tuple(order)
        every = list(keypoints)
        if allpos is not None and len(every) == len(labels):
            row = {l: i for i, l in enumerate(labels)}
            self.neutral = allpos[[row[l] for l in order]] if order else np.zeros((0, 3))
            ok = np.isfinite(allpos).all(axis=1)
        else:
            self.neutral = (np.array([keypoints[l].neutral for l in self.labels], dtype=np.float64)
                            .reshape(-1, 3))
            ok = np.isfinite(np.array([keypoints[l].neutral for l in every]).reshape(-1, 3)).all(axis=1)
        #: label -> neutral position, for the key points whose position is finite
        self.good = {l: keypoints[l].neutral for l, good in zip(every, ok.tolist()) if good}
        self.finite = bool(ok.all()) and not self.unauthored
        self.index = {l: i for i, l in enumerate(self.labels)}
        self._units = self._unit_rows = self._mesh = self._sets = self._bound = None
        self._size: float | None = None
        self._frame_ok: bool | None = None
        self._good_xyz: dict | None = None
        self._units_error: str | None = None

    @property
    def children(self) -> dict:
        if self._children is None:
            self._children = {p.GetName(): p for p in self.prim.GetChildren()}
        return self._children

    # -- facial units and the face size that scales every tolerance
    def _compute_units(self) -> None:
        if self._units is not None or self._units_error is not None:
            return
        if not self.finite or not self.labels:
            self._units_error = "key points missing or not finite"
            return
        try:
            units = params.face_units(self.labels, self.neutral, self.tol)
            # params.unit_table, without measuring the face a second time
            self._unit_rows = np.array([units.get(n, units[ext]) for n, ext in _unit_lookup(self.labels)],
                                       dtype=np.float64).reshape(-1, 3)
            self._units = units
        except (DegenerateFaceError, UsdSmileError, ValueError) as exc:
            self._units_error = getattr(exc, "message", str(exc))

    @property
    def units(self) -> dict[str, float] | None:
        self._compute_units()
        return self._units

    @property
    def unit_rows(self) -> np.ndarray | None:
        self._compute_units()
        return self._unit_rows

    @property
    def units_error(self) -> str | None:
        self._compute_units()
        return self._units_error

    @property
    def size(self) -> float:
        """ES when the face has one, else the key points' largest extent (mesh units)."""
        if self._size is None:
            units = self.units
            if units and units.get("ES", 0.0) > 0:
                self._size = units["ES"]
            else:
                finite = self.neutral[np.isfinite(self.neutral).all(axis=1)]
                extent = float(np.ptp(finite, axis=0).max()) if len(finite) > 1 else 0.0
                self._size = extent if extent > 0 else 1.0
        return self._size

    def get(self, label: str) -> np.ndarray | None:
        """The neutral position of ``label`` if it is there and finite."""
        return self.good.get(label)

    @property
    def good_xyz(self) -> dict[str, list[float]]:
        """:attr:`good` with each position as plain floats (cheaper to index one coordinate at a time)."""
        if self._good_xyz is None:
            good = self.good
            self._good_xyz = dict(zip(good, np.array(list(good.values())).reshape(-1, 3).tolist()))
        return self._good_xyz

    @property
    def frame_ok(self) -> bool:
        if self._frame_ok is None:
            from usdsmile.core.frame import orthonormality_error

            f = self.frame
            self._frame_ok = bool(np.isfinite(f).all()) and orthonormality_error(f) <= self.tol.orthonormal
        return self._frame_ok

    # -- the mesh, read only when a rule needs it
    @property
    def mesh(self) -> "MeshView":
        if self._mesh is None:
            self._mesh = MeshView(self.asset.stage, self.mesh_path)
        return self._mesh

    @property
    def on_mesh(self) -> list[str]:
        return [l for l, kp in self.keypoints.items() if kp.binding.kind in ("vertex", "barycentric", "weights")]

    def bound_positions(self) -> dict[str, np.ndarray]:
        """Face-frame positions of the key points whose bindings are valid on the mesh."""
        if self._bound is None:
            self._bound = {}
            mesh = self.mesh
            if mesh.points is None or not self.frame_ok:
                return self._bound
            n = len(mesh.points)
            labels, rows = [], []
            single, single_idx = [], []  # vertex bindings: one gather for all of them
            for label in self.on_mesh:
                b = self.keypoints[label].binding
                if (b.vertex_indices and len(b.weights) == len(b.vertex_indices)
                        and all(0 <= i < n for i in b.vertex_indices)):
                    if len(b.vertex_indices) == 1 and b.weights[0] == 1.0:
                        single.append(label)
                        single_idx.append(b.vertex_indices[0])
                    else:
                        labels.append(label)
                        rows.append(b.position(mesh.points))
            if single:
                labels = single + labels
                rows = list(mesh.points[single_idx]) + rows
            if rows:
                from usdsmile.core.frame import to_face

                local = np.array(rows)
                ok = np.isfinite(local).all(axis=1)
                face = to_face(local, self.frame)
                self._bound = {l: p for l, p, good in zip(labels, face, ok) if good}
        return self._bound

    # -- smile sets
    @property
    def sets(self) -> list["SetView"]:
        if self._sets is None:
            names = []
            for schema in self.prim.GetAppliedSchemas():
                base, _, instance = str(schema).partition(":")
                if base == SET_API and instance:
                    names.append(instance)
            self._sets = [SetView(self, n) for n in names]
        return self._sets

    def kp_path(self, label: str) -> str:
        return f"{self.path}/{label}"


_UNIT_LOOKUP: dict[tuple, list] = {}


def _unit_lookup(labels: tuple) -> list[tuple[str, str]]:
    """Per key point and axis (flat), the unit's name and the extent it falls back to (cached per profile)."""
    lookup = _UNIT_LOOKUP.get(labels)
    if lookup is None:
        lookup = [(n, f"EXT{'XYZ'[a]}") for names in params.unit_names(labels) for a, n in enumerate(names)]
        if len(_UNIT_LOOKUP) < 64:
            _UNIT_LOOKUP[labels] = lookup
    return lookup


_USD_ATTRIBUTE = _USD_RELATIONSHIP = None


def _usd_attribute():
    """``Usd.Attribute`` (an isinstance test is much cheaper than ``hasattr`` on a USD object)."""
    global _USD_ATTRIBUTE, _USD_RELATIONSHIP
    if _USD_ATTRIBUTE is None:
        from pxr import Usd

        _USD_ATTRIBUTE, _USD_RELATIONSHIP = Usd.Attribute, Usd.Relationship
    return _USD_ATTRIBUTE


def _getter(prim) -> Callable:
    def get(name):
        attr = prim.GetAttribute(name)
        return attr.Get() if attr else None
    return get


class MeshView:
    """Points and topology of the rig's mesh (``points`` None when unusable; ``problem`` says why)."""

    def __init__(self, stage, path: str | None):
        self.path = path
        self.points = None
        self.problem: str | None = None
        self.attribute: str | None = None
        self.counts = self.indices = None
        if not path:
            self.problem = "the rig names no mesh (rel mesh has no target)"
            return
        prim = stage.GetPrimAtPath(path)
        if not prim:
            self.problem = f"the rig's mesh {path} does not exist"
            return
        if prim.GetTypeName() != "Mesh":
            self.problem = f"the rig's mesh {path} is a {prim.GetTypeName() or 'typeless prim'}, not a Mesh"
            return
        pts = prim.GetAttribute("points").Get()
        if pts is None or len(pts) == 0:
            self.problem, self.attribute = "the mesh has no points", "points"
            return
        self.points = np.asarray(pts, dtype=np.float64).reshape(-1, 3)
        counts = prim.GetAttribute("faceVertexCounts").Get()
        indices = prim.GetAttribute("faceVertexIndices").Get()
        self.counts = np.asarray(counts if counts is not None else [], dtype=np.int64)
        self.indices = np.asarray(indices if indices is not None else [], dtype=np.int64)


class SetView:
    """One SmileSetAPI instance, read tolerantly."""

    def __init__(self, rig: RigView, name: str):
        self.rig = rig
        self.name = name
        prim = rig.prim
        self.attrs: dict[str, object] = {}
        self.authored: set[str] = set()
        cut = len(f"smileSet:{name}:")
        attribute = _usd_attribute()
        for attr in prim.GetAuthoredPropertiesInNamespace(["smileSet", name]):
            if isinstance(attr, attribute) or (not isinstance(attr, _USD_RELATIONSHIP) and hasattr(attr, "Get")):
                key = attr.GetName()[cut:]
                self.attrs[key] = attr.Get()
                self.authored.add(key)
        a = self.attrs
        self.labels = tuple(map(str, a.get("keyPoints") or ()))
        self.mode = str(a.get("mode") or "fapu")
        self.parameters = _rows(a.get("parameters"))
        self.smiling = _rows(a.get("smilingPositions")) if a.get("smilingPositions") else None
        self.rotation = np.array(a.get("rotation") or (0.0, 0.0, 0.0), dtype=np.float64).reshape(-1)
        self.rotation_order = str(a.get("rotationOrder") or "XYZ")
        self.fallbacks = tuple(map(str, a.get("paperFallbacks") or ()))
        self.provenance = Provenance(
            method=str(a.get("provenance:method") or "authored"),
            source=str(a.get("provenance:source") or ""),
            created=str(a.get("provenance:created") or ""),
            tool=str(a.get("provenance:tool") or ""),
            notes=str(a.get("provenance:notes") or ""),
        )

    def attr(self, name: str) -> str:
        return f"smileSet:{self.name}:{name}"

    @property
    def shaped(self) -> bool:
        """Labels unique and all on the rig; parameters (and smiling positions) one row per label."""
        return (len(set(self.labels)) == len(self.labels) and len(self.parameters) == len(self.labels)
                and all(l in self.rig.keypoints for l in self.labels)
                and (self.smiling is None or len(self.smiling) == len(self.labels))
                and self.mode in MODES)

    def to_model(self) -> SmileSet:
        return SmileSet(self.name, self.labels, self.parameters, self.mode, self.rotation,
                        self.rotation_order, self.fallbacks, self.smiling, self.provenance)

    def expected_smiling(self) -> np.ndarray | None:
        """The parameters applied to the rig's neutral face (rows of ``labels``), or None."""
        rig = self.rig
        if not (self.shaped and rig.finite and rig.units is not None
                and np.isfinite(self.parameters).all()) or not self.labels:
            return None
        pos = rig.index
        if any(l not in pos for l in self.labels):
            return None
        rows = [pos[l] for l in self.labels]
        return apply_rows(rig.neutral[rows], self.parameters, rig.unit_rows[rows], self.mode,
                          self.labels, self.fallbacks)


def apply_rows(neutral: np.ndarray, parameters: np.ndarray, units: np.ndarray, mode: str,
               labels: Sequence[str], fallbacks: Sequence[str]) -> np.ndarray | None:
    """:func:`usdsmile.core.params.apply_units` (the rig's units are measured once per asset,
    not once per set); None where the set cannot be applied (a finding elsewhere)."""
    try:
        return params.apply_units(labels, neutral, parameters, units, mode=mode, paper_fallbacks=fallbacks)
    except (UsdSmileError, ValueError):
        return None


def _rows(value) -> np.ndarray:
    if value is None:
        return np.zeros((0, 3))
    try:
        return np.array(value, dtype=np.float64).reshape(-1, 3)
    except (TypeError, ValueError):
        return np.zeros((0, 3))


class Asset:
    """An opened stage and what the rules share about it (one traversal)."""

    def __init__(self, stage, file: str, tol: Tolerances = TOLERANCES):
        from pxr import Usd

        self.stage = stage
        self.file = file
        self.tol = tol
        by_type: dict[str, list] = {}
        for prim in stage.Traverse(Usd.TraverseInstanceProxies()):
            t = prim.GetTypeName()
            if t:
                lst = by_type.get(t)
                if lst is None:
                    by_type[t] = [prim]
                else:
                    lst.append(prim)
        self.by_type = by_type
        self._rigs: list[RigView] | None = None
        self.strays: dict[str, list[str]] = {}  # parent path -> labels of key points outside a rig

    def prims(self, type_name: str) -> list:
        return self.by_type.get(type_name, [])

    @property
    def rigs(self) -> list[RigView]:
        if self._rigs is None:
            rigs = self.prims(RIG_TYPE)
            paths = [r.GetPath() for r in rigs]
            by_parent: dict = {p: [] for p in paths}
            strays: dict = {}
            for kp in self.prims(KEYPOINT_TYPE):
                parent = kp.GetPath().GetParentPath()
                lst = by_parent.get(parent)
                if lst is not None:
                    lst.append(kp)
                else:
                    strays.setdefault(parent, []).append(kp.GetName())
            self.strays = {str(k): v for k, v in strays.items()}
            self._rigs = [RigView(self, r, by_parent[p]) for r, p in zip(rigs, paths)]
        return self._rigs


