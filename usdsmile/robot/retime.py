"""Re-timing: stretch a smile's onset or offset until every actuator keeps to its limits.

Pure numpy. A movement of duration T follows its curve f over u = t / T: an actuator's
velocity is ``q_u / T`` and its acceleration ``q_uu / T**2``, where ``q_u`` and ``q_uu`` are its
derivatives over u (through the channels' own derivatives, usdsmile.robot.channels). So the
shortest duration that keeps an actuator within ``max_velocity`` and ``max_acceleration`` is
``max(max|q_u| / v_max, sqrt(max|q_uu| / a_max))``, over the part of the movement where it is
not clamped at ``min``/``max`` (there it stands still). Durations are whole frames of the
timeline (rounded up), so a re-timed sequence is still a frame timeline; every later segment
moves later by what was added, and the gaps between segments keep their length. A movement of
zero frames (``--onset 0``: a step) gets at least one frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np

from usdsmile.core import timing
from usdsmile.core.rates import Placed, ease3, velocity_steps

PHASES = ("onset", "offset")
GRID = 2049  # samples of u in [0, 1] per movement when looking for its peak rates
MARGIN = 1e-6  # relative: what the grid may miss of a peak


@dataclass(frozen=True)
class Span:
    """A segment in whole frames from the timeline's first frame."""

    smile: str
    start: int
    onset: int
    hold: int
    offset: int
    curves: tuple[str, str]  # of the onset, of the offset

    @property
    def end(self) -> int:
        return self.start + self.onset + self.hold + self.offset

    def placed(self, fps: float) -> Placed:
        return Placed(self.smile, self.start / fps, self.onset / fps, self.hold / fps, self.offset / fps,
                      *self.curves)

    def curve(self, phase: str) -> str:
        return self.curves[PHASES.index(phase)]

    def phase_frames(self, phase: str) -> tuple[int, int]:
        """(first, last) frame offset of a phase of this span."""
        if phase == "onset":
            return self.start, self.start + self.onset
        return self.end - self.offset, self.end


def spans(tl: "timing.Timeline") -> list[Span]:
    out = []
    for seg in tl.segments:
        ph = seg.phases(tl.fps)
        env = seg.envelope
        out.append(Span(seg.smile, seg.start - tl.start, ph.onset, ph.hold, ph.offset,
                        (env.curve, env.offset_curve or env.curve)))
    return out


@dataclass
class Limits:
    """What the actuators allow: ``matrix`` (J, C) maps channels to positions (home at neutral)."""

    names: list[str]
    matrix: np.ndarray
    home: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    vmax: np.ndarray
    amax: np.ndarray
    units: list[str]


def _movement(model, span: Span, phase: str):
    """u, and per u the channels (value, d/du, d2/du2) of one movement of a span."""
    u = np.linspace(0.0, 1.0, GRID)
    f, f1, f2 = ease3(span.curve(phase), u)
    if phase == "onset":
        w, wu, wuu = f, f1, f2
    else:
        w, wu, wuu = 1.0 - f, -f1, -f2
    g, g1, g2 = model.along(span.smile, w)
    return u, g, g1 * wu[:, None], g2 * (wu * wu)[:, None] + g1 * wuu[:, None]


def need(model, rest: np.ndarray, lim: Limits, span: Span, phase: str) -> tuple[float, str]:
    """The shortest duration (seconds) of a movement that keeps every actuator within its rate
    limits, and which actuator and limit decide it."""
    _, g, cu, cuu = _movement(model, span, phase)
    m = lim.matrix
    q = lim.home[None] + (g - rest[None]) @ m.T
    free = (q >= lim.lo[None]) & (q <= lim.hi[None])
    qu = np.abs(cu @ m.T) * free
    quu = np.abs(cuu @ m.T) * free
    t_v = qu.max(axis=0) / lim.vmax * (1 + MARGIN)
    t_a = np.sqrt(quu.max(axis=0) / lim.amax) * (1 + MARGIN)
    j_v, j_a = int(np.argmax(t_v)), int(np.argmax(t_a))
    if t_v[j_v] >= t_a[j_a]:
        return float(t_v[j_v]), f"{lim.names[j_v]}: velocity {float(qu.max(axis=0)[j_v]):.6g} x 1/T"
    return float(t_a[j_a]), f"{lim.names[j_a]}: acceleration {float(quu.max(axis=0)[j_a]):.6g} x 1/T^2"


