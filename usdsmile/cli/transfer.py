"""``usdsmile transfer SRC DST --smile TYPE|all [--src-rig PATH] [--dst-rig PATH] [--mode] [-o OUT]
[--dry-run] [--json]``."""

from __future__ import annotations


def register(sub, help_text: str) -> None:
    p = sub.add_parser("transfer", help=help_text, description=help_text + ". DST's root layer is "
                       "edited in place atomically (temporary file, then rename); with -o a new layer "
                       "that sublayers DST is written and DST is untouched.")
    p.add_argument("src", help="the face asset that has the smile")
    p.add_argument("dst", help="the face asset to put it on")
    p.add_argument("--smile", required=True, help="smile type (any spelling or adjective), or 'all'")
    p.add_argument("--mode", choices=["fapu", "paper"], help="re-express the set in this mode (default: as SRC)")
    p.add_argument("--src-rig", metavar="PATH", help="SRC's SmileRig, in a stage with several (a shot): the "
                   "rig or the character's root prim")
    p.add_argument("--dst-rig", metavar="PATH", help="DST's SmileRig, likewise; with both, SRC and DST may be "
                   "one stage (one character's smile onto another)")
    p.add_argument("-o", "--output", metavar="OUT", help="write a new layer that sublayers DST")
    p.add_argument("--dry-run", action="store_true", help="print what would change, write nothing")
    p.add_argument("--common", action="store_true",
                   help="if the key-point profiles differ, transfer the key points both have")
    p.add_argument("--no-mesh", dest="mesh", action="store_false",
                   help="key points only: no BlendShape of DST's mesh")
    p.add_argument("--compact", action="store_true",
                   help="in place: rewrite DST whole instead of saving incrementally (a .usdc saved "
                        "incrementally keeps the replaced arrays of earlier edits)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON (format usdsmile.transfer)")
    p.set_defaults(func=run)


def run(args) -> int:
    from usdsmile.transfer import transfer

    result = transfer(args.src, args.dst, args.smile, mode=args.mode, out=args.output,
                      dry_run=args.dry_run, common=args.common, mesh=args.mesh, compact=args.compact,
                      src_rig=args.src_rig, dst_rig=args.dst_rig)
    if args.json:
        from . import print_json

        print_json("transfer", result.to_json())
        return 0
    if args.dry_run:
        print("\n".join(result.diff))
    verb = "would write" if args.dry_run else "wrote"
    for s in result.sets:
        moving = result.shapes.get(s.name)
        shape = f", mesh shape {moving} moving points" if moving is not None else ""
        if result.attached.get(s.name):
            shape += f", shapes on {len(result.attached[s.name])} attached meshes"
        print(f"{verb} {args.output or args.dst}: smile {s.name} from {args.src}:{result.source_rig} onto "
              f"{result.target_rig} ({s.mode}, "
              f"{len(s.labels)} key points{shape})")
    return 0
