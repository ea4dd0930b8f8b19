"""Anatomy figures for docs/transfer.md: jaw line and chin, nose, lids, folded triangles, key points.

    python bench/anatomy.py

ICT-FaceKit faces built from samples/source/ict (the generic identity and two at +-3 SD of
several identity modes, as tests/test_anatomy.py builds them), ICT's own Duchenne (AU6 +
AU12) measured on the generic face and transferred to each; the hero's two sets.  For each:
the plain biharmonic deformation (default static mask, no anatomy: what usdsmile did before),
the anatomical one (what it does now) and, on ICT faces, ICT's own shape on the same mesh.
Prints a markdown table.  Not a speed bench: no timings.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "tests"), str(ROOT / "samples"), str(ROOT)]

import ictskin as ictfaces  # noqa: E402
from test_anatomy import HERO_CORNERS, HERO_JAW, IDENTITIES, _eyeballs  # noqa: E402

from usdsmile.core.frame import to_face, vectors_to_mesh  # noqa: E402
from usdsmile.mesh import shapes  # noqa: E402
from usdsmile.mesh.cache import cached_basis  # noqa: E402
from usdsmile.mesh.topology import flipped_triangles  # noqa: E402
from usdsmile.usd import rigwrite, usdio  # noqa: E402
from usdsmile.usd.anatomy import eyeballs  # noqa: E402
from usdsmile.usd.basis import asset_basis  # noqa: E402


def _row(label, neutral, offsets, tris, corners, jaw_pts, chin, lid_depth, kp_err, tip, alae=None):
    c = np.linalg.norm(offsets[corners], axis=1).mean()
    jaw = np.linalg.norm(offsets[jaw_pts], axis=1).max() / c
    ch = np.linalg.norm(offsets[chin]) / c
    nose = np.linalg.norm(offsets[tip]) / c
    wings = "—" if alae is None else f"{100 * np.linalg.norm(offsets[alae], axis=1).mean() / c:.0f} %"
    flips = len(flipped_triangles(neutral, neutral + offsets, tris))
    lid = "—" if lid_depth is None else f"{10 * lid_depth:.2f}"
    err = "—" if kp_err is None else f"{kp_err:.0e}"
    return (f"| {label} | {c:.2f} | {100 * jaw:.0f} % | {100 * ch:.0f} % | {100 * nose:.0f} % | {wings} | {lid} | "
            f"{flips} | {err} |")


def _kp_error(rig, smile, offsets, mesh_points) -> float:
    smiled = mesh_points + offsets
    size = shapes.face_size(rig)
    worst = 0.0
    target = shapes.smiling_positions(rig, smile)
    for label in shapes.handle_labels(rig):
        got = to_face(rig.keypoints[label].binding.position(smiled)[None], rig.frame)[0]
        worst = max(worst, float(np.linalg.norm(got - target[label])) / size)
    return worst


def ict_rows(tmp: Path) -> list[str]:
    from usdsmile.transfer import transfer
    from usdsmile.usd.edit import editing

    rows = []
    faces = {n: ictfaces.write_face(tmp / f"{n}.usda", ids) for n, ids in IDENTITIES.items()}
    source = tmp / "measured.usda"
    with editing(faces["generic"].path, source) as edit:
        rigwrite.write_smile_set(edit.stage.GetPrimAtPath(usdio.read_rig(edit.stage).path),
                              ictfaces.measured_duchenne(faces["generic"].path))
    tris = ictfaces.skin_triangles()
    lm = ictfaces.kit()["landmarks68"]
    chin, tip, alae = int(lm[8]), int(lm[30]), [int(lm[i]) for i in range(31, 36)]  # Multi-PIE 8, 30, 31-35
    for name, face in faces.items():
        out = tmp / f"{name}_out.usda"
        transfer(source, face.path, "duchenne", out=out)
        stage = usdio.open_stage(out)
        rig = usdio.read_rig(stage)
        mesh = usdio.read_mesh(stage, rig.mesh)
        smile = rig.smiles["duchenne"]
        pts = to_face(mesh.points, rig.frame)
        plain = cached_basis(pts, mesh.triangles, shapes.handles(rig))
        before = vectors_to_mesh(plain.apply(shapes.handle_displacements(rig, smile)), rig.frame)
        now = shapes.mesh_offsets(rig, smile, asset_basis(stage, rig)[0])
        own = ictfaces.expression()[:ictfaces.SKIN_POINTS]
        balls = _eyeballs(face)

        def depth(o):
            from test_anatomy import _lid_depth

            return _lid_depth(face, mesh.points, o)

        for label, o in (("before", before), ("now", now), ("ICT's own", own)):
            err = None if label == "ICT's own" else _kp_error(rig, smile, o, mesh.points)
            rows.append(_row(f"ICT {name}, Duchenne: {label}", mesh.points, o, tris, ictfaces.lip_corners(),
                             ictfaces.jaw_points(), chin, depth(o), err, tip, alae))
        del balls
    return rows


def hero_rows() -> list[str]:
    rows = []
    stage = usdio.open_stage(ROOT / "samples" / "hero.usda")
    rig = usdio.read_rig(stage)
    face_basis, _ = asset_basis(stage, rig)
    mesh = usdio.read_mesh(stage, rig.mesh)
    pts = to_face(mesh.points, rig.frame)
    plain = cached_basis(pts, mesh.triangles, shapes.handles(rig))
    balls = eyeballs(stage, rig)
    for name in ("knowing", "paper_table4"):
        smile = rig.smiles[name]
        before = vectors_to_mesh(plain.apply(shapes.handle_displacements(rig, smile)), rig.frame)
        now = shapes.mesh_offsets(rig, smile, face_basis)
        for label, o in (("before", before), ("now", now)):
            face_o = to_face(mesh.points + o, rig.frame)
            outside = [ball.depth(pts) <= 0 for ball in balls]
            lid = max(float(ball.depth(face_o[m]).max()) for ball, m in zip(balls, outside))
            rows.append(_row(f"hero, {name}: {label}", mesh.points, o, mesh.triangles, HERO_CORNERS,
                             HERO_JAW, 152, lid, _kp_error(rig, smile, o, mesh.points), 1))  # 1: the nose tip
    return rows


def main() -> None:
    print("| face, smile: deformation | lip corners (cm) | jaw line / corners | chin / corners | nose tip / corners "
          "| nostrils / corners | lids into the eyeball (mm) | flipped triangles | key-point error (x ES) |")
    print("|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for row in ict_rows(Path(tmp)) + hero_rows():
            print(row)


if __name__ == "__main__":
    main()
