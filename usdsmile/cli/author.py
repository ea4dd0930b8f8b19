"""``usdsmile author FACE --mesh PATH (--keypoints FILE | --profile NAME) [-o OUT]``."""

from __future__ import annotations


def register(sub, help_text: str) -> None:
    p = sub.add_parser("author", help=help_text, description=help_text + ". Key points are "
                       "vertex indices or mesh-local positions (snapped to the surface and bound "
                       "barycentrically); the face frame is fitted from them. Without -o the asset "
                       "is edited in place, atomically; with -o a new layer sublayers it.")
    p.add_argument("face", help="the face asset (.usd, .usda, .usdc)")
    p.add_argument("--mesh", required=True, help="prim path of the face Mesh")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--keypoints", metavar="FILE", help="key-point file (.json or .csv)")
    src.add_argument("--profile", choices=["mediapipe468"], help="built-in binding of a known topology")
    p.add_argument("--rig", metavar="PATH", help="prim path of the SmileRig (default: beside the mesh)")
    p.add_argument("-o", "--output", metavar="OUT", help="write a new layer that sublayers FACE")
    p.add_argument("--dry-run", action="store_true", help="print what would change, write nothing")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from usdsmile import author
    from usdsmile.core import keypoints_io
    from usdsmile.usd import usdio
    from usdsmile.usd.edit import editing

    from . import report

    table = (author.topology_profile(args.profile) if args.profile
             else keypoints_io.read(args.keypoints, allow_custom=True))
    with editing(args.face, args.output, dry_run=args.dry_run) as edit:
        stage = edit.stage
        mesh = usdio.read_mesh(stage, args.mesh)
        rig_path = args.rig or author.default_rig_path(stage, args.mesh)
        old = {}
        existing = stage.GetPrimAtPath(rig_path)
        if existing and existing.GetTypeName() == usdio.RIG_TYPE:
            old = dict(usdio.read_rig(stage, rig_path).smiles)
        rig = author.build_rig(mesh, table, topology=args.profile or "", smiles=old, file=str(args.face))
        if existing:
            stage.RemovePrim(rig_path)  # the old spec on the edit target; sets were refitted
        usdio.define_rig(stage, rig, rig_path)
    bound = sum(1 for k in rig.keypoints.values() if k.binding.on_mesh)
    summary = {
        "asset": str(args.face), "written": None if args.dry_run else str(edit.target),
        "rig": rig_path, "mesh": args.mesh, "keypoints": len(rig.keypoints), "bound": bound,
        "unbound": [l for l, k in rig.keypoints.items() if not k.binding.on_mesh],
        "origin": [float(x) for x in rig.frame[3, :3]], "smile_sets_refitted": sorted(old),
    }
    report(args, edit, summary,
           f"{edit.target}: rig {rig_path} on {args.mesh}, {len(rig.keypoints)} key points "
           f"({bound} bound, unbound: {', '.join(summary['unbound']) or 'none'})"
           + (f", refitted sets: {', '.join(sorted(old))}" if old else ""))
    return 0
