"""``usdsmile author FACE --mesh PATH (--keypoints FILE | --profile NAME | --auto) [-o OUT]``."""

from __future__ import annotations


def register(sub, help_text: str) -> None:
    p = sub.add_parser("author", help=help_text, description=help_text + ". Key points are "
                       "vertex indices or mesh-local positions (snapped to the surface and bound "
                       "barycentrically), or found on the mesh itself with --auto; the face frame "
                       "is fitted from them. Without -o the asset is edited in place, atomically; "
                       "with -o a new layer sublayers it.",
                       epilog="--auto registers a canonical face template onto any face mesh (any "
                       "topology, up axis, unit, placement; open or closed eyes and mouth) and "
                       "refuses, writing nothing, when the mesh is not one face or the fit is poor. "
                       "See docs/author.md.")
    p.add_argument("face", help="the face asset (.usd, .usda, .usdc)")
    p.add_argument("--mesh", required=True, help="prim path of the face Mesh")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--keypoints", metavar="FILE", help="key-point file (.json or .csv)")
    src.add_argument("--profile", choices=["mediapipe468"], help="built-in binding of a known topology")
    src.add_argument("--auto", action="store_true",
                     help="find the key points on the mesh (no texture, any topology)")
    p.add_argument("--review", metavar="OUT.png",
                   help="with --auto: draw the placed key points (inspect's front view) for a human to confirm")
    p.add_argument("--rig", metavar="PATH", help="prim path of the SmileRig (default: beside the mesh)")
    p.add_argument("--eyes", metavar="LEFT,RIGHT", help="bind the pupils LH, RH to these Xformable eye prims "
                   "(the subject's left first); the gaze turns them about their origins")
    p.add_argument("--attach", metavar="PATH=MODE", action="append", default=[],
                   help="attach mesh PATH as surface, eye, rigid, jaw or static, overriding the proposal "
                        "(repeatable); the other meshes of the asset are proposed by name and geometry")
    p.add_argument("--no-attach", action="store_true", help="attach no other mesh")
    p.add_argument("--guides", action="store_true", help="add guide-purpose preview prims under the rig (key "
                   "points, face frame) so a viewport shows it with guides on; kept and refreshed by later authoring")
    p.add_argument("-o", "--output", metavar="OUT", help="write a new layer that sublayers FACE")
    p.add_argument("--dry-run", action="store_true", help="print what would change, write nothing")
    p.add_argument("--json", action="store_true", help="print the summary as JSON (with --auto: per-point confidence)")
    p.set_defaults(func=run)


