#!/usr/bin/env python3
"""Rebuild the sample face assets from MediaPipe's canonical face (samples/source/).

    python samples/build_samples.py [--out samples] [--levels 2]

* hero.usda    Y-up, centimetres, at the origin, with eye prims the pupils follow;
               carries the paper's measured smile (``paper_table4``, measured from
               paper_table4.csv) and an authored ``knowing`` smile.
* villain.usda Z-up, metres, away from the origin and turned; wider jaw, narrower
               eyes, longer face; no smile sets (a transfer target).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import samplefaces

from usdsmile.core import frame
from usdsmile.core.model import PAPER_LABELS, Provenance, SmileSet  # noqa: E402
from usdsmile.measure import fit_to, load_poses, measure_set, now_iso  # noqa: E402
from usdsmile.usd import rigwrite, usdio
from usdsmile.usd.edit import editing  # noqa: E402

#: The authored knowing smile, in fapu units (fractions of the face's own distances):
#: a closed-mouth, one-sided smile -- the left lip corner drawn up and back more than
#: the right, lower lids raised (a slight squint), the right brow lifted, the gaze
#: turned a little to the subject's left, the head dipped and turned.
KNOWING = {
    "LA": (0.0, -0.01, 0.0), "LB": (0.0, 0.0, 0.0), "LC": (0.0, -0.01, 0.0),
    "RA": (0.0, 0.02, 0.0), "RB": (0.0, 0.05, 0.01), "RC": (0.0, 0.04, 0.0),
    "LD": (0.0, 0.0, 0.0), "LE": (0.0, -0.12, 0.0), "LF": (0.0, 0.02, 0.0), "LG": (0.0, 0.30, 0.02),
    "RD": (0.0, 0.0, 0.0), "RE": (0.0, -0.05, 0.0), "RF": (0.0, 0.01, 0.0), "RG": (0.0, 0.18, 0.01),
    "LH": (0.04, 0.0, 0.0), "RH": (0.04, 0.0, 0.0),
    "LI": (0.07, 0.11, -0.06), "RI": (-0.03, 0.05, -0.03), "J": (0.01, 0.01, 0.0), "K": (0.01, 0.015, 0.0),
}
KNOWING_ROTATION = (-4.0, 7.0, 3.0)


def build(out: Path, levels: int = 2) -> list[Path]:
    face = samplefaces.canonical_face(levels)
    hero_path, villain_path = out / "hero.usda", out / "villain.usda"
    samplefaces.write_face_asset(
        hero_path, face, name="Hero", eyes=True,
        doc="usdsmile sample hero: MediaPipe canonical face (Apache-2.0, see NOTICE), opened and subdivided.")
    # the villain: other proportions, Z-up metres, away from the origin
    rig_frame = frame.fit({l: face.points[v] for l, v in _vertices().items()})
    in_face = frame.to_face(face.points, rig_frame)
    warped = frame.to_mesh(samplefaces.reshape_face(in_face, **samplefaces.VILLAIN), rig_frame)
    villain = samplefaces.FaceMesh(warped, face.triangles, face.uvs)
    samplefaces.write_face_asset(
        villain_path, villain, name="Villain",
        placement=samplefaces.Placement("Z", 1.0, (1.2, -0.4, 1.55), 20.0),
        doc="usdsmile sample villain: wider jaw, narrower eyes, longer face; Z-up metres.")
    # the paper's measured smile and an authored knowing smile on the hero
    neutral, smiling = load_poses(HERE / "paper_table4.csv", None)
    measured = measure_set("paper_table4", neutral, smiling, mode="fapu",
                           notes="Li et al. Table 4 (Asian male face); the paper does not say which of "
                                 "the 32 types it is.")
    measured = measured.with_(provenance=measured.provenance.__class__(
        "measured", "samples/paper_table4.csv (Li et al., Table 4)", measured.provenance.created,
        measured.provenance.tool, measured.provenance.notes))
    knowing = SmileSet("knowing", PAPER_LABELS, np.array([KNOWING[l] for l in PAPER_LABELS]), mode="fapu",
                       rotation=np.array(KNOWING_ROTATION), provenance=Provenance(
                           "authored", "usdsmile samples/build_samples.py", now_iso(), "",
                           "Authored for the sample: closed-mouth one-sided smile, slight squint, "
                           "raised right brow, sideways glance, head dipped and turned."))
    with editing(hero_path) as edit:
        rig = usdio.read_rig(edit.stage)
        prim = edit.stage.GetPrimAtPath(rig.path)
        for s in (measured, knowing):
            rigwrite.write_smile_set(prim, fit_to(rig, s))
    return [hero_path, villain_path]


def _vertices() -> dict[str, int]:
    from usdsmile.author import topology_profile

    return {l: v for l, v in topology_profile("mediapipe468").vertices.items() if v is not None}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=HERE)
    p.add_argument("--levels", type=int, default=2, help="Loop subdivision levels (default 2)")
    args = p.parse_args(argv)
    for path in build(args.out, args.levels):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
