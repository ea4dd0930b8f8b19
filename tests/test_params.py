"""Property tests for the smile maths (pure numpy): both modes, rotation, degeneracy."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SAMPLES
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from usdsmile.core import params, rotation
from usdsmile.core.errors import DegenerateFaceError, KeyPointError
from usdsmile.core.keypoints_io import read
from usdsmile.core.model import PAPER_LABELS

L = PAPER_LABELS
TABLE4 = read(SAMPLES / "paper_table4.csv")
N0 = np.array([TABLE4.positions[l] for l in L])
N1 = np.array([TABLE4.smiling[l] for l in L])
# Table 4 has J.x = K.x = 0 exactly: a face for the paper mode must avoid exact zeros
# only where the fallback is not recorded, which measure() handles itself.

face_noise = arrays(np.float64, (20, 3), elements=st.floats(-0.6, 0.6))
smile_noise = arrays(np.float64, (20, 3), elements=st.floats(-3.0, 3.0))
scales = st.tuples(*[st.floats(0.2, 5.0)] * 3)
angles = st.tuples(*[st.floats(-45, 45)] * 3)
modes = st.sampled_from(["fapu", "paper"])


def close(a, b, rel=1e-9):
    scale = max(np.abs(b).max(), 1.0)
    return np.abs(a - b).max() <= rel * scale


@settings(max_examples=150, deadline=None)
@given(face_noise, smile_noise, modes)
def test_parameters_applied_back_to_the_face_reproduce_its_smile(noise, smile, mode):
    neutral = N0 + noise
    smiling = neutral + smile
    m = params.measure(L, neutral, smiling, mode=mode)
    back = params.apply(L, neutral, m.parameters, mode=mode, paper_fallbacks=m.paper_fallbacks)
    assert np.all(np.isfinite(m.parameters))
    assert close(back, smiling)


@settings(max_examples=150, deadline=None)
@given(face_noise, smile_noise, scales, modes)
def test_a_face_scaled_per_axis_about_o_gets_the_smile_scaled_the_same(noise, smile, s, mode):
    neutral = N0 + noise
    smiling = neutral + smile
    s = np.array(s)
    m = params.measure(L, neutral, smiling, mode=mode)
    on_scaled = params.apply(L, neutral * s, m.parameters, mode=mode, paper_fallbacks=m.paper_fallbacks)
    assert close(on_scaled, smiling * s)
    # and measuring on the scaled face gives the same parameters (unit-free)
    m2 = params.measure(L, neutral * s, smiling * s, mode=mode)
    assert m2.paper_fallbacks == m.paper_fallbacks
    assert np.allclose(m2.parameters, m.parameters, rtol=1e-9, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(face_noise, smile_noise, angles, st.sampled_from(["XYZ", "ZYX", "YXZ"]), modes)
def test_a_posed_smile_is_measured_with_its_head_rotation_removed(noise, smile, rot, order, mode):
    neutral = N0 + noise
    smiling = neutral + smile
    posed = rotation.pose(smiling, rot, order)
    m_posed = params.measure(L, neutral, posed, mode=mode, rotation=rot, rotation_order=order, posed=True)
    m_plain = params.measure(L, neutral, smiling, mode=mode)
    assert np.allclose(m_posed.parameters, m_plain.parameters, rtol=1e-9, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(angles, st.sampled_from(["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]))
def test_rotation_is_orthonormal_and_unpose_undoes_pose(rot, order):
    r = rotation.matrix(rot, order)
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(r), 1.0)
    assert np.allclose(rotation.unpose(rotation.pose(N1, rot, order), rot, order), N1, atol=1e-9)


def test_rotation_order_xyz_turns_about_x_first_like_usd_rotatexyz():
    from pxr import Gf

    rot = (-20.42, -10.82, 15.21)
    # USD: rotateXYZ = rotate about X, then Y, then Z (row vectors: v * Rx * Ry * Rz)
    m = Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(1, 0, 0), rot[0])) * \
        Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(0, 1, 0), rot[1])) * \
        Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(0, 0, 1), rot[2]))
    usd = np.array(m.ExtractRotationMatrix())  # row-vector matrix
    assert np.allclose(rotation.matrix(rot, "XYZ").T, usd, atol=1e-12)


def test_fapu_units_are_positive_and_named():
    units = params.face_units(L, N0)
    for name in ("ES", "MW", "IRISD", "EMS", "FD"):
        assert units[name] > 0, name
    assert units["MW"] == pytest.approx(38.56)
    assert units["ES"] == pytest.approx((8.09 + 18.62) / 2 + (8.40 + 18.37) / 2)


def test_paper_mode_records_near_zero_denominators_of_table4():
    m = params.measure(L, N0, N1, mode="paper")
    assert set(m.paper_fallbacks) == {"J.x", "K.x", "LD.y"}
    assert np.all(np.isfinite(m.parameters))


def test_paper_mode_can_refuse_near_zero_denominators_naming_the_key_point_and_axis():
    with pytest.raises(KeyPointError, match=r"LD\.y"):
        params.measure(L, N0, N1, mode="paper", on_near_zero="error")


@pytest.mark.parametrize("broken, unit", [
    (lambda p: p * 0.0, "ES"),
    (lambda p: np.where(np.isin(np.arange(20), [L.index(l) for l in "LE LG RE RG".split()])[:, None],
                        p * [1, 0, 1], p), "IRISD"),
    (lambda p: p * [1, 1, 0], "FD"),
])
def test_degenerate_faces_raise_naming_the_unit(broken, unit):
    with pytest.raises(DegenerateFaceError, match=unit):
        params.face_units(L, broken(N0.copy()))


def test_non_finite_inputs_are_refused_never_propagated():
    bad = N1.copy()
    bad[3, 1] = np.nan
    with pytest.raises(KeyPointError, match="RA"):
        params.measure(L, N0, bad)
    with pytest.raises(KeyPointError, match="RA"):
        params.apply(L, N0, np.where(np.isnan(bad), np.inf, 0.0))


def test_duplicated_labels_are_refused():
    labels = list(L)
    labels[1] = "LA"
    with pytest.raises(KeyPointError, match="LA"):
        params.face_units(labels, N0)


@settings(max_examples=50, deadline=None)
@given(face_noise)
def test_paper_and_fapu_agree_on_the_smiling_points_for_the_same_smile(noise):
    neutral = N0 + noise
    smiling = N1 + noise
    for mode in ("fapu", "paper"):
        m = params.measure(L, neutral, smiling, mode=mode)
        assert close(params.apply(L, neutral, m.parameters, mode=mode, paper_fallbacks=m.paper_fallbacks),
                     smiling)
