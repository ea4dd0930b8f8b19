"""``usdsmile solve FACE --smile TYPE --vocabulary arkit [-o OUT] [--fps N] [--symmetry S] [--sparsity L]
[--rig PATH] [--dry-run] [--json]``."""

from __future__ import annotations


def register(sub, help_text: str) -> None:
    from usdsmile.core import shapefit

    from . import add_dry_run_flag, add_json_flag, add_rig_flag

    p = sub.add_parser("solve", help=help_text, description=help_text + ". Writes OUT.json (the weights "
                       "and the fit), OUT.usda (a layer over FACE with a SkelAnimation of the weights) and "
                       "OUT.csv (a Live Link Face take); OUT defaults to FACE's stem + .TYPE.arkit beside it. "
                       "See docs/arkit.md.")
    p.add_argument("face", help="a rigged face whose mesh has ARKit-named UsdSkel blend shapes")
    p.add_argument("--smile", required=True, help="a smile set on FACE's rig (any spelling of its type)")
    p.add_argument("--vocabulary", default="arkit", choices=["arkit"], help="the shapes to solve for (arkit)")
    p.add_argument("-o", "--output", metavar="OUT", help="stem of OUT.json, OUT.usda and OUT.csv")
    p.add_argument("--fps", type=float, default=60.0, help="frame rate of the CSV's timecode (default 60)")
    p.add_argument("--symmetry", type=float, default=shapefit.SYMMETRY, metavar="S",
                   help=f"weight of the left/right symmetry term (default {shapefit.SYMMETRY:g}; 0: none)")
    p.add_argument("--sparsity", type=float, default=shapefit.SPARSITY, metavar="L",
                   help=f"weight of the L1 sparsity term (default {shapefit.SPARSITY:g}; 0: none)")
    add_rig_flag(p)
    add_dry_run_flag(p, "the USD layer it would write")
    add_json_flag(p, "solve", "the weights and the fit")
    p.set_defaults(func=run)


def run(args) -> int:
    from usdsmile.solve import solve

    from . import json_or_diff

    sol = solve(args.face, args.smile, vocabulary=args.vocabulary, out=args.output, rig=args.rig, fps=args.fps,
                symmetry=args.symmetry, sparsity=args.sparsity, dry_run=args.dry_run)
    if json_or_diff(args, sol.to_json(), sol.diff):
        return 0
    fit = sol.to_json()["fit"]
    used = sorted(((w, c) for c, w in sol.channels.items() if w > 0.005), reverse=True)
    print(f"{'would write' if args.dry_run else 'wrote'} {', '.join(sol.outputs)}: {sol.smile} on {sol.rig} as "
          f"{len(used)} ARKit channels, key points within {100 * fit['max']:.2f} % of |LF-RF| "
          f"(rms {100 * fit['rms']:.2f} %)")
    if used:
        print("  " + ", ".join(f"{c}={w:.3f}" for w, c in used))
    return 0
