"""Images out of renders, with OpenImageIO: contact sheets, labels, PNG/JPEG/EXR files.

OpenImageIO is imported inside the functions only (other commands never load it).

* Tiling: :func:`sheet` pastes tiles into a canvas (``ImageBufAlgo.paste``) in a
  grid chosen by :func:`grid`, each with a label band above it.
* Labels: ``ImageBufAlgo.render_text`` with a font the OpenImageIO wheel ships
  (DroidSans, see :func:`font`). Without a usable font, :func:`font` returns None
  and the caller draws the labels with VTK's text into each tile instead.
* Writing: :func:`write_image`, atomically (:mod:`usdsmile.core.atomic`). PNG and JPEG
  get the 8-bit sRGB-encoded render as is. EXR keeps linear float values: the
  8-bit values are decoded with the sRGB transfer function (IEC 61966-2-1, the
  piecewise curve: ``c/12.92`` below 0.04045, ``((c+0.055)/1.055)**2.4`` above)
  into 32-bit float linear Rec.709, tagged ``oiio:ColorSpace = lin_rec709_scene``.
"""

from __future__ import annotations

import math
import os
from functools import lru_cache
from pathlib import Path
from typing import Sequence

import numpy as np

from usdsmile.core.errors import OutputError, UsageError

#: Output suffix -> OpenImageIO format name.
FORMATS = {".png": "png", ".jpg": "jpeg", ".jpeg": "jpeg", ".exr": "openexr"}
PREFERRED_FONTS = ("DroidSans", "DroidSans-Bold", "DejaVuSans", "LiberationSans-Regular", "FreeSans")
BACKGROUND = (0.10, 0.10, 0.12)
LABEL = (0.95, 0.95, 0.95)


def check_output(path: str | os.PathLike) -> Path:
    """The output path, or :class:`UsageError` (unknown suffix) / :class:`OutputError` (unwritable)."""
    from usdsmile.core.atomic import check_writable

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise UsageError(f"unknown image type {suffix or '(no suffix)'!r}: give .png, .jpg or .exr",
                         file=str(path))
    return check_writable(path, what="image")


def srgb_to_linear(values) -> np.ndarray:
    """sRGB-encoded values in 0..1 -> linear (the IEC 61966-2-1 decoding), float32."""
    c = np.asarray(values, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4).astype(np.float32)


def as_rgb8(image) -> np.ndarray:
    """(h, w, 3|4) uint8 -> contiguous (h, w, 3) uint8, or ValueError naming the shape."""
    arr = np.asarray(image)
    if arr.ndim != 3 or arr.shape[2] not in (3, 4) or arr.dtype != np.uint8:
        raise ValueError(f"image must be (h, w, 3) uint8, got {arr.shape} {arr.dtype}")
    return np.ascontiguousarray(arr[:, :, :3])


def image_buf(image):
    """An OpenImageIO ImageBuf of a (h, w, 3) uint8 or float array."""
    import OpenImageIO as oiio

    arr = np.ascontiguousarray(image)
    h, w, c = arr.shape
    fmt = "uint8" if arr.dtype == np.uint8 else "float"
    buf = oiio.ImageBuf(oiio.ImageSpec(w, h, c, fmt))
    buf.set_pixels(oiio.ROI(0, w, 0, h, 0, 1, 0, c), arr)
    return buf


def pixels(buf) -> np.ndarray:
    """ImageBuf -> (h, w, c) uint8 array."""
    import OpenImageIO as oiio

    return np.asarray(buf.get_pixels(oiio.UINT8))


@lru_cache(maxsize=1)
def font() -> str | None:
    """A font ``render_text`` can draw with (one the wheel ships if any), or None."""
    import OpenImageIO as oiio

    listed = [f for f in (oiio.get_string_attribute("font_list") or "").split(";") if f]
    for name in [f for f in PREFERRED_FONTS if f in listed] + listed + [""]:
        probe = oiio.ImageBuf(oiio.ImageSpec(64, 24, 3, "float"))
        if oiio.ImageBufAlgo.render_text(probe, 2, 18, "Ag", 16, name, (1, 1, 1)):
            if np.asarray(probe.get_pixels()).max() > 0:
                return name or "(default)"
        oiio.geterror()  # clear
    return None


def render_label(buf, x: int, y: int, text: str, size: int, *, colour=LABEL) -> bool:
    """Draw ``text`` with its baseline at (x, y); False (nothing drawn) if there is no font."""
    import OpenImageIO as oiio

    name = font()
    if name is None:
        return False
    ok = oiio.ImageBufAlgo.render_text(buf, int(x), int(y), text, int(size),
                                       "" if name == "(default)" else name, tuple(colour))
    if not ok:
        oiio.geterror()
    return bool(ok)


