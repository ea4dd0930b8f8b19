"""Pictures of a smile: the pyvista scenes that ``usdsmile inspect`` draws.

Two halves, so that a pipeline script (or a test) can use either:

* **what to draw** (pure numpy + USD reading, no VTK): :func:`load_face` reads an
  asset into a :class:`Face`; :func:`neutral_panel`, :func:`smiling_panel`,
  :func:`mesh_panel` turn it into :class:`Panel` s, one per viewport;
* **drawing** (pyvista, imported inside the functions only): :func:`build_scene`
  puts panels side by side in an off-screen (or interactive) plotter,
  :func:`screenshot` reads the pixels back, :func:`keypoint_pixels` says where the
  camera put each key-point marker.

Every face is drawn in its own face frame (:mod:`usdsmile.frame`) scaled by its
face size ES (:func:`usdsmile.shapes.face_size`, the eye separation): O at the
origin, +X the subject's left, +Y up, +Z out of the face, one unit = ES. A Y-up
centimetre hero and a Z-up metre villain placed anywhere therefore look the same,
and ``front`` always looks down -Z of the face frame at the face.

The smiling mesh is neutral + :func:`usdsmile.shapes.mesh_offsets` (the shared
deformation; nothing is re-implemented here), then turned about O by the set's
head rotation (:func:`usdsmile.rotation.pose`); ``pose=False`` draws it unturned.
Its colours are |offset| of the deformation alone (the rigid head turn is not a
displacement of the face), in the stage's units, or in ES when comparing faces.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from . import rotation, shapes, usdio
from .frame import to_face
from .model import ORIGIN, FaceRig

VIEWS = ("front", "side", "three-quarter")

#: The colours the pictures use (RGB in 0..1). Markers are pure magenta, drawn
#: without lighting, so that a test can find them in the pixels.
MARKER = (1.0, 0.0, 1.0)
ORIGIN_COLOUR = (1.0, 0.85, 0.0)
ARROW = (1.0, 0.5, 0.0)
AXES = ((0.9, 0.1, 0.1), (0.1, 0.8, 0.1), (0.2, 0.4, 1.0))
NEUTRAL_SKIN = (0.82, 0.80, 0.78)
EYE = (0.93, 0.93, 0.93)
BACKGROUND = (0.16, 0.17, 0.20)
TEXT = (0.95, 0.95, 0.95)
CMAP = "viridis"  # no magenta in it

MARKER_RADIUS = 0.045  # in ES
AXIS_LENGTH = 0.6  # in ES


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
    eyeballs: tuple = ()  # usdsmile.mesh.eyeball.Eyeball (face frame) the lids slide over
    _basis: object = None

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


def load_face(path: str | os.PathLike, *, rig_path: str | None = None) -> Face:
    """Read an asset for drawing. An asset without a SmileRig gives ``rig=None`` and
    its first Mesh (see :attr:`Face.rig`); any other defect raises as usual."""
    from pxr import UsdGeom

    from .errors import AssetError

    stage = usdio.open_stage(path)
    file = str(path)
    rig = None
    if rig_path or usdio.find_rigs(stage):
        rig = usdio.read_rig(stage, rig_path).with_(file=file)
        mesh = usdio.read_mesh(stage, rig.mesh)
        frame = np.asarray(rig.frame, dtype=np.float64)
    else:
        mesh_path = _first_mesh(stage)
        if mesh_path is None:
            raise AssetError("no SmileRig and no Mesh prim: nothing to draw", file=file)
        mesh = usdio.read_mesh(stage, mesh_path)
        frame = _guessed_frame(stage, mesh.points)
    units = unit_name(UsdGeom.GetStageMetersPerUnit(stage))
    balls = ()
    if rig is not None:
        from .usd.anatomy import eyeballs

        balls = tuple(eyeballs(stage, rig))
    return Face(file, mesh, rig, frame, units, _eyes(stage, mesh.path), balls)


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
                 keypoints=kps, eyes=_eye_spheres(face))


def smiling_panel(face: Face, smile: str, *, pose: bool = True, normalise: bool = False,
                  caption: str | None = None) -> Panel:
    """The smiling mesh coloured by |offset|; key points, displacement arrows, turned axes.

    ``normalise``: colours in ES (comparable between faces) instead of the stage's units.
    """
    rig = face.rig
    s = rig.smiles[smile]
    offsets = shapes.mesh_offsets(rig, s, face.basis())  # mesh-local
    magnitude = np.linalg.norm(offsets, axis=1)
    points = face.to_drawing(face.mesh.points + offsets)
    target = shapes.smiling_positions(rig, s)
    labels = [l for l in rig.labels if l in target]
    start = np.array([rig.keypoints[l].neutral for l in labels]).reshape(-1, 3) / face.size
    end = np.array([target[l] for l in labels]).reshape(-1, 3) / face.size
    turn = rotation.matrix(s.rotation, s.rotation_order) if pose else np.eye(3)
    points, start, end = points @ turn.T, start @ turn.T, end @ turn.T
    kps = dict(zip(labels, end))
    if ORIGIN in rig.keypoints:
        kps[ORIGIN] = (rig.keypoints[ORIGIN].neutral / face.size) @ turn.T
    if normalise:
        scalars, title = magnitude / face.size, "displacement (ES)"
    else:
        scalars, title = magnitude, f"displacement ({face.units})"
    moved = np.linalg.norm(end - start, axis=1) > 1e-9
    if caption is None:
        turned = ("head turn " + ", ".join(f"{a:g}" for a in s.rotation) + f" deg {s.rotation_order}"
                  if pose and np.any(s.rotation) else "head unturned" if np.any(s.rotation) else "")
        caption = "smiling" + (f" ({turned})" if turned else "")
    return Panel(caption, points, face.mesh.triangles, scalars=scalars, scalar_title=title,
                 clim=(0.0, float(magnitude.max() / (face.size if normalise else 1.0)) or 1.0),
                 keypoints=kps, arrows=(start[moved], end[moved]), axes=turn.T.copy(),
                 eyes=_eye_spheres(face, turn))


def smile_title(face: Face, smile: str | None, sep: str = "\n") -> str:
    """``hero.usda`` + ``sep`` + ``knowing (Knowing smile), fapu mode``."""
    from . import catalogue

    if smile is None:
        return face.name
    s = face.smiles[smile]
    kind = catalogue.get(smile).name if catalogue.is_known(smile) else "custom set"
    return f"{face.name}{sep}{smile} ({kind}), {s.mode} mode"


# ------------------------------------------------------------------ drawing


@dataclass
class Scene:
    """A built plotter and what each of its viewports holds."""

    plotter: object  # pyvista.Plotter
    panels: list[Panel]
    size: tuple[int, int]

    def close(self) -> None:
        self.plotter.close()


def camera_position(view: str, centre: np.ndarray, distance: float):
    """(position, focal point, view up) for a named view in drawing space."""
    directions = {"front": (0.0, 0.0, 1.0), "side": (1.0, 0.0, 0.0), "three-quarter": (0.7, 0.15, 1.0)}
    if view not in directions:
        raise ValueError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")
    d = np.asarray(directions[view], dtype=np.float64)
    d /= np.linalg.norm(d)
    return [tuple(centre + distance * d), tuple(centre), (0.0, 1.0, 0.0)]


VIEW_ANGLE = 30.0  # degrees, vertical
FILL = (0.92, 0.76)  # the share of a viewport's width and height the face may fill


def fit_camera(points, view: str, aspect: float, view_angle: float = VIEW_ANGLE,
               fill: tuple[float, float] = FILL):
    """The camera position for ``view`` at which every point's projection fits the
    viewport (``aspect`` = width / height), filling at most ``fill`` of it."""
    pts = np.asarray(points, dtype=np.float64)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = (lo + hi) / 2
    position, _, up = camera_position(view, centre, 1.0)
    w = np.asarray(position) - centre  # towards the camera
    w /= np.linalg.norm(w)
    u = np.asarray(up) - (np.asarray(up) @ w) * w
    u /= np.linalg.norm(u)
    r = np.cross(u, w)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]) - centre
    t = math.tan(math.radians(view_angle) / 2)
    need = np.maximum(np.abs(corners @ u) / (t * fill[1]), np.abs(corners @ r) / (t * aspect * fill[0]))
    distance = float(np.max(corners @ w + need)) or 1.0
    return [tuple(centre + distance * w), tuple(centre), tuple(u)]


def _faces(triangles: np.ndarray) -> np.ndarray:
    tris = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
    return np.hstack([np.full((len(tris), 1), 3, dtype=np.int64), tris]).ravel()


LABEL_DEPTH = 0.25  # in ES behind O, seen from the camera: no label further back


def _draw_panel(plotter, panel: Panel, font: int, show_labels: bool, title: str = "",
                towards_camera: np.ndarray = np.array([0.0, 0.0, 1.0])) -> None:
    import pyvista as pv

    surf = pv.PolyData(np.asarray(panel.points, dtype=np.float64), _faces(panel.triangles))
    if panel.scalars is not None:
        surf.point_data["displacement"] = np.asarray(panel.scalars, dtype=np.float64)
        plotter.add_mesh(surf, scalars="displacement", cmap=CMAP, clim=panel.clim, smooth_shading=True,
                         show_scalar_bar=False)
        plotter.add_scalar_bar(panel.scalar_title, n_labels=3, fmt="%.3g", color=TEXT, vertical=False,
                               title_font_size=font, label_font_size=font, position_x=0.35,
                               position_y=0.02, width=0.6, height=0.1)
    else:
        plotter.add_mesh(surf, color=NEUTRAL_SKIN, smooth_shading=True)
    for centre, radius in panel.eyes:
        plotter.add_mesh(pv.Sphere(radius=radius, center=centre, theta_resolution=24, phi_resolution=24),
                         color=EYE, smooth_shading=True)
    if panel.axes is not None:  # O and the frame's axes: on top, so the skin cannot hide them
        overlay = _overlay(plotter)
        for axis, colour in zip(panel.axes, AXES):
            arrow = pv.Arrow(start=(0, 0, 0), direction=axis, tip_length=0.2, tip_radius=0.04,
                             shaft_radius=0.015, scale=AXIS_LENGTH)
            overlay.AddActor(_actor(arrow, colour))
        if ORIGIN in panel.keypoints:
            overlay.AddActor(_actor(pv.Sphere(radius=MARKER_RADIUS * 1.3, center=panel.keypoints[ORIGIN]),
                                    ORIGIN_COLOUR))
    if panel.keypoints:
        labels = [l for l in panel.keypoints if l != ORIGIN]
        if labels:
            pts = np.array([panel.keypoints[l] for l in labels])
            ball = pv.Sphere(radius=MARKER_RADIUS, theta_resolution=12, phi_resolution=12)
            plotter.add_mesh(pv.PolyData(pts).glyph(geom=ball, scale=False, orient=False),
                             color=MARKER, lighting=False)
        if show_labels:  # leave out the labels of key points on the far side of the head
            origin = panel.keypoints.get(ORIGIN, np.zeros(3))
            all_labels = [l for l, p in panel.keypoints.items()
                          if (np.asarray(p) - origin) @ towards_camera > -LABEL_DEPTH]
            # beside the marker (to its right, seen from the camera), not over it
            right = np.cross((0.0, 1.0, 0.0), towards_camera)
            right = right / (np.linalg.norm(right) or 1.0)
            shift = right * MARKER_RADIUS * 1.4 + np.array([0.0, 1.0, 0.0]) * MARKER_RADIUS * 0.3
            plotter.add_point_labels(np.array([panel.keypoints[l] for l in all_labels]) + shift, all_labels,
                                     font_size=max(6, font - 2), text_color=TEXT, shape_color=(0.1, 0.1, 0.1),
                                     shape_opacity=0.45, show_points=False, always_visible=True,
                                     margin=1, bold=False, reset_camera=False)
    if panel.arrows is not None and len(panel.arrows[0]):
        start, end = panel.arrows
        plotter.add_mesh(pv.line_segments_from_points(np.stack([start, end], axis=1).reshape(-1, 3)),
                         color=ARROW, line_width=max(2, font // 5), lighting=False)
        plotter.add_arrows(start, end - start, mag=1.0, color=ARROW, lighting=False)
    _text(plotter, f"{title}\n{panel.caption}" if title else panel.caption, (0.02, 0.98), font)


def _overlay(plotter):
    """A renderer drawn over the current viewport (layer 1), sharing its camera."""
    from vtkmodules.vtkRenderingCore import vtkRenderer

    base = plotter.renderer
    overlay = vtkRenderer()
    overlay.SetLayer(1)
    overlay.SetViewport(base.GetViewport())
    overlay.SetActiveCamera(base.GetActiveCamera())
    overlay.InteractiveOff()
    overlay.SetBackgroundAlpha(0.0)
    window = plotter.ren_win
    window.SetNumberOfLayers(max(2, window.GetNumberOfLayers()))
    window.AddRenderer(overlay)
    base._usdsmile_overlays = getattr(base, "_usdsmile_overlays", []) + [overlay]
    return overlay


def _actor(mesh, colour):
    from vtkmodules.vtkRenderingCore import vtkActor, vtkPolyDataMapper

    mapper = vtkPolyDataMapper()
    mapper.SetInputData(mesh)
    actor = vtkActor()
    actor.SetMapper(mapper)
    actor.GetProperty().SetColor(*colour)
    actor.GetProperty().LightingOff()
    return actor


def _text(plotter, text: str, xy: tuple[float, float], px: int, *, right: bool = False) -> None:
    """Text at normalised viewport coordinates ``xy`` (its top-left, or top-right), ``px`` high."""
    actor = plotter.add_text(text, position=xy, viewport=True, font_size=max(1, px // 2), color=TEXT)
    actor.prop.SetVerticalJustificationToTop()
    if right:
        actor.prop.SetJustificationToRight()


def build_scene(panels: Sequence[Panel], *, size: tuple[int, int] = (1600, 900), view: str = "front",
                title: str = "", off_screen: bool = True, labels: bool = True,
                caption: str | None = None) -> Scene:
    """Panels side by side (cameras linked) in a pyvista plotter; nothing is rendered yet.

    ``title`` goes over the first viewport; ``caption`` (a contact-sheet label drawn by
    VTK when OpenImageIO has no font) over the last.
    """
    import pyvista as pv

    if view not in VIEWS:
        raise ValueError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")
    width, height = (int(v) for v in size)
    plotter = pv.Plotter(off_screen=off_screen, shape=(1, len(panels)), window_size=(width, height),
                         border=False)
    font = max(7, min(18, height // 32))
    position, focal, _ = camera_position(view, np.zeros(3), 1.0)
    towards = np.asarray(position) - np.asarray(focal)
    for i, panel in enumerate(panels):
        plotter.subplot(0, i)
        plotter.set_background(BACKGROUND)
        _draw_panel(plotter, panel, font, labels, title if i == 0 else "", towards)
    if caption:
        plotter.subplot(0, len(panels) - 1)
        _text(plotter, caption, (0.98, 0.98), font + 2, right=True)
    if len(panels) > 1:
        plotter.link_views()
    for renderer in plotter.renderers:  # overlays follow their viewport's (now shared) camera
        for overlay in getattr(renderer, "_usdsmile_overlays", ()):
            overlay.SetActiveCamera(renderer.GetActiveCamera())
    plotter.subplot(0, 0)
    allpts = np.vstack([p.points for p in panels])
    aspect = (width / len(panels)) / height
    plotter.camera_position = fit_camera(allpts, view, aspect, VIEW_ANGLE)
    plotter.camera.view_angle = VIEW_ANGLE
    plotter.renderer.reset_camera_clipping_range()
    return Scene(plotter, list(panels), (width, height))


def screenshot(scene: Scene) -> np.ndarray:
    """Render and read back: (height, width, 3) uint8, sRGB-encoded display values."""
    img = scene.plotter.screenshot(return_img=True)
    return np.ascontiguousarray(np.asarray(img)[:, :, :3], dtype=np.uint8)


def keypoint_pixels(scene: Scene, viewport: int) -> dict[str, tuple[float, float]]:
    """label -> (x, y) image pixel (x right, y down from the top row) of each key-point
    marker in ``viewport`` of a rendered scene, as the renderer's camera projects it."""
    from vtkmodules.vtkRenderingCore import vtkCoordinate

    renderer = scene.plotter.renderers[viewport]
    coord = vtkCoordinate()
    coord.SetCoordinateSystemToWorld()
    _, height = scene.plotter.window_size
    out = {}
    for label, p in scene.panels[viewport].keypoints.items():
        coord.SetValue(*map(float, p))
        x, y = coord.GetComputedDoubleDisplayValue(renderer)
        out[label] = (float(x), float(height - 1 - y))
    return out


