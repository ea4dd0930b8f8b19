"""The ARKit face vocabulary: Apple's 52 blend-shape channels, and names spelt any common way.

Apple's ``ARFaceAnchor.BlendShapeLocation`` names 52 channels (``eyeBlinkLeft`` ...
``tongueOut``). Rigs spell them several ways: ``mouthSmileLeft`` (Apple), ``MouthSmileLeft``
(Live Link Face, Unreal), ``mouthSmile_L`` (ICT-FaceKit, many DCC rigs), ``mouthSmile_l``,
``mouthSmile.L``. :func:`parse` reads any of them as (channel, half).

Some rigs split a channel Apple keeps whole: ICT-FaceKit has ``browInnerUp_L``/``_R`` and
``cheekPuff_L``/``_R`` where ARKit has one ``browInnerUp`` and one ``cheekPuff``, so ICT's 53
shapes are ARKit's 52 less ``tongueOut`` (ICT has no tongue shape) with those two split.
A half is ``(channel, "L")`` / ``(channel, "R")``; driving a channel drives all its halves with
the same weight. ``mouthClose`` is in both: ARKit's lips-together-while-the-jaw-is-open
corrective, meant to be used with ``jawOpen`` (alone it pushes the lips through each other).

Left/right are the subject's, as ARKit's (``eyeBlinkLeft`` closes the subject's left eye).
Pure: no pxr.
"""

from __future__ import annotations

import re

#: Apple's 52 channels, in Live Link Face's column order (its CSV header, after Timecode and
#: BlendShapeCount).
CHANNELS: tuple[str, ...] = (
    "eyeBlinkLeft", "eyeLookDownLeft", "eyeLookInLeft", "eyeLookOutLeft", "eyeLookUpLeft",
    "eyeSquintLeft", "eyeWideLeft",
    "eyeBlinkRight", "eyeLookDownRight", "eyeLookInRight", "eyeLookOutRight", "eyeLookUpRight",
    "eyeSquintRight", "eyeWideRight",
    "jawForward", "jawRight", "jawLeft", "jawOpen",
    "mouthClose", "mouthFunnel", "mouthPucker", "mouthRight", "mouthLeft",
    "mouthSmileLeft", "mouthSmileRight", "mouthFrownLeft", "mouthFrownRight",
    "mouthDimpleLeft", "mouthDimpleRight", "mouthStretchLeft", "mouthStretchRight",
    "mouthRollLower", "mouthRollUpper", "mouthShrugLower", "mouthShrugUpper",
    "mouthPressLeft", "mouthPressRight", "mouthLowerDownLeft", "mouthLowerDownRight",
    "mouthUpperUpLeft", "mouthUpperUpRight",
    "browDownLeft", "browDownRight", "browInnerUp", "browOuterUpLeft", "browOuterUpRight",
    "cheekPuff", "cheekSquintLeft", "cheekSquintRight", "noseSneerLeft", "noseSneerRight",
    "tongueOut",
)
assert len(CHANNELS) == 52 and len(set(CHANNELS)) == 52

_LOWER = {c.lower(): c for c in CHANNELS}
#: the side suffixes rigs use, longest first
_SIDE = re.compile(r"^(?P<stem>.+?)(?:[_.\-\s]?(?P<side>left|right)|[_.\-\s](?P<short>[lr]))$", re.IGNORECASE)


def _strip(name: str) -> str:
    """A name without a namespace or a ``blendShape.`` prefix (``Face:mouthSmile_L``)."""
    name = str(name).strip()
    for sep in (":", "|", "."):
        if sep in name and not re.search(r"\.[lLrR]$", name):
            name = name.rpartition(sep)[2]
    return name


def parse(name: str) -> tuple[str, str | None] | None:
    """``(channel, half)`` of a blend-shape name in any spelling, or None if it is not ARKit.

    ``half`` is None for a whole channel (``mouthSmile_L`` is the whole ``mouthSmileLeft``),
    ``"L"``/``"R"`` for half of a channel ARKit keeps whole (``browInnerUp_L``).
    """
    name = _strip(name)
    whole = _LOWER.get(name.lower())
    if whole:
        return whole, None
    m = _SIDE.match(name)
    if not m:
        return None
    stem, side = m.group("stem"), (m.group("side") or m.group("short")).lower()
    side_word = "Left" if side.startswith("l") else "Right"
    sided = _LOWER.get((stem + side_word).lower())
    if sided:
        return sided, None
    whole = _LOWER.get(stem.lower())
    if whole and not has_sides(whole):
        return whole, side_word[0]
    return None


def canonical(name: str) -> str | None:
    """The ARKit spelling of a whole channel's name (``MouthSmile_L`` -> ``mouthSmileLeft``),
    ``browInnerUp_L`` for a half, None if the name is not ARKit."""
    parsed = parse(name)
    if parsed is None:
        return None
    channel, half = parsed
    return channel if half is None else f"{channel}_{half}"


def has_sides(channel: str) -> bool:
    return channel.endswith(("Left", "Right"))


def mirror(channel: str) -> str | None:
    """The other side's channel (``mouthSmileLeft`` -> ``mouthSmileRight``), None if unsided."""
    if channel.endswith("Left"):
        return channel[:-4] + "Right"
    if channel.endswith("Right"):
        return channel[:-5] + "Left"
    return None


def pairs() -> list[tuple[str, str]]:
    """The 20 (left, right) channel pairs (mirror images: jawLeft and jawRight too), in CHANNELS order of the left one."""
    return [(c, mirror(c)) for c in CHANNELS if c.endswith("Left")]


def pascal(channel: str) -> str:
    """Live Link Face's column name (``mouthSmileLeft`` -> ``MouthSmileLeft``)."""
    return channel[:1].upper() + channel[1:]


def key(name: str) -> str:
    """A name's spelling-free key: its :func:`canonical` ARKit spelling, else the name itself."""
    return canonical(name) or str(name)


def match(requested, rig_names) -> dict[str, float]:
    """``{rig shape name: weight}`` for ``requested`` ({name in any spelling: weight}).

    A name is matched to the rig's shape of the same key (``mouthSmileLeft`` finds the rig's
    ``mouthSmile_L``); a whole channel the rig splits drives both halves (``browInnerUp`` on
    ICT drives ``browInnerUp_L`` and ``_R``). Raises KeyError(name) for a name the rig lacks.
    """
    by_key: dict[str, str] = {}
    for n in rig_names:
        by_key.setdefault(key(n), n)
    halves: dict[str, list[str]] = {}
    for n in rig_names:
        parsed = parse(n)
        if parsed and parsed[1]:
            halves.setdefault(parsed[0], []).append(n)
    out: dict[str, float] = {}
    for name, w in requested.items():
        if name in rig_names:
            out[name] = w
        elif key(name) in by_key:
            out[by_key[key(name)]] = w
        elif key(name) in halves:
            for half in halves[key(name)]:
                out[half] = w
        else:
            raise KeyError(name)
    return out


def channels_of(rig_names) -> dict[str, list[str]]:
    """``{ARKit channel: [the rig's shapes that make it]}`` (one shape, or the two halves of a
    channel the rig splits), in CHANNELS order; channels the rig lacks are left out."""
    out: dict[str, list[str]] = {}
    for n in rig_names:
        parsed = parse(n)
        if parsed:
            out.setdefault(parsed[0], []).append(n)
    return {c: out[c] for c in CHANNELS if c in out}
