"""Key-point labels in 2-D: VTK's side of :mod:`usdsmile.preview.labels`.

After the camera is set, :func:`project` maps drawing-space points to image pixels with
the renderer's own camera matrix; :func:`label_viewport` measures every label with
VTK's text renderer (the FreeType sizes the picture is drawn with), asks
:func:`usdsmile.preview.labels.place_with_fonts` for boxes clear of the face's outline,
the frame's axes, the title and each other, and draws each label as a 2-D text actor on
a dark box with a leader line to its marker. :func:`relabel` re-places them after the
camera moved (turntable frames, an interactive window). Each viewport's placements are
kept on the scene (``scene.placements``) for tests and callers.
"""

from __future__ import annotations

import numpy as np

from usdsmile.core.model import ORIGIN
from usdsmile.preview import labels as placer

LABEL_TEXT = (0.97, 0.97, 0.97)
LABEL_BOX = (0.06, 0.06, 0.08)
LABEL_BOX_OPACITY = 0.78
LEADER = (0.95, 0.55, 0.95)  # a light magenta: seen on the pale skin and on the dark background
LABEL_DEPTH = 0.25  # in ES behind O, seen from the camera: the far side of the head keeps no labels
GAP = 3  # pixels between two label boxes


def viewport_pixels(renderer, size) -> tuple[float, float, float, float]:
    """(x0, y0, x1, y1) of a renderer's viewport in image pixels (y down)."""
    w, h = size
    vx0, vy0, vx1, vy1 = renderer.GetViewport()
    return (vx0 * w, (1 - vy1) * h, vx1 * w, (1 - vy0) * h)


def project(renderer, size, points) -> np.ndarray:
    """(n, 3) drawing-space points -> (n, 3) image pixels (x right, y down, as
    ``keypoint_pixels``) and depth (NDC z), with the renderer's camera."""
    x0, y0, x1, y1 = viewport_pixels(renderer, size)
    vw, vh = x1 - x0, y1 - y0
    m = renderer.GetActiveCamera().GetCompositeProjectionTransformMatrix(vw / vh, -1, 1)
    mat = np.array([[m.GetElement(i, j) for j in range(4)] for i in range(4)])
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    h = np.hstack([pts, np.ones((len(pts), 1))]) @ mat.T
    ndc = h[:, :3] / h[:, 3:4]
    xd = x0 + (ndc[:, 0] + 1) / 2 * vw
    yd = (size[1] - y1) + (ndc[:, 1] + 1) / 2 * vh  # display y (up)
    return np.column_stack([xd, size[1] - 1 - yd, ndc[:, 2]])


def _measure(texts, font: int, pad: int) -> np.ndarray:
    import vtkmodules.vtkRenderingFreeType  # noqa: F401  (the FreeType text renderer)
    from vtkmodules.vtkRenderingCore import vtkTextProperty, vtkTextRenderer

    prop = vtkTextProperty()
    prop.SetFontSize(font)
    renderer = vtkTextRenderer.GetInstance()
    out = []
    for text in texts:
        box = [0, 0, 0, 0]
        renderer.GetBoundingBox(prop, text, box, 72)
        out.append((box[1] - box[0] + 1 + 2 * pad, box[3] - box[2] + 1 + 2 * pad))
    return np.array(out, dtype=np.float64).reshape(-1, 2)


def add_text(renderer, text: str, font: int, colour, xy, *, display: bool = True,
             justify: str = "left"):
    """A 2-D text actor, its top at ``xy`` (display pixels, or normalised viewport
    coordinates with ``display=False``), ``justify`` left, centred or right."""
    from vtkmodules.vtkRenderingCore import vtkTextActor

    actor = vtkTextActor()
    actor.SetInput(text)
    coord = actor.GetPositionCoordinate()
    coord.SetCoordinateSystemToDisplay() if display else coord.SetCoordinateSystemToNormalizedViewport()
    actor.SetPosition(*xy)
    prop = actor.GetTextProperty()
    prop.SetFontSize(font)
    prop.SetColor(*colour)
    prop.SetVerticalJustificationToTop()
    {"left": prop.SetJustificationToLeft, "centred": prop.SetJustificationToCentered,
     "right": prop.SetJustificationToRight}[justify]()
    renderer.AddViewProp(actor)
    return actor


def text_size(text: str, font: int) -> tuple[int, int]:
    """(width, height) in pixels of ``text`` at ``font`` in VTK's default font."""
    w, h = _measure([text], font, 0)[0]
    return int(w), int(h)


def _wrap(text: str, size: int, width: float, split) -> list[str]:
    lines = []
    for line in text.split("\n"):
        current = ""
        for word in split(line):
            trial = f"{current} {word}" if current else word
            if current and text_size(trial, size)[0] > width:
                lines.append(current)
                current = word
            else:
                current = trial
        lines.append(current)
    return lines


def fit_text(text: str, font: int, width: float, smallest: int = 7) -> tuple[str, int]:
    """``text`` wrapped at ", " and " (" (then shrunk, then wrapped at every space) until
    every line is at most ``width`` pixels wide: (text, font)."""
    phrases = lambda l: l.replace(", ", ",\0").replace(" (", "\0(").split("\0")  # noqa: E731
    for split, sizes in ((phrases, range(font, smallest - 1, -1)), (str.split, [smallest])):
        for size in sizes:
            lines = _wrap(text, size, width, split)
            if all(text_size(l, size)[0] <= width for l in lines):
                return "\n".join(lines), size
    return "\n".join(lines), smallest