def _reason(model, rest, lim: Limits, span: Span, phase: str, frames: int, fps: float) -> str:
    if frames == 0:
        return "a step (0 frames): no actuator can follow it"
    if lim is None:
        return ""
    _, g, cu, cuu = _movement(model, span, phase)
    m, t = lim.matrix, frames / fps
    q = lim.home[None] + (g - rest[None]) @ m.T
    free = (q >= lim.lo[None]) & (q <= lim.hi[None])
    v = (np.abs(cu @ m.T) * free).max(axis=0) / t
    a = (np.abs(cuu @ m.T) * free).max(axis=0) / t ** 2
    over_v, over_a = v / lim.vmax, a / lim.amax
    j = int(np.argmax(np.maximum(over_v, over_a)))
    unit = f" {lim.units[j]}" if lim.units[j] else ""
    if over_v[j] >= over_a[j]:
        return f"{lim.names[j]} would move at {v[j]:.4g}{unit}/s > max_velocity {lim.vmax[j]:.4g}"
    return f"{lim.names[j]} would accelerate at {a[j]:.4g}{unit}/s^2 > max_acceleration {lim.amax[j]:.4g}"


def grow(plan: list[Span], i: int, phase: str, frames: int) -> list[Span]:
    """``plan`` with span i's phase ``frames`` long; later spans move by what it gained."""
    old = getattr(plan[i], phase)
    delta = frames - old
    out = list(plan)
    out[i] = replace(plan[i], **{phase: frames})
    for k in range(i + 1, len(out)):
        out[k] = replace(out[k], start=out[k].start + delta)
    return out


def retime(plan: Sequence[Span], fps: float, model, rest, lim: Limits | None) -> tuple[list[Span], list[dict]]:
    """Stretch each movement of ``plan`` to what the limits need (``lim`` None: only steps get
    one frame). Returns the new plan and one report entry per stretched movement."""
    plan, report = list(plan), []
    for i in range(len(plan)):
        for phase in PHASES:
            span, n = plan[i], getattr(plan[i], phase)
            required = need(model, rest, lim, span, phase)[0] if lim is not None else 0.0
            n_new = max(n, 1, math.ceil(required * fps - 1e-9))
            if n_new == n:
                continue
            report.append(entry(model, rest, lim, span, i, phase, n, n_new, fps))
            plan = grow(plan, i, phase, n_new)
    return plan, report


def entry(model, rest, lim, span: Span, i: int, phase: str, n: int, n_new: int, fps: float) -> dict:
    return {"segment": i, "smile": span.smile, "phase": phase, "frames": [n, n_new],
            "seconds": [round(n / fps, 9), round(n_new / fps, 9)],
            "because": _reason(model, rest, lim, span, phase, n, fps)}


def velocity_step_report(plan: Sequence[Span], fps: float, model, rest, lim: Limits | None) -> list[dict]:
    """The movements whose curve starts or stops with a velocity step (``linear``, ``ease-in``,
    ``ease-out``): the size of the step of the actuator that jumps most (or of the weight)."""
    out = []
    for i, span in enumerate(plan):
        for phase in PHASES:
            n = getattr(span, phase)
            curve = span.curve(phase)
            d0, d1 = velocity_steps(curve)
            if n == 0 or (d0 == 0 and d1 == 0):
                continue
            _, _, cu, _ = _movement(model, span, phase)
            ends = cu[[0, -1]] / (n / fps)
            item = {"segment": i, "smile": span.smile, "phase": phase, "curve": curve}
            if lim is not None:
                jumps = np.abs(ends @ lim.matrix.T).max(axis=0)
                j = int(np.argmax(jumps))
                item.update(actuator=lim.names[j], velocity_step=round(float(jumps[j]), 9))
            else:
                item["weight_rate_step"] = round(max(abs(d0), abs(d1)) / (n / fps), 9)
            out.append(item)
    return out
