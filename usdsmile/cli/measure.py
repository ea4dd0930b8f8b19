"""``usdsmile measure NEUTRAL [SMILING] --smile TYPE --into FACE``."""

from __future__ import annotations


def _angles(text: str):
    parts = [p for p in text.replace(" ", "").split(",") if p]
    if len(parts) != 3:
        raise ValueError("give three angles RX,RY,RZ")
    return [float(p) for p in parts]


def register(sub, help_text: str) -> None:
    p = sub.add_parser("measure", help=help_text, description=help_text + ". A pose is a rigged "
                       "asset or a key-point file in face-frame coordinates; a Table 4 style CSV "
                       "(label,X0,Y0,Z0,X1,Y1,Z1 with a Rotate row) holds both poses.")
    p.add_argument("neutral", help="neutral pose: rigged asset or key-point file")
    p.add_argument("smiling", nargs="?", help="smiling pose (omit when NEUTRAL holds both)")
    p.add_argument("--smile", required=True, help="smile type (any spelling or adjective)")
    p.add_argument("--custom", action="store_true", help="the smile is a studio type not in the catalogue")
    p.add_argument("--mode", choices=["fapu", "paper"], default="fapu", help="parameter mode (default fapu)")
    p.add_argument("--into", required=True, metavar="FACE", help="rigged asset to store the set on")
    p.add_argument("-o", "--output", metavar="OUT", help="write a new layer that sublayers FACE")
    p.add_argument("--rotation", type=_angles, metavar="RX,RY,RZ", help="head rotation in degrees")
    p.add_argument("--rotation-order", choices=["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
    p.add_argument("--posed", action="store_true", help="the smiling pose still has the head rotation")
    p.add_argument("--strict-paper", action="store_true",
                   help="paper mode: fail on near-zero neutral coordinates instead of the recorded fallback")
    p.add_argument("--notes", default="", help="provenance notes")
    p.add_argument("--dry-run", action="store_true", help="print what would change, write nothing")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from usdsmile.core import catalogue
    from usdsmile.core.errors import UsageError
    from usdsmile.measure import fit_to, load_poses, measure_set
    from usdsmile.usd import rigwrite, usdio
    from usdsmile.usd.edit import editing

    from . import report

    if args.custom:
        from pxr import Sdf

        if not Sdf.Path.IsValidIdentifier(args.smile):
            raise UsageError(f"custom smile name {args.smile!r} must be an identifier (letters, digits, _)")
        name = args.smile
    else:
        name = catalogue.resolve(args.smile)
    neutral, smiling = load_poses(args.neutral, args.smiling)
    smile = measure_set(name, neutral, smiling, mode=args.mode, rotation=args.rotation,
                        rotation_order=args.rotation_order, posed=args.posed,
                        strict_paper=args.strict_paper, notes=args.notes)
    with editing(args.into, args.output, dry_run=args.dry_run,
                 inputs=(args.neutral, args.smiling)) as edit:
        rig = usdio.read_rig(edit.stage, editable=True)
        stored = fit_to(rig, smile, neutral)
        rigwrite.write_smile_set(edit.stage.GetPrimAtPath(rig.path), stored)
    summary = {"asset": str(args.into), "written": None if args.dry_run else str(edit.target),
               "rig": rig.path, "smile": name, "mode": stored.mode, "keypoints": len(stored.labels),
               "rotation": [float(x) for x in stored.rotation],
               "paper_fallbacks": list(stored.paper_fallbacks), "source": stored.provenance.source}
    fb = f", paper fallbacks {' '.join(stored.paper_fallbacks)}" if stored.paper_fallbacks else ""
    report(args, edit, summary,
           f"{edit.target}: smile set {name} ({stored.mode}, {len(stored.labels)} key points, "
           f"rotation {tuple(round(float(x), 3) for x in stored.rotation)}{fb}) on {rig.path}")
    return 0
