"""Fixed-rate trajectories: channel samples, actuator positions within their limits, and the
``trajectory_msgs/JointTrajectory`` document. Pure numpy.

:func:`solve` re-times the plan (usdsmile.robot.retime), samples it at ``rate`` Hz from t = 0
to the first sample at or after the (re-timed) end, maps the channels to actuators, clamps
positions to ``[min, max]`` (velocity and acceleration are 0 where clamped) and checks every
sample against every limit; a sample that still exceeds one (the peak search missed it) grows
its movement by a frame until none does. Positions start and end at home: every segment starts
and ends at weight 0 once no movement is zero frames long.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from usdsmile.robot import retime as rt
from usdsmile.robot.channels import head_quaternions

MAX_RATE = 10_000.0
TOL = 1e-9  # relative slack of the limit checks (floating point)


@dataclass
class Solved:
    plan: list
    fps: float
    rate: float
    frames: int  # timeline length in frames after re-timing (last frame offset)
    times: np.ndarray
    channels: tuple[np.ndarray, np.ndarray, np.ndarray]  # value, velocity, acceleration (n, C)
    joints: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # (n, J) each
    retimed: list = field(default_factory=list)
    clamped: list = field(default_factory=list)
    velocity_steps: list = field(default_factory=list)


def sample_times(frames: int, fps: float, rate: float) -> np.ndarray:
    """0, 1/rate, ... up to the first sample at or after ``frames / fps`` (monotonic)."""
    n = math.ceil(frames / fps * rate - 1e-9)
    return np.arange(n + 1, dtype=np.float64) / rate


def _joints(values, vel, acc, rest, lim: rt.Limits):
    q = lim.home[None] + (values - rest[None]) @ lim.matrix.T
    v, a = vel @ lim.matrix.T, acc @ lim.matrix.T
    over = (q < lim.lo[None]) | (q > lim.hi[None])
    excess = np.maximum(q - lim.hi[None], lim.lo[None] - q)
    q = np.clip(q, lim.lo[None], lim.hi[None])
    v, a = np.where(over, 0.0, v), np.where(over, 0.0, a)
    return q, v, a, over, excess


def _violation(times, v, a, lim: rt.Limits):
    bad = (np.abs(v) > lim.vmax[None] * (1 + TOL)) | (np.abs(a) > lim.amax[None] * (1 + TOL))
    rows = np.nonzero(bad.any(axis=1))[0]
    return None if not len(rows) else float(times[rows[0]])


def _phase_at(plan, t: float, fps: float):
    for i, span in enumerate(plan):
        for phase in rt.PHASES:
            a, b = span.phase_frames(phase)
            if a / fps - 1e-12 <= t <= b / fps + 1e-12 and getattr(span, phase) > 0:
                return i, phase
    raise RuntimeError(f"a limit is exceeded at {t} s outside any movement")  # not reachable: rates are 0 there


def solve(model, plan, frames: int, fps: float, rate: float, lim: rt.Limits | None) -> Solved:
    """See the module doc. ``plan``: the timeline's spans; ``frames``: its length in frames."""
    rest = model.rest()
    original = list(plan)
    plan, report = rt.retime(plan, fps, model, rest, lim)
    for _ in range(1000):
        end = frames + (plan[-1].end - original[-1].end if plan else 0)
        times = sample_times(end, fps, rate)
        values, vel, acc = model.evaluate([s.placed(fps) for s in plan], times)
        if lim is None:
            return Solved(plan, fps, rate, end, times, (values, vel, acc), None, report, [],
                          rt.velocity_step_report(plan, fps, model, rest, None))
        q, v, a, over, excess = _joints(values, vel, acc, rest, lim)
        t_bad = _violation(times, v, a, lim)
        if t_bad is None:
            break
        i, phase = _phase_at(plan, t_bad, fps)
        n = getattr(plan[i], phase)
        item = next((r for r in report if r["segment"] == i and r["phase"] == phase), None)
        if item is None:
            report.append(rt.entry(model, rest, lim, plan[i], i, phase, n, n + 1, fps))
        else:
            item["frames"][1], item["seconds"][1] = n + 1, round((n + 1) / fps, 9)
        plan = rt.grow(plan, i, phase, n + 1)
    else:
        raise RuntimeError("re-timing did not converge")  # not reachable: each step lowers the rates
    clamped = []
    for j, name in enumerate(lim.names):
        rows = np.nonzero(over[:, j])[0]
        if len(rows):
            clamped.append({"actuator": name, "samples": int(len(rows)),
                            "from_s": round(float(times[rows[0]]), 9), "to_s": round(float(times[rows[-1]]), 9),
                            "max_excess": round(float(excess[rows, j].max()), 9),
                            "limit": "max" if _side(values[rows[0]], rest, lim, j) else "min"})
    return Solved(plan, fps, rate, end, times, (values, vel, acc), (q, v, a), report, clamped,
                  rt.velocity_step_report(plan, fps, model, rest, lim))


def _side(values_row, rest, lim: rt.Limits, j: int) -> bool:
    """Whether actuator j's unclamped position at this row is above its max."""
    q = lim.home[j] + (values_row - rest) @ lim.matrix[j]
    return bool(q > lim.hi[j])


# ---------------------------------------------------------------- documents


def duration(t: float) -> dict:
    """builtin_interfaces/Duration of ``t`` seconds (t >= 0)."""
    ns = int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def joint_trajectory(names, solved: Solved) -> dict:
    """The JointTrajectory message as JSON (field names as in trajectory_msgs/msg)."""
    q, v, a = solved.joints
    points = [{"positions": q[i].tolist(), "velocities": v[i].tolist(), "accelerations": a[i].tolist(),
               "effort": [], "time_from_start": duration(float(t))} for i, t in enumerate(solved.times)]
    return {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}, "joint_names": list(names),
            "points": points}


def _triple(arrays, cols, shape=None) -> dict:
    out = {}
    for key, arr in zip(("values", "velocities", "accelerations"), arrays):
        part = arr[:, cols]
        out[key] = (part.reshape(len(part), *shape) if shape else part).tolist()
    return out


def channel_document(model, solved: Solved) -> dict:
    """Head quaternion and angles, gaze, key points (head frame) and parameters per sample."""
    names = model.names
    idx = {n: i for i, n in enumerate(names)}
    k = len(model.labels)
    kp = [idx[f"kp.{l}.{a}"] for l in model.labels for a in "xyz"]
    par = [idx[f"param.{l}.{a}"] for l in model.labels for a in "xyz"]
    head = [idx[h] for h in ("head.pitch", "head.yaw", "head.roll")]
    doc = {"head": {"quaternion": head_quaternions(solved.channels[0][:, head]).tolist(),
                    **_triple(solved.channels, head)},
           "gaze": {s: _triple(solved.channels, [idx[f"gaze.{s}.pitch"], idx[f"gaze.{s}.yaw"]])
                    for s in model.eye_centres},
           "keypoints": {"labels": list(model.labels), **_triple(solved.channels, kp, (k, 3))},
           "parameters": {"labels": list(model.labels), **_triple(solved.channels, par, (k, 3))}}
    return doc


def segments_document(solved: Solved, first_frame: int) -> list[dict]:
    out = []
    for s in solved.plan:
        out.append({"smile": s.smile, "start": first_frame + s.start, "apex": first_frame + s.start + s.onset,
                    "hold_end": first_frame + s.end - s.offset, "end": first_frame + s.end,
                    "onset_s": round(s.onset / solved.fps, 9), "offset_s": round(s.offset / solved.fps, 9),
                    "curve": s.curves[0], "offset_curve": s.curves[1]})
    return out
