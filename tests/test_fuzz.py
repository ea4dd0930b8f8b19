"""Property fuzzing of the pure parsers and maths: any input gives a result or a UsdSmileError.

Over 10,000 hypothesis cases in all (counted and checked by the last test), on the
key-point parsers, the smile parameters, rotations, the face frame, the catalogue and
the bake timing spec. Nothing may escape as another exception type (ValueError,
IndexError, OverflowError, a scipy error...): the command line would print
"internal error" for it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from usdsmile.core import catalogue, frame, keypoints_io, params, rotation, timing
from usdsmile.core.errors import UsdSmileError
from usdsmile.core.model import PAPER_LABELS, ROTATION_ORDERS

COUNT: dict[str, int] = {}


def fuzz(n: int):
    return settings(max_examples=n, deadline=None, database=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                           HealthCheck.data_too_large])


def _tally(name: str) -> None:
    COUNT[name] = COUNT.get(name, 0) + 1


def _only_our_errors(fn, *args, **kwargs):
    try:
        return fn(*args, **kwargs)
    except UsdSmileError as exc:
        assert "\n" not in str(exc), str(exc)
        return None


# ------------------------------------------------------------------ values that break things
NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-10 ** 6, 10 ** 6),
    st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, 1e308, 5e-324, 1e12, 1e13]),
)
HUGE = int("9" * 4300)  # the most digits int() still takes; a JSON number of 4,301 digits raises
WEIRD_INTS = st.one_of(st.integers(-10, 10 ** 6), st.integers(), st.integers(-2 ** 70, 2 ** 70),
                       st.sampled_from([2 ** 31 - 1, 2 ** 31, -2 ** 63, 10 ** 30, HUGE]))
WEIRD_TEXT = st.one_of(
    st.text(max_size=12),
    st.sampled_from(["\u00b2", "--1", "-", "+1", " 7 ", "1e3", "0x10", "\u0663", "\u00bd", "nan", "inf",
                     "-inf", "1_000", "9" * 4301, "-" + "9" * 5000, "", " ", "\x00", "NaN", "1e400"]),
)
LABELS = st.sampled_from(list(PAPER_LABELS) + ["O", "ZZ", "Nose", "", " LA", "L A", "1x", "Rotate", "é"])
INTERESTING = [None, True, False, 0, 3, -3, 3.5, "336", "\u00b2", "--1", " 7 ", "-0", HUGE, 2 ** 31, 2 ** 31 - 1,
               [1, 2, 3], [1, 2], [], ["nan", 0, 0], [1e300, 0, 0], [1, 2, 3, 4], ["1", "2", "3"], [True, 0, 0],
               {"vertex": 5}, {"vertex": "\u00b2"}, {"vertex": HUGE}, {"vertex": None}, {"vertex": [1]},
               {"position": [1, 2, 3]}, {"position": "x"}, {"position": [HUGE, 0, 0]}, {"meaning": "x"}, {},
               "x", "", float("nan"), float("inf"), -1e308, {"keypoints": {}}, [[1, 2, 3]]]
JSON_VALUE = st.one_of(st.sampled_from(INTERESTING), NUMBERS, WEIRD_INTS, st.text(max_size=6))
PROFILE_TEXT = (Path(__file__).resolve().parents[1] / "samples/source/keypoints_mediapipe468.json").read_text()


def _dumps(doc) -> str:
    return json.dumps(doc, allow_nan=True)


@st.composite
def keypoint_json(draw):
    kind = draw(st.sampled_from(["wrapped", "flat", "raw", "mutated", "mutated"]))
    if kind == "raw":
        return draw(st.text(max_size=120))
    if kind == "mutated":  # a real profile with a few characters changed
        text = PROFILE_TEXT
        for _ in range(draw(st.integers(1, 4))):
            i = draw(st.integers(0, len(text) - 1))
            text = text[:i] + draw(st.sampled_from(["", "\"", "}", "{", ",", "-", "9" * 40, "\u00b2", "e999",
                                                     "null", "[", "]", ":"])) + text[i + draw(st.integers(0, 3)):]
        return text
    entries = draw(st.dictionaries(LABELS | st.text(max_size=4), JSON_VALUE, max_size=6))
    body = {"keypoints": entries} if kind == "wrapped" else dict(entries)
    if draw(st.booleans()):
        body["rotation"] = draw(JSON_VALUE)
    if draw(st.booleans()):
        body["rotation_order"] = draw(st.sampled_from(list(ROTATION_ORDERS)) | JSON_VALUE)
    text = _dumps(body)
    if draw(st.booleans()):  # the same key twice, as a hand-edited file has it
        text = text.replace('"LB"', '"LA"')
    return text.replace('"9999', "9999") if draw(st.booleans()) else text


@fuzz(2500)
@given(keypoint_json(), st.booleans())
def test_json_keypoint_files(text, custom):
    _tally("keypoints_json")
    _check_table(_only_our_errors(keypoints_io.parse_json, text, file="f.json", allow_custom=custom))


def _check_table(table) -> None:
    """What a key-point table a parser accepted must be: unique labels, finite 3-vectors, indices >= 0."""
    if table is not None:
        assert table.labels and len(set(table.labels)) == len(table.labels)
        for p in list(table.positions.values()) + ([table.rotation] if table.rotation is not None else []):
            assert p.shape == (3,) and np.isfinite(p).all()
        assert all(v is None or (isinstance(v, int) and v >= 0) for v in table.vertices.values())


CELL = st.one_of(st.sampled_from(["\u00b2", "--1", " 7 ", "1e3", "nan", "inf", "9" * 4301, "", "\x00", "1e400", "-3",
                                  "0", "336", "1.5", '"', '"a,b"', "#", "Rotate", "rotation", "x"]),
                 NUMBERS.map(str), LABELS, st.text(max_size=5))
HEADERS = st.sampled_from(["label,vertex", "label,x,y,z", "label,X0,Y0,Z0,X1,Y1,Z1", "LABEL , Vertex", "x", ""])


TABLE4_TEXT = (Path(__file__).resolve().parents[1] / "samples/paper_table4.csv").read_text()


@st.composite
def keypoint_csv(draw):
    if draw(st.booleans()):  # the paper's Table 4 with a few characters changed
        text = TABLE4_TEXT
        for _ in range(draw(st.integers(1, 4))):
            i = draw(st.integers(0, len(text) - 1))
            text = text[:i] + draw(CELL | st.sampled_from(["\n", ",", "\n#", "\r"])) + text[i + draw(st.integers(0, 3)):]
        return text
    header = draw(HEADERS)
    width = header.count(",") + 1
    rows = draw(st.lists(st.lists(CELL, min_size=max(width - 2, 0), max_size=width), max_size=8))
    return "\n".join([header] + [",".join([draw(LABELS)] + r) for r in rows])


@fuzz(2500)
@given(keypoint_csv(), st.booleans())
def test_csv_keypoint_files(text, custom):
    _tally("keypoints_csv")
    _check_table(_only_our_errors(keypoints_io.parse_csv, text, file="f.csv", allow_custom=custom))


# ------------------------------------------------------------------ the smile maths
def arrays(rows=st.integers(0, 22), cols=st.sampled_from([3, 3, 3, 2, 4])):
    return st.tuples(rows, cols).flatmap(lambda shape: st.lists(
        st.lists(NUMBERS, min_size=shape[1], max_size=shape[1]), min_size=shape[0], max_size=shape[0]))


FACE = np.array([[7, 7, 6], [15, 12, 7], [23, 8, -3], [-7, 7, 6], [-15, 12, 7], [-23, 8, -3], [8, 0, -1],
                 [14, 5, 4], [19, 1, -2], [14, -3, 2], [-8, 0, -1], [-14, 5, 4], [-19, 1, -2], [-14, -3, 2],
                 [14, 2, 1], [-14, 2, 1], [19, -30, -5], [-19, -30, -5], [0, -29, 4], [0, -30, 3.7]], float)


@st.composite
def faces(draw):
    """Label lists (sometimes duplicated, custom or short) with points (sometimes broken)."""
    if draw(st.booleans()):
        labels = list(PAPER_LABELS)
        pts = FACE * draw(st.sampled_from([1.0, -1.0, 0.0, 1e-300, 1e300, 1e-12]))
        if draw(st.booleans()):
            i = draw(st.integers(0, 19))
            pts = pts.copy()
            pts[i, draw(st.integers(0, 2))] = draw(NUMBERS)
        if draw(st.booleans()):
            labels[draw(st.integers(0, 19))] = draw(LABELS)
        return labels, pts
    labels = draw(st.lists(LABELS, max_size=22))
    return labels, draw(arrays(rows=st.just(len(labels)) | st.integers(0, 22)))


@fuzz(700)
@given(faces())
def test_face_units(face):
    _tally("face_units")
    labels, pts = face
    units = _only_our_errors(params.face_units, labels, pts)
    if units is not None:
        assert all(math.isfinite(u) and u > 0 for u in units.values())


@fuzz(700)
@given(faces(), arrays(), st.sampled_from(["fapu", "paper", "other"]), st.booleans(),
       st.one_of(st.none(), arrays(rows=st.just(1)).map(lambda a: a[0] if a else [])),
       st.sampled_from(list(ROTATION_ORDERS) + ["xyz", "QQQ", ""]), st.sampled_from(["fallback", "error"]))
def test_measure(face, smiling, mode, posed, rot, order, near):
    _tally("measure")
    labels, neutral = face
    if len(smiling) == len(labels) and np.random.default_rng(len(labels)).random() < 0.5:
        smiling = np.asarray(neutral, dtype=float) * 1.01 if len(neutral) == len(labels) else smiling
    m = _only_our_errors(params.measure, labels, neutral, smiling, mode=mode, rotation=rot,
                         rotation_order=order, posed=posed, on_near_zero=near)
    if m is not None:
        assert np.isfinite(m.parameters).all()


@fuzz(700)
@given(faces(), arrays(), st.sampled_from(["fapu", "paper", "x"]),
       st.lists(st.sampled_from(["J.x", "K.y", "LA.w", "ZZ.x", "", ".", "J.", 3]), max_size=3))
def test_apply(face, parameters, mode, fallbacks):
    _tally("apply")
    labels, neutral = face
    out = _only_our_errors(params.apply, labels, neutral, parameters, mode=mode, paper_fallbacks=fallbacks)
    if out is not None:
        assert np.isfinite(out).all(), "apply gave non-finite key points without an error"


# ------------------------------------------------------------------ rotations, the face frame
ANGLES = st.one_of(st.lists(NUMBERS, min_size=0, max_size=4), st.just("xyz"), st.none(), NUMBERS)
ORDERS = st.sampled_from(list(ROTATION_ORDERS) + ["xyz", "XXY", "", "XYZW"]) | st.text(max_size=4)


@fuzz(900)
@given(ANGLES, ORDERS, arrays())
def test_rotation(angles, order, points):
    _tally("rotation")
    r = _only_our_errors(rotation.matrix, angles, order)
    if r is not None:
        assert np.allclose(r @ r.T, np.eye(3), atol=1e-9)
    posed = _only_our_errors(rotation.pose, points, angles, order)
    if posed is not None:
        back = _only_our_errors(rotation.unpose, posed, angles, order)
        assert back is not None


@fuzz(600)
@given(st.lists(NUMBERS, min_size=3, max_size=3), st.lists(st.lists(NUMBERS, min_size=9, max_size=9),
                                                        min_size=1, max_size=3))
def test_rotation_vectors_and_quaternions(vec, mats):
    _tally("rotvec")
    _only_our_errors(rotation.from_rotvec, vec)
    _only_our_errors(rotation.quat_from_matrix, mats)
    _only_our_errors(rotation.rotvec, mats[0])


@st.composite
def keypoint_dicts(draw):
    labels = draw(st.lists(LABELS, max_size=20, unique=True))
    if draw(st.booleans()):
        labels = sorted(set(labels) | {"LD", "RD", "LI", "RI"})
    values = {}
    for label in labels:
        kind = draw(st.integers(0, 9))
        if kind == 0:
            values[label] = draw(st.lists(NUMBERS, max_size=4))
        elif kind == 1:
            values[label] = draw(WEIRD_TEXT)
        else:
            base = FACE[PAPER_LABELS.index(label)] if label in PAPER_LABELS else np.zeros(3)
            values[label] = base * draw(st.sampled_from([1.0, 0.0, 1e300, 1e-300, -1.0]))
    return values


@fuzz(900)
@given(keypoint_dicts())
def test_frame_fit(points):
    _tally("frame")
    f = _only_our_errors(frame.fit, points)
    if f is not None:
        assert np.isfinite(f).all() and frame.orthonormality_error(f) < 1e-6


@fuzz(300)
@given(st.lists(NUMBERS, min_size=0, max_size=17), arrays())
def test_frame_transforms(matrix, points):
    _tally("frame")
    for fn in (frame.to_face, frame.to_mesh, frame.vectors_to_mesh):
        _only_our_errors(fn, points, matrix)
    _only_our_errors(frame.orthonormality_error, matrix)


# ------------------------------------------------------------------ catalogue and timing
NAMES = st.one_of(st.text(max_size=30), st.sampled_from(
    ["knowing", "Knowing smile", "17", "0", "33", "-1", "9" * 5000, "smile", "smile smile", "warm-smile",
     "\u00b2", "conspiratorial", "  ", "\x00", "KNOWING", "knowing smile smile"]), WEIRD_TEXT)


@fuzz(1000)
@given(NAMES, st.lists(NAMES, max_size=3))
def test_catalogue_resolve(name, extra):
    _tally("catalogue")
    rid = _only_our_errors(catalogue.resolve, name, extra)
    if rid is not None:
        assert catalogue.is_known(rid) or rid in extra
    _only_our_errors(catalogue.select, name, extra, file="f.usda")


SEGMENT = st.builds(lambda n, a, b, sep: f"{n}{sep}{a}-{b}" if sep else n, NAMES | st.sampled_from(
    ["knowing", "warm", "hearty"]), WEIRD_INTS.map(str) | WEIRD_TEXT, WEIRD_INTS.map(str) | WEIRD_TEXT,
    st.sampled_from([":", "", " : ", "::"]))
SPECS = st.one_of(st.lists(SEGMENT, max_size=4).map(",".join), st.text(max_size=40))
FRAMES = st.one_of(st.none(), st.builds(lambda a, b: f"{a}:{b}", WEIRD_INTS | WEIRD_TEXT, WEIRD_INTS | WEIRD_TEXT),
                   st.text(max_size=12), st.tuples(st.integers(-10, 10 ** 12), st.integers(-10, 10 ** 12)))
SECONDS = st.one_of(st.none(), NUMBERS, st.sampled_from([1e300, 1e9, -1.0, 0.0, 3600.0, 3600.5]))


@fuzz(1200)
@given(SPECS, FRAMES, NUMBERS | WEIRD_TEXT, st.one_of(st.none(), st.sampled_from(
    ["linear", "ease-in-out", "wobbly", ""]), st.text(max_size=8)), SECONDS, SECONDS)
def test_timing_spec(spec, frames, fps, curve, onset, offset):
    _tally("timing")
    _only_our_errors(timing.parse_smiles, spec)
    if isinstance(frames, str):
        _only_our_errors(timing.parse_frames, frames)
    _only_our_errors(timing.check_fps, fps)
    tl = _only_our_errors(timing.build, spec, frames=frames, fps=fps, curve=curve, onset=onset, offset=offset)
    if tl is not None:
        assert len(tl.frames) <= timing.MAX_FRAMES
        assert np.isfinite(tl.weights).all() and (tl.weights >= 0).all() and (tl.weights <= 1).all()


def test_zz_more_than_ten_thousand_cases_ran():
    total = sum(COUNT.values())
    print(f"\nfuzz cases: {total} ({', '.join(f'{k} {v}' for k, v in sorted(COUNT.items()))})")
    assert total >= 10_000, COUNT
