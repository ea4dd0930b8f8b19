"""``usdsmile catalogue [NAME] [--json]`` and ``usdsmile catalogue --match FACE --smile NAME [--rig PATH]``."""

from __future__ import annotations


def register(sub, help_text: str) -> None:
    from . import add_json_flag, add_rig_flag

    p = sub.add_parser("catalogue", help=help_text, description=help_text + ". NAME may be a "
                       "type in any spelling (knowing, 'Knowing smile', 17) or an adjective "
                       "(conspiratorial); an ambiguous or unknown name exits 1. With NAME it also "
                       "shows whether the smile library has the type and its FACS recipe; --match "
                       "ranks the library's types by their distance to FACE's set (docs/library.md).")
    p.add_argument("name", nargs="?", help="a smile type or adjective to resolve")
    p.add_argument("--match", metavar="FACE", help="rank the 32 library types nearest to FACE's set --smile")
    p.add_argument("--smile", metavar="NAME", help="with --match: FACE's smile set to recognise")
    p.add_argument("--top", type=int, default=None, metavar="N", help="with --match: print the N nearest (default all)")
    add_rig_flag(p)
    add_json_flag(p, "catalogue", "the types")
    p.set_defaults(func=run)


def _library_json(type_id: str) -> dict:
    from usdsmile import library
    from usdsmile.core import recipes

    out = {"library": library.has(type_id)}
    e = library.entry(type_id) if out["library"] else None
    if e is not None:
        out["library_set"] = {"mode": library.document()["mode"], "rotation": e["rotation"],
                              "keypoints": len(e["parameters"]), "source": e["source"]}
    if recipes.has(type_id):
        out["recipe"] = recipes.get(type_id).to_json()
    return out


def _print_type(t) -> None:
    from usdsmile import library
    from usdsmile.core import recipes

    print(f"{t.id}  ({t.number:02d} {t.name}): {', '.join(t.adjectives)}")
    if library.has(t.id):
        s = library.rig().smiles[t.id]
        rot = "/".join(f"{a:g}" for a in s.rotation)
        print(f"  library: yes, measured on the ICT-FaceKit neutral ({s.mode}, {len(s.labels)} key points, "
              f"head {rot} degrees {s.rotation_order})")
    else:
        print("  library: no set")
    if recipes.has(t.id):
        r = recipes.get(t.id)
        how = "Table 1's adjectives alone" if r.table1_only else (
            "the literature" + (f"; the adjectives decide {', '.join(r.from_adjectives)}" if r.from_adjectives else ""))
        print(f"  recipe v{recipes.version()}: {r.describe()} (from {how})")
        print("  shapes: " + ", ".join(f"{n}={w:g}" for n, w in recipes.shape_weights(r).items()))
        print(f"  reasoning: {r.reasoning}")
        refs = recipes.document()["references"]
        for key in r.references:
            print(f"  - {refs[key]}")


def _match(args) -> int:
    from usdsmile.core import catalogue
    from usdsmile.core.errors import UsageError
    from usdsmile.library.use import match_face

    from . import print_json

    if args.smile is None:
        raise UsageError("--match FACE needs --smile NAME (FACE's set to recognise)")
    if args.name is not None:
        raise UsageError("give NAME or --match FACE, not both")
    if args.top is not None and args.top < 1:
        raise UsageError(f"--top must be at least 1, got {args.top}")
    rig, name, ranking = match_face(args.match, args.smile, args.rig)
    if args.json:
        print_json("catalogue", {"asset": str(args.match), "rig": rig.path, "smile": name,
                                 "ranking": [m.to_json() for m in ranking[:args.top]]})
        return 0
    print(f"{args.match}:{rig.path} smile {name}: nearest library types (docs/library.md, distance)")
    for i, m in enumerate(ranking[:args.top], 1):
        t = catalogue.get(m.type_id)
        print(f"{i:3d}. {m.type_id:<14} {m.distance:.4f}  (parameters rms {m.parameters_rms:.4f}, head "
              f"{m.rotation_deg:.1f} deg)  {t.name}")
    return 0


def run(args) -> int:
    from usdsmile.core import catalogue
    from usdsmile.core.errors import UsageError

    from . import print_json

    if args.match is not None:
        return _match(args)
    if args.smile is not None or args.rig is not None:
        raise UsageError("--smile and --rig go with --match FACE")
    if args.name is None:
        items = catalogue.types()
        if args.json:
            from usdsmile import library

            print_json("catalogue", {"types": [{**t.to_json(), "library": library.has(t.id)} for t in items]})
        else:
            for t in items:
                print(f"{t.number:2d}  {t.id:<14} {t.name:<20} {', '.join(t.adjectives)}")
        return 0
    t = catalogue.get(catalogue.resolve(args.name))
    if args.json:
        print_json("catalogue", {**t.to_json(), **_library_json(t.id)})
    else:
        _print_type(t)
    return 0
