"""Drawing panels with pyvista (imported inside the functions only): :func:`build_scene`
puts panels side by side in an off-screen (or interactive) plotter, :func:`screenshot`
reads the pixels back, :func:`keypoint_pixels` says where the camera put each marker.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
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
CMAP = "viridis"  # no magenta in it

MARKER_RADIUS = 0.045  # in ES
AXIS_LENGTH = 0.6  # in ES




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


LABEL_DEPTH = 0.25  # in ES behind O, seen from the camera: no label further back


def _draw_panel(plotter, panel: Panel, font: int, show_labels: bool, title: str = "",
                towards_camera: np.ndarray = np.array([0.0, 0.0, 1.0])) -> None:
    pv = _pyvista()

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
    for points, triangles, (colour, opacity) in panel.parts:  # the rig's attached meshes
        plotter.add_mesh(pv.PolyData(np.asarray(points, dtype=np.float64), _faces(triangles)),
                         color=colour, opacity=opacity, smooth_shading=True)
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
    pv = _pyvista()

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
