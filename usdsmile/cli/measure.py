"""``usdsmile measure NEUTRAL [SMILING] --smile TYPE --into FACE``."""

from __future__ import annotations


def _angles(text: str):
    parts = [p for p in text.replace(" ", "").split(",") if p]
    if len(parts) != 3:
        raise ValueError("give three angles RX,RY,RZ")
    return [float(p) for p in parts]


def register(sub, help_text: str) -> None:
    from . import add_dry_run_flag, add_json_flag, add_rig_flag

    p = sub.add_parser("measure", help=help_text, description=help_text + ". A pose is a rigged "
                       "asset or a key-point file in face-frame coordinates; a Table 4 style CSV "
                       "(label,X0,Y0,Z0,X1,Y1,Z1 with a Rotate row) holds both poses.")
    p.add_argument("neutral", help="neutral pose: rigged asset or key-point file")
    p.add_argument("smiling", nargs="?", help="smiling pose (omit when NEUTRAL holds both)")
    p.add_argument("--smile", required=True, help="smile type (any spelling or adjective)")
    p.add_argument("--from-blendshapes", metavar="NAME=W,...", dest="blendshapes",
                   help="the smiling pose is NEUTRAL posed with its own UsdSkel blend shapes at these weights "
                   "(ARKit names in any spelling: mouthSmile_L, mouthSmileLeft; weights in [0, 1]); see docs/arkit.md")
    p.add_argument("--custom", action="store_true", help="the smile is a studio type not in the catalogue")
    p.add_argument("--mode", choices=["fapu", "paper"], default="fapu", help="parameter mode (default fapu)")
    p.add_argument("--into", required=True, metavar="FACE", help="rigged asset to store the set on")
    add_rig_flag(p, whose="FACE's (--into)")
    add_rig_flag(p, "--pose-rig", "the rigged NEUTRAL and SMILING assets'")
    p.add_argument("-o", "--output", metavar="OUT", help="write a new layer that sublayers FACE")
    p.add_argument("--rotation", type=_angles, metavar="RX,RY,RZ", help="head rotation in degrees")
    p.add_argument("--rotation-order", choices=["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"])
    p.add_argument("--posed", action="store_true", help="the smiling pose still has the head rotation")
    p.add_argument("--strict-paper", action="store_true",
                   help="paper mode: fail on near-zero neutral coordinates instead of the recorded fallback")
    p.add_argument("--notes", default="", help="provenance notes")
    add_dry_run_flag(p)
    add_json_flag(p, "measure")
    p.set_defaults(func=run)


def run(args) -> int:
    from usdsmile.measure import measure

    from . import report

    r = measure(args.neutral, args.smiling, args.smile, args.into, custom=args.custom, mode=args.mode,
                rotation=args.rotation, rotation_order=args.rotation_order, posed=args.posed,
                strict_paper=args.strict_paper, notes=args.notes, out=args.output, dry_run=args.dry_run,
                rig=args.rig, pose_rig=args.pose_rig, blendshapes=args.blendshapes)
    s = r.smile
    fb = f", paper fallbacks {' '.join(s.paper_fallbacks)}" if s.paper_fallbacks else ""
    report(args, r.diff, r.to_json(),
           f"{r.target}: smile set {s.name} ({s.mode}, {len(s.labels)} key points, "
           f"rotation {tuple(round(float(x), 3) for x in s.rotation)}{fb}) on {r.rig}")
    return 0
