"""``usdsmile transfer [SRC] DST --smile TYPE|all [--library] [--src-rig PATH] [--dst-rig PATH] [--mode M] [-o OUT] [--json]``."""

from __future__ import annotations


def register(sub, help_text: str) -> None:
    from . import add_dry_run_flag, add_json_flag, add_rig_flag

    p = sub.add_parser("transfer", help=help_text, description=help_text + ". DST's root layer is "
                       "edited in place atomically (temporary file, then rename); with -o a new layer "
                       "that sublayers DST is written and DST is untouched.")
    p.add_argument("src", nargs="?", metavar="SRC", help="the face asset that has the smile (omitted, or with "
                   "--library: the smile library)")
    p.add_argument("dst", nargs="?", metavar="DST", help="the face asset to put it on")
    p.add_argument("--library", action="store_true", help="take the smile from the smile library (the 32 "
                   "types measured on the ICT face from their FACS recipes; docs/library.md): give DST only")
    p.add_argument("--smile", required=True, help="smile type (any spelling or adjective), or 'all'")
    p.add_argument("--mode", choices=["fapu", "paper"], help="re-express the set in this mode (default: as SRC)")
    add_rig_flag(p, "--src-rig", "SRC's")
    add_rig_flag(p, "--dst-rig", "DST's", "; with both flags SRC and DST may be one stage (a character's smile "
                 "onto another)")
    p.add_argument("-o", "--output", metavar="OUT", help="write a new layer that sublayers DST")
    add_dry_run_flag(p)
    p.add_argument("--common", action="store_true",
                   help="if the key-point profiles differ, transfer the key points both have")
    p.add_argument("--no-mesh", dest="mesh", action="store_false",
                   help="key points only: no BlendShape of DST's mesh")
    p.add_argument("--compact", action="store_true",
                   help="in place: rewrite DST whole instead of saving incrementally (a .usdc saved "
                        "incrementally keeps the replaced arrays of earlier edits)")
    add_json_flag(p, "transfer")
    p.set_defaults(func=run)


def run(args) -> int:
    from usdsmile.core.errors import UsageError
    from usdsmile.transfer import transfer

    if args.src is None:
        raise UsageError("give SRC DST, or DST with --library")
    if args.dst is None:  # SRC omitted: the library
        args.src, args.dst, args.library = None, args.src, True
    elif args.library:
        raise UsageError("--library takes the smile from the library: give DST only, not SRC")
    result = transfer(args.src, args.dst, args.smile, mode=args.mode, out=args.output,
                      dry_run=args.dry_run, common=args.common, mesh=args.mesh, compact=args.compact,
                      src_rig=args.src_rig, dst_rig=args.dst_rig, library=args.library)
    from . import json_or_diff

    if json_or_diff(args, result.to_json(), result.diff):
        return 0
    verb = "would write" if args.dry_run else "wrote"
    origin = result.source if args.library else f"{args.src}:{result.source_rig}"
    for s in result.sets:
        moving = result.shapes.get(s.name)
        shape = f", mesh shape {moving} moving points" if moving is not None else ""
        if result.attached.get(s.name):
            shape += f", shapes on {len(result.attached[s.name])} attached meshes"
        print(f"{verb} {result.written or args.output or args.dst}: smile {s.name} from {origin} onto "
              f"{result.target_rig} ({s.mode}, "
              f"{len(s.labels)} key points{shape})")
    return 0
