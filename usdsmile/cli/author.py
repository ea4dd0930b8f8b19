"""``usdsmile author FACE --mesh PATH (--keypoints FILE | --profile NAME | --auto) [-o OUT]``."""

from __future__ import annotations


def register(sub, help_text: str) -> None:
    from . import add_dry_run_flag, add_json_flag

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
    add_dry_run_flag(p)
    add_json_flag(p, "author", "the summary (with --auto: per-point confidence)")
    p.set_defaults(func=run)


def run(args) -> int:
    from usdsmile.author import author

    from . import report

    r = author(args.face, args.mesh, keypoints=args.keypoints, profile=args.profile, auto=args.auto,
               rig=args.rig, eyes=args.eyes, attach=args.attach, no_attach=args.no_attach,
               out=args.output, dry_run=args.dry_run, review=args.review, guides=args.guides)
    auto = r.auto or {}
    low = sorted(l for l, p in auto.get("points", {}).items() if p["confidence"] < 0.5)
    report(args, r.diff, r.to_json(),
           f"{r.target}: rig {r.rig_path} on {r.mesh}, {len(r.rig.keypoints)} key points "
           f"({r.bound} bound, unbound: {', '.join(r.unbound) or 'none'}"
           + (f", on eye prims: {', '.join(r.on_eye_prims)}" if r.on_eye_prims else "") + ")"
           + (f", refitted sets: {', '.join(r.refitted)}" if r.refitted else "")
           + (f", found automatically in {auto['seconds']:.1f} s"
              + (f" (low confidence: {', '.join(low)})" if low else "") if r.auto else "")
           + (f", review {r.review}" if args.review else "")
           + "".join(f"\n  attached {a.mesh}: {a.mode}{' (' + a.key_point + ')' if a.key_point else ''} -- {why}"
                     for a, why in r.attachments))
    return 0
