"""Put a smile rig on a face asset: bind the key points, fit the face frame.

Key points come as vertex indices or as positions in the mesh's local space
(snapped to the surface and bound by barycentric coordinates), from a
key-point file or a built-in topology profile (``mediapipe468``).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from functools import lru_cache
from importlib import resources

import numpy as np

from usdsmile.core import frame as face_frame
from usdsmile.core import params
from usdsmile.core.errors import AssetError, KeyPointError, UsageError
from usdsmile.core.keypoints_io import KeyPointTable
from usdsmile.core.model import (
    ORIGIN,
    PAPER_LABELS,
    Binding,
    FaceRig,
    KeyPoint,
    SmileSet,
)
from usdsmile.usd.usdio import MeshData

TOPOLOGIES = ("mediapipe468",)


@lru_cache(maxsize=None)
def topology_profile(name: str) -> KeyPointTable:
    """The built-in binding of a known topology as a key-point table."""
    if name not in TOPOLOGIES:
        raise UsageError(f"unknown profile {name!r} (known: {', '.join(TOPOLOGIES)})")
    doc = json.loads(resources.files("usdsmile.data").joinpath(f"{name}.json").read_text("utf-8"))
    vertices = {label: entry.get("vertex") for label, entry in doc["keypoints"].items()}
    return KeyPointTable(file=f"<profile {name}>", vertices=vertices)


def check_topology(mesh: MeshData, name: str, *, file: str | None = None) -> None:
    """Raise :class:`AssetError` unless ``mesh`` has the topology profile ``name`` was made for
    (point count and triangle hash, through any Loop subdivision: see
    :mod:`usdsmile.mesh.profile_topology`)."""
    from usdsmile.mesh import profile_topology

    if name not in TOPOLOGIES:
        raise UsageError(f"unknown profile {name!r} (known: {', '.join(TOPOLOGIES)})")
    doc = json.loads(resources.files("usdsmile.data").joinpath(f"{name}.json").read_text("utf-8"))
    spec = doc["topology_check"]
    why = profile_topology.check(mesh.triangles, len(mesh.points), int(spec["points"]),
                                 spec["triangles_sha256"].values())
    if why:
        raise AssetError(f"is not the {name} topology: the mesh {why}", file=file, prim=mesh.path,
                         attribute="faceVertexIndices", hint="bind the key points with --keypoints instead")


def _merge(a: Binding, b: Binding, wa: float, wb: float) -> Binding:
    acc: dict[int, float] = {}
    for binding, scale in ((a, wa), (b, wb)):
        for i, w in zip(binding.vertex_indices, binding.weights):
            acc[i] = acc.get(i, 0.0) + w * scale
    return Binding("weights", tuple(acc), tuple(acc.values()))


def bind(mesh: MeshData, table: KeyPointTable, *, file: str | None = None,
         eyes: dict | None = None) -> dict[str, tuple[np.ndarray, Binding]]:
    """Mesh-local position and binding of every key point of ``table``; ``eyes`` (pupil label ->
    (eye prim path, mesh-local position)) binds pupils to eye prims at those positions."""
    from usdsmile.mesh.surface import snap

    n = len(mesh.points)
    out: dict[str, tuple[np.ndarray, Binding]] = {}
    for label, (eye, pos) in (eyes or {}).items():
        out[label] = (np.asarray(pos, dtype=np.float64).reshape(3).copy(), Binding("eye", eye=eye))
    for label, v in table.vertices.items():
        if v is None or label in out:
            continue
        if not 0 <= v < n:
            raise KeyPointError(f"key point {label}: vertex {v} is past the mesh's {n} points",
                                file=table.file, prim=mesh.path)
        out[label] = (mesh.points[v].copy(), Binding.vertex(v))
    given = [l for l in table.positions if l not in out]
    if given:
        tris = mesh.triangles
        tri_face = mesh.triangle_faces()
        query = np.array([table.positions[l] for l in given])
        tri, bary, snapped, _ = snap(mesh.points, query, tris)
        for label, t, w, q in zip(given, tri, bary, snapped):
            out[label] = (q, Binding("barycentric", tuple(int(i) for i in tris[t]),
                                     tuple(float(x) for x in w), int(tri_face[t])))
    # pupils without a vertex: the centre of the eye opening, kept as numbers only
    for label, v in table.vertices.items():
        if v is None and label not in out:
            side = label[0]
            lids = [f"{side}{c}" for c in "DEFG"]
            if label not in ("LH", "RH") or not all(l in out for l in lids):
                raise KeyPointError(f"key point {label} has no vertex and no position", file=table.file)
            out[label] = (np.mean([out[l][0] for l in lids], axis=0), Binding())
    return out


def build_rig(mesh: MeshData, table: KeyPointTable, *, binding_profile: str = "",
              smiles: dict[str, SmileSet] | None = None, eyes: dict | None = None,
              bound: dict[str, tuple[np.ndarray, Binding]] | None = None,
              file: str | None = None) -> FaceRig:
    """A :class:`FaceRig` for ``mesh`` from ``table`` (or from positions and bindings already
    ``bound``, as ``author --auto`` finds them); existing ``smiles`` are re-fitted;
    ``eyes`` as for :func:`bind`.  ``binding_profile`` (a built-in profile's name, recorded as the
    rig's ``bindingProfile``) is verified on the mesh first (:func:`check_topology`)."""
    if binding_profile:
        check_topology(mesh, binding_profile, file=file)
    if bound is None:
        bound = bind(mesh, table, eyes=eyes)
    elif eyes:  # pupils found elsewhere, bound to eye prims
        bound = {**bound, **{l: (np.asarray(p, dtype=np.float64).reshape(3).copy(), Binding("eye", eye=e))
                             for l, (e, p) in eyes.items()}}
    custom = [l for l in bound if l not in PAPER_LABELS]
    missing = [l for l in PAPER_LABELS if l not in bound]
    if missing:  # a studio may add key points, never leave the paper's out
        raise KeyPointError(f"key points missing: {', '.join(missing)}", file=table.file)
    seen: dict[tuple, str] = {}
    for label, (pos, _) in bound.items():
        key = tuple(np.round(pos, 12))
        if key in seen and label not in ("LH", "RH"):
            raise KeyPointError(f"key points {seen[key]} and {label} are at the same place", file=table.file)
        seen[key] = label
    frame = face_frame.fit({l: p for l, (p, _) in bound.items()})
    labels = [l for l in PAPER_LABELS if l in bound] + custom
    local = np.array([bound[l][0] for l in labels])
    neutral = face_frame.to_face(local, frame)
    keypoints = {ORIGIN: KeyPoint(ORIGIN, np.zeros(3), _merge(bound["LD"][1], bound["RD"][1], 0.5, 0.5))}
    for label, pos in zip(labels, neutral):
        keypoints[label] = KeyPoint(label, pos, bound[label][1])
    params.face_units(labels, neutral)  # degenerate faces fail here, not later
    from usdsmile.mesh import jaw

    kp = dict(zip(labels, neutral))
    pivot = jaw.fit_pivot(face_frame.to_face(mesh.points, frame), kp) if jaw.has_jaw(kp) else None
    rig = FaceRig(keypoints=keypoints, frame=frame, mesh=mesh.path,
                  profile="custom" if custom else "paper", binding_profile=binding_profile, jaw_pivot=pivot)
    if smiles:
        rig = rig.with_(smiles={n: refit(rig, s) for n, s in smiles.items()})
    return rig


def refit(rig: FaceRig, smile: SmileSet) -> SmileSet:
    """``smile`` with its smiling positions recomputed for ``rig``'s neutral face."""
    labels = tuple(l for l in smile.labels if l in rig.keypoints)
    keep = [smile.labels.index(l) for l in labels]
    smiling = params.apply(labels, rig.neutral(labels), smile.parameters[keep], mode=smile.mode,
                           paper_fallbacks=[f for f in smile.paper_fallbacks if f.rpartition(".")[0] in labels])
    return smile.with_(labels=labels, parameters=smile.parameters[keep], smiling=smiling)


def default_rig_path(stage, mesh_path: str) -> str:
    from pxr import Sdf

    mesh = Sdf.Path(mesh_path)
    default = stage.GetDefaultPrim()
    if default and mesh.HasPrefix(default.GetPath()) and mesh != default.GetPath():
        return str(mesh.GetParentPath().AppendChild("SmileRig"))
    if default and mesh == default.GetPath():
        return str(mesh.AppendChild("SmileRig"))
    parent = mesh.GetParentPath()
    return str(parent.AppendChild("SmileRig")) if parent != Sdf.Path.absoluteRootPath else "/SmileRig"


def check_rig_path(stage, rig_path: str, mesh_path: str, *, file: str | None = None) -> None:
    """Refuse a ``--rig`` path whose authoring would remove something that is not a rig.

    ``author`` replaces an existing SmileRig there (its sets are refitted); any other
    prim -- the mesh, a parent of it, a Scope of other data -- is never removed.
    """
    from pxr import Sdf

    from usdsmile.usd.usdio import is_rig

    if not Sdf.Path.IsValidPathString(rig_path) or not Sdf.Path(rig_path).IsAbsoluteRootOrPrimPath() \
            or Sdf.Path(rig_path) == Sdf.Path.absoluteRootPath:
        raise UsageError(f"--rig {rig_path!r} is not an absolute prim path", file=file)
    rig, mesh = Sdf.Path(rig_path).MakeAbsolutePath(Sdf.Path.absoluteRootPath), Sdf.Path(mesh_path)
    if mesh.HasPrefix(rig):
        raise UsageError(f"--rig {rig_path} is the mesh or one of its ancestors; a rig is a prim of its own",
                         file=file, prim=rig_path)
    existing = stage.GetPrimAtPath(rig)
    if existing and not is_rig(existing):
        kind = existing.GetTypeName() or "typeless prim"
        raise UsageError(f"--rig {rig_path} is an existing {kind}, not a SmileRig; author never removes it",
                         file=file, prim=rig_path, hint="name a new prim path, or an existing SmileRig to replace")


# ---------------------------------------------------------------- the command


@dataclass
class AuthorResult:
    """What :func:`author` did (``usdsmile author``; ``to_json`` is its ``--json`` body)."""

    asset: str
    written: str | None
    rig: FaceRig
    rig_path: str
    mesh: str
    refitted: list[str]
    attachments: list = field(default_factory=list)  # (Attachment, why)
    auto: dict | None = None
    review: str | None = None
    diff: list[str] = field(default_factory=list)
    target: str = ""  # the file written (or that would be)

    @property
    def bound(self) -> int:
        return sum(1 for k in self.rig.keypoints.values() if k.binding.on_mesh)

    @property
    def unbound(self) -> list[str]:
        return [l for l, k in self.rig.keypoints.items() if not k.binding.on_mesh and k.binding.kind != "eye"]

    @property
    def on_eye_prims(self) -> list[str]:
        return [l for l, k in self.rig.keypoints.items() if k.binding.kind == "eye"]

    def to_json(self) -> dict:
        doc = {
            "asset": self.asset, "written": self.written, "dry_run": self.written is None,
            "rig": self.rig_path, "mesh": self.mesh, "keypoints": len(self.rig.keypoints), "bound": self.bound,
            "unbound": self.unbound, "on_eye_prims": self.on_eye_prims,
            "origin": [float(x) for x in self.rig.frame[3, :3]], "smile_sets_refitted": sorted(self.refitted),
            "attachments": [{"mesh": a.mesh, "mode": a.mode, "key_point": a.key_point, "why": why}
                            for a, why in self.attachments],
        }
        if self.auto is not None:
            doc["auto"] = self.auto
        if self.review is not None:
            doc["review"] = self.review
        return doc


def _table(keypoints, profile, auto) -> KeyPointTable:
    from usdsmile.core import keypoints_io

    if [keypoints is not None, profile is not None, bool(auto)].count(True) != 1:
        raise UsageError("give one of --keypoints FILE, --profile NAME and --auto")
    if auto:
        from usdsmile import autoauthor

        return autoauthor.table()
    return topology_profile(profile) if profile else keypoints_io.read(keypoints, allow_custom=True)


def author(face: str | os.PathLike, mesh: str, *, keypoints: str | os.PathLike | None = None,
           profile: str | None = None, auto: bool = False, rig: str | None = None,
           eyes: str | None = None, attach=(), no_attach: bool = False,
           out: str | os.PathLike | None = None, dry_run: bool = False,
           review: str | os.PathLike | None = None, guides: bool = False) -> AuthorResult:
    """``usdsmile author``: put a rig on ``mesh`` of ``face`` from one of ``keypoints`` (a file),
    ``profile`` (a built-in topology binding) or ``auto``; ``rig`` is where (default: beside the
    mesh); ``eyes`` ``"LEFT,RIGHT"`` eye prims; ``attach`` ``PATH=MODE`` overrides. Edits ``face``
    in place, or writes ``out`` sublayering it; ``dry_run`` writes nothing; ``review`` (with
    ``auto``) draws the placed key points to that image; ``guides`` adds guide-purpose preview prims
    (kept and refreshed when the rig is re-authored)."""
    from usdsmile.mesh.shapes import face_size
    from usdsmile.usd import parts, rigwrite, usdio
    from usdsmile.usd.edit import editing
    from usdsmile.usd.rigpick import check_prim_path, instance_problem

    check_prim_path(mesh, "--mesh")
    if rig is not None:
        check_prim_path(rig, "--rig")
    if review and not auto:
        raise UsageError("--review draws the key points --auto found: give --auto")
    if review and dry_run:
        raise UsageError("--review draws the written rig: leave out --dry-run (use -o OUT to keep the asset as it is)")
    if review:
        from usdsmile.preview.contact import check_output

        check_output(review)
    table = _table(keypoints, profile, auto)
    overrides, eye_prims = parts.parse_attach(list(attach)), parts.parse_eyes(eyes)
    if no_attach and overrides:
        raise UsageError("--no-attach and --attach contradict each other")
    file, binding_profile, found = str(face), profile or "", None
    with editing(face, out, dry_run=dry_run) as edit:
        stage = edit.stage
        mesh_data = usdio.read_mesh(stage, mesh)
        problem = instance_problem(stage.GetPrimAtPath(mesh), file, "Mesh")
        if problem is not None:
            raise problem
        rig_path = rig or default_rig_path(stage, mesh)
        check_rig_path(stage, rig_path, mesh, file=file)
        old = {}
        existing = stage.GetPrimAtPath(rig_path)
        if usdio.is_rig(existing):
            old = dict(usdio.read_rig(stage, rig_path, editable=True).smiles)
        bound = None
        if auto:
            from usdsmile import autoauthor

            bound, fit, seconds = autoauthor.find(stage, mesh_data, file=file)
            found = autoauthor.summary(fit, seconds)
        made = build_rig(mesh_data, table, binding_profile=binding_profile, smiles=old, bound=bound, file=file)
        if eye_prims:  # the pupils' place needs the face frame: fit it, then bind them and fit again
            was = {l: made.keypoints[l].neutral @ made.frame[:3, :3] + made.frame[3, :3] for l in ("LH", "RH")}
            pupils = parts.eye_pupils(stage, mesh, eye_prims, made.frame, table, file=file, fallback=was)
            made = build_rig(mesh_data, table, binding_profile=binding_profile, smiles=old, eyes=pupils,
                             bound=bound, file=file)
        made = made.with_(path=rig_path, file=file)
        proposals = [] if no_attach else parts.propose(stage, made, overrides, face_size=face_size(made))
        from usdsmile.usd import guides as guide_prims

        had_guides = guide_prims.present(stage, rig_path)
        if existing:
            stage.RemovePrim(rig_path)  # the old spec on the edit target; sets were refitted
        rigwrite.define_rig(stage, made, rig_path)
        parts.write(stage, made, rig_path, proposals)
        if guides or had_guides:  # the key points moved: guides follow them
            guide_prims.write(stage, made)
        diff = edit.diff() if dry_run else []
    result = AuthorResult(file, None if dry_run else str(edit.target), made, rig_path, mesh, sorted(old),
                          proposals, found, diff=diff, target=str(edit.target))
    if review:
        from usdsmile.preview.command import inspect

        shot = inspect(edit.target, out=review, interactive=False, size=(1200, 900), rig=rig_path)
        result.review = shot.written[0] if shot.written else None
    return result