def turntable(scene: Scene, frames: int):
    """Yield ``frames`` screenshots orbiting the camera once about the face's +Y axis."""
    camera = scene.plotter.camera
    for _ in range(int(frames)):
        yield screenshot(scene)
        camera.Azimuth(360.0 / frames)
        scene.plotter.render()


def show(scene: Scene) -> None:
    """Open the interactive window (needs a display)."""
    scene.plotter.show()


# ------------------------------------------------------------------ the inspect command


@dataclass
class InspectResult:
    """What :func:`inspect` did: the images written, the smiles drawn, warnings for stderr."""

    written: list[str] = field(default_factory=list)
    smiles: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    interactive: bool = False
    seconds: float = 0.0


def has_display(environ: Mapping[str, str] | None = None) -> bool:
    env = os.environ if environ is None else environ
    return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))


def offscreen_gl_problem() -> str | None:
    """Why an off-screen render cannot work here (Linux without a display, and neither
    libEGL nor libOSMesa loadable, where VTK would crash), or None. A cheap check, not
    a guarantee: the tests probe for real in a subprocess."""
    import ctypes
    import sys

    if not sys.platform.startswith("linux") or has_display():
        return None
    for lib in ("libEGL.so.1", "libEGL.so", "libOSMesa.so.8", "libOSMesa.so"):
        try:
            ctypes.CDLL(lib)
            return None
        except OSError:
            continue
    return ("no off-screen OpenGL: neither libEGL nor libOSMesa can be loaded "
            "(on Debian: apt-get install libegl1 libgl1-mesa-dri)")


