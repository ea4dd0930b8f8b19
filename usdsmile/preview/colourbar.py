"""The motion panel's colour bar, drawn as 2-D actors so every part of it stays inside its
viewport: a strip of the log-scale lookup table, ticks at decades (and the maximum), the
unit under it. :func:`ticks` is pure; :func:`add_colour_bar` draws (VTK)."""

from __future__ import annotations

import math

import numpy as np


def ticks(lo: float, hi: float) -> list[tuple[float, float]]:
    """(value, position 0..1 along a log bar from ``lo`` to ``hi``): the decades inside and
    both ends (an end dropped when a decade sits within 12 % of it)."""
    if not (0 < lo < hi):
        return [(hi, 1.0)]
    span = math.log10(hi / lo)
    pos = lambda v: math.log10(v / lo) / span  # noqa: E731
    decades = [10.0 ** k for k in range(math.ceil(math.log10(lo) - 1e-9), math.floor(math.log10(hi) + 1e-9) + 1)]
    out = [(v, pos(v)) for v in decades]
    for end in (lo, hi):
        if all(abs(pos(end) - p) > 0.12 for _, p in out):
            out.append((end, pos(end)))
    return sorted(out, key=lambda t: t[1])


def label(value: float) -> str:
    return f"{value:.2g}"


def add_colour_bar(renderer, lut, lo: float, hi: float, title: str, font: int, window_size, colour) -> tuple:
    """Draw the bar at the bottom of ``renderer``'s viewport, its labels in ``colour``;
    its (x0, y0, x1, y1) image box."""
    from vtkmodules.vtkCommonCore import vtkPoints, vtkUnsignedCharArray
    from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
    from vtkmodules.vtkRenderingCore import vtkActor2D, vtkCoordinate, vtkPolyDataMapper2D

    from usdsmile.preview.annotate import add_text, text_size, viewport_pixels

    x0, y0, x1, y1 = viewport_pixels(renderer, window_size)
    height = window_size[1]
    left, right = x0 + 0.1 * (x1 - x0), x0 + 0.9 * (x1 - x0)
    _, th = text_size("0.1", font)
    bottom = y1 - 4  # image y (down): tick labels, then the bar, then the title above it
    bar_lo, bar_hi = bottom - th - 4, bottom - th - 4 - max(6, font)
    steps = 64
    pts, quads, colours = vtkPoints(), vtkCellArray(), vtkUnsignedCharArray()
    colours.SetNumberOfComponents(3)
    for i in range(steps):
        xa, xb = left + (right - left) * i / steps, left + (right - left) * (i + 1) / steps
        for x, y in ((xa, bar_lo), (xb, bar_lo), (xb, bar_hi), (xa, bar_hi)):
            pts.InsertNextPoint(x, height - 1 - y, 0.0)
        quads.InsertNextCell(4, tuple(range(4 * i, 4 * i + 4)))
        rgb = [0.0, 0.0, 0.0]
        lut.GetColor(lo * (hi / lo) ** ((i + 0.5) / steps), rgb)
        colours.InsertNextTuple3(*(int(round(255 * c)) for c in rgb))
    data = vtkPolyData()
    data.SetPoints(pts)
    data.SetPolys(quads)
    data.GetCellData().SetScalars(colours)
    coord = vtkCoordinate()
    coord.SetCoordinateSystemToDisplay()
    mapper = vtkPolyDataMapper2D()
    mapper.SetInputData(data)
    mapper.SetTransformCoordinate(coord)
    mapper.SetColorModeToDirectScalars()
    mapper.SetScalarModeToUseCellData()
    bar = vtkActor2D()
    bar.SetMapper(mapper)
    renderer.AddViewProp(bar)

    def text(s, x, y_top):
        add_text(renderer, s, font, colour, (x, height - 1 - y_top), justify="centred")

    for value, at in ticks(lo, hi):
        s = label(value)
        w = text_size(s, font)[0]
        x = min(max(left + at * (right - left), x0 + 2 + w / 2), x1 - 2 - w / 2)
        text(s, x, bar_lo + 2)
    tw = text_size(title, font)[0]
    text(title, min(max((left + right) / 2, x0 + 2 + tw / 2), x1 - 2 - tw / 2), bar_hi - th - 4)
    return (x0 + 2, bar_hi - th - 6, x1 - 2, bottom)


def ramp(stops, colours, n: int = 256) -> np.ndarray:
    """(n, 3) colours interpolated between ``colours`` at ``stops`` (0..1)."""
    t = np.linspace(0.0, 1.0, n)
    return np.stack([np.interp(t, stops, [c[k] for c in colours]) for k in range(3)], axis=1)
