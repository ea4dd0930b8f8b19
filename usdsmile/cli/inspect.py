"""``usdsmile inspect FACE [--smile TYPE|all] [-o OUT] [--size WxH] [--view V] [--compare OTHER]``.

Nothing heavy at module level: ``usdsmile inspect --help`` answers without VTK;
the drawing is :func:`usdsmile.preview.command.inspect`.
"""

from __future__ import annotations

import argparse
import sys

from usdsmile.core.errors import UsageError

VIEWS = ("front", "side", "three-quarter")  # = usdsmile.preview.scene.VIEWS (not imported: keep --help light)


def parse_size(text: str) -> tuple[int, int]:
    """``"1600x900"`` -> (1600, 900)."""
    import re

    m = re.fullmatch(r"\s*(\d{1,6})\s*[xX]\s*(\d{1,6})\s*", text, flags=re.ASCII)
    if not m:
        raise argparse.ArgumentTypeError(f"size must be WIDTHxHEIGHT, e.g. 1600x900, got {text!r}")
    w, h = int(m.group(1)), int(m.group(2))
    return w, h  # the range (16..8192 a side) is checked by usdsmile.preview.command.inspect


def register(sub, help_text: str) -> None:
    from . import add_json_flag, add_rig_flag

    p = sub.add_parser(
        "inspect", help=help_text,
        description=help_text + ". Left: the neutral face with its key points, O and the face-frame "
        "axes; right: the smiling face coloured by vertex displacement, with displacement arrows. "
        "Every face is drawn in its own face frame, in eye separations (ES). With -o (or with no "
        "display) the render is off-screen; with a display and no -o a window opens.",
        epilog="Without a SmileRig the mesh alone is drawn (a warning, exit 0). Exit codes: 0 ok; "
        "1 bad asset, unknown smile set, unwritable output; 2 usage (bad flag, unknown image type, "
        "no display and no -o). See docs/inspect.md.")
    p.add_argument("face", help="the face asset (.usd/.usda/.usdc/.usdz)")
    p.add_argument("--smile", metavar="TYPE|all",
                   help="the smile set to draw (any spelling or adjective), or 'all' for a contact "
                   "sheet (default: the asset's first set)")
    p.add_argument("-o", "--output", metavar="OUT", help="write an image: .png, .jpg or .exr (linear float)")
    p.add_argument("--size", type=parse_size, default=(1600, 900), metavar="WxH",
                   help="image (or contact sheet) size in pixels (default 1600x900)")
    p.add_argument("--view", choices=VIEWS, default="front", help="camera (default front: down -Z of the face frame)")
    p.add_argument("--library", action="store_true", help="draw the smile library's sets of the types --smile "
                   "names (all: the 32) on FACE, instead of FACE's own (docs/library.md)")
    p.add_argument("--compare", metavar="OTHER",
                   help="draw the same smile on OTHER beside FACE (colours in ES, comparable)")
    p.add_argument("--no-pose", dest="pose", action="store_false",
                   help="draw the smiling face without the set's head rotation")
    p.add_argument("--no-labels", dest="labels", action="store_false", help="key-point markers without labels")
    p.add_argument("--turntable", type=int, default=0, metavar="N",
                   help="write N frames orbiting the face: OUT.0001.png ... (or a %%04d in OUT)")
    p.add_argument("--html", metavar="OUT.html", help="write one self-contained web page instead: the face "
                   "in three.js, a slider per smile, key points, the baked clip (docs/export.md)")
    add_rig_flag(p)
    add_rig_flag(p, "--compare-rig", "OTHER's")
    add_json_flag(p, "inspect", "what was drawn and written (instead of the file names)")
    p.set_defaults(func=run)


def run(args) -> int:
    import contextlib

    if args.html and _picture_flags(args):
        raise UsageError(f"--html writes a page and takes no picture flags: {', '.join(_picture_flags(args))} "
                         "(drop them, or draw a picture without --html)")
    if args.library:  # the library's sets on FACE, in a temporary layer over it
        from usdsmile.library.use import library_layer

        face = library_layer(args.face, args.smile, args.rig)
    else:
        face = contextlib.nullcontext(args.face)
    with face as face_path:
        if args.html:
            return _html(args, face_path)
        from usdsmile.preview.command import inspect

        result = inspect(face_path, smile=args.smile, out=args.output, size=args.size, view=args.view,
                         compare=args.compare, pose=args.pose, labels=args.labels,
                         turntable_frames=args.turntable, rig=args.rig, compare_rig=args.compare_rig)
    for warning in result.warnings:
        print(f"usdsmile inspect: warning: {warning}", file=sys.stderr)
    if args.json:
        from . import print_json

        print_json("inspect", {"asset": str(args.face), "compare": args.compare, "written": result.written,
                               "smiles": result.smiles, "warnings": result.warnings,
                               "interactive": result.interactive, "seconds": round(result.seconds, 3)})
        return 0
    for path in result.written:
        print(path)
    return 0


def _picture_flags(args) -> list[str]:
    """The picture-only flags given with --html (the page has its own view, labels and poses)."""
    given = {"-o": args.output, "--compare": args.compare, "--compare-rig": args.compare_rig,
             "--turntable": args.turntable, "--view": args.view != "front", "--no-pose": not args.pose,
             "--no-labels": not args.labels}
    return [flag for flag, value in given.items() if value]


def _html(args, face_path) -> int:
    from usdsmile.export import write_html

    result = write_html(face_path, args.html, smile=args.smile, rig=args.rig)
    if args.json:
        from . import print_json

        print_json("inspect", {"asset": str(args.face), "written": [result.written], "smiles": result.smiles,
                               "html": result.to_json()})
        return 0
    print(result.written)
    return 0
