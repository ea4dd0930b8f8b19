"""The closed-form rates of the timing curves and envelopes (usdsmile.core.rates) and of the
gaze angles (usdsmile.robot.channels) agree with central finite differences; the continuous
envelope agrees with the bake's per-frame weights."""

from __future__ import annotations

import numpy as np
import pytest

from usdsmile.core import rates, timing
from usdsmile.robot import retime
from usdsmile.robot.channels import gaze_angles, head_quaternions


@pytest.mark.parametrize("name", list(timing.CURVES))
def test_curve_derivatives_match_finite_differences(name):
    u = np.linspace(0.013, 0.987, 97)
    u = u[np.abs(u - 0.5) > 1e-3]  # cubic's f'' jumps at 0.5
    h = 1e-5
    f, d1, d2 = rates.ease3(name, u)
    fp, fm = timing.ease(name, u + h), timing.ease(name, u - h)
    np.testing.assert_allclose(f, timing.ease(name, u), atol=0)
    np.testing.assert_allclose(d1, (fp - fm) / (2 * h), atol=1e-7)
    _, d1p, _ = rates.ease3(name, u + h)
    _, d1m, _ = rates.ease3(name, u - h)
    np.testing.assert_allclose(d2, (d1p - d1m) / (2 * h), atol=1e-5)


def test_velocity_steps_name_the_curves_that_jump():
    steps = {name: rates.velocity_steps(name) for name in timing.CURVES}
    assert steps["linear"] == (1.0, 1.0)
    assert steps["ease-in"] == (0.0, 2.0) and steps["ease-out"] == (2.0, 0.0)
    for smooth in ("ease-in-out", "smootherstep", "cubic", "sine"):
        assert steps[smooth] == pytest.approx((0.0, 0.0), abs=1e-12)


@pytest.mark.parametrize("curve", ["ease-in-out", "smootherstep", "sine", "ease-out"])
def test_envelope_is_the_bakes_weights_at_frames_and_its_rates_are_its_derivatives(curve):
    fps = 24.0
    tl = timing.build("knowing:3-40", frames=(1, 48), fps=fps, curve=curve)
    placed = retime.spans(tl)[0].placed(fps)  # the segment as the trajectory and Live Link bakes place it
    w, dw, ddw = rates.envelope_at(placed, tl.times)
    np.testing.assert_allclose(w, tl.weights[:, 0], atol=1e-12)
    t = np.linspace(0.01, placed.t_end + 0.2, 400)
    edges = np.array([placed.t0, placed.t0 + placed.onset, placed.t0 + placed.onset + placed.hold, placed.t_end])
    t = t[np.min(np.abs(t[:, None] - edges[None]), axis=1) > 1e-3]
    h = 1e-6
    w0, dw0, ddw0 = rates.envelope_at(placed, t)
    np.testing.assert_allclose(dw0, (rates.envelope_at(placed, t + h)[0] - rates.envelope_at(placed, t - h)[0]) / (2 * h),
                               atol=1e-5)
    np.testing.assert_allclose(ddw0, (rates.envelope_at(placed, t + h)[1] - rates.envelope_at(placed, t - h)[1]) / (2 * h),
                               atol=1e-3)
    assert np.abs(ddw0).max() > 1.0  # it does accelerate


def test_gaze_angle_derivatives_match_finite_differences():
    rng = np.random.default_rng(3)
    for _ in range(20):
        d0 = rng.normal(size=3) * 0.3 + np.array([0, 0, 1.2])
        dd = rng.normal(size=3) * 0.4
        w = np.linspace(0.0, 1.0, 11)
        h = 1e-6
        ang, d1, d2 = gaze_angles(d0[None] + w[:, None] * dd[None], dd)
        ap = gaze_angles(d0[None] + (w + h)[:, None] * dd[None], dd)
        am = gaze_angles(d0[None] + (w - h)[:, None] * dd[None], dd)
        np.testing.assert_allclose(d1, (ap[0] - am[0]) / (2 * h), atol=1e-5)
        np.testing.assert_allclose(d2, (ap[1] - am[1]) / (2 * h), atol=1e-4)
    # looking straight ahead is (0, 0); toward +X is a positive yaw, toward +Y a positive pitch
    ang, _, _ = gaze_angles(np.array([[0.0, 0, 1], [1.0, 0, 1], [0.0, 1, 1]]), np.zeros(3))
    np.testing.assert_allclose(ang, [[0, 0], [0, 45], [45, 0]], atol=1e-12)


def test_head_quaternions_are_the_rotation_vectors():
    from usdsmile.core.rotation import from_rotvec, quat_from_matrix

    v = np.array([[0.0, 0, 0], [-4.0, 7.0, 3.0], [30.0, -20.0, 10.0]])
    q = head_quaternions(v)
    np.testing.assert_allclose(q, quat_from_matrix(from_rotvec(np.radians(v))), atol=1e-12)
