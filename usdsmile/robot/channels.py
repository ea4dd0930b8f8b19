"""What moves on a face, per smile, as functions of the smile's weight and of time.

Pure numpy. Channel names (the inputs a calibration file may combine, docs/robot.md):

* ``kp.LABEL.x|y|z``: a key point's coordinate in the head frame (the face frame: origin O,
  +X the subject's left, +Y up, +Z out of the face; head rotation removed), mesh units;
* ``param.LABEL.x|y|z``: the same displacement from neutral made unit-free (divided by the
  face's ``fapu`` unit of that key point and axis, usdsmile.core.params), 0 at neutral;
* ``head.pitch|yaw|roll``: the head rotation's rotation vector about the face frame's X, Y, Z,
  in degrees (the smile set's rotation scaled by the weight, as bake turns the head);
* ``gaze.L|R.pitch|yaw``: each pupil's direction from its eyeball centre, degrees: yaw =
  atan2(x, z) (+ toward the subject's left), pitch = atan2(y, hypot(x, z)) (+ up).

Key points, parameters and head angles are linear in the weight; gaze angles are not, and
their derivatives are taken in closed form. Time derivatives follow by the chain rule from
:func:`usdsmile.core.rates.envelope_at`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from usdsmile.core.rates import Placed, envelope_at

AXES = "xyz"
HEAD = ("head.pitch", "head.yaw", "head.roll")
EYES = {"L": "LH", "R": "RH"}


@dataclass(frozen=True)
class FaceMotion:
    """A face's smiles as straight lines in key-point space (what bake's motion() interpolates)."""

    labels: tuple[str, ...]
    neutral: np.ndarray  # (k, 3) head frame
    units: np.ndarray  # (k, 3) fapu unit of each coordinate
    deltas: Mapping[str, np.ndarray]  # smile -> (k, 3) apex displacement
    head: Mapping[str, np.ndarray]  # smile -> (3,) rotation vector, degrees
    eye_centres: Mapping[str, np.ndarray] = field(default_factory=dict)  # "L"/"R" -> (3,) head frame

    @property
    def names(self) -> tuple[str, ...]:
        kp = [f"kp.{l}.{a}" for l in self.labels for a in AXES]
        par = [f"param.{l}.{a}" for l in self.labels for a in AXES]
        gaze = [f"gaze.{s}.{x}" for s in self.eye_centres for x in ("pitch", "yaw")]
        return tuple(kp + par + list(HEAD) + gaze)

    def _linear(self, smile: str) -> tuple[np.ndarray, np.ndarray]:
        """(base, slope) of the linear channels (kp, param, head) for ``smile``."""
        d = np.asarray(self.deltas[smile], dtype=np.float64).reshape(-1)
        base = np.concatenate([self.neutral.reshape(-1), np.zeros(d.size), np.zeros(3)])
        slope = np.concatenate([d, (np.asarray(self.deltas[smile]) / self.units).reshape(-1),
                                np.asarray(self.head.get(smile, np.zeros(3)), dtype=np.float64)])
        return base, slope

    def along(self, smile: str, w) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(value, d/dw, d2/dw2) of every channel, (n, C) each, at weights ``w`` (n,) of ``smile``."""
        w = np.atleast_1d(np.asarray(w, dtype=np.float64))
        base, slope = self._linear(smile)
        val = base[None] + w[:, None] * slope[None]
        d1 = np.broadcast_to(slope, val.shape).copy()
        d2 = np.zeros_like(val)
        cols = [(val, d1, d2)]
        for side, centre in self.eye_centres.items():
            i = self.labels.index(EYES[side])
            p0 = self.neutral[i] - np.asarray(centre, dtype=np.float64)
            dp = np.asarray(self.deltas[smile][i], dtype=np.float64)
            cols.append(gaze_angles(p0[None] + w[:, None] * dp[None], dp))
        return tuple(np.concatenate([c[k] for c in cols], axis=1) for k in range(3))

    def rest(self) -> np.ndarray:
        """(C,) every channel at the neutral face."""
        any_smile = next(iter(self.deltas))
        return self.along(any_smile, [0.0])[0][0]

    def evaluate(self, pieces: Sequence[Placed], t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(value, velocity, acceleration) of every channel at times ``t`` (n,), seconds, per
        second: the placed envelopes must not overlap (a sequence's segments never do)."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        rest = self.rest()
        val = np.broadcast_to(rest, (len(t), len(rest))).copy()
        vel, acc = np.zeros_like(val), np.zeros_like(val)
        for p in pieces:
            rows = (t >= p.t0) & (t <= p.t_end)
            if not rows.any():
                continue
            w, dw, ddw = envelope_at(p, t[rows])
            g, g1, g2 = self.along(p.smile, w)
            val[rows] = g
            vel[rows] = g1 * dw[:, None]
            acc[rows] = g2 * (dw * dw)[:, None] + g1 * ddw[:, None]
        return val, vel, acc


def gaze_angles(d, dd) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(n, 2) gaze (pitch, yaw) in degrees of directions ``d`` (n, 3) moving at ``dd`` (3,) per
    unit weight, with their first and second derivatives with respect to the weight."""
    d = np.asarray(d, dtype=np.float64)
    x, y, z = d[:, 0], d[:, 1], d[:, 2]
    ex, ey, ez = (float(c) for c in dd)
    rho2 = x * x + z * z
    rho = np.sqrt(rho2)
    yaw = np.arctan2(x, z)
    n_yaw = z * ex - x * ez  # constant along the line
    yaw1 = n_yaw / rho2
    yaw2 = -n_yaw * 2.0 * (x * ex + z * ez) / (rho2 * rho2)
    pitch = np.arctan2(y, rho)
    rho1 = (x * ex + z * ez) / rho
    rho_2 = (ex * ex + ez * ez - rho1 * rho1) / rho
    a = rho * ey - y * rho1
    b = rho2 + y * y
    pitch1 = a / b
    pitch2 = (-y * rho_2 * b - a * 2.0 * (x * ex + y * ey + z * ez)) / (b * b)
    deg = 180.0 / np.pi
    return (np.stack([pitch, yaw], axis=1) * deg, np.stack([pitch1, yaw1], axis=1) * deg,
            np.stack([pitch2, yaw2], axis=1) * deg)


def head_quaternions(rotvec_deg) -> np.ndarray:
    """(n, 4) unit quaternions (w, x, y, z) of rotation vectors (n, 3) in degrees (w >= 0, as
    the USD bake's ``quat_from_matrix`` gives them)."""
    from usdsmile.core.rotation import from_rotvec, quat_from_matrix

    return quat_from_matrix(from_rotvec(np.radians(np.atleast_2d(np.asarray(rotvec_deg, dtype=np.float64)))))