def frame_paths(out: str | os.PathLike, frames: int) -> list[Path]:
    """``turn.png`` -> ``turn.0001.png`` ...; a ``%04d`` in the name is used as given."""
    out = str(out)
    pattern = out if "%" in out else str(Path(out).with_suffix("")) + ".%04d" + Path(out).suffix
    try:
        return [Path(pattern % (i + 1)) for i in range(frames)]
    except (TypeError, ValueError):
        from .errors import UsageError

        raise UsageError(f"bad frame pattern {out!r}: use one %04d", file=out) from None


def _choose(face: Face, smile: str | None, warnings: list[str]) -> list[str]:
    """The smile sets to draw (an empty list: the neutral face only)."""
    from . import catalogue
    from .errors import AssetError, SmileNameError

    names = sorted(face.smiles)
    if smile is None:
        if not names:
            warnings.append(f"{face.file}: no smile sets: drawing the neutral face")
            return []
        if len(names) > 1:
            warnings.append(f"{face.file}: showing {names[0]} of {', '.join(names)} "
                            "(--smile TYPE picks one, --smile all draws them all)")
        return names[:1]
    if smile == "all":
        if not names:
            raise AssetError("has no smile sets to show", file=face.file, prim=face.rig.path,
                             hint="usdsmile transfer can put one on it")
        return names
    try:
        return [catalogue.select(smile, names, file=face.file, prim=face.rig.path)]
    except SmileNameError as exc:  # unknown or ambiguous name: also say what the asset has
        raise SmileNameError(f"{exc.message}; the asset has: {', '.join(names) or 'none'}",
                             candidates=exc.candidates, file=face.file, prim=face.rig.path,
                             hint=exc.hint) from exc


