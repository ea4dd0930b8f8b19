#!/usr/bin/env python3
"""Accuracy of ``author --auto`` (``autokey.place``) on the faces of tests/test_autokey.py.

    python bench/autokey_accuracy.py [FACE ...]

Per face: the mean and worst key-point distance in |LF - RF| of the ground truth, the worst
but the brows, and each facial unit's error against the ground truth's (the table in
docs/author.md). Faces: hero, villain, hero_dec, villain_dec, rolled, the ICT heads of
test_autokey.ICT_FACES and three ICT expressions (jawOpen, smile, blink); then the unseen set:
ICT identities no rule was tuned on (bench/autokey_brows.py's five and eight random mixes of
modes 0-9 at 2-3 SD, drawn once with numpy's default_rng(18) and listed here; three of them
are also in test_autokey.UNSEEN_ICT).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT / "tests"), str(ROOT / "samples"), str(ROOT / "bench"), str(ROOT)]

#: random mixes of ICT identity modes (mode, SD) no rule was tuned on
RANDOM_ICT = {"r1-3.0,3-2.6,7+2.6": ((1, -3.0), (3, -2.6), (7, 2.6)), "r3-2.7,4+2.9,6+2.9": ((3, -2.7), (4, 2.9), (6, 2.9)),
              "r0-2.6,6+2.6": ((0, -2.6), (6, 2.6)), "r1+2.9,6-2.1,9-2.6": ((1, 2.9), (6, -2.1), (9, -2.6)),
              "r6+2.4,7+2.4": ((6, 2.4), (7, 2.4)), "r5+2.8,7+2.2,9-2.7": ((5, 2.8), (7, 2.2), (9, -2.7)),
              "r1+2.4,8-2.7": ((1, 2.4), (8, -2.7)), "r3-2.1,6-2.0": ((3, -2.1), (6, -2.0))}
EXPRESSIONS = {"jawOpen": {"jawOpen": 0.6},
               "smile": {n: 1.0 for n in ("cheekSquint_L", "cheekSquint_R", "mouthSmile_L", "mouthSmile_R")},
               "blink": {"eyeBlink_L": 1.0, "eyeBlink_R": 1.0}}


def faces():
    import samplefaces
    import test_autokey as T
    from usdsmile import autoauthor
    from usdsmile.usd import usdio

    hero = samplefaces.canonical_face(2)
    stage = usdio.open_stage(T.SAMPLES / "villain.usda")
    mesh = usdio.read_mesh(stage, "/Villain/Face")
    rig = usdio.read_rig(stage)
    vtruth = {l: k.binding.position(mesh.points) for l, k in rig.keypoints.items() if k.binding.on_mesh}
    vup = autoauthor.stage_up_in_mesh(stage, mesh.path)
    yield "hero", lambda: (hero.points, hero.triangles, T.mp_truth(hero.points), T.Y_UP)
    yield "villain", lambda: (mesh.points, mesh.triangles, vtruth, vup)
    yield "hero_dec", lambda: (*T.cluster_decimate(hero.points, hero.triangles, 0.2), T.mp_truth(hero.points), T.Y_UP)
    yield "villain_dec", lambda: (*T.cluster_decimate(mesh.points, mesh.triangles, 0.002), vtruth, vup)
    small = samplefaces.canonical_face(1)
    rz = T.rot_z(20)
    yield "rolled", lambda: (small.points @ rz.T, small.triangles,
                             {l: v @ rz.T for l, v in T.mp_truth(small.points).items()}, T.Y_UP)
    for name, identity in T.ICT_FACES.items():
        yield f"ict_{name}", lambda identity=identity: (*T.ict_face(identity), T.Y_UP)
    for name, weights in EXPRESSIONS.items():
        yield f"ict_{name}", lambda weights=weights: (*T.ict_face(expression=weights), T.Y_UP)
    from autokey_brows import OTHER_ICT

    for name, identity in {**OTHER_ICT, **RANDOM_ICT}.items():
        yield f"unseen_{name}", lambda identity=identity: (*T.ict_face(identity), T.Y_UP)


def main(argv=None) -> int:
    import test_autokey as T
    from usdsmile.mesh import autokey

    want = set(argv if argv is not None else sys.argv[1:])
    brows = {"LA", "LB", "LC", "RA", "RB", "RC"}
    for name, build in faces():
        if want and name not in want:
            continue
        p, t, truth, up = build()
        try:
            r = autokey.place(p, t, up)
        except Exception as exc:  # noqa: BLE001 - report the refusal, go on
            print(f"{name:>24}  refused: {exc}")
            continue
        err = T.errors(r, truth)
        core = {l: err[l] for l in T.CORE}
        rest = {l: e for l, e in core.items() if l not in brows}
        w, wr = max(core, key=core.get), max(rest, key=rest.get)
        mine, ref = T.units({l: r.points[l].position for l in T.CORE}), T.units(truth)
        units = " ".join(f"{u} {100 * (mine[u] / ref[u] - 1):+.1f}%" for u in ("ES", "MW", "IRISD", "EMS", "FD"))
        print(f"{name:>24}  mean {np.mean(list(core.values())):.4f}  worst {w} {core[w]:.3f}  "
              f"but brows {wr} {rest[wr]:.3f} (mean {np.mean(list(rest.values())):.4f})  {units}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
