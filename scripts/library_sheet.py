#!/usr/bin/env python3
"""Draw samples/library.png: the 32 smile-library types on the hero, one inspect contact sheet.

    python scripts/library_sheet.py [--out samples/library.png] [--size 2400x3000]

The same as ``usdsmile inspect samples/hero.usda --library --smile all -o samples/library.png``:
each library set (measured on the ICT face from its FACS recipe, docs/library.md) is transferred
onto the hero in a temporary layer and drawn with usdsmile's own contact sheet.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main(argv: list[str] | None = None) -> int:
    from usdsmile.cli.inspect import parse_size
    from usdsmile.library.use import library_layer
    from usdsmile.preview.command import inspect

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--face", type=Path, default=ROOT / "samples" / "hero.usda")
    p.add_argument("--out", type=Path, default=ROOT / "samples" / "library.png")
    p.add_argument("--size", type=parse_size, default=(2400, 3000))
    args = p.parse_args(argv)
    with library_layer(args.face, "all") as layer:
        result = inspect(layer, smile="all", out=args.out, size=args.size, interactive=False)
    print(f"{', '.join(result.written)}: {len(result.smiles)} library types on {args.face.name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