def run(args) -> int:
    from pxr import Sdf

    from usdsmile import author
    from usdsmile.core import keypoints_io
    from usdsmile.core.errors import UsageError
    from usdsmile.mesh.shapes import face_size
    from usdsmile.usd import parts, rigwrite, usdio
    from usdsmile.usd.edit import editing

    from . import report

    for flag, value in (("--mesh", args.mesh), ("--rig", args.rig)):
        if value is not None and not (Sdf.Path.IsValidPathString(value) and Sdf.Path(value).IsAbsoluteRootOrPrimPath()
                                      and value != "/"):
            raise UsageError(f"{flag} {value!r} is not an absolute prim path (e.g. /Head/Face)")
    if args.review and not args.auto:
        raise UsageError("--review draws the key points --auto found: give --auto")
    if args.review and args.dry_run:
        raise UsageError("--review draws the written rig: leave out --dry-run (use -o OUT to keep the asset as it is)")
    if args.review:
        from usdsmile.preview.contact import check_output

        check_output(args.review)
    if args.auto:
        from usdsmile import autoauthor

        table = autoauthor.table()
    else:
        table = (author.topology_profile(args.profile) if args.profile
                 else keypoints_io.read(args.keypoints, allow_custom=True))
    overrides, eyes = parts.parse_attach(args.attach), parts.parse_eyes(args.eyes)
    if args.no_attach and overrides:
        raise UsageError("--no-attach and --attach contradict each other")
    auto = None
    with editing(args.face, args.output, dry_run=args.dry_run) as edit:
        stage = edit.stage
        mesh = usdio.read_mesh(stage, args.mesh)
        rig_path = args.rig or author.default_rig_path(stage, args.mesh)
        author.check_rig_path(stage, rig_path, args.mesh, file=str(args.face))
        old = {}
        existing = stage.GetPrimAtPath(rig_path)
        if usdio.is_rig(existing):
            old = dict(usdio.read_rig(stage, rig_path, editable=True).smiles)
        bound = None
        if args.auto:
            bound, result, seconds = autoauthor.find(stage, mesh, file=str(args.face))
            auto = autoauthor.summary(result, seconds)
        rig = author.build_rig(mesh, table, binding_profile=args.profile or "", smiles=old, bound=bound,
                               file=str(args.face))
        if eyes:  # the pupils' place needs the face frame: fit it, then bind them and fit again
            was = {l: rig.keypoints[l].neutral @ rig.frame[:3, :3] + rig.frame[3, :3] for l in ("LH", "RH")}
            pupils = parts.eye_pupils(stage, args.mesh, eyes, rig.frame, table, file=str(args.face), fallback=was)
            rig = author.build_rig(mesh, table, binding_profile=args.profile or "", smiles=old, eyes=pupils, bound=bound,
                                   file=str(args.face))
        rig = rig.with_(path=rig_path, file=str(args.face))
        proposals = [] if args.no_attach else parts.propose(stage, rig, overrides, face_size=face_size(rig))
        from usdsmile.usd import guides

        had_guides = guides.present(stage, rig_path)
        if existing:
            stage.RemovePrim(rig_path)  # the old spec on the edit target; sets were refitted
        rigwrite.define_rig(stage, rig, rig_path)
        parts.write(stage, rig, rig_path, proposals)
        if args.guides or had_guides:  # the key points moved: guides follow them
            guides.write(stage, rig)
    bound_count = sum(1 for k in rig.keypoints.values() if k.binding.on_mesh)
    summary = {
        "asset": str(args.face), "written": None if args.dry_run else str(edit.target),
        "rig": rig_path, "mesh": args.mesh, "keypoints": len(rig.keypoints), "bound": bound_count,
        "unbound": [l for l, k in rig.keypoints.items() if not k.binding.on_mesh and k.binding.kind != "eye"],
        "on_eye_prims": [l for l, k in rig.keypoints.items() if k.binding.kind == "eye"],
        "origin": [float(x) for x in rig.frame[3, :3]], "smile_sets_refitted": sorted(old),
        "attachments": [{"mesh": a.mesh, "mode": a.mode, "key_point": a.key_point, "why": why}
                        for a, why in proposals],
    }
    if auto is not None:
        summary["auto"] = auto
    if args.review:
        from usdsmile.preview.command import inspect

        shot = inspect(edit.target, out=args.review, interactive=False, size=(1200, 900))
        summary["review"] = shot.written[0] if shot.written else None
    low = sorted(l for l, p in (auto or {}).get("points", {}).items() if p["confidence"] < 0.5)
    report(args, edit, summary,
           f"{edit.target}: rig {rig_path} on {args.mesh}, {len(rig.keypoints)} key points "
           f"({bound_count} bound, unbound: {', '.join(summary['unbound']) or 'none'}"
           + (f", on eye prims: {', '.join(summary['on_eye_prims'])}" if summary["on_eye_prims"] else "") + ")"
           + (f", refitted sets: {', '.join(sorted(old))}" if old else "")
           + (f", found automatically in {auto['seconds']:.1f} s"
              + (f" (low confidence: {', '.join(low)})" if low else "") if auto else "")
           + (f", review {summary['review']}" if args.review else "")
           + "".join(f"\n  attached {a.mesh}: {a.mode}{' (' + a.key_point + ')' if a.key_point else ''} -- {why}"
                     for a, why in proposals))
    return 0
