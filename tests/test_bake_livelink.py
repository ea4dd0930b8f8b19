"""``usdsmile bake --as livelink``: a Live Link Face take of a smile's timeline, the face's own
ARKit blend shapes solved per sample (the ICT sample: ICT-FaceKit's shapes, a face we did not make)."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from usdsmile.bake import bake
from usdsmile.cli import main
from usdsmile.core import livelink

ROOT = Path(__file__).resolve().parent.parent
SAMPLES = ROOT / "samples"


@pytest.fixture(scope="module")
def turned_ict(tmp_path_factory):
    """A copy of the ICT sample (with its blend-shape sublayer) with a set ``warm``: duchenne
    turning the head and glancing left (head and eye columns to check)."""
    from usdsmile.usd import rigwrite, usdio

    folder = tmp_path_factory.mktemp("ict")
    shutil.copy(SAMPLES / "ict_face.usda", folder)
    shutil.copy(SAMPLES / "ict_face_arkit.usdc", folder)  # its blend shapes, which it sublayers
    path = folder / "ict_face.usda"
    stage = usdio.open_stage(path)
    rig = usdio.read_rig(stage)
    s = rig.smiles["duchenne"]
    p = np.array(s.parameters, dtype=np.float64)
    for label in ("LH", "RH"):
        p[s.labels.index(label)] = [0.04, 0.0, 0.0]  # both pupils toward the subject's left
    warm = s.with_(name="warm", parameters=p, rotation=np.array([-4.0, 7.0, 3.0]), smiling=None)
    rigwrite.write_smile_set(stage.GetPrimAtPath(rig.path), warm)
    stage.GetRootLayer().Save()
    return path


def test_the_take_is_the_solve_per_sample(turned_ict, tmp_path):
    from usdsmile.bake_livelink import scaled
    from usdsmile.core.rates import Placed, envelope_at
    from usdsmile.rigshapes import open_face
    from usdsmile.solve import solve_set

    out = tmp_path / "take.csv"
    result = bake(turned_ict, "warm", as_="livelink", rate=30, out=out)
    assert result.written == [str(out)]
    lines = out.read_text().splitlines()
    assert lines[0].split(",") == list(livelink.HEADER)
    rows = livelink.read(out)
    assert len(rows) == math.ceil(47 / 24 * 30) + 1 == result.report["samples"]
    assert all(r["BlendShapeCount"] == 61 for r in rows)
    assert [r["Timecode"] for r in rows[:3]] == ["00:00:00:00.000", "00:00:00:01.000", "00:00:00:02.000"]
    values = [c for c in livelink.VALUES]
    assert all(rows[0][c] == 0.0 for c in values) and all(rows[-1][c] == 0.0 for c in values)
    face = open_face(turned_ict)
    smile = face.rig.smiles["warm"]
    seg = result.segments[0]
    placed = Placed(smile.name, 0.0, (seg["apex"] - 1) / 24, (seg["hold_end"] - seg["apex"]) / 24,
                    (seg["end"] - seg["hold_end"]) / 24, seg["curve"], seg["offset_curve"])
    apex = solve_set(face, smile).channels
    hold = rows[int(round(((seg["apex"] + seg["hold_end"]) / 2 - 1) / 24 * 30))]  # inside the hold
    for channel, w in apex.items():
        assert hold[channel[0].upper() + channel[1:]] == pytest.approx(w, abs=1e-7)
    assert hold["MouthSmileLeft"] > 0.5 and hold["CheekSquintRight"] > 0.5
    k = 7  # on the onset
    w = float(envelope_at(placed, np.array([k / 30]))[0][0])
    assert 0.1 < w < 0.9
    mid = solve_set(face, scaled(smile, w)).channels
    for channel, v in mid.items():
        assert rows[k][channel[0].upper() + channel[1:]] == pytest.approx(v, abs=1e-7)
    assert rows[k]["MouthSmileLeft"] < hold["MouthSmileLeft"]
    # the head: the set's rotation (radians; pitch about X, yaw about Y, roll about Z) at the apex
    from usdsmile.core.rotation import matrix, rotvec

    r = rotvec(matrix(smile.rotation, smile.rotation_order))
    assert (hold["HeadPitch"], hold["HeadYaw"], hold["HeadRoll"]) == pytest.approx(tuple(r), abs=1e-7)
    assert hold["LeftEyeYaw"] > 0.01 and hold["RightEyeYaw"] > 0.01  # the glance to the left
    assert rows[0]["LeftEyeYaw"] == 0.0


def test_a_face_without_arkit_shapes_is_refused_in_one_line(tmp_path, capsys):
    code = main(["bake", str(SAMPLES / "hero.usda"), "--smile", "knowing", "--as", "livelink",
                 "-o", str(tmp_path / "x.csv")])
    err = capsys.readouterr().err.strip()
    assert code == 1 and len(err.splitlines()) == 1
    assert "has no ARKit blend shapes" in err and "hero.usda" in err
    assert not list(tmp_path.iterdir())


def test_calibration_is_for_trajectories_only(tmp_path, capsys):
    code = main(["bake", str(SAMPLES / "ict_face.usda"), "--smile", "duchenne", "--as", "livelink",
                 "--calibration", str(SAMPLES / "robot12.yaml"), "-o", str(tmp_path / "x.csv")])
    assert code == 2 and "--calibration goes with --as trajectory" in capsys.readouterr().err


def test_library_sets_solve_too(tmp_path):
    out = tmp_path / "warm.csv"
    result = bake(SAMPLES / "ict_face.usda", "warm", as_="livelink", rate=20, out=out, library=True)
    rows = livelink.read(out)
    assert result.report["solves"] > 5
    assert max(r["MouthSmileLeft"] for r in rows) > 0.2 and rows[0]["MouthSmileLeft"] == rows[-1]["MouthSmileLeft"] == 0


def test_solves_take_and_the_bakes_apex_agree_on_the_head_whatever_the_rotation_order(turned_ict, tmp_path):
    """Both write a head turn as its rotation vector's components, in radians; the set's Euler
    angles differ from those for every turn about more than one axis (here by ~0.2 deg)."""
    import json

    from usdsmile.core import livelink
    from usdsmile.core.rotation import matrix, rotvec
    from usdsmile.rigshapes import open_face
    from usdsmile.solve import solve_set

    face = open_face(turned_ict)
    warm = face.rig.smiles["warm"]
    code = main(["bake", str(turned_ict), "--smile", "warm", "--as", "livelink", "-o", str(tmp_path / "w.csv")])
    assert code == 0
    rows = livelink.read(tmp_path / "w.csv")
    apex = max(rows, key=lambda r: r["MouthSmileLeft"])
    head = solve_set(face, warm).head()
    for column in ("HeadPitch", "HeadYaw", "HeadRoll"):
        assert head[column] == pytest.approx(apex[column], abs=1e-6)
    assert abs(head["HeadYaw"] - np.radians(warm.rotation[1])) > 1e-3  # not the Euler angle
    for order in ("XYZ", "ZYX", "YXZ"):
        v = rotvec(matrix(warm.rotation, order))
        got = livelink.head_columns(warm.rotation, order)
        assert (got["HeadPitch"], got["HeadYaw"], got["HeadRoll"]) == pytest.approx(tuple(v), abs=1e-12)
    doc = json.loads(json.dumps(solve_set(face, warm.with_(rotation_order="ZYX")).to_json()))
    assert doc["head"]["HeadYaw"] == pytest.approx(rotvec(matrix(warm.rotation, "ZYX"))[1], abs=1e-9)
