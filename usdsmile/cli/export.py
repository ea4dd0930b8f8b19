"""``usdsmile export FACE -o OUT.glb [--smile TYPE|all|SEQUENCE] [--bake A:B] [--fps N] [--rig PATH]
[--validate] [--json]``: the face's rig as glTF 2.0 morph targets (docs/export.md)."""

from __future__ import annotations


def register(sub, help_text: str) -> None:
    from . import add_json_flag, add_rig_flag

    p = sub.add_parser("export", help=help_text, description=help_text + ": every mesh of the rig in metres "
                       "and +Y up, one morph target per smile, the key points as nodes, the head rotation "
                       "as node animations and, with --bake, the bake's clip. FACE is only read. "
                       "See docs/export.md.")
    p.add_argument("face", help="the face asset (with a SmileRig)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.glb", help="the glTF binary to write")
    p.add_argument("--smile", metavar="TYPE|all", help="the smile set (any spelling), all of them (default), "
                   "or a bake sequence TYPE:A-B,... for --bake")
    p.add_argument("--bake", metavar="A:B", help="add the baked clip over frames A:B (inclusive), timed as "
                   "usdsmile bake times it")
    p.add_argument("--fps", type=float, default=24.0, help="frames per second of the clip (default 24)")
    p.add_argument("--validate", action="store_true", help="run the Khronos glTF validator (npm "
                   "gltf-validator, vendored in web/) on the output; errors fail the command")
    add_rig_flag(p)
    add_json_flag(p, "export")
    p.set_defaults(func=run)


def run(args) -> int:
    from usdsmile.export import export

    result = export(args.face, args.output, smile=args.smile, bake=args.bake, fps=args.fps, rig=args.rig)
    body = result.to_json()
    if args.validate:
        from usdsmile.export import validator

        body["validator"] = validator.check(result.written)
    if args.json:
        from . import print_json

        print_json("export", body)
        return 0
    targets = sum(len(m["targets"]) for m in result.meshes.values())
    print(f"wrote {result.written}: {len(result.meshes)} meshes, {targets} morph targets "
          f"({', '.join(result.smiles) or 'no smiles'}), animations {', '.join(result.animations) or 'none'}, "
          f"{result.bytes:,} bytes")
    if args.validate:
        v = body["validator"]
        print(f"  gltf-validator {v['version']}: {v['errors']} errors, {v['warnings']} warnings, "
              f"{v['infos']} infos")
    return 0
