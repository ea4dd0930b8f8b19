"""Live Link Face CSV: the take file Epic's Live Link Face app exports (and Unreal's
LiveLinkFaceImporter, Blender and MotionBuilder add-ons read).

One header row, then one row per frame::

    Timecode,BlendShapeCount,EyeBlinkLeft,...,TongueOut,HeadYaw,HeadPitch,HeadRoll,
    LeftEyeYaw,LeftEyePitch,LeftEyeRoll,RightEyeYaw,RightEyePitch,RightEyeRoll
    00:00:00:00.000,61,0.000000,...

``Timecode`` is ``HH:MM:SS:FF.mmm`` (frames at the take's rate, then the sub-frame as
thousandths); ``BlendShapeCount`` is 61, the number of value columns that follow (the 52
ARKit channels in Apple's order, then head and eye rotations). The channels are weights in
[0, 1]; the rotations are in radians (as ARKit reports the anchor's transform), yaw about the
head's up axis, pitch about its left-right axis, roll about its forward axis. usdsmile writes
a head turn as its rotation vector's components (:func:`head_columns`), the same numbers in
``usdsmile solve``'s take and ``bake --as livelink``'s.

``write(path, frames, fps)`` writes any number of frames: each a mapping with ARKit channel
names (any spelling :func:`usdsmile.core.arkit.parse` reads; halves such as ``browInnerUp_L``
are averaged into their channel) and optionally ``HeadYaw`` ... ``RightEyeRoll``. Pure: no pxr.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping

from usdsmile.core import arkit
from usdsmile.core.errors import UsageError

ROTATIONS: tuple[str, ...] = ("HeadYaw", "HeadPitch", "HeadRoll", "LeftEyeYaw", "LeftEyePitch", "LeftEyeRoll",
                              "RightEyeYaw", "RightEyePitch", "RightEyeRoll")
VALUES: tuple[str, ...] = tuple(arkit.pascal(c) for c in arkit.CHANNELS) + ROTATIONS
HEADER: tuple[str, ...] = ("Timecode", "BlendShapeCount") + VALUES
BLEND_SHAPE_COUNT = len(VALUES)  # 61, as the app writes


def head_columns(rotation_deg, order: str = "XYZ", weight: float = 1.0) -> dict[str, float]:
    """``HeadPitch``, ``HeadYaw``, ``HeadRoll`` (radians) of a smile set's head rotation (Euler
    degrees in ``order``) at ``weight``: the rotation vector's components about the face frame's
    X, Y and Z, as ``bake --as livelink`` turns the head (not the Euler angles themselves, which
    differ from them for every turn about more than one axis)."""
    from usdsmile.core.rotation import matrix, rotvec

    v = rotvec(matrix(rotation_deg, order)) * float(weight)
    return {"HeadPitch": float(v[0]), "HeadYaw": float(v[1]), "HeadRoll": float(v[2])}


def timecode(frame: int, fps: float, start_seconds: float = 0.0) -> str:
    """``HH:MM:SS:FF.mmm`` of ``frame`` (0-based) at ``fps`` from ``start_seconds``."""
    if not (fps > 0 and math.isfinite(fps)):
        raise UsageError(f"frame rate {fps!r} must be a positive number")
    t = start_seconds + frame / fps
    whole = math.floor(t + 1e-9)
    sub = (t - whole) * fps
    ff = math.floor(sub + 1e-9)
    milli = int(round((sub - ff) * 1000)) % 1000
    h, rem = divmod(int(whole), 3600)
    m, s = divmod(rem, 60)
    return f"{h:02d}:{m:02d}:{s:02d}:{ff:02d}.{milli:03d}"


def row(values: Mapping[str, float]) -> list[float]:
    """The 61 values of one frame, in column order: channels from ``values`` (any spelling;
    halves averaged; missing ones 0), rotations by column name (missing ones 0)."""
    channel = dict.fromkeys(arkit.CHANNELS, 0.0)
    halves: dict[str, list[float]] = {}
    rot = dict.fromkeys(ROTATIONS, 0.0)
    for name, w in values.items():
        if name in rot:
            rot[name] = float(w)
            continue
        parsed = arkit.parse(name)
        if parsed is None:
            raise UsageError(f"{name!r} is neither an ARKit channel nor a Live Link Face rotation column")
        ch, half = parsed
        if half is None:
            channel[ch] = float(w)
        else:
            halves.setdefault(ch, []).append(float(w))
    for ch, ws in halves.items():
        channel[ch] = sum(ws) / len(ws)
    return [channel[c] for c in arkit.CHANNELS] + [rot[r] for r in ROTATIONS]


def lines(frames: Iterable[Mapping[str, float]], fps: float = 60.0, start_seconds: float = 0.0) -> list[str]:
    """The CSV's lines (header first), without line ends."""
    out = [",".join(HEADER)]
    for i, values in enumerate(frames):
        vals = row(values)
        out.append(",".join([timecode(i, fps, start_seconds), str(BLEND_SHAPE_COUNT)] + [f"{v:.8f}" for v in vals]))
    return out


def write(path: str | os.PathLike, frames: Iterable[Mapping[str, float]], fps: float = 60.0,
          start_seconds: float = 0.0) -> int:
    """Write a Live Link Face CSV to ``path`` (atomically); return the number of frame rows."""
    from usdsmile.core.atomic import write_text

    text = lines(frames, fps, start_seconds)
    write_text(path, "\n".join(text) + "\n")
    return len(text) - 1


def read(path: str | os.PathLike) -> list[dict[str, float]]:
    """The frames of a Live Link Face CSV as {column: value} (timecode under ``Timecode``, as text)."""
    import csv

    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    out = []
    for r in rows[1:]:
        if not r:
            continue
        d: dict = {"Timecode": r[0]}
        d.update({h: float(v) for h, v in zip(header[1:], r[1:])})
        out.append(d)
    return out
