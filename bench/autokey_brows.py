#!/usr/bin/env python3
"""Where ``author --auto``'s brow points miss, split into face-frame components.

    python bench/autokey_brows.py [--slide S] [--inner N] [FACE ...]

Per face (bench/autokey_accuracy.py's hero, villain, decimated copies and the ICT heads of
test_autokey.ICT_FACES, plus five other ICT identities no test uses), each brow point's
error (placed minus ground truth) in |LF - RF| of the ground truth, along the fitted
face frame's up, forward (out of the face) and outward (away from the midline) axes, and
the distance. ``--slide`` / ``--inner`` re-run the non-rigid fit with another
point-to-point weight / more inner iterations (facefit.nonrigid_fit's ``slide`` and
``inner``) to see whether a better-settled fit moves the brows.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT / "tests"), str(ROOT / "samples"), str(ROOT / "bench"), str(ROOT)]

#: ICT identities (mode, standard deviations) that no test uses
OTHER_ICT = {"id5+3": ((5, 3.0),), "id6-3,id8+3": ((6, -3.0), (8, 3.0)), "id2-3,id7-3": ((2, -3.0), (7, -3.0)),
             "id4+3,id9-3": ((4, 3.0), (9, -3.0)), "id8-3": ((8, -3.0),)}
BROWS = ("LA", "LB", "LC", "RA", "RB", "RC")


def faces():
    import autokey_accuracy
    import test_autokey as T

    for name, build in autokey_accuracy.faces():
        if name not in ("ict_jawOpen", "ict_smile", "ict_blink"):
            yield name, build
    for name, identity in OTHER_ICT.items():
        yield f"ict_{name}", lambda identity=identity: (*T.ict_face(identity), T.Y_UP)


def main(argv=None) -> int:
    import functools

    import test_autokey as T
    from usdsmile.mesh import autokey, facefit

    ap = argparse.ArgumentParser()
    ap.add_argument("--slide", type=float)
    ap.add_argument("--inner", type=int)
    ap.add_argument("face", nargs="*")
    args = ap.parse_args(argv)
    kw = {k: v for k, v in (("slide", args.slide), ("inner", args.inner)) if v is not None}
    if kw:
        facefit.nonrigid_fit = functools.partial(facefit.nonrigid_fit, **kw)
    print(f"{'face':>18}  mean   " + "  ".join(f"{l + ' up/fwd/out = dist':>27}" for l in BROWS))
    for name, build in faces():
        if args.face and name not in args.face:
            continue
        p, t, truth, up = build()
        r = autokey.place(p, t, up)
        ew = np.linalg.norm(truth["LF"] - truth["RF"])
        err = T.errors(r, truth)
        cells = []
        for label in BROWS:
            e = (r.points[label].position - truth[label]) @ r.axes.T / ew
            out = e[0] if label[0] == "L" else -e[0]
            cells.append(f"{e[1]:+.3f} {e[2]:+.3f} {out:+.3f} = {err[label]:.3f}")
        print(f"{name:>18}  {np.mean([err[l] for l in T.CORE]):.4f} " + "  ".join(cells), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
