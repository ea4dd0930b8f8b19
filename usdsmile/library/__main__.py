"""``python -m usdsmile.library [--check | --write] [--face F] [--npz F]``: regenerate the library.

``--check`` (default) measures every recipe again and compares the result with the shipped
``usdsmile/data/smile_library.json`` and ``.usda`` exactly: exit 0 if they are identical, 1 naming
the types (or the part) that differ. ``--write`` writes the regenerated files.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def compare(new: dict, old: dict) -> list[str]:
    """What differs between two library documents: type ids, or top-level keys."""
    old_sets = {e["type"]: e for e in old.get("sets", [])}
    bad = [e["type"] for e in new["sets"] if old_sets.get(e["type"]) != e]
    bad += [t for t in old_sets if t not in {e["type"] for e in new["sets"]}]
    bad += [k for k in sorted(set(new) | set(old)) if k != "sets" and new.get(k) != old.get(k)]
    return bad


def usda_differs(path: Path, doc: dict) -> list[str]:
    """The sets (or ``neutral``) of the USD layer at ``path`` that differ from ``doc``'s, read with
    usdsmile's own reader (the layer's text may differ between USD versions)."""
    import numpy as np

    from usdsmile.core.errors import UsdSmileError
    from usdsmile.library import smile_set
    from usdsmile.usd import usdio

    try:
        rig = usdio.read_rig(usdio.open_stage(path))
    except UsdSmileError as exc:
        return [f"unreadable ({exc})"]
    bad = [] if np.array_equal(rig.neutral(tuple(doc["labels"])), np.array(doc["neutral"])) else ["neutral"]
    for e in doc["sets"]:
        want, got = smile_set(e, doc), rig.smiles.get(e["type"])
        if got is None or not (np.array_equal(got.parameters, want.parameters)
                               and np.array_equal(got.rotation, want.rotation)
                               and got.provenance == want.provenance and got.labels == want.labels):
            bad.append(e["type"])
    return bad + ([] if len(rig.smiles) == len(doc["sets"]) else ["extra sets"])


def json_text(doc: dict) -> str:
    return json.dumps(doc, indent=1, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    from usdsmile.core.errors import UsdSmileError
    from usdsmile.library import JSON_NAME, USDA_NAME, build

    p = argparse.ArgumentParser(prog="python -m usdsmile.library", description=__doc__.splitlines()[0])
    g = p.add_mutually_exclusive_group()
    g.add_argument("--check", action="store_true", help="regenerate and compare exactly (default)")
    g.add_argument("--write", action="store_true", help="regenerate and write the package data")
    p.add_argument("--face", type=Path, help=f"the rigged ICT sample (default {build.FACE})")
    p.add_argument("--npz", type=Path, help=f"the ICT-FaceKit arrays (default {build.NPZ})")
    p.add_argument("--data", type=Path, default=Path(build.__file__).resolve().parents[1] / "data",
                   help="the folder of smile_library.json/.usda (default: the package's data)")
    args = p.parse_args(argv)
    try:
        doc = build.measure_library(args.face, args.npz)
        text_json, text_usda = json_text(doc), build.usda_text(doc)
    except UsdSmileError as exc:
        print(f"python -m usdsmile.library: error: {exc}", file=sys.stderr)
        return 1
    jpath, upath = args.data / JSON_NAME, args.data / USDA_NAME
    if args.write:
        jpath.write_text(text_json, encoding="utf-8")
        upath.write_text(text_usda, encoding="utf-8")
        print(f"wrote {jpath} and {upath}: {len(doc['sets'])} smile sets")
        return 0
    try:
        old = json.loads(jpath.read_text("utf-8"))
    except (OSError, ValueError) as exc:
        print(f"python -m usdsmile.library: error: {jpath}: cannot read the shipped library ({exc})", file=sys.stderr)
        return 1
    bad = compare(doc, old)
    if not bad and jpath.read_text("utf-8") != text_json:
        bad = ["smile_library.json (formatting)"]
    if not bad and (not upath.is_file() or upath.read_text("utf-8") != text_usda):
        bad = [f"{USDA_NAME}: {t}" for t in usda_differs(upath, doc)]  # another USD may print it otherwise
    if bad:
        print(f"python -m usdsmile.library: the regenerated library differs from {args.data}: {', '.join(bad)}",
              file=sys.stderr)
        return 1
    print(f"ok: {len(doc['sets'])} smile sets reproduce {jpath} and {upath} exactly")
    return 0


if __name__ == "__main__":
    sys.exit(main())
