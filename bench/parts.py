#!/usr/bin/env python3
"""Benchmark what attached meshes cost a transfer and a bake, on the ICT production sample.

    python bench/parts.py [--repeat 3]
    python bench/parts.py --follow      # how the attached meshes follow (no timings)

Times, each in a fresh subprocess (wall time; best of --repeat, in interleaved rounds, the
deformation basis cached), ``usdsmile transfer samples/hero.usda DST --smile knowing -o OUT``
and ``usdsmile bake`` of the result, on two copies of samples/ict_face.usda: as shipped (13
attached meshes: 6 follow the skin, 2 ride on the jaw), and the baseline with its SmileAttachment
prims removed (the skin alone). Prints each time and the ratio to the baseline.

``--follow`` measures instead how the attached meshes follow, against ICT's own shapes: on the
sample's identity and three at +-3 SD (tests/ictfaces.py), ICT's lid shapes and three of its
smiles applied to the skin, each surface-attached mesh put where transfer would (its binding,
the points off the skin kept no deeper in the eyeballs than on the neutral), compared
with where ICT's own shape puts it (worst error over the points on the skin, and worst and
mean over all points, as % of the lid's motion there); the jaw: the paper's Table 4 smile
(open mouth) and hero's knowing (closed) transferred onto the sample, the lower teeth's
rigid-motion residual and turn; and how much deeper than on the neutral the surface-attached
meshes go into the eyeballs for three smiles transferred onto the four identities (mm).
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _measure import timed  # noqa: E402


def strip_attachments(path: Path) -> None:
    from pxr import Sdf, Usd

    layer = Sdf.Layer.FindOrOpen(str(path))
    stage = Usd.Stage.Open(layer)
    for prim in [p for p in stage.Traverse() if p.GetTypeName() == "SmileAttachment"]:
        stage.RemovePrim(prim.GetPath())
    layer.Save()


SURFACE = ("Eyelashes", "EyeOcclusion", "LacrimalFluid")
LID_SHAPES = ("eyeBlink_L", "eyeBlink_R", "eyeSquint_L", "eyeSquint_R", "eyeWide_L", "eyeWide_R",
              "cheekSquint_L", "cheekSquint_R")


def follow(tmp: Path) -> None:
    import numpy as np

    sys.path[:0] = [str(ROOT / "tests"), str(ROOT)]
    from ictfaces import ict_face, ict_points, part_range, skin_range
    from test_parts import SMILES

    from usdsmile.mesh import attach, shapes
    from usdsmile.usd import anatomy, attachments, usdio

    print("| identity | mesh | on the skin: worst | all points: worst | all points: mean |")
    print("|---|---|---|---|---|")
    s = skin_range()
    for identity in ("neutral", "wide", "narrow", "mixed"):
        stage = usdio.open_stage(ict_face(tmp, identity, smile=False))
        rig = usdio.read_rig(stage)
        skin, size = usdio.read_mesh(stage, rig.mesh), shapes.face_size(rig)
        atts = {a.mesh.rpartition("/")[2]: a for a in attachments.read_attachments(stage, rig)}
        balls = anatomy.eyeballs(stage, rig)
        worst: dict = {}
        base = ict_points(identity)
        for shape in (*LID_SHAPES, *SMILES):
            moved = ict_points(identity, SMILES.get(shape, {shape: 1.0}))
            delta = moved - base
            for kind in SURFACE:
                for side in ("Left", "Right"):
                    att, r = atts[kind + side], part_range(kind + side)
                    rest = attachments.skin_space_points(stage, rig, att.mesh, topology=False)[1]
                    on = attach.closest_triangles(skin.points, skin.triangles, rest)[3] <= attach.ROOT_DISTANCE * size
                    ours = attach.surface_offsets(att.binding, skin.points, moved[s.start:s.stop] - skin.points,
                                                  balls, rig.frame, attach.ROOT_DISTANCE * size)  # as transfer
                    foot = np.linalg.norm(np.einsum("mk,mkc->mc", att.binding.barycentric,
                                                    delta[s.start:s.stop][att.binding.vertices]), axis=1)
                    if foot[on].max() < 0.01:  # the other eye's shape
                        continue
                    err = np.linalg.norm(ours - delta[r.start:r.stop], axis=1)
                    w = worst.setdefault(kind, [0.0, 0.0, 0.0])
                    w[0] = max(w[0], err[on].max() / foot[on].max())
                    w[1] = max(w[1], err.max() / foot.max())
                    w[2] = max(w[2], err.mean() / foot.max())
        for kind, (on_, all_, mean) in worst.items():
            print(f"| {identity} | {kind} | {100 * on_:.1f} % | {100 * all_:.0f} % | {100 * mean:.0f} % |")
    jaw_figures(tmp)
    into_the_eyeball(tmp)


def into_the_eyeball(tmp: Path) -> None:
    """How much deeper than on the neutral the surface-attached meshes go into the eyeballs,
    for three smiles transferred onto four ICT identities (mm)."""
    import numpy as np

    from ictfaces import ict_face

    from usdsmile.core.frame import to_face
    from usdsmile.transfer import transfer
    from usdsmile.usd import anatomy, attachments, usdio
    from usdsmile.usd import skel as skelio

    print()
    print("| identity | smile | lacrimal fluid | eye occlusion | eyelashes |")
    print("|---|---|---|---|---|")
    (tmp / "eyes").mkdir(exist_ok=True)
    for identity in ("neutral", "wide", "narrow", "mixed"):
        path = ict_face(tmp / "eyes", identity, smile=False)
        for src, smile in (("ict_face.usda", "duchenne"), ("hero.usda", "knowing"), ("hero.usda", "paper_table4")):
            transfer(ROOT / "samples" / src, path, smile)
            stage = usdio.open_stage(path)
            rig = usdio.read_rig(stage)
            balls = anatomy.eyeballs(stage, rig)
            worst: dict = {}
            for att in attachments.read_attachments(stage, rig):
                if att.mode != "surface":
                    continue
                _, rest = attachments.skin_space_points(stage, rig, att.mesh, topology=False)
                shape = skelio.read_blend_shape(stage, att.mesh, smile, len(rest))
                m = attachments.to_skin(stage, rig.mesh, att.mesh)
                moved = rest + shape @ m[:3, :3]
                kind = att.mesh.rpartition("/")[2].replace("Left", "").replace("Right", "")
                for ball in balls:
                    before = ball.depth(to_face(rest, rig.frame))
                    after = ball.depth(to_face(moved, rig.frame))
                    worst[kind] = max(worst.get(kind, 0.0), float((after - np.maximum(before, 0.0)).max()))
            print(f"| {identity} | {smile} | " + " | ".join(f"{10 * max(worst[k], 0.0):.2f}" for k in SURFACE[::-1]) + " |")


def jaw_figures(tmp: Path) -> None:
    import numpy as np

    from usdsmile.core.frame import to_face
    from usdsmile.core.rotation import rotation_angle
    from usdsmile.mesh import attach, shapes
    from usdsmile.transfer import transfer
    from usdsmile.usd import attachments, usdio
    from usdsmile.usd import skel as skelio

    face = tmp / "ict_jaw.usda"
    shutil.copy(ROOT / "samples" / "ict_face.usda", face)
    print()
    print("| smile on the ICT sample | lower teeth moved (ES) | rigid residual (ES) | turned | upper teeth |")
    print("|---|---|---|---|---|")
    for smile in ("paper_table4", "knowing"):
        transfer(ROOT / "samples" / "hero.usda", face, smile)
        stage = usdio.open_stage(face)
        rig = usdio.read_rig(stage)
        size = shapes.face_size(rig)
        cells = []
        for mesh in ("/ICTFace/LowerTeeth", "/ICTFace/UpperTeeth"):
            _, rest = attachments.skin_space_points(stage, rig, mesh, topology=False)
            off = skelio.read_blend_shape(stage, mesh, smile, len(rest))
            if off is None:
                cells.append("no shape: still")
                continue
            a, b = to_face(rest, rig.frame), to_face(rest + off, rig.frame)
            r, t = attach.rigid_fit(a, b)
            cells.append(f"{np.linalg.norm(b - a, axis=1).max() / size:.3f} | "
                         f"{np.linalg.norm(a @ r.T + t - b, axis=1).max() / size:.0e} | "
                         f"{np.degrees(rotation_angle(r)):.1f} deg")
        low = cells[0] if "|" in cells[0] else f"{cells[0]} | — | —"
        print(f"| {smile} | {low} | {cells[1]} |")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--follow", action="store_true", help="measure how attached meshes follow; no timings")
    args = p.parse_args(argv)
    sys.path.insert(0, str(ROOT))
    import usdsmile  # noqa: F401  (registers the schema)

    if args.follow:
        with tempfile.TemporaryDirectory() as tmp:
            follow(Path(tmp))
        return 0

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        env = dict(os.environ, PYTHONPATH=str(ROOT), USDSMILE_CACHE_DIR=str(tmp / "cache"))
        faces = {"baseline (skin only)": tmp / "skin.usda", "13 attached meshes": tmp / "parts.usda"}
        for path in faces.values():
            shutil.copy(ROOT / "samples" / "ict_face.usda", path)
        strip_attachments(faces["baseline (skin only)"])
        usd = [sys.executable, "-m", "usdsmile"]
        best: dict[tuple[str, str], float] = {}
        for round_ in range(args.repeat + 1):  # round 0 fills the basis cache
            for name, face in faces.items():
                out = face.with_name(face.stem + "_knowing.usda")
                t = timed([*usd, "transfer", str(ROOT / "samples" / "hero.usda"), str(face), "--smile", "knowing",
                           "-o", str(out)], env)["seconds"]
                b = timed([*usd, "bake", str(out), "--smile", "knowing", "-o", str(face.with_name(face.stem + ".bake.usda"))],
                          env)["seconds"]
                if round_:
                    for step, s in (("transfer", t), ("bake", b)):
                        best[name, step] = min(best.get((name, step), s), s)
        base = "baseline (skin only)"
        print(f"{'':24s} {'transfer':>18s} {'bake (skel)':>18s}")
        for name in faces:
            cells = [f"{best[name, s]:.2f} s ({best[name, s] / best[base, s]:.2f}x)" for s in ("transfer", "bake")]
            print(f"{name:24s} {cells[0]:>18s} {cells[1]:>18s}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
