"""``usdsmile schema-path``: the folder to put on PXR_PLUGINPATH_NAME."""

from __future__ import annotations


def register(sub, help_text: str) -> None:
    from . import add_json_flag

    p = sub.add_parser("schema-path", help=help_text, description=help_text + ". DCCs "
                       "(Maya, Houdini, usdview, usdchecker) then know the usdSmile types "
                       "without importing usdsmile.")
    add_json_flag(p, "schema-path", "the folder")
    p.set_defaults(func=run)


def run(args) -> int:
    from usdsmile.usd.plugin import schema_path

    if args.json:
        from . import print_json

        print_json("schema-path", {"path": str(schema_path())})
        return 0
    print(schema_path())
    return 0
