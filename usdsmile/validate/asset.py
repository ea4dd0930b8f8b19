"""What the validation rules share about an asset: one traversal, and each rig read once by
:mod:`usdsmile.usd.usdio`'s reader into the same :class:`~usdsmile.core.model.FaceRig` the
commands use (tolerantly: the errors a command would raise are recorded on
``FaceRig.problems``), with the facts the rules derive from it (units, face size, bound
positions) computed once, lazily.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from usdsmile.core import params
from usdsmile.core.errors import DegenerateFaceError, KeyPointError, UsdSmileError
from usdsmile.core.model import FaceRig, SmileSet
from usdsmile.core.tolerances import TOLERANCES, Tolerances
from usdsmile.usd import usdio
from usdsmile.usd.tokens import KEYPOINT_FAMILY, RIG_FAMILY, family_version, set_attr
from usdsmile.usd.tokens import KeyPoint as K


def _f(x: float) -> str:
    return f"{x:.3g}"


_UNIT_LOOKUP: dict[tuple, list] = {}


def _unit_lookup(labels: tuple) -> list[tuple[str, str]]:
    """Per key point and axis (flat), the unit's name and the extent it falls back to (cached per profile)."""
    lookup = _UNIT_LOOKUP.get(labels)
    if lookup is None:
        lookup = [(n, f"EXT{'XYZ'[a]}") for names in params.unit_names(labels) for a, n in enumerate(names)]
        if len(_UNIT_LOOKUP) < 64:
            _UNIT_LOOKUP[labels] = lookup
    return lookup


class RigFacts:
    """One SmileRig: the :class:`FaceRig` read from it (``model``) and what the rules derive from it."""

    def __init__(self, asset: "Asset", prim, keypoint_prims: list):
        self.asset = asset
        self.prim = prim
        self.tol = asset.tol
        self.model: FaceRig = usdio.read_rig_prim(prim, asset.file, keypoints=keypoint_prims, tolerant=True)
        m = self.model
        self.path = m.path
        self.profile = m.profile
        self.frame = m.frame
        self.mesh_path = m.mesh
        self.keypoints = m.keypoints
        self.sets: list[SmileSet] = list(m.smiles.values())
        #: key points whose neutralPosition is not authored (the reader's "neutral position is missing")
        self.unauthored_problems = [p for p in m.problems
                                    if isinstance(p, KeyPointError) and p.attribute == K.NEUTRAL]
        self.unauthored = [p.prim.rsplit("/", 1)[-1] for p in self.unauthored_problems]
        self.labels = m.labels
        self.neutral = m.neutral()
        ok = np.isfinite(self.neutral).all(axis=1) if len(self.neutral) else np.zeros(0, bool)
        #: label -> neutral position, for the key points whose position is finite
        self.good = {l: self.neutral[i] for i, l in enumerate(self.labels) if ok[i]}
        o = m.keypoints.get("O")
        if o is not None and np.isfinite(o.neutral).all():
            self.good["O"] = o.neutral
        self.finite = all(np.isfinite(kp.neutral).all() for kp in m.keypoints.values()) and not self.unauthored
        self.index = {l: i for i, l in enumerate(self.labels)}
        self._children = self._units = self._unit_rows = self._units_error = None
        self._mesh_read = False
        self._mesh: usdio.MeshData | None = None
        self.mesh_problems: list = []
        self._bound = self._size = self._frame_ok = self._good_xyz = None
        self._expected: dict[str, np.ndarray | None] = {}
        #: what several rules derive from the rig, found by the first that asks (by name)
        self.shared: dict[str, object] = {}

    def problems(self, *attributes: str) -> list[UsdSmileError]:
        """The reader's problems on these attributes."""
        return [p for p in self.model.problems if p.attribute in attributes]

    @property
    def children(self) -> dict:
        if self._children is None:
            self._children = {p.GetName(): p for p in self.prim.GetChildren()}
        return self._children

    def kp_path(self, label: str) -> str:
        return f"{self.path}/{label}"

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
        """:func:`usdsmile.core.params.face_size` of the rig (the one face size every tool uses)."""
        if self._size is None:
            self._size = params.face_size(self.units, self.neutral)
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

    # -- the mesh, read (by usdio, tolerantly) only when a rule needs it
    @property
    def mesh(self) -> usdio.MeshData | None:
        """The rig's mesh as the commands read it, or None if there is none to read
        (:attr:`mesh_problems` says why, and lists its defects)."""
        if not self._mesh_read:
            self._mesh_read = True
            self._mesh = usdio.read_mesh(self.asset.stage, self.mesh_path, problems=self.mesh_problems)
        return self._mesh

    @property
    def on_mesh(self) -> list[str]:
        return [l for l, kp in self.keypoints.items() if kp.binding.kind in ("vertex", "barycentric", "weights")]

    def bound_positions(self) -> dict[str, np.ndarray]:
        """Face-frame positions of the key points whose bindings are valid on the mesh."""
        if self._bound is None:
            self._bound = {}
            mesh = self.mesh
            if mesh is None or not self.frame_ok:
                return self._bound
            points = mesh.points
            n = len(points)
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
                        rows.append(b.position(points))
            if single:
                labels = single + labels
                rows = list(points[single_idx]) + rows
            if rows:
                from usdsmile.core.frame import to_face

                local = np.array(rows)
                ok = np.isfinite(local).all(axis=1)
                face = to_face(local, self.frame)
                self._bound = {l: p for l, p, good in zip(labels, face, ok) if good}
        return self._bound

    # -- smile sets
    def shaped(self, s: SmileSet) -> bool:
        """Labels unique and all on the rig; parameters (and smiling positions) one row per label."""
        from usdsmile.core.model import MODES

        return (len(set(s.labels)) == len(s.labels) and len(s.parameters) == len(s.labels)
                and all(l in self.keypoints for l in s.labels)
                and (s.smiling is None or len(s.smiling) == len(s.labels))
                and s.mode in MODES)

    def expected_smiling(self, s: SmileSet) -> np.ndarray | None:
        """The set's parameters applied to the rig's neutral face (rows of ``s.labels``), or None."""
        if s.name not in self._expected:
            self._expected[s.name] = self._expect(s)
        return self._expected[s.name]

    def _expect(self, s: SmileSet) -> np.ndarray | None:
        if not (self.shaped(s) and self.finite and self.units is not None
                and np.isfinite(s.parameters).all()) or not s.labels:
            return None
        pos = self.index
        if any(l not in pos for l in s.labels):
            return None
        rows = [pos[l] for l in s.labels]
        return apply_rows(self.neutral[rows], s.parameters, self.unit_rows[rows], s.mode, s.labels,
                          s.paper_fallbacks)

    def set_attr(self, s: SmileSet, name: str) -> str:
        return set_attr(name, s.name)


