"""How well ``usdsmile solve --vocabulary arkit`` recovers known ARKit weights (docs/arkit.md).

    python bench/arkit.py [--out DIR]

On the ICT sample and two ICT identities built here (``narrow``, ``mixed``), for a few known
weight sets: measure a set from the rig's own blend shapes (``measure --from-blendshapes``),
solve it back, and print the largest weight error over the 52 channels and the largest
key-point error as a fraction of the eye separation |LF-RF|. Accuracy, not speed.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

CASES = {
    "duchenne": {"cheekSquint_L": 1, "cheekSquint_R": 1, "mouthSmile_L": 1, "mouthSmile_R": 1},
    "asymmetric": {"mouthSmile_L": 0.8, "mouthSmile_R": 0.5, "cheekSquint_L": 0.6, "mouthDimple_R": 0.3},
    "open": {"mouthSmile_L": 0.7, "mouthSmile_R": 0.7, "jawOpen": 0.3, "eyeSquint_L": 0.4, "eyeSquint_R": 0.4},
    "brows": {"mouthSmile_L": 0.5, "mouthSmile_R": 0.5, "browInnerUp_L": 0.5, "browInnerUp_R": 0.5,
              "mouthUpperUp_L": 0.3},
    "contempt": {"mouthSmile_L": 0.6, "mouthDimple_L": 0.5, "eyeBlink_R": 0.3},
    "pressed": {"mouthPress_L": 0.5, "mouthPress_R": 0.5, "mouthSmile_L": 0.4, "mouthSmile_R": 0.4},
}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, help="keep the files here (default: a temporary folder)")
    args = p.parse_args(argv)
    from ictfaces import ict_face

    from usdsmile.core import arkit
    from usdsmile.measure import measure
    from usdsmile.solve import solve

    folder = args.out or Path(tempfile.mkdtemp())
    folder.mkdir(parents=True, exist_ok=True)
    shutil.copy(ROOT / "samples" / "ict_face.usda", folder)
    shutil.copy(ROOT / "samples" / "ict_face_arkit.usdc", folder)
    faces = {"sample": folder / "ict_face.usda"}
    faces.update({n: ict_face(folder, n, smile=False, blendshapes=True) for n in ("narrow", "mixed")})
    print(f"{'face':8s} {'case':11s} {'max weight error':>17s} {'worst channel':>22s} {'key points (|LF-RF|)':>21s}")
    for face, path in faces.items():
        for case, weights in CASES.items():
            out = folder / f"{path.stem}_{case}.usda"
            measure(path, None, "warm", path, out=out, blendshapes=weights)
            sol = solve(out, "warm", out=folder / f"{path.stem}_{case}.solved")
            want = dict.fromkeys(arkit.CHANNELS, 0.0)
            want.update({arkit.parse(n)[0]: float(w) for n, w in weights.items()})
            err = {c: sol.channels[c] - want[c] for c in arkit.CHANNELS}
            worst = max(err, key=lambda c: abs(err[c]))
            print(f"{face:8s} {case:11s} {max(abs(e) for e in err.values()):17.4f} {worst:>22s} "
                  f"{100 * sol.errors.max() / sol.eye_separation:20.3f}%")
    return 0


if __name__ == "__main__":
    sys.exit(main())