def _common(face: Face, other: Face, smile: str | None) -> list[str]:
    from . import catalogue
    from .errors import AssetError, SmileNameError

    both = sorted(set(face.smiles) & set(other.smiles))

    def have(f: Face) -> str:
        return f"{f.file} has {', '.join(sorted(f.smiles)) or 'none'}"

    if smile in (None, "all"):
        if not both:
            raise AssetError(f"no smile set on both faces to compare ({have(face)}; {have(other)})")
        return both if smile == "all" else both[:1]
    try:
        chosen = catalogue.resolve(smile, extra=sorted(set(face.smiles) | set(other.smiles)))
    except SmileNameError as exc:
        raise AssetError(f"{exc.message} ({have(face)}; {have(other)})") from exc
    if chosen not in both:
        raise AssetError(f"smile set {chosen!r} (from {smile!r}) is not on both faces "
                         f"({have(face)}; {have(other)})", hint="usdsmile transfer can copy it over")
    return [chosen]


def _panels(face: Face, name: str | None, other: Face | None, pose: bool) -> tuple[list[Panel], str]:
    """The viewports and the title for one picture."""
    if face.rig is None:
        return [mesh_panel(face)], face.name
    if other is not None:
        a = smiling_panel(face, name, pose=pose, normalise=True, caption=f"{face.name} ({face.smiles[name].mode})")
        b = smiling_panel(other, name, pose=pose, normalise=True,
                          caption=f"{other.name} ({other.smiles[name].mode})")
        top = max(a.clim[1], b.clim[1])
        a.clim = b.clim = (0.0, top)
        return [a, b], smile_title(face, name, sep="\n").split("\n", 1)[1] + f"\n{face.name} vs {other.name}"
    if name is None:
        return [neutral_panel(face)], f"{face.name}\nno smile sets"
    return [neutral_panel(face), smiling_panel(face, name, pose=pose)], smile_title(face, name)


