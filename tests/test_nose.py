"""The nose's ridge (usdsmile.mesh.nose) found from the key points alone, on faces we did not
make (ICT-FaceKit identities, a renumbered copy) and ours, and no nose on a face that shows none."""

from __future__ import annotations

import numpy as np
import pytest

import ictskin as ictfaces
from conftest import SAMPLES
from usdsmile.core.frame import to_face
from usdsmile.mesh import nose
from usdsmile.usd import usdio


def _face(path):
    stage = usdio.open_stage(path)
    rig = usdio.read_rig(stage)
    mesh = usdio.read_mesh(stage, rig.mesh)
    return to_face(mesh.points, rig.frame), {l: rig.keypoints[l].neutral for l in rig.labels}, rig


@pytest.mark.parametrize("ids", [(), (3, -3, 3, 0, -3, 3), (-2.5, 0, 2, 0, 0, 0, 0, 0, 0, -2)],
                         ids=["generic", "plus3", "mixed"])
def test_the_tip_is_icts_nose_tip_landmark_and_the_ridge_runs_up_the_midline(tmp_path, ids):
    face = ictfaces.write_face(tmp_path / "f.usda", ids)
    pts, kp, rig = _face(face.path)
    lf = np.linalg.norm(kp["LF"] - kp["RF"])
    tip, bridge = nose.ridge(pts, kp)
    assert np.linalg.norm(tip - pts[int(ictfaces.kit()["landmarks68"][30])]) <= 0.02 * lf
    assert bridge[1] > tip[1] and bridge[2] < tip[2] and abs(bridge[0]) < 0.1 * lf
    held = nose.nose_static(pts, kp)
    assert 10 <= held.sum() <= 200  # a strip of the ridge, not the face
    assert np.abs(pts[held, 0]).max() <= nose.RIDGE_RADIUS * lf * 1.001
    lm = ictfaces.kit()["landmarks68"]
    assert not held[[int(lm[i]) for i in (31, 35, 48, 54)]].any()  # the alae's sides and the lip corners move


def test_a_renumbered_copy_holds_the_same_points(tmp_path):
    pts, kp, _ = _face(SAMPLES / "ict_face.usda")
    perm = np.random.default_rng(3).permutation(len(pts))
    held = nose.nose_static(pts, kp)
    np.testing.assert_array_equal(nose.nose_static(pts[perm], kp), held[perm])


def test_the_heros_nose_is_found_and_a_face_without_one_gets_none():
    pts, kp, _ = _face(SAMPLES / "hero.usda")
    lf = np.linalg.norm(kp["LF"] - kp["RF"])
    tip, _ = nose.ridge(pts, kp)
    assert np.linalg.norm(tip - pts[1]) <= 0.1 * lf  # MediaPipe's vertex 1 is its nose tip
    assert nose.nose_static(pts, kp).any()
    flat = pts.copy()
    mid = (np.abs(flat[:, 0]) < 0.3 * lf) & (flat[:, 1] < 0) & (flat[:, 1] > kp["J"][1])
    flat[mid, 2] = min(kp["J"][2], kp["LI"][2])  # a face with the nose planed off (a mask, a robot)
    assert nose.ridge(flat, kp) is None and not nose.nose_static(flat, kp).any()
    missing = {k: v for k, v in kp.items() if k != "J"}
    assert nose.ridge(pts, missing) is None
