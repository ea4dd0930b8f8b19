"""``usdsmile upgrade FACE [-o OUT] [--dry-run] [--json]``."""

from __future__ import annotations


DESCRIPTION = (
    "Each rig, its key points and its smile sets move to the current version of their schema family "
    "(SmileRig_1, SmileKeyPoint_1, SmileSetAPI_1); nothing else changes, and nothing is written unless the "
    "upgraded asset reads the same numbers as before. Without -o the asset is edited in place, atomically; "
    "with -o a new layer sublayers it."
)
EPILOG = ("An asset already current is left untouched (exit 0). A schema version newer than this usdsmile is "
          "refused (exit 1). See docs/schema-versions.md.")


def register(sub, help_text: str) -> None:
    from . import add_dry_run_flag, add_json_flag

    p = sub.add_parser("upgrade", help=help_text, description=f"{help_text}. {DESCRIPTION}", epilog=EPILOG)
    p.add_argument("face", help="the face asset (.usd, .usda, .usdc)")
    p.add_argument("-o", "--output", metavar="OUT", help="write a new layer that sublayers FACE")
    add_dry_run_flag(p)
    add_json_flag(p, "upgrade")
    p.set_defaults(func=run)


def run(args) -> int:
    from usdsmile.upgrade import upgrade

    from . import print_json, report

    result = upgrade(args.face, args.output, dry_run=args.dry_run)
    summary = result.summary()
    if not result.changes:
        if args.json:
            print_json("upgrade", summary)
        else:
            print(f"{args.face}: already current ({', '.join(summary['current'].values())}); nothing written")
        return 0
    report(args, result.edit.diff() if args.dry_run else [], summary, f"{result.target}: " + "; ".join(result.changes))
    return 0
