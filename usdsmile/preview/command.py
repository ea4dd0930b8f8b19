"""The ``usdsmile inspect`` command as a function: :func:`inspect` loads faces, chooses the
smiles, builds the panels and writes images, frames or contact sheets (or shows them).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

from usdsmile.core.progress import bar
from usdsmile.preview.drawing import build_scene, screenshot, show, turntable
from usdsmile.preview.extras import require_inspect
from usdsmile.preview.scene import (
    VIEWS,
    Face,
    Panel,
    load_face,
    mesh_panel,
    motion_panel,
    neutral_panel,
    smile_title,
    smiling_panel,
)

#: documented bounds on what one inspect may draw (docs/inspect.md): an 8192x8192 RGBA
#: image is 256 MiB in VTK and as much again in OpenImageIO
MAX_SIDE = 8192
MAX_TURNTABLE = 3600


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
        from usdsmile.core.errors import UsageError

        raise UsageError(f"bad frame pattern {out!r}: use one %04d", file=out) from None


def _choose(face: Face, smile: str | None, warnings: list[str]) -> list[str]:
    """The smile sets to draw (an empty list: the neutral face only)."""
    from usdsmile.core import catalogue
    from usdsmile.core.errors import AssetError, SmileNameError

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
    from usdsmile.core import catalogue
    from usdsmile.core.errors import AssetError, SmileNameError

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


def _panels(face: Face, name: str | None, other: Face | None, pose: bool) -> tuple[list[Panel], str, int]:
    """The viewports, the title and the number of columns for one picture: neutral |
    smiling | motion, one row per face (two with ``other``, on one ES colour scale)."""
    if face.rig is None:
        return [mesh_panel(face)], face.name, 1
    if name is None:
        return [neutral_panel(face)], f"{face.name}\nno smile sets", 1
    if other is None:
        return ([neutral_panel(face), smiling_panel(face, name, pose=pose), motion_panel(face, name)],
                smile_title(face, name), 3)
    rows = [(f, motion_panel(f, name, normalise=True)) for f in (face, other)]
    top = max(m.clim[1] for _, m in rows)
    panels = []
    for f, motion in rows:
        motion.clim = (top / 100, top)
        panels += [neutral_panel(f, caption=f"{f.name}: neutral"),
                   smiling_panel(f, name, pose=pose, normalise=True,
                                 caption=f"{f.name}: smiling ({f.smiles[name].mode} mode)"), motion]
    title = smile_title(face, name, sep="\n").split("\n", 1)[1] + f"\n{face.name} vs {other.name}"
    return panels, title, 3


def inspect(face_path: str | os.PathLike, *, smile: str | None = None, out: str | os.PathLike | None = None,
            size: tuple[int, int] = (1600, 900), view: str = "front",
            compare: str | os.PathLike | None = None, pose: bool = True, labels: bool = True,
            turntable_frames: int = 0, interactive: bool | None = None, rig: str | None = None,
            compare_rig: str | None = None) -> InspectResult:
    """``usdsmile inspect``: draw FACE (and OTHER) and write ``out`` or open a window.

    ``rig`` and ``compare_rig`` name the SmileRig to draw in stages that have several.

    ``interactive=None`` means: a window if there is a display and no ``out``. Errors
    in the arguments (image type, unwritable output, no display) are raised before
    anything is read or rendered.
    """
    import time

    from usdsmile.core.errors import AssetError, UsageError
    from usdsmile.preview import contact

    started = time.perf_counter()
    width, height = (int(v) for v in size)
    if not (16 <= width <= MAX_SIDE and 16 <= height <= MAX_SIDE):
        raise UsageError(f"--size {width}x{height}: each side must be 16..{MAX_SIDE} pixels")
    if view not in VIEWS:
        raise UsageError(f"--view must be one of {', '.join(VIEWS)}, got {view!r}")
    if compare_rig is not None and compare is None:
        raise UsageError("--compare-rig names the rig of --compare OTHER: give --compare")
    if interactive is None:
        interactive = out is None and has_display()
    if interactive and (turntable_frames or smile == "all"):
        raise UsageError("--turntable and --smile all make image files: give -o OUT.png")
    if not interactive and out is None:
        raise UsageError("no display: give -o OUT.png (or .jpg, .exr)")
    if turntable_frames < 0:
        raise UsageError(f"--turntable needs a positive number of frames, got {turntable_frames}")
    if turntable_frames > MAX_TURNTABLE:
        raise UsageError(f"--turntable {turntable_frames}: at most {MAX_TURNTABLE} frames (one per 0.1 degree)")
    require_inspect()  # before check_output, which asks OpenImageIO about the image type
    targets = frame_paths(out, turntable_frames) if out is not None and turntable_frames else (
        [Path(out)] if out is not None else [])
    for target in targets:
        contact.check_output(target)

    if not interactive and (problem := offscreen_gl_problem()):
        from usdsmile.core.errors import OutputError

        raise OutputError(problem)
    result = InspectResult(interactive=interactive)
    face = load_face(face_path, rig_path=rig)
    other = load_face(compare, rig_path=compare_rig, flag="--compare-rig") if compare is not None else None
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
        with bar(len(names), "contact sheet") as shown:
            for name in names:
                panels, title, columns = _panels(face, name, other, pose)
                label = title.replace("\n", ": ", 1).replace("\n", ", ")
                scene = build_scene(panels, size=(tw, th), view=view, labels=labels,
                                    title="" if sheet_labels else title, caption=None, columns=columns)
                try:
                    tiles.append((screenshot(scene), label))
                finally:
                    scene.close()
                shown.advance()
        what = f"{face.name} vs {other.name}" if other is not None else face.name
        image = contact.sheet(tiles, (width, height), labels=sheet_labels,
                              header=f"{what}: {len(tiles)} smile sets, {view} view")
        result.written.append(str(contact.write_image(out, image, description=what)))
        result.seconds = time.perf_counter() - started
        return result

    panels, title, columns = _panels(face, names[0], other, pose)
    scene = build_scene(panels, size=(width, height), view=view, title=title, labels=labels,
                        off_screen=not interactive, columns=columns)
    try:
        if interactive:
            show(scene)
        elif turntable_frames:
            with bar(turntable_frames, "turntable") as shown:
                for target, image in zip(targets, turntable(scene, turntable_frames)):
                    result.written.append(str(contact.write_image(target, image, description=title)))
                    shown.advance()
        else:
            result.written.append(str(contact.write_image(out, screenshot(scene),
                                                          description=title.replace("\n", ": "))))
    finally:
        scene.close()
    result.seconds = time.perf_counter() - started
    return result
