"""Pictures of a smile: the scene data that ``usdsmile inspect`` draws.

What to draw (pure numpy + USD reading, no VTK): :func:`load_face` reads an asset into a
:class:`Face`; :func:`neutral_panel`, :func:`smiling_panel`, :func:`mesh_panel` turn it into
:class:`Panel` s, one per viewport. Drawing them is :mod:`usdsmile.preview.drawing`; the
inspect command is :mod:`usdsmile.preview.command`.

Every face is drawn in its own face frame (:mod:`usdsmile.core.frame`) scaled by its
face size ES (:func:`usdsmile.mesh.shapes.face_size`, the eye separation): O at the
origin, +X the subject's left, +Y up, +Z out of the face, one unit = ES. A Y-up
centimetre hero and a Z-up metre villain placed anywhere therefore look the same,
and ``front`` always looks down -Z of the face frame at the face.

The smiling mesh is neutral + :func:`usdsmile.mesh.shapes.mesh_offsets` (the shared
deformation; nothing is re-implemented here), then turned about O by the set's
head rotation (:func:`usdsmile.core.rotation.pose`); ``pose=False`` draws it unturned.
It is drawn in the same neutral material as the neutral face. The motion is a panel
of its own (:func:`motion_panel`): the neutral face coloured by |offset| of the
deformation alone (the rigid head turn is not a displacement of the face), in mm for
metric stages (else the stage's units), or in ES when comparing faces, with the key
points' displacement arrows scaled up by :func:`arrow_scale`.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from usdsmile.core import rotation
from usdsmile.core.frame import to_face
from usdsmile.core.model import ORIGIN, FaceRig
from usdsmile.mesh import shapes
from usdsmile.preview.parts import load_parts, style
from usdsmile.preview.parts import smiling as smiling_parts
from usdsmile.usd import usdio

VIEWS = ("front", "side", "three-quarter")


def unit_name(meters_per_unit: float) -> str:
    """``0.01`` -> ``"cm"``; an unusual unit -> ``"units (0.3048 m)"``."""
    for mpu, name in ((1.0, "m"), (0.01, "cm"), (0.001, "mm"), (0.1, "dm"), (0.0254, "in"),
                      (0.3048, "ft"), (1000.0, "km")):
        if math.isclose(meters_per_unit, mpu, rel_tol=1e-6):
            return name
    return f"units ({meters_per_unit:g} m)"


# ------------------------------------------------------------------ what to draw


@dataclass
class Face:
    """A face asset read for drawing. Geometry is mesh-local; ``rig`` is None if it has none."""

    file: str
    mesh: usdio.MeshData
    rig: FaceRig | None
    frame: np.ndarray  # (4, 4) face -> mesh local (the rig's, or guessed from upAxis)
    units: str
    eyes: list[tuple[np.ndarray, float]] = field(default_factory=list)  # (centre mesh-local, radius)
    parts: list = field(default_factory=list)  # preview.parts.Part: the rig's attached meshes
    eyeballs: tuple = ()  # usdsmile.mesh.eyeball.Eyeball (face frame) the lids slide over
    _basis: object = None
    meters_per_unit: float = 0.0  # the stage's metersPerUnit (0: unknown)
    _offsets: dict = field(default_factory=dict)  # smile -> mesh offsets (n, 3), solved once

    @property
    def name(self) -> str:
        return Path(self.file).name

    @property
    def smiles(self) -> Mapping:
        return self.rig.smiles if self.rig is not None else {}

    @property
    def size(self) -> float:
        """ES in mesh units (or, without a rig, a third of the mesh's width)."""
        if self.rig is not None:
            return shapes.face_size(self.rig)
        extent = np.ptp(to_face(self.mesh.points, self.frame), axis=0)
        return float(max(extent[0], extent[1]) / 3 or 1.0)

    def basis(self):
        if self._basis is None:
            usdio.check_bindings(self.rig, self.mesh)
            self._basis = shapes.basis(self.rig, self.mesh.points, self.mesh.triangles, eyeballs=self.eyeballs)
        return self._basis

    def offsets(self, smile: str) -> np.ndarray:
        """The mesh-local offsets (n, 3) of ``smile``, solved once for all the panels showing it."""
        if smile not in self._offsets:
            self._offsets[smile] = shapes.mesh_offsets(self.rig, self.rig.smiles[smile], self.basis())
        return self._offsets[smile]

    def to_drawing(self, mesh_points) -> np.ndarray:
        """Mesh-local points (n, 3) -> drawing space: face frame / ES."""
        return to_face(mesh_points, self.frame) / self.size


def _guessed_frame(stage, points: np.ndarray) -> np.ndarray:
    """Without a rig: +Y up for Y-up stages; Z-up stages face -Y. O at the bounds' centre."""
    from pxr import UsdGeom

    frame = np.eye(4)
    if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z:
        frame[:3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]
    frame[3, :3] = (points.min(axis=0) + points.max(axis=0)) / 2
    return frame


def _first_mesh(stage) -> str | None:
    from pxr import Usd, UsdGeom

    for prim in stage.Traverse(Usd.TraverseInstanceProxies()):
        if prim.IsA(UsdGeom.Mesh):
            return str(prim.GetPath())
    return None


def _eyes(stage, mesh_path: str) -> list[tuple[np.ndarray, float]]:
    """Sphere prims (eyeballs) as (centre in the mesh's local space, radius)."""
    from pxr import Usd, UsdGeom

    t = Usd.TimeCode.Default()
    mesh_prim = stage.GetPrimAtPath(mesh_path)
    to_mesh = UsdGeom.Xformable(mesh_prim).ComputeLocalToWorldTransform(t).GetInverse()
    out = []
    for prim in stage.Traverse(Usd.TraverseInstanceProxies()):
        if not prim.IsA(UsdGeom.Sphere):
            continue
        m = UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(t) * to_mesh
        centre = np.array(m.ExtractTranslation(), dtype=np.float64)
        scale = float(np.linalg.norm(np.array(m.GetRow3(0))))
        radius = float(UsdGeom.Sphere(prim).GetRadiusAttr().Get() or 1.0) * scale
        out.append((centre, radius))
    return out


def load_face(path: str | os.PathLike, *, rig_path: str | None = None, flag: str = "--rig") -> Face:
    """Read an asset for drawing (``rig_path``: its rig, in a stage with several; ``flag``: the
    option that names it). An asset without a SmileRig gives ``rig=None`` and its first Mesh (see
    :attr:`Face.rig`); any other defect raises as usual."""
    from pxr import UsdGeom

    from usdsmile.core.errors import AssetError

    stage = usdio.open_stage(path)
    file = str(path)
    rig = None
    if rig_path or usdio.find_rigs(stage):
        rig = usdio.read_rig(stage, rig_path, flag=flag).with_(file=file)
        mesh = usdio.read_mesh(stage, rig.mesh)
        frame = np.asarray(rig.frame, dtype=np.float64)
    else:
        mesh_path = _first_mesh(stage)
        if mesh_path is None:
            raise AssetError("no SmileRig and no Mesh prim: nothing to draw", file=file)
        mesh = usdio.read_mesh(stage, mesh_path)
        frame = _guessed_frame(stage, mesh.points)
    units = unit_name(UsdGeom.GetStageMetersPerUnit(stage))
    parts = load_parts(stage, rig) if rig is not None else []
    balls = ()
    if rig is not None:
        from usdsmile.usd.anatomy import eyeballs

        balls = tuple(eyeballs(stage, rig))
    return Face(file, mesh, rig, frame, units, _eyes(stage, mesh.path), parts, balls,
                meters_per_unit=float(UsdGeom.GetStageMetersPerUnit(stage)))


@dataclass
class Panel:
    """One viewport's content, in drawing space (face frame / ES)."""

    caption: str
    points: np.ndarray  # (n, 3) mesh points
    triangles: np.ndarray  # (t, 3)
    scalars: np.ndarray | None = None  # (n,) colour-mapped values
    scalar_title: str = ""
    clim: tuple[float, float] | None = None
    keypoints: dict[str, np.ndarray] = field(default_factory=dict)  # label -> (3,)
    arrows: tuple[np.ndarray, np.ndarray] | None = None  # (starts (k, 3), ends (k, 3))
    axes: np.ndarray | None = field(default_factory=lambda: np.eye(3))  # rows X, Y, Z; None: no axes
    eyes: list[tuple[np.ndarray, float]] = field(default_factory=list)  # (centre, radius)
    parts: list[tuple[np.ndarray, np.ndarray, tuple]] = field(default_factory=list)  # (points, tris, (colour, opacity))
    heat: bool = False  # colour the skin by ``scalars`` (the motion panel); else the neutral material
    labelled: bool = True  # the key points get name labels (the motion panel's markers do not)
    legend: str = ""  # a line under the colour bar: the arrows' scale


def _eye_spheres(face: Face, turn: np.ndarray | None = None) -> list[tuple[np.ndarray, float]]:
    out = []
    for centre, radius in face.eyes:
        c = face.to_drawing(centre[None])[0]
        out.append((c if turn is None else c @ turn.T, radius / face.size))
    return out


def mesh_panel(face: Face) -> Panel:
    """The mesh alone (an asset without a rig): no key points, no frame."""
    return Panel(f"{face.name}: mesh only (no SmileRig)", face.to_drawing(face.mesh.points),
                 face.mesh.triangles, axes=None, eyes=_eye_spheres(face))


def neutral_panel(face: Face, *, caption: str | None = None) -> Panel:
    rig = face.rig
    kps = {l: rig.keypoints[l].neutral / face.size for l in rig.labels}
    if ORIGIN in rig.keypoints:
        kps[ORIGIN] = rig.keypoints[ORIGIN].neutral / face.size
    return Panel(caption or "neutral", face.to_drawing(face.mesh.points), face.mesh.triangles,
                 keypoints=kps, eyes=_eye_spheres(face),
                 parts=[(face.to_drawing(p.points), p.triangles, style(p)) for p in face.parts])


def smiling_panel(face: Face, smile: str, *, pose: bool = True, normalise: bool = False,
                  caption: str | None = None) -> Panel:
    """The smiling mesh in the neutral material; key points, turned axes. ``scalars`` holds
    |offset| (in ES with ``normalise``, else the stage's units) for callers; the picture
    shows it in :func:`motion_panel`."""
    rig = face.rig
    s = rig.smiles[smile]
    offsets = face.offsets(smile)  # mesh-local
    magnitude = np.linalg.norm(offsets, axis=1)
    points = face.to_drawing(face.mesh.points + offsets)
    target = shapes.smiling_positions(rig, s)
    labels = [l for l in rig.labels if l in target]
    start = np.array([rig.keypoints[l].neutral for l in labels]).reshape(-1, 3) / face.size
    end = np.array([target[l] for l in labels]).reshape(-1, 3) / face.size
    turn = rotation.matrix(s.rotation, s.rotation_order) if pose else np.eye(3)
    points, start, end = points @ turn.T, start @ turn.T, end @ turn.T
    kps = dict(zip(labels, end))
    jaw = None
    if any(p.mode == "jaw" for p in face.parts):
        from usdsmile.mesh.attach import jaw_transform

        jaw = jaw_transform(face.basis(), shapes.handle_displacements(rig, s))
    posed = smiling_parts(face.parts, rig, target, face.mesh.points, face.mesh.triangles, offsets, jaw,
                           face.eyeballs)
    parts = [(face.to_drawing(pts) @ (np.eye(3) if p.mode == "static" else turn).T, p.triangles, style(p))
             for p, pts in zip(face.parts, posed)]
    if ORIGIN in rig.keypoints:
        kps[ORIGIN] = (rig.keypoints[ORIGIN].neutral / face.size) @ turn.T
    if normalise:
        scalars, title = magnitude / face.size, "displacement (ES)"
    else:
        scalars, title = magnitude, f"displacement ({face.units})"
    if caption is None:
        turned = ("head turn " + ", ".join(f"{a:g}" for a in s.rotation) + f" deg {s.rotation_order}"
                  if pose and np.any(s.rotation) else "head unturned" if np.any(s.rotation) else "")
        caption = "smiling" + (f" ({turned})" if turned else "")
    return Panel(caption, points, face.mesh.triangles, scalars=scalars, scalar_title=title,
                 clim=(0.0, float(magnitude.max() / (face.size if normalise else 1.0)) or 1.0),
                 keypoints=kps, arrows=None, axes=turn.T.copy(),
                 eyes=_eye_spheres(face, turn), parts=parts)


def display_units(face: Face, normalise: bool) -> tuple[float, str]:
    """(factor from mesh units, name) of the motion panel's colours: ES when comparing
    faces, mm on metric stages (an animator's unit for 0.3-10 mm moves), else the stage's."""
    if normalise:
        return 1.0 / face.size, "ES"
    if face.units in ("m", "cm", "mm", "dm", "km") and face.meters_per_unit > 0:
        return face.meters_per_unit / 0.001, "mm"
    return 1.0, face.units


ARROW_REACH = 0.4  # in ES: the longest scaled arrow reaches about this far


def arrow_scale(lengths, reach: float = ARROW_REACH) -> float:
    """The 1-2-3-5 factor (at least 1) that makes the longest arrow about ``reach`` ES long."""
    top = float(np.max(lengths, initial=0.0))
    if top <= 0 or top >= reach:
        return 1.0
    want = reach / top
    exp = 10.0 ** math.floor(math.log10(want))
    return max(1.0, max(m * exp for m in (1, 2, 3, 5, 10) if m * exp <= want * 1.000001))


def motion_panel(face: Face, smile: str, *, normalise: bool = False, caption: str | None = None,
                 clim: tuple[float, float] | None = None) -> Panel:
    """The neutral face coloured by how far each vertex moves in ``smile`` (head turn left
    out), with the key points' displacement arrows scaled up by :func:`arrow_scale`."""
    rig = face.rig
    s = rig.smiles[smile]
    factor, unit = display_units(face, normalise)
    magnitude = np.linalg.norm(face.offsets(smile), axis=1) * factor
    target = shapes.smiling_positions(rig, s)
    labels = [l for l in rig.labels if l in target]
    start = np.array([rig.keypoints[l].neutral for l in labels]).reshape(-1, 3) / face.size
    move = np.array([target[l] for l in labels]).reshape(-1, 3) / face.size - start
    lengths = np.linalg.norm(move, axis=1)
    k = arrow_scale(lengths)
    moved = lengths > 1e-9
    kps = {l: rig.keypoints[l].neutral / face.size for l in labels}
    top = float(magnitude.max()) or 1.0
    return Panel(caption or "motion: how far each point moves\n(the head turn left out)", face.to_drawing(face.mesh.points), face.mesh.triangles,
                 scalars=magnitude, scalar_title=f"displacement ({unit})", clim=clim or (top / 100, top),
                 keypoints=kps, arrows=(start[moved], start[moved] + k * move[moved]), axes=None,
                 eyes=_eye_spheres(face), heat=True, labelled=False,
                 legend=f"arrows ×{k:g} (true length)" if k == 1 else f"arrows ×{k:g}",
                 parts=[(face.to_drawing(p.points), p.triangles, style(p)) for p in face.parts])


def smile_title(face: Face, smile: str | None, sep: str = "\n") -> str:
    """``hero.usda`` + ``sep`` + ``knowing (Knowing smile), fapu mode``."""
    from usdsmile.core import catalogue

    if smile is None:
        return face.name
    s = face.smiles[smile]
    kind = catalogue.get(smile).name if catalogue.is_known(smile) else "custom set"
    return f"{face.name}{sep}{smile} ({kind}), {s.mode} mode"
