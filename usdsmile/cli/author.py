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
    p.add_argument("--eyes", metavar="LEFT,RIGHT", help="bind the pupils LH, RH to these Xformable eye prims "
                   "(the subject's left first); the gaze turns them about their origins")
    p.add_argument("--attach", metavar="PATH=MODE", action="append", default=[],
                   help="attach mesh PATH as surface, eye, rigid, jaw or static, overriding the proposal "
                        "(repeatable); the other meshes of the asset are proposed by name and geometry")
    p.add_argument("--no-attach", action="store_true", help="attach no other mesh")
    p.add_argument("-o", "--output", metavar="OUT", help="write a new layer that sublayers FACE")
    p.add_argument("--dry-run", action="store_true", help="print what would change, write nothing")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from usdsmile import author
    from usdsmile.core import keypoints_io
    from usdsmile.mesh.shapes import face_size
    from usdsmile.usd import parts, usdio
    from usdsmile.usd.edit import editing

    from . import report

    table = (author.topology_profile(args.profile) if args.profile
             else keypoints_io.read(args.keypoints, allow_custom=True))
    overrides, eyes = parts.parse_attach(args.attach), parts.parse_eyes(args.eyes)
    if args.no_attach and overrides:
        from usdsmile.core.errors import UsageError

        raise UsageError("--no-attach and --attach contradict each other")
    with editing(args.face, args.output, dry_run=args.dry_run) as edit:
        stage = edit.stage
        mesh = usdio.read_mesh(stage, args.mesh)
        rig_path = args.rig or author.default_rig_path(stage, args.mesh)
        old = {}
        existing = stage.GetPrimAtPath(rig_path)
        if existing and existing.GetTypeName() == usdio.RIG_TYPE:
            old = dict(usdio.read_rig(stage, rig_path).smiles)
        rig = author.build_rig(mesh, table, topology=args.profile or "", smiles=old, file=str(args.face))
        if eyes:  # the pupils' place needs the face frame: fit it, then bind them and fit again
            was = {l: rig.keypoints[l].neutral @ rig.frame[:3, :3] + rig.frame[3, :3] for l in ("LH", "RH")}
            pupils = parts.eye_pupils(stage, args.mesh, eyes, rig.frame, table, file=str(args.face), fallback=was)
            rig = author.build_rig(mesh, table, topology=args.profile or "", smiles=old, eyes=pupils,
                                      file=str(args.face))
        rig = rig.with_(path=rig_path, file=str(args.face))
        proposals = [] if args.no_attach else parts.propose(stage, rig, overrides, face_size=face_size(rig))
        if existing:
            stage.RemovePrim(rig_path)  # the old spec on the edit target; sets were refitted
        usdio.define_rig(stage, rig, rig_path)
        parts.write(stage, rig, rig_path, proposals)
    bound = sum(1 for k in rig.keypoints.values() if k.binding.on_mesh)
    summary = {
        "asset": str(args.face), "written": None if args.dry_run else str(edit.target),
        "rig": rig_path, "mesh": args.mesh, "keypoints": len(rig.keypoints), "bound": bound,
        "unbound": [l for l, k in rig.keypoints.items() if not k.binding.on_mesh and k.binding.kind != "eye"],
        "on_eye_prims": [l for l, k in rig.keypoints.items() if k.binding.kind == "eye"],
        "origin": [float(x) for x in rig.frame[3, :3]], "smile_sets_refitted": sorted(old),
        "attachments": [{"mesh": a.mesh, "mode": a.mode, "key_point": a.key_point, "why": why}
                        for a, why in proposals],
    }
    report(args, edit, summary,
           f"{edit.target}: rig {rig_path} on {args.mesh}, {len(rig.keypoints)} key points "
           f"({bound} bound, unbound: {', '.join(summary['unbound']) or 'none'}"
           + (f", on eye prims: {', '.join(summary['on_eye_prims'])}" if summary["on_eye_prims"] else "") + ")"
           + (f", refitted sets: {', '.join(sorted(old))}" if old else "")
           + "".join(f"\n  attached {a.mesh}: {a.mode}{' (' + a.key_point + ')' if a.key_point else ''} -- {why}"
                     for a, why in proposals))
    return 0