def inspect(face_path: str | os.PathLike, *, smile: str | None = None, out: str | os.PathLike | None = None,
            size: tuple[int, int] = (1600, 900), view: str = "front",
            compare: str | os.PathLike | None = None, pose: bool = True, labels: bool = True,
            turntable_frames: int = 0, interactive: bool | None = None) -> InspectResult:
    """``usdsmile inspect``: draw FACE (and OTHER) and write ``out`` or open a window.

    ``interactive=None`` means: a window if there is a display and no ``out``. Errors
    in the arguments (image type, unwritable output, no display) are raised before
    anything is read or rendered.
    """
    import time

    from . import contact
    from .errors import AssetError, UsageError

    started = time.perf_counter()
    width, height = (int(v) for v in size)
    if not (16 <= width <= 16384 and 16 <= height <= 16384):
        raise UsageError(f"--size {width}x{height}: each side must be 16..16384 pixels")
    if view not in VIEWS:
        raise UsageError(f"--view must be one of {', '.join(VIEWS)}, got {view!r}")
    if interactive is None:
        interactive = out is None and has_display()
    if interactive and (turntable_frames or smile == "all"):
        raise UsageError("--turntable and --smile all make image files: give -o OUT.png")
    if not interactive and out is None:
        raise UsageError("no display: give -o OUT.png (or .jpg, .exr)")
    if turntable_frames < 0:
        raise UsageError(f"--turntable needs a positive number of frames, got {turntable_frames}")
    targets = frame_paths(out, turntable_frames) if out is not None and turntable_frames else (
        [Path(out)] if out is not None else [])
    for target in targets:
        contact.check_output(target)

    if not interactive and (problem := offscreen_gl_problem()):
        from .errors import OutputError

        raise OutputError(problem)
    result = InspectResult(interactive=interactive)
    face = load_face(face_path)
    other = load_face(compare) if compare is not None else None
    if face.rig is None:
        if other is not None:
            raise AssetError("no SmileRig: cannot compare a smile", file=face.file)
        result.warnings.append(f"{face.file}: no SmileRig: drawing the mesh only")
        names: list[str | None] = [None]
    elif other is not None:
        if other.rig is None:
            raise AssetError("no SmileRig: cannot compare a smile", file=other.file)
        names = _common(face, other, smile)
    else:
        names = _choose(face, smile, result.warnings) or [None]
    result.smiles = [n for n in names if n is not None]

    if smile == "all" and face.rig is not None:
        sheet_labels = labels and contact.font() is not None
        if not sheet_labels:
            result.warnings.append("OpenImageIO has no font: tile labels drawn by VTK instead")
        tw, th = contact.tile_size(len(names), (width, height))
        tiles = []
        for name in names:
            panels, title = _panels(face, name, other, pose)
            label = title.replace("\n", ": ", 1).replace("\n", ", ")
            scene = build_scene(panels, size=(tw, th), view=view, labels=labels,
                                title="" if sheet_labels else title, caption=None)
            try:
                tiles.append((screenshot(scene), label))
            finally:
                scene.close()
        what = f"{face.name} vs {other.name}" if other is not None else face.name
        image = contact.sheet(tiles, (width, height), labels=sheet_labels,
                              header=f"{what}: {len(tiles)} smile sets, {view} view")
        result.written.append(str(contact.write_image(out, image, description=what)))
        result.seconds = time.perf_counter() - started
        return result

    panels, title = _panels(face, names[0], other, pose)
    scene = build_scene(panels, size=(width, height), view=view, title=title, labels=labels,
                        off_screen=not interactive)
    try:
        if interactive:
            show(scene)
        elif turntable_frames:
            for target, image in zip(targets, turntable(scene, turntable_frames)):
                result.written.append(str(contact.write_image(target, image, description=title)))
        else:
            result.written.append(str(contact.write_image(out, screenshot(scene),
                                                          description=title.replace("\n", ": "))))
    finally:
        scene.close()
    result.seconds = time.perf_counter() - started
    return result
