"""Drawing panels with pyvista (imported inside the functions only): :func:`build_scene`
puts panels side by side in an off-screen (or interactive) plotter, :func:`screenshot`
reads the pixels back, :func:`keypoint_pixels` says where the camera put each marker.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from usdsmile.core.model import ORIGIN
from usdsmile.preview.scene import VIEWS, Panel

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
HEAT = ((0.86, 0.85, 0.83), (0.98, 0.86, 0.35), (0.96, 0.52, 0.12), (0.80, 0.12, 0.08), (0.42, 0.02, 0.04))
HEAT_STOPS = (0.0, 0.3, 0.55, 0.8, 1.0)
HEAT_ARROW = (0.08, 0.22, 0.85)  # blue on the warm colours

MARKER_RADIUS = 0.045  # in ES
AXIS_LENGTH = 0.6  # in ES




@dataclass
class Scene:
    """A built plotter and what each of its viewports holds."""

    plotter: object  # pyvista.Plotter
    panels: list[Panel]
    size: tuple[int, int]
    labellers: dict = field(default_factory=dict)  # viewport -> annotate.ViewportLabels
    placements: dict = field(default_factory=dict)  # viewport -> [labels.Placement] (image pixels)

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
LABEL_FILL = (0.72, 0.72)  # ... leaving margins for the key points' labels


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


def _pyvista():
    """pyvista, with VTK told to render through EGL when there is no display.

    Without a DISPLAY, VTK's default X window first fails (and prints a colour-coded
    "bad X server connection" warning on stderr) before it falls back to EGL; choosing
    EGL up front renders the same pixels with nothing on stderr. A user's own
    ``VTK_DEFAULT_OPENGL_WINDOW`` is kept.
    """
    import os
    import sys

    if sys.platform.startswith("linux") and not os.environ.get("DISPLAY") \
            and not os.environ.get("WAYLAND_DISPLAY"):
        os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista

    return pyvista


def heat_lut(lo: float, hi: float):
    """A log-scale lookup table over (lo, hi): pale (still) through yellow and orange to
    dark red; no magenta in it (the markers are magenta)."""
    from vtkmodules.vtkCommonCore import vtkLookupTable

    lut = vtkLookupTable()
    lut.SetNumberOfTableValues(256)
    from usdsmile.preview.colourbar import ramp

    for i, c in enumerate(ramp(HEAT_STOPS, HEAT)):
        lut.SetTableValue(i, *c, 1.0)
    lut.SetScaleToLog10()
    lut.SetRange(lo, hi)
    return lut


def _heat_mesh(plotter, surf, panel: Panel, font: int) -> None:
    from usdsmile.preview.colourbar import add_colour_bar

    lo, hi = panel.clim
    lo = max(lo, hi * 1e-6)
    surf.point_data["displacement"] = np.clip(np.asarray(panel.scalars, dtype=np.float64), lo, hi)
    lut = heat_lut(lo, hi)
    actor = plotter.add_mesh(surf, scalars="displacement", smooth_shading=True, show_scalar_bar=False)
    actor.mapper.lookup_table = lut
    actor.mapper.SetScalarRange(lo, hi)
    add_colour_bar(plotter.renderer, lut, lo, hi, panel.scalar_title, font, plotter.window_size, TEXT)


def _draw_panel(plotter, panel: Panel, font: int, title: str = "") -> None:
    pv = _pyvista()

    surf = pv.PolyData(np.asarray(panel.points, dtype=np.float64), _faces(panel.triangles))
    if panel.heat and panel.scalars is not None:
        _heat_mesh(plotter, surf, panel, font)
    else:  # the neutral and the smiling face: one material, one light kit
        plotter.add_mesh(surf, color=NEUTRAL_SKIN, smooth_shading=True)
    for centre, radius in panel.eyes:
        plotter.add_mesh(pv.Sphere(radius=radius, center=centre, theta_resolution=24, phi_resolution=24),
                         color=EYE, smooth_shading=True)
    for points, triangles, (colour, opacity) in panel.parts:  # the rig's attached meshes
        plotter.add_mesh(pv.PolyData(np.asarray(points, dtype=np.float64), _faces(triangles)),
                         color=colour, opacity=opacity, smooth_shading=True)
    if panel.axes is not None:  # O and the frame's axes: on top, so the skin cannot hide them
        overlay = _overlay(plotter, 1)
        for axis, colour in zip(panel.axes, AXES):
            arrow = pv.Arrow(start=(0, 0, 0), direction=axis, tip_length=0.2, tip_radius=0.04,
                             shaft_radius=0.015, scale=AXIS_LENGTH)
            overlay.AddActor(_actor(arrow, colour))
        if ORIGIN in panel.keypoints:  # and O over its axes (the Z arrow points at a front camera)
            _overlay(plotter, 2).AddActor(_actor(pv.Sphere(radius=MARKER_RADIUS * 1.3,
                                                           center=panel.keypoints[ORIGIN]), ORIGIN_COLOUR))
    names = [l for l in panel.keypoints if l != ORIGIN]
    if names:
        pts = np.array([panel.keypoints[l] for l in names])
        ball = pv.Sphere(radius=MARKER_RADIUS * (0.7 if panel.heat else 1.0), theta_resolution=12,
                         phi_resolution=12)
        plotter.add_mesh(pv.PolyData(pts).glyph(geom=ball, scale=False, orient=False),
                         color=MARKER, lighting=False)
    if panel.arrows is not None and len(panel.arrows[0]):
        start, end = panel.arrows
        colour = HEAT_ARROW if panel.heat else ARROW
        plotter.add_mesh(pv.line_segments_from_points(np.stack([start, end], axis=1).reshape(-1, 3)),
                         color=colour, line_width=max(2, font // 4), lighting=False)
        plotter.add_arrows(start, end - start, mag=1.0, color=colour, lighting=False)
    text = "\n".join(t for t in (title, panel.caption, panel.legend) if t)
    return _text(plotter, text, (0.02, 0.985), font)


def _overlay(plotter, layer: int = 1):
    """A renderer drawn over the current viewport (``layer`` 1, 2...), sharing its camera."""
    from vtkmodules.vtkRenderingCore import vtkRenderer

    base = plotter.renderer
    overlay = vtkRenderer()
    overlay.SetLayer(layer)
    overlay.SetViewport(base.GetViewport())
    overlay.SetActiveCamera(base.GetActiveCamera())
    overlay.InteractiveOff()
    overlay.SetBackgroundAlpha(0.0)
    window = plotter.ren_win
    window.SetNumberOfLayers(max(layer + 1, window.GetNumberOfLayers()))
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


def _text(plotter, text: str, xy: tuple[float, float], px: int, *, right: bool = False):
    """Text at normalised viewport coordinates ``xy`` (its top-left, or top-right), ``px``
    pixels high, wrapped and shrunk to fit the viewport; its (x0, y0, x1, y1) image box."""
    from usdsmile.preview.annotate import add_text, fit_text, text_size, viewport_pixels

    x0, y0, x1, y1 = viewport_pixels(plotter.renderer, plotter.window_size)
    text, px = fit_text(text, px, (x1 - x0) * (1 - 2 * min(xy[0], 1 - xy[0])) - 2)
    add_text(plotter.renderer, text, px, TEXT, xy, display=False, justify="right" if right else "left")
    w, h = text_size(text, px)
    left = x0 + xy[0] * (x1 - x0) - (w if right else 0)
    top = y0 + (1 - xy[1]) * (y1 - y0)
    return (left - 2, top - 2, left + w + 2, top + h + 2)


def build_scene(panels: Sequence[Panel], *, size: tuple[int, int] = (1600, 900), view: str = "front",
                title: str = "", off_screen: bool = True, labels: bool = True,
                caption: str | None = None, columns: int | None = None) -> Scene:
    """Panels in a grid of ``columns`` (default: one row), cameras linked, in a pyvista
    plotter; the key-point labels are placed (``scene.placements``), nothing is rendered yet.

    ``title`` goes over the first viewport; ``caption`` (a contact-sheet label drawn by
    VTK when OpenImageIO has no font) over it.
    """
    from usdsmile.preview import annotate

    pv = _pyvista()

    if view not in VIEWS:
        raise ValueError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")
    width, height = (int(v) for v in size)
    cols = int(columns or len(panels))
    rows = -(-len(panels) // cols)
    plotter = pv.Plotter(off_screen=off_screen, shape=(rows, cols), window_size=(width, height),
                         border=False)
    font = max(7, min(18, (height // rows) // 32, (width // cols) // 26))
    position, focal, _ = camera_position(view, np.zeros(3), 1.0)
    towards = np.asarray(position) - np.asarray(focal)
    title = "\n".join(t for t in (caption, title) if t)
    boxes = []
    for i, panel in enumerate(panels):
        plotter.subplot(i // cols, i % cols)
        plotter.set_background(BACKGROUND)
        boxes.append(_draw_panel(plotter, panel, font, title if i == 0 else ""))
    if len(panels) > 1:
        plotter.link_views()
    for renderer in plotter.renderers:  # overlays follow their viewport's (now shared) camera
        for overlay in getattr(renderer, "_usdsmile_overlays", ()):
            overlay.SetActiveCamera(renderer.GetActiveCamera())
    plotter.subplot(0, 0)
    allpts = np.vstack([p.points for p in panels])
    aspect = (width / cols) / (height / rows)
    labelled = labels and any(p.labelled and p.keypoints for p in panels)
    plotter.camera_position = fit_camera(allpts, view, aspect, VIEW_ANGLE, LABEL_FILL if labelled else FILL)
    plotter.camera.view_angle = VIEW_ANGLE
    plotter.renderer.reset_camera_clipping_range()
    built = Scene(plotter, list(panels), (width, height))
    if labelled:
        for i, (panel, box) in enumerate(zip(panels, boxes)):
            names = annotate.visible_labels(panel, towards, view) if panel.labelled else []
            if names:
                built.labellers[i] = annotate.ViewportLabels(plotter.renderers[i], panel, max(7, font - 2),
                                                             names, [box], (width, height))
        relabel(built)
    return built


def relabel(scene: Scene) -> None:
    """Place every viewport's labels again for the camera as it is now."""
    for i, labeller in scene.labellers.items():
        scene.placements[i] = labeller.update(MARKER_RADIUS, AXIS_LENGTH)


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
        relabel(scene)
        scene.plotter.render()


def show(scene: Scene) -> None:
    """Open the interactive window (needs a display); the labels follow the camera."""
    if scene.labellers:
        scene.plotter.camera.AddObserver("ModifiedEvent", lambda *_: relabel(scene))
    scene.plotter.show()