def visible_labels(panel, towards_camera, view: str = "front") -> list[str]:
    """The labels drawn: every key point of a front or three-quarter view; in a side view
    those not more than LABEL_DEPTH behind O as seen from the camera (the far side of
    the head hides the others)."""
    if view != "side":
        return list(panel.keypoints)
    origin = np.asarray(panel.keypoints.get(ORIGIN, np.zeros(3)))
    return [l for l, p in panel.keypoints.items()
            if (np.asarray(p) - origin) @ towards_camera > -LABEL_DEPTH]


class ViewportLabels:
    """The label actors of one viewport; :meth:`update` re-places them."""

    def __init__(self, renderer, panel, font: int, names: list[str], obstacles, size):
        from vtkmodules.vtkCommonCore import vtkPoints
        from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
        from vtkmodules.vtkRenderingCore import (vtkActor2D, vtkCoordinate, vtkPolyDataMapper2D,
                                                 vtkTextActor)

        self.renderer, self.panel, self.font, self.names = renderer, panel, font, names
        self.obstacles, self.size = list(obstacles), size
        self.placements: list[placer.Placement] = []
        self.used_font = font
        self.polys = {}
        for kind, colour, opacity, width in (("leaders", LEADER, 1.0, 1.5), ("boxes", LABEL_BOX,
                                                                            LABEL_BOX_OPACITY, 1)):
            data = vtkPolyData()
            data.SetPoints(vtkPoints())
            data.SetLines(vtkCellArray()) if kind == "leaders" else data.SetPolys(vtkCellArray())
            coord = vtkCoordinate()
            coord.SetCoordinateSystemToDisplay()
            mapper = vtkPolyDataMapper2D()
            mapper.SetInputData(data)
            mapper.SetTransformCoordinate(coord)
            actor = vtkActor2D()
            actor.SetMapper(mapper)
            actor.GetProperty().SetColor(*colour)
            actor.GetProperty().SetOpacity(opacity)
            actor.GetProperty().SetLineWidth(width)
            renderer.AddViewProp(actor)
            self.polys[kind] = data
        self.texts = []
        for name in names:
            actor = vtkTextActor()
            actor.SetInput(name)
            prop = actor.GetTextProperty()
            prop.SetColor(*(LABEL_TEXT if name != ORIGIN else (1.0, 0.9, 0.3)))
            prop.SetJustificationToCentered()
            prop.SetVerticalJustificationToCentered()
            actor.GetPositionCoordinate().SetCoordinateSystemToDisplay()
            renderer.AddViewProp(actor)
            self.texts.append(actor)

    def update(self, marker_radius: float, axes_length: float) -> list[placer.Placement]:
        panel, size = self.panel, self.size
        region = viewport_pixels(self.renderer, size)
        region = (region[0] + 2, region[1] + 2, region[2] - 2, region[3] - 2)
        anchors = project(self.renderer, size, [panel.keypoints[n] for n in self.names])[:, :2]
        outline = project(self.renderer, size, panel.points)[:, :2]
        # the frame's axes from O, and how big a marker looks, in pixels
        walls = []
        origin = np.asarray(panel.keypoints.get(ORIGIN, np.zeros(3)))
        o = project(self.renderer, size, origin[None])[0, :2]
        ends = project(self.renderer, size, origin + axes_length * np.asarray(panel.axes))[:, :2] \
            if panel.axes is not None else np.zeros((0, 2))
        for e in ends:
            d = e - o
            n = np.array([-d[1], d[0]]) / (np.linalg.norm(d) or 1.0) * 3
            walls += [[o + n, e + n], [o - n, e - n], [o, e]]
        r = project(self.renderer, size, [origin, origin + [marker_radius, 0, 0], origin + [0, marker_radius, 0]])
        px = max(3.0, float(np.max(np.linalg.norm(r[1:, :2] - r[0, :2], axis=1))) + 1.5)
        fonts = list(range(self.font, max(6, self.font // 2) - 1, -1))
        pad = max(2, self.font // 6)
        self.used_font, self.placements = placer.place_with_fonts(
            self.names, anchors, lambda f: _measure(self.names, f, pad), fonts, region,
            outline=placer.Silhouette(outline, region, triangles=panel.triangles), obstacles=self.obstacles,
            segments=np.array(walls).reshape(-1, 2, 2),
            gap=GAP, marker=px)
        self._draw()
        return self.placements

    def _draw(self) -> None:
        from vtkmodules.vtkCommonCore import vtkPoints
        from vtkmodules.vtkCommonDataModel import vtkCellArray

        h = self.size[1]
        flip = lambda x, y: (x, h - 1 - y, 0.0)  # noqa: E731  (image pixels -> display)
        pts, lines = vtkPoints(), vtkCellArray()
        bpts, quads = vtkPoints(), vtkCellArray()
        for i, (p, actor) in enumerate(zip(self.placements, self.texts)):
            (ax, ay), (bx, by) = p.leader
            pts.InsertNextPoint(*flip(ax, ay))
            pts.InsertNextPoint(*flip(bx, by))
            lines.InsertNextCell(2, (2 * i, 2 * i + 1))
            x0, y0, x1, y1 = p.box
            for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1)):
                bpts.InsertNextPoint(*flip(x, y))
            quads.InsertNextCell(4, tuple(range(4 * i, 4 * i + 4)))
            actor.GetTextProperty().SetFontSize(self.used_font)
            actor.SetPosition(*flip((x0 + x1) / 2, (y0 + y1) / 2)[:2])
        self.polys["leaders"].SetPoints(pts)
        self.polys["leaders"].SetLines(lines)
        self.polys["boxes"].SetPoints(bpts)
        self.polys["boxes"].SetPolys(quads)
        for data in self.polys.values():
            data.Modified()
