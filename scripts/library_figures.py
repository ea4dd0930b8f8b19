#!/usr/bin/env python3
"""The smile library's figures on ICT identities (docs/library.md): how close the library's
``warm`` is to ICT's own Duchenne on each identity, and how often ``catalogue --match`` puts a
recipe measured on that identity first.

    python scripts/library_figures.py

Identities: tests/ictfaces.py's wide, narrow and mixed (several modes at +-3 SD at once) and one
more (identity002 -2, identity006 +3, identity008 -3) that no test uses. Builds each face in a
temporary folder (about 5 s each).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

IDENTITIES = ("wide", "narrow", "mixed", {"identity002": -2.0, "identity006": 3.0, "identity008": -3.0})


def main() -> int:
    from ictfaces import ict_data, ict_face, ict_points

    from usdsmile import library
    from usdsmile.core import params
    from usdsmile.library import build, match
    from usdsmile.library.use import library_sets
    from usdsmile.usd import usdio

    def plain(a, b):  # the plain alternative: rms over all parameters, theta^2 / 3
        theta = match.distance(a, b).rotation_deg * np.pi / 180
        return np.sqrt(np.mean((a.parameters - b.parameters) ** 2) + theta * theta / 3)

    first = total = plain_first = 0
    with tempfile.TemporaryDirectory() as tmp:
        for identity in IDENTITIES:
            name = identity if isinstance(identity, str) else "unseen"
            path = ict_face(tmp, identity, smile=True, name=name)
            rig = usdio.read_rig(usdio.open_stage(path))
            own = rig.smiles["duchenne"]
            neutral = rig.neutral(own.labels)
            duchenne = params.apply(own.labels, neutral, own.parameters, mode=own.mode)
            warm = library_sets(rig, ["warm"])["warm"].smiling
            err = np.linalg.norm(warm - duchenne, axis=1)
            motion = np.linalg.norm(duchenne - neutral, axis=1)
            runs = build.measure_recipes(path, ict_data(), library.types(), ict_points(identity))
            next(runs)
            wrong = []
            for type_id, _, _, _, s in runs:
                best = match.rank(rig, s, library.rig())[0].type_id
                total += 1
                first += best == type_id
                plain_first += min(library.rig().smiles.values(), key=lambda q: plain(s, q)).name == type_id
                if best != type_id:
                    wrong.append(f"{type_id}->{best}")
            print(f"{name:7s} warm vs ICT's Duchenne: max key-point error {err.max():.3f} cm = "
                  f"{err.max() / motion.max():.3f} of the max motion ({motion.max():.3f} cm), rms "
                  f"{np.sqrt((err ** 2).mean() / (motion ** 2).mean()):.3f} of the rms motion; match first "
                  f"{32 - len(wrong)}/32 {' '.join(wrong)}")
    print(f"match: a recipe measured on the identity ranks first in {first} of {total} "
          f"(with a plain rms distance over the parameters: {plain_first})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
