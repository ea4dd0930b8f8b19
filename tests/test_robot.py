"""``usdsmile bake --as trajectory``: robot-face trajectories (docs/robot.md).

Real stages (the hero and the ICT sample), the real calibration sample (samples/robot12.yaml),
rosbag2 folders written and read back with the ``rosbags`` package."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from usdsmile.bake import bake
from usdsmile.cli import main

ROOT = Path(__file__).resolve().parent.parent
ROBOT12 = ROOT / "samples" / "robot12.yaml"
JOINTS = ["brow_left", "brow_right", "lid_left", "lid_right", "lip_corner_left", "lip_corner_right", "jaw",
          "eyes_pan", "eyes_tilt", "neck_pan", "neck_tilt", "neck_roll"]


def load(base: Path):
    doc = json.loads(base.with_name(base.name + ".json").read_text())
    msg = json.loads(base.with_name(base.name + ".joint_trajectory.json").read_text())
    pts = msg["points"]
    t = np.array([p["time_from_start"]["sec"] + p["time_from_start"]["nanosec"] * 1e-9 for p in pts])
    q, v, a = (np.array([p[k] for p in pts]) for k in ("positions", "velocities", "accelerations"))
    return doc, msg, t, q, v, a


def limits(doc):
    acts = doc["calibration"]["actuators"]
    return {k: np.array([x[k] for x in acts]) for k in ("home", "min", "max", "max_velocity", "max_acceleration")}


def assert_within_limits(doc, t, q, v, a):
    lim = limits(doc)
    assert np.all(np.diff(t) > 0), "time is monotonic"
    np.testing.assert_allclose(np.diff(t), 1.0 / doc["rate"], atol=2e-9)  # fixed rate (nanosecond rounding)
    assert np.all(q >= lim["min"]) and np.all(q <= lim["max"])
    assert np.all(np.abs(v) <= lim["max_velocity"] * (1 + 1e-9))
    assert np.all(np.abs(a) <= lim["max_acceleration"] * (1 + 1e-9))
    np.testing.assert_array_equal(q[0], lim["home"])
    np.testing.assert_array_equal(q[-1], lim["home"])
    np.testing.assert_array_equal(v[[0, -1]], 0.0)


def hermite_error(doc, t, q, v, a) -> float:
    """Largest |integral of the velocities - positions| / range, integrating each interval with
    the velocities and accelerations at its ends (Hermite's rule: exact for cubic velocities)."""
    lim = limits(doc)
    h = np.diff(t)[:, None]
    steps = h * (v[1:] + v[:-1]) / 2 + h * h / 12 * (a[:-1] - a[1:])
    integral = q[0] + np.vstack([np.zeros_like(q[0]), np.cumsum(steps, axis=0)])
    return float((np.abs(integral - q) / (lim["max"] - lim["min"])).max())


@pytest.fixture(scope="module")
def hero_knowing(tmp_path_factory):
    base = tmp_path_factory.mktemp("robot") / "hero_knowing"
    result = bake(ROOT / "samples" / "hero.usda", "knowing", as_="trajectory", calibration=ROBOT12, out=base)
    return base, result


def test_the_rosbag_holds_the_message_written(hero_knowing):
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_typestore

    base, result = hero_knowing
    doc, msg, t, q, v, a = load(base)
    bag = base.with_name(base.name + ".rosbag2")
    assert sorted(result.written) == sorted(str(p) for p in (base.with_name(base.name + ".json"),
                                                              base.with_name(base.name + ".joint_trajectory.json"), bag))
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:  # rosbags' own reader, not ours
        rows = [(c.topic, c.msgtype, store.deserialize_cdr(raw, c.msgtype)) for c, _, raw in reader.messages()]
    assert len(rows) == 1
    topic, msgtype, m = rows[0]
    assert (topic, msgtype) == ("/usdsmile/joint_trajectory", "trajectory_msgs/msg/JointTrajectory")
    assert list(m.joint_names) == msg["joint_names"] == JOINTS
    assert len(m.points) == len(msg["points"]) == len(t) > 90
    np.testing.assert_array_equal(np.array([p.positions for p in m.points]), q)
    np.testing.assert_array_equal(np.array([p.velocities for p in m.points]), v)
    np.testing.assert_array_equal(np.array([p.accelerations for p in m.points]), a)
    assert [(p.time_from_start.sec, p.time_from_start.nanosec) for p in m.points] == \
        [(p["time_from_start"]["sec"], p["time_from_start"]["nanosec"]) for p in msg["points"]]
    assert np.abs(q).max(axis=0)[[0, 1, 2, 4, 7, 9]].min() > 1.0  # brows, lids, lips, eyes, neck move


def test_no_sample_exceeds_a_limit_and_it_starts_and_ends_at_home(hero_knowing):
    base, result = hero_knowing
    doc, msg, t, q, v, a = load(base)
    assert_within_limits(doc, t, q, v, a)
    assert doc["retimed"] == [] and doc["calibration"]["clamped"] == []


def test_channels_hold_the_smile_head_and_gaze(hero_knowing):
    from usdsmile.core import rotation
    from usdsmile.usd import usdio

    base, _ = hero_knowing
    doc = load(base)[0]
    rig = usdio.read_rig(usdio.open_stage(ROOT / "samples" / "hero.usda"))
    s = rig.smiles["knowing"]
    apex = doc["times"].index(min(doc["times"], key=lambda x: abs(x - 0.75)))  # inside the hold
    params = np.array(doc["parameters"]["values"][apex])
    np.testing.assert_allclose(params, s.parameters, atol=1e-9)  # the set's unit-free parameters
    assert np.abs(np.array(doc["parameters"]["values"][0])).max() == 0.0
    q = rotation.quat_from_matrix(rotation.matrix(s.rotation, s.rotation_order))[0]
    np.testing.assert_allclose(doc["head"]["quaternion"][apex], q, atol=1e-12)
    kp = np.array(doc["keypoints"]["values"])
    vel = np.array(doc["keypoints"]["velocities"])
    dt = 1.0 / doc["rate"]
    fd = (kp[2:] - kp[:-2]) / (2 * dt)
    assert np.abs(vel[1:-1] - fd).max() < 0.05 * np.abs(vel).max()  # analytic vs central differences
    yaw = np.array(doc["gaze"]["L"]["values"])[:, 1]
    assert abs(yaw[apex] - yaw[0]) > 1.0  # knowing turns the eyes


def test_integrating_the_velocities_gives_the_positions(tmp_path):
    """Samples on the frame grid (25 fps, 100 Hz) and a curve with continuous acceleration."""
    base = tmp_path / "k"
    bake(ROOT / "samples" / "hero.usda", "knowing", as_="trajectory", calibration=ROBOT12, out=base, fps=25,
         rate=100, curve="smootherstep")
    doc, msg, t, q, v, a = load(base)
    assert hermite_error(doc, t, q, v, a) <= 1e-6


def test_the_velocities_integrate_exactly_to_the_positions_with_clamping_on_the_ict_face():
    """The closed-form velocity (clamped: 0 where the position is held at a limit), integrated
    adaptively between the samples, gives the sampled positions: ease-in-out, off-grid samples."""
    import yaml
    from scipy.integrate import quad_vec

    from usdsmile import bake_trajectory as bt
    from usdsmile.motion import timeline
    from usdsmile.robot import calibration, retime
    from usdsmile.robot import trajectory as tr
    from usdsmile.usd import usdio

    stage = usdio.open_stage(ROOT / "samples" / "ict_face.usda")
    rig = usdio.read_rig(stage)
    tl = timeline(rig, "duchenne", None, 24.0, None, None, None)
    model = bt.face_motion(stage, rig, tl)
    data = yaml.safe_load(ROBOT12.read_text())
    data["actuators"]["lip_corner_left"]["gain"] = 150  # drives it past its max
    lim = bt.limits(calibration.parse(data, "clamping.yaml"), model)
    sol = tr.solve(model, retime.spans(tl), tl.end - tl.start, tl.fps, 20, lim)
    assert [c["actuator"] for c in sol.clamped] == ["lip_corner_left"]
    rest, pieces = model.rest(), [s.placed(sol.fps) for s in sol.plan]

    def velocity(t):
        val, v, a = model.evaluate(pieces, [t])
        return tr._joints(val, v, a, rest, lim)[1][0]

    q, t = sol.joints[0], sol.times
    err = max(float((np.abs(q[i] + quad_vec(velocity, t[i], t[i + 1], epsabs=1e-12)[0] - q[i + 1])
                     / (lim.hi - lim.lo)).max()) for i in range(len(t) - 1))
    assert err <= 1e-6
    assert np.abs(q[:, JOINTS.index("lip_corner_left")]).max() == 30.0  # held at its max


def test_tight_limits_retime_the_movement_and_say_so(tmp_path, capsys):
    import yaml

    cal = yaml.safe_load(ROBOT12.read_text())
    cal["actuators"]["neck_pan"].update(max_velocity=5.0, max_acceleration=20.0)
    path = tmp_path / "slow_neck.yaml"
    path.write_text(yaml.safe_dump(cal, sort_keys=False))
    base = tmp_path / "slow"
    code = main(["bake", str(ROOT / "samples" / "hero.usda"), "--smile", "knowing", "--as", "trajectory",
                 "--calibration", str(path), "--fps", "25", "--rate", "100", "--curve", "smootherstep", "-o", str(base)])
    err = capsys.readouterr().err
    assert code == 0
    doc, msg, t, q, v, a = load(base)
    assert {r["phase"] for r in doc["retimed"]} == {"onset", "offset"}
    assert all("neck_pan" in r["because"] for r in doc["retimed"])
    assert err.count("re-timed knowing") == 2 and "neck_pan" in err
    assert doc["frames"][1] > 48 and t[-1] > 47 / 25
    assert_within_limits(doc, t, q, v, a)
    j = JOINTS.index("neck_pan")
    assert np.abs(v[:, j]).max() > 0.95 * 5.0  # it now moves as fast as it may
    assert hermite_error(doc, t, q, v, a) <= 1e-6


@pytest.fixture(scope="module")
def two_sets(tmp_path_factory):
    """A copy of the hero with a second smile set, warm (unless the hero has one already)."""
    from usdsmile.usd import rigwrite, usdio

    path = tmp_path_factory.mktemp("seq") / "hero.usda"
    shutil.copy(ROOT / "samples" / "hero.usda", path)
    stage = usdio.open_stage(path)
    rig = usdio.read_rig(stage)
    if "warm" not in rig.smiles:
        knowing = rig.smiles["knowing"]
        warm = knowing.with_(name="warm", parameters=knowing.parameters * np.array([0.6, 1.4, 1.0]),
                             rotation=np.array([3.0, -5.0, -2.0]), smiling=None)
        rigwrite.write_smile_set(stage.GetPrimAtPath(rig.path), warm)
        stage.GetRootLayer().Save()
    return path


@pytest.mark.parametrize("library", [False, True], ids=["own sets", "library sets"])
def test_a_sequence_exports_continuously(two_sets, tmp_path, library):
    base = tmp_path / "seq"
    face = ROOT / "samples" / "hero.usda" if library else two_sets  # --library: the measured library's sets
    bake(face, "knowing:1-24,warm:25-60", as_="trajectory", calibration=ROBOT12, out=base, library=library)
    doc, msg, t, q, v, a = load(base)
    assert_within_limits(doc, t, q, v, a)
    lim = limits(doc)
    h = 1.0 / doc["rate"]
    # continuity: no step in position or velocity anywhere (mean-value bounds of the limits)
    assert np.all(np.abs(np.diff(q, axis=0)) <= lim["max_velocity"] * h * (1 + 1e-9))
    assert np.all(np.abs(np.diff(v, axis=0)) <= lim["max_acceleration"] * h * (1 + 1e-6))
    knowing, warm = doc["segments"]
    assert (knowing["smile"], warm["smile"]) == ("knowing", "warm") and knowing["end"] < warm["start"]
    t_end, t_start = (knowing["end"] - 1) / doc["fps"], (warm["start"] - 1) / doc["fps"]
    between = (t >= t_end) & (t <= t_start)
    np.testing.assert_array_equal(q[between], np.broadcast_to(lim["home"], q[between].shape))
    np.testing.assert_array_equal(v[between], 0.0)
    near = (t > t_end - 0.05) & (t < t_start + 0.05)  # velocities tend to 0 at both sides of the boundary
    assert np.abs(v[near]).max() <= (lim["max_acceleration"] * 0.05).max()
    during = lambda seg: (t > (seg["start"] - 1) / doc["fps"]) & (t < (seg["end"] - 1) / doc["fps"])  # noqa: E731
    assert np.abs(q[during(knowing)]).max() > 1.0 and np.abs(q[during(warm)]).max() > 1.0
    if not library:
        neck = JOINTS.index("neck_pan")
        assert np.sign(q[during(knowing), neck].sum()) != np.sign(q[during(warm), neck].sum())  # two sets


def test_the_ict_face_exports(tmp_path):
    base = tmp_path / "ict"
    result = bake(ROOT / "samples" / "ict_face.usda", "duchenne", as_="trajectory", calibration=ROBOT12, out=base)
    doc, msg, t, q, v, a = load(base)
    assert_within_limits(doc, t, q, v, a)
    assert set(doc["gaze"]) == {"L", "R"} and result.report["samples"] == len(t)
    for name in ("lip_corner_left", "lip_corner_right", "lid_left"):
        assert np.abs(q[:, JOINTS.index(name)]).max() > 2.0  # Duchenne: cheeks raise the lids, lips rise


def test_without_a_calibration_only_the_channels_are_written(tmp_path):
    base = tmp_path / "plain"
    result = bake(ROOT / "samples" / "hero.usda", "knowing", as_="trajectory", out=base, rate=30)
    assert result.written == [str(tmp_path / "plain.json")]
    doc = json.loads((tmp_path / "plain.json").read_text())
    assert doc["format"] == "usdsmile.trajectory" and doc["rate"] == 30 and "calibration" not in doc
    assert len(doc["times"]) == math.ceil(47 / 24 * 30) + 1  # 1:48 is 47 frame intervals at 24 fps
    assert doc["times"][-1] >= 47 / 24


def test_a_second_export_replaces_the_bag_and_a_folder_that_is_no_bag_is_refused(tmp_path, capsys):
    from usdsmile.robot import rosbag

    base = tmp_path / "again" / "r"
    base.parent.mkdir()
    bag = base.with_name("r.rosbag2")
    bake(ROOT / "samples" / "hero.usda", "knowing", as_="trajectory", calibration=ROBOT12, out=base)
    before = rosbag.read(bag)
    bake(ROOT / "samples" / "hero.usda", "knowing", as_="trajectory", calibration=ROBOT12, out=base, rate=25)
    after = rosbag.read(bag)
    assert len(after) == 1 and len(after[0][3].points) < len(before[0][3].points)  # 25 Hz now
    assert not [p for p in bag.parent.iterdir() if p.name.startswith(".")]  # no temporary left
    (tmp_path / "x.rosbag2").mkdir()
    (tmp_path / "x.rosbag2" / "keep.txt").write_text("mine")
    code = main(["bake", str(ROOT / "samples" / "hero.usda"), "--smile", "knowing", "--as", "trajectory",
                 "--calibration", str(ROBOT12), "-o", str(tmp_path / "x")])
    assert code == 1 and "is not a rosbag2 folder" in capsys.readouterr().err
    assert sorted(p.name for p in (tmp_path / "x.rosbag2").iterdir()) == ["keep.txt"]
    assert not list(tmp_path.glob("x.*json"))


BAD = {
    "unknown key point": ("actuators:\n  brow:\n    input: {param.ZZ.y: 1}\n    gain: 1\n    home: 0\n    min: -1\n"
                          "    max: 1\n    max_velocity: 1\n    max_acceleration: 1\n", "unknown key point 'ZZ'", "brow"),
    "min > max": ("actuators:\n  jaw:\n    input: param.K.y\n    gain: 1\n    home: 0\n    min: 5\n    max: -5\n"
                  "    max_velocity: 1\n    max_acceleration: 1\n", "min 5 is greater than max -5", "jaw"),
    "zero range": ("actuators:\n  jaw:\n    input: param.K.y\n    gain: 1\n    home: 2\n    min: 2\n    max: 2\n"
                   "    max_velocity: 1\n    max_acceleration: 1\n", "zero range", "jaw"),
    "bad yaml": ("actuators:\n  jaw: [1, 2\n", "not valid YAML at line", None),
    "duplicate actuator": ("actuators:\n  jaw: {input: head.yaw, gain: 1, home: 0, min: -1, max: 1, max_velocity: 1, "
                           "max_acceleration: 1}\n  jaw: {input: head.yaw, gain: 1, home: 0, min: -1, max: 1, "
                           "max_velocity: 1, max_acceleration: 1}\n", "duplicate key 'jaw'", None),
    "home outside": ("actuators:\n  neck:\n    input: head.yaw\n    gain: 1\n    home: 9\n    min: -5\n    max: 5\n"
                     "    max_velocity: 1\n    max_acceleration: 1\n", "home 9 lies outside [-5, 5]", "neck"),
    "no velocity": ("actuators:\n  neck:\n    input: head.yaw\n    gain: 1\n    home: 0\n    min: -5\n    max: 5\n"
                    "    max_velocity: 0\n    max_acceleration: 1\n", "max_velocity must be > 0", "neck"),
}


@pytest.mark.parametrize("case", list(BAD))
def test_a_bad_calibration_is_one_line_naming_file_and_actuator(case, tmp_path, capsys):
    text, message, actuator = BAD[case]
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    base = tmp_path / "out"
    code = main(["bake", str(ROOT / "samples" / "hero.usda"), "--smile", "knowing", "--as", "trajectory",
                 "--calibration", str(path), "-o", str(base)])
    err = capsys.readouterr().err.strip()
    assert code == 1
    assert len(err.splitlines()) == 1 and str(path) in err and message in err, err
    if actuator:
        assert f"{path}:actuators.{actuator}" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.yaml"]  # nothing written


def test_default_outputs_of_a_file_inside_a_package_go_beside_the_package(tmp_path):
    from usdsmile.bake import default_output
    from usdsmile.bake_livelink import output as livelink_output
    from usdsmile.bake_trajectory import outputs as trajectory_outputs
    from usdsmile.solve import default_stem

    inner = f"{tmp_path / 'pkg.usdz'}[face.usda]"
    assert default_output(inner) == tmp_path / "pkg.bake.usda"
    assert trajectory_outputs(None, inner, True) == {
        "trajectory": tmp_path / "pkg.trajectory.json",
        "joint_trajectory": tmp_path / "pkg.trajectory.joint_trajectory.json",
        "rosbag2": tmp_path / "pkg.trajectory.rosbag2"}
    assert livelink_output(None, inner) == tmp_path / "pkg.livelink.csv"
    assert default_stem(inner, "knowing") == tmp_path / "pkg.knowing.arkit"
    assert default_output(tmp_path / "face.usda", "keypoints") == tmp_path / "face.bake.json"


def test_clamping_and_velocity_steps_are_said_on_stderr_and_a_dry_run_writes_nothing(tmp_path, capsys):
    import yaml

    cal = yaml.safe_load(ROBOT12.read_text())
    cal["actuators"]["lip_corner_left"].update(min=-1.0, max=1.0)  # the smile pulls it far past 1 deg
    path = tmp_path / "tight_lips.yaml"
    path.write_text(yaml.safe_dump(cal, sort_keys=False))
    args = ["bake", str(ROOT / "samples" / "hero.usda"), "--smile", "knowing", "--as", "trajectory",
            "--calibration", str(path), "--curve", "linear", "-o", str(tmp_path / "lips")]
    assert main([*args, "--dry-run"]) == 0
    dry = capsys.readouterr()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tight_lips.yaml"]  # nothing written
    assert dry.out.startswith("would write ")
    assert main(args) == 0
    err = capsys.readouterr().err
    doc, msg, t, q, v, a = load(tmp_path / "lips")
    j = JOINTS.index("lip_corner_left")
    assert np.abs(q[:, j]).max() == 1.0
    (c,) = [c for c in doc["calibration"]["clamped"] if c["actuator"] == "lip_corner_left"]
    assert (f"usdsmile bake: clamped lip_corner_left to its {c['limit']} on {c['samples']} samples" in err
            and c["samples"] > 0)
    steps = [ln for ln in err.splitlines() if "starts or stops with a velocity step" in ln]
    assert len(steps) == 2 and all(ln.startswith("usdsmile bake: warning: knowing (segment 1) ") for ln in steps)
    assert {"onset", "offset"} == {ln.split()[6] for ln in steps} and all("curve linear" in ln for ln in steps)
    assert dry.err == err  # the dry run says the same


def test_a_killed_writers_bag_folder_is_swept_and_the_bag_counts_as_published(tmp_path, monkeypatch, capsys):
    import subprocess
    import sys

    from usdsmile.core import atomic

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()  # a pid that has ended
    stale = tmp_path / f".r.rosbag2{atomic.TEMP_MARK}{dead}-0badf00d"
    (stale / "r.rosbag2").mkdir(parents=True)
    (stale / "r.rosbag2" / "r.rosbag2.db3").write_bytes(b"half a bag")
    assert atomic.is_temporary(stale)
    atomic.PUBLISHED.clear()
    bake(ROOT / "samples" / "hero.usda", "knowing", as_="trajectory", calibration=ROBOT12, out=tmp_path / "r")
    assert not stale.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert tmp_path / "r.rosbag2" in atomic.PUBLISHED
    # without the rosbags package a dry run refuses as the real run would, instead of promising the bag
    monkeypatch.setitem(sys.modules, "rosbags", None)
    monkeypatch.setitem(sys.modules, "rosbags.rosbag2", None)
    code = main(["bake", str(ROOT / "samples" / "hero.usda"), "--smile", "knowing", "--as", "trajectory",
                 "--calibration", str(ROBOT12), "-o", str(tmp_path / "q"), "--dry-run"])
    err = capsys.readouterr().err
    assert code != 0 and "writing a rosbag2 file needs the rosbags package" in err and len(err.strip().splitlines()) == 1
