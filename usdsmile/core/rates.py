"""Rates of the timing curves: the easing curves of :mod:`usdsmile.core.timing` and their first
and second derivatives, and an envelope as a function of continuous time.

Pure numpy, no ``pxr``. A robot controller wants velocities and accelerations that are exact,
not finite differences of baked frames: each curve here is given with its derivatives in closed
form (tests/test_rates.py checks them against central differences), and :func:`envelope_at`
evaluates a smile's weight, its rate and its acceleration at any time of its segment.

A curve with ``f'(0) != 0`` or ``f'(1) != 0`` (``linear``, ``ease-in`` at its end,
``ease-out`` at its start) starts or stops with a velocity step: :func:`velocity_steps` says
so, since no finite acceleration produces one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usdsmile.core import timing


def _cubic_d(u):
    return np.where(u < 0.5, 12.0 * u * u, 3.0 * (2.0 - 2.0 * u) ** 2)


def _cubic_dd(u):
    return np.where(u < 0.5, 24.0 * u, -12.0 * (2.0 - 2.0 * u))


#: name -> (f', f'') of :data:`usdsmile.core.timing.CURVES`, over u in [0, 1]
DERIVATIVES = {
    "linear": (lambda u: np.ones_like(u), lambda u: np.zeros_like(u)),
    "ease-in-out": (lambda u: 6.0 * u * (1.0 - u), lambda u: 6.0 - 12.0 * u),
    "smootherstep": (lambda u: 30.0 * u * u * (u - 1.0) ** 2, lambda u: 60.0 * u * (2.0 * u * u - 3.0 * u + 1.0)),
    "cubic": (_cubic_d, _cubic_dd),
    "ease-in": (lambda u: 2.0 * u, lambda u: np.full_like(u, 2.0)),
    "ease-out": (lambda u: 2.0 * (1.0 - u), lambda u: np.full_like(u, -2.0)),
    "sine": (lambda u: np.pi / 2.0 * np.sin(np.pi * u), lambda u: np.pi ** 2 / 2.0 * np.cos(np.pi * u)),
}


def ease3(name: str, u) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(f, f', f'') of curve ``name`` at ``u`` (clipped to [0, 1]), derivatives with respect to u."""
    key = timing.curve_name(name)
    u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
    d1, d2 = DERIVATIVES[key]
    return timing.ease(key, u), np.asarray(d1(u), dtype=np.float64), np.asarray(d2(u), dtype=np.float64)


def velocity_steps(name: str) -> tuple[float, float]:
    """f'(0) and f'(1) of a curve: non-zero values start or stop a movement with a velocity step."""
    d1 = DERIVATIVES[timing.curve_name(name)][0]
    return float(d1(np.array(0.0))), float(d1(np.array(1.0)))


@dataclass(frozen=True)
class Placed:
    """One smile's envelope on continuous time (seconds): it starts at ``t0``, rises for
    ``onset`` seconds, holds for ``hold``, falls for ``offset``."""

    smile: str
    t0: float
    onset: float
    hold: float
    offset: float
    curve: str
    offset_curve: str

    @property
    def t_end(self) -> float:
        return self.t0 + self.onset + self.hold + self.offset


def _snap(u: np.ndarray) -> np.ndarray:
    """u within 1e-12 of 0 or 1 is 0 or 1: a sample time computed as k / rate that lands on a
    phase's end up to rounding gets the end's weight exactly (home is home)."""
    return np.where(u < SNAP, 0.0, np.where(u > 1.0 - SNAP, 1.0, u))


SNAP = 1e-12


def envelope_at(p: Placed, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(w, dw/dt, d2w/dt2) of placed envelope ``p`` at times ``t`` (seconds, any shape).

    Outside ``[t0, t_end]`` the weight is 0; on the hold it is 1. A zero-length onset is a
    step up at ``t0`` (weight 1 from ``t0`` on), a zero-length offset ends the segment at the apex.
    """
    t = np.asarray(t, dtype=np.float64)
    w, dw, ddw = np.zeros_like(t), np.zeros_like(t), np.zeros_like(t)
    apex, hold_end, end = p.t0 + p.onset, p.t0 + p.onset + p.hold, p.t_end
    inside = (t >= p.t0) & (t <= end)
    w[inside] = 1.0
    if p.onset > 0:
        rising = (t >= p.t0) & (t < apex)
        f, d1, d2 = ease3(p.curve, _snap((t[rising] - p.t0) / p.onset))
        w[rising], dw[rising], ddw[rising] = f, d1 / p.onset, d2 / p.onset ** 2
    if p.offset > 0:
        falling = (t > hold_end) & (t <= end)
        f, d1, d2 = ease3(p.offset_curve, _snap((t[falling] - hold_end) / p.offset))
        w[falling], dw[falling], ddw[falling] = 1.0 - f, -d1 / p.offset, -d2 / p.offset ** 2
    return w, dw, ddw