def apply_rows(neutral: np.ndarray, parameters: np.ndarray, units: np.ndarray, mode: str,
               labels: Sequence[str], fallbacks: Sequence[str]) -> np.ndarray | None:
    """:func:`usdsmile.core.params.apply_units` (the rig's units are measured once per asset,
    not once per set); None where the set cannot be applied (a finding elsewhere)."""
    try:
        return params.apply_units(labels, neutral, parameters, units, mode=mode, paper_fallbacks=fallbacks)
    except (UsdSmileError, ValueError):
        return None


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
        self._rigs: list[RigFacts] | None = None
        self.strays: dict[str, list[str]] = {}  # parent path -> labels of key points outside a rig

    def prims(self, type_name: str) -> list:
        return self.by_type.get(type_name, [])

    def family(self, family: str) -> list:
        """The prims of every version of a usdSmile ``family`` (SmileRig, SmileRig_1, ...), in traversal order."""
        names = [t for t in self.by_type if family_version(t)[0] == family]
        if len(names) <= 1:
            return list(self.by_type.get(names[0], [])) if names else []
        from pxr import Usd

        order = {p.GetPath(): i for i, p in enumerate(self.stage.Traverse(Usd.TraverseInstanceProxies()))}
        return sorted((p for t in names for p in self.by_type[t]), key=lambda p: order.get(p.GetPath(), -1))

    @property
    def rigs(self) -> list[RigFacts]:
        if self._rigs is None:
            rigs = self.family(RIG_FAMILY)
            paths = [r.GetPath() for r in rigs]
            by_parent: dict = {p: [] for p in paths}
            strays: dict = {}
            for kp in self.family(KEYPOINT_FAMILY):
                parent = kp.GetPath().GetParentPath()
                lst = by_parent.get(parent)
                if lst is not None:
                    lst.append(kp)
                else:
                    strays.setdefault(parent, []).append(kp.GetName())
            self.strays = {str(k): v for k, v in strays.items()}
            self._rigs = [RigFacts(self, r, by_parent[p]) for r, p in zip(rigs, paths)]
        return self._rigs
