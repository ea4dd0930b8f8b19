"""Films on the eyeballs (ICT's eye occlusion and lacrimal fluid, surface-attached meshes the
lids carry) slide over the eyeball as the lids do: transfer keeps each point no deeper in it
than on the neutral (usdsmile.mesh.eyeball.keep_no_deeper, applied where the one function
that computes surface offsets, usdsmile.usd.attachments.surface_offsets, computes them)."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
from ictfaces import ict_face

from usdsmile.core.frame import to_face
from usdsmile.mesh import attach, eyeball, shapes
from usdsmile.transfer import transfer
from usdsmile.usd import anatomy, attachments, usdio
from usdsmile.usd import skel as skelio

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]
FILMS = ("EyeOcclusionLeft", "EyeOcclusionRight", "LacrimalFluidLeft", "LacrimalFluidRight")
#: deeper in the eyeball than on the neutral by at most this (cm: 0.1 mm)
DEEPER = 1e-2


def _face(tmp_path, identity):
    if identity == "sample":
        path = tmp_path / "ict_face.usda"
        shutil.copy(ROOT / "samples" / "ict_face.usda", path)
        shutil.copy(ROOT / "samples" / "ict_face_arkit.usdc", tmp_path)  # its blend shapes (a sublayer)
        return path
    return ict_face(tmp_path, identity, smile=False)


@pytest.mark.parametrize("identity", ["sample", "wide"])
@pytest.mark.parametrize("smile", ["knowing", "paper_table4"])
def test_films_on_the_eyeball_go_no_deeper_into_it_than_on_the_neutral(tmp_path, identity, smile):
    path = _face(tmp_path, identity)
    transfer(ROOT / "samples" / "hero.usda", path, smile)
    stage = usdio.open_stage(path)
    rig = usdio.read_rig(stage)
    skin, size = usdio.read_mesh(stage, rig.mesh), shapes.face_size(rig)
    skin_off = skelio.read_blend_shape(stage, rig.mesh, smile, len(skin.points))
    balls = anatomy.eyeballs(stage, rig)
    assert len(balls) == 2
    atts = {a.mesh.rpartition("/")[2]: a for a in attachments.read_attachments(stage, rig)}
    carried, on_lid = 0.0, [0.0]
    for name in FILMS:
        att = atts[name]
        _, rest = attachments.skin_space_points(stage, rig, att.mesh, topology=False)
        m = attachments.to_skin(stage, rig.mesh, att.mesh)
        moved = rest + skelio.read_blend_shape(stage, att.mesh, smile, len(rest)) @ m[:3, :3]
        carried_by_lid = rest + attach.surface_offsets(att.binding, skin.points, skin_off)  # no eyeballs
        on = np.linalg.norm(att.binding.offsets, axis=1) <= attach.ROOT_DISTANCE * size  # go with the lid
        near = np.zeros(len(rest), dtype=bool)
        for ball in balls:
            before, after = ball.depth(to_face(rest, rig.frame)), ball.depth(to_face(moved, rig.frame))
            deeper = after - np.maximum(before, 0.0)
            worst = float(deeper[~on].max())
            on_lid[0] = max(on_lid[0], float(deeper[on].max()))
            assert worst <= DEEPER, f"{identity} {smile} {name}: {10 * worst:.2f} mm deeper than on the neutral"
            carried = max(carried, float((ball.depth(to_face(carried_by_lid, rig.frame))
                                          - np.maximum(before, 0))[~on].max()))
            near |= ~on & (-before < eyeball.FILM_BAND * ball.mean_radius()) & (
                np.linalg.norm(to_face(rest, rig.frame) - ball.centre, axis=1) < 1.6 * ball.mean_radius() * 1.2)
        # the points away from the eyeball, and those on the lid skin, move exactly as the lid
        # carries them (float32 shapes)
        assert (~near).any(), name
        assert np.abs(moved[~near] - carried_by_lid[~near]).max() < 1e-5 * size, name
    # without the push the lids would carry the films into the eyeball: the test can fail. (Not
    # on the wide face's open-mouth smile since the nose's ridge holds still: its lids alone now
    # carry the films 0.00 mm in, 1.5 mm before; there the test checks only that none goes deeper.)
    if (identity, smile) != ("wide", "paper_table4"):
        assert carried > 3 * DEEPER, f"{identity} {smile}: the lids alone carry the films only {10 * carried:.2f} mm in"
    if identity == "sample":  # validate's attachment-follows applies the same push (the same function)
        from conftest import run_cli

        proc = run_cli("validate", path)
        assert proc.returncode == 0 and "attachment-follows" not in proc.stdout, proc.stdout
    print(identity, smile, f"lids alone carry the films {10 * carried:.2f} mm deeper than on the neutral; "
          f"the points on the lid skin (which go with it) {10 * on_lid[0]:.2f} mm")


def test_keep_no_deeper_pushes_radially_and_leaves_far_points_alone():
    ball = eyeball.Eyeball.sphere([0.0, 0.0, 0.0], 1.0)
    rest = np.array([[0, 0, 1.0], [0, 0, 0.98], [0.0, 0.6, 0.8 * 1.05], [0, 0, 1.5]])
    moved = rest - [0, 0, 0.3]
    push = eyeball.keep_no_deeper([ball], rest, moved)
    out = moved + push
    depth = ball.depth(out)
    assert np.allclose(depth[:2], ball.depth(rest[:2]), atol=1e-12)  # on it and marginally inside: as deep
    assert np.allclose(np.cross(push[:2], moved[:2]), 0, atol=1e-12)  # along the ray
    assert 0 < np.linalg.norm(push[2]) and depth[2] <= ball.depth(rest[2:3])[0] + 1e-12  # in the band: out
    assert np.all(push[3] == 0)  # 0.5 radius out: untouched