def fit_label(text: str, size: int, width: int, smallest: int = 8) -> tuple[str, int]:
    """(text, size) that ``render_text`` draws at most ``width`` pixels wide: the size
    shrunk down to ``smallest``, then the text cut short with "..." (never clipped)."""
    import OpenImageIO as oiio

    name = font()
    face = "" if name in (None, "(default)") else name

    def wide(t: str, s: int) -> int:
        roi = oiio.ImageBufAlgo.text_size(t, s, face)
        return roi.width if roi.defined else 0

    for s in range(int(size), smallest - 1, -1):
        if wide(text, s) <= width:
            return text, s
    while len(text) > 1 and wide(text + "...", smallest) > width:
        text = text[:-1]
    return text.rstrip(" ,:") + "...", smallest


def grid(n: int, size: tuple[int, int], *, header: int = 0, band: int = 0,
         aspect: float = 16 / 9) -> tuple[int, int, int, int]:
    """(columns, rows, tile width, tile height) for ``n`` tiles in a ``size`` sheet,
    each under a ``band``-high label, the sheet under a ``header``: the largest tiles
    of shape ``aspect`` that fit."""
    if n < 1:
        raise ValueError(f"a contact sheet needs at least one tile, got {n}")
    width, height = size
    best = None
    for cols in range(1, n + 1):
        rows = math.ceil(n / cols)
        tw, th = width // cols, (height - header) // rows - band
        scale = min(tw / aspect, th)
        if th > 0 and (best is None or scale > best[0]):
            best = (scale, cols, rows, tw, th)
    if best is None:
        raise UsageError(f"--size {width}x{height} is too small for {n} tiles")
    return best[1:]


def sheet(tiles: Sequence[tuple[np.ndarray, str]], size: tuple[int, int], *, header: str = "",
          labels: bool = True) -> np.ndarray:
    """Tile ``(image, label)`` pairs (images (th, tw, 3) uint8, all one size) into a
    (height, width, 3) uint8 sheet with a label band over each tile.

    ``labels=False``: no bands (the tiles already carry their label)."""
    import OpenImageIO as oiio

    width, height = (int(v) for v in size)
    text = max(10, min(28, height // 36))
    band = int(text * 1.6) if labels else 0
    head = int(text * 1.9) if header and labels else 0
    cols, rows, tw, th = grid(len(tiles), (width, height), header=head, band=band)
    canvas = oiio.ImageBuf(oiio.ImageSpec(width, height, 3, "uint8"))
    oiio.ImageBufAlgo.fill(canvas, BACKGROUND)
    if head:
        render_label(canvas, text // 2, int(text * 1.35), *fit_label(header, int(text * 1.15), width - text))
    for i, (image, label) in enumerate(tiles):
        img = as_rgb8(image)
        if img.shape[:2] != (th, tw):
            raise ValueError(f"tile {i} must be ({th}, {tw}, 3), got {img.shape}")
        x, y = (i % cols) * tw, head + (i // cols) * (th + band)
        if band:
            render_label(canvas, x + text // 2, y + int(text * 1.2), *fit_label(label, text, tw - text))
        if not oiio.ImageBufAlgo.paste(canvas, x, y + band, 0, 0, image_buf(img)):
            raise RuntimeError(f"OpenImageIO could not paste tile {i}: {oiio.geterror()}")
    return pixels(canvas)


def tile_size(n: int, size: tuple[int, int], *, header: bool = True) -> tuple[int, int]:
    """The (width, height) each of ``n`` tiles is rendered at for :func:`sheet` of ``size``."""
    height = int(size[1])
    text = max(10, min(28, height // 36))
    labelled = font() is not None
    band = int(text * 1.6) if labelled else 0
    head = int(text * 1.9) if header and labelled else 0
    _, _, tw, th = grid(n, size, header=head, band=band)
    return tw, th


def write_image(path: str | os.PathLike, image, *, description: str = "") -> Path:
    """Write a (h, w, 3) uint8 render to PNG, JPEG or EXR (linear float), atomically."""
    import OpenImageIO as oiio

    from usdsmile.core.atomic import write_with

    path = check_output(path)
    fmt = FORMATS[path.suffix.lower()]
    rgb = as_rgb8(image)
    if fmt == "openexr":
        buf = image_buf(srgb_to_linear(rgb / 255.0))
        buf.specmod().attribute("oiio:ColorSpace", "lin_rec709_scene")
        buf.specmod().attribute("compression", "zip")
    else:
        buf = image_buf(rgb)
        buf.specmod().attribute("oiio:ColorSpace", "srgb_rec709_scene")
        if fmt == "jpeg":
            buf.specmod().attribute("Compression", "jpeg:92")
    if description:
        buf.specmod().attribute("ImageDescription", description)
    buf.specmod().attribute("Software", "usdsmile inspect")

    def _write(tmp: Path) -> None:
        if not buf.write(os.fspath(tmp), fileformat=fmt):
            raise OutputError(f"OpenImageIO could not write the image: {buf.geterror() or oiio.geterror()}",
                              file=str(path))

    return write_with(path, _write)


def read_image(path: str | os.PathLike) -> np.ndarray:
    """(h, w, c) float32 pixels of an image file (values as stored: EXR linear, PNG 0..1)."""
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(os.fspath(path))
    if buf.has_error:
        raise OutputError(f"cannot read the image: {buf.geterror()}", file=str(path))
    return np.asarray(buf.get_pixels(oiio.FLOAT))
