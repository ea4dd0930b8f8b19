"""``usdsmile schema-path [--schema-only] [--json]``: what to put on PXR_PLUGINPATH_NAME."""

from __future__ import annotations


def register(sub, help_text: str) -> None:
    from . import add_json_flag

    p = sub.add_parser("schema-path", help=help_text, description=help_text + ". Prints the schema "
                       "folder and the validators folder as one path list, so that DCCs (Maya, Houdini, "
                       "usdview, usdchecker) know the usdSmile types and its UsdValidation validators "
                       "without importing usdsmile.")
    p.add_argument("--schema-only", action="store_true",
                   help="print the schema folder alone (no validators)")
    add_json_flag(p, "schema-path", "the folders")
    p.set_defaults(func=run)


def run(args) -> int:
    import os

    from usdsmile.usd.plugin import schema_path

    folders = [schema_path()]
    if not args.schema_only:
        folders.append(schema_path() / "validators")
    if args.json:
        from . import print_json

        print_json("schema-path", {"path": os.pathsep.join(map(os.fspath, folders)),
                                   "folders": [os.fspath(f) for f in folders]})
        return 0
    print(os.pathsep.join(map(os.fspath, folders)))
    return 0
