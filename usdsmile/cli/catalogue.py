"""``usdsmile catalogue [NAME] [--json]``."""

from __future__ import annotations



def register(sub, help_text: str) -> None:
    from . import add_json_flag

    p = sub.add_parser("catalogue", help=help_text, description=help_text + ". NAME may be a "
                       "type in any spelling (knowing, 'Knowing smile', 17) or an adjective "
                       "(conspiratorial); an ambiguous or unknown name exits 1.")
    p.add_argument("name", nargs="?", help="a smile type or adjective to resolve")
    add_json_flag(p, "catalogue", "the types")
    p.set_defaults(func=run)


def run(args) -> int:
    from usdsmile.core import catalogue

    from . import print_json

    if args.name is None:
        items = catalogue.types()
        if args.json:
            print_json("catalogue", {"types": [t.to_json() for t in items]})
        else:
            for t in items:
                print(f"{t.number:2d}  {t.id:<14} {t.name:<20} {', '.join(t.adjectives)}")
        return 0
    t = catalogue.get(catalogue.resolve(args.name))
    if args.json:
        print_json("catalogue", t.to_json())
    else:
        print(f"{t.id}  ({t.number:02d} {t.name}): {', '.join(t.adjectives)}")
    return 0
