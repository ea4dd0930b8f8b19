"""When a smile moves: onset -> apex -> hold -> offset envelopes on a frame timeline.

Pure numpy, no ``pxr``. A smile occupies a segment of frames ``[start, end]``
(inclusive). Its weight is 0 at ``start``, rises over the *onset* to 1 at the
*apex*, *holds* at 1, and falls over the *offset* back to 0 at ``end``; the hold
is whatever the segment leaves once onset and offset are placed. Each movement
follows an easing curve (the curve gives the movement's progress over its own
duration, for the rise and the fall alike). Several smiles are sequenced on one
timeline as non-overlapping segments (``knowing:1-24,warm:25-60``).

The per-type defaults (:data:`TYPE_TIMING`) are *defaults*, chosen where the
smile-dynamics literature supports a difference; they are not measurements of
any face. Every command lets the user override them.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace
from typing import Callable, Mapping, Sequence

import numpy as np

from usdsmile.core.errors import UsageError

# ----------------------------------------------------------------- easing curves


def _linear(u):
    return u


def _smoothstep(u):
    return u * u * (3.0 - 2.0 * u)


def _smootherstep(u):
    return u * u * u * (u * (6.0 * u - 15.0) + 10.0)


def _cubic(u):
    return np.where(u < 0.5, 4.0 * u ** 3, 1.0 - (2.0 - 2.0 * u) ** 3 / 2.0)


def _ease_in(u):
    return u * u


def _ease_out(u):
    return 1.0 - (1.0 - u) ** 2


def _sine(u):
    return (1.0 - np.cos(np.pi * u)) / 2.0


#: name -> progress curve f: [0, 1] -> [0, 1], f(0) = 0, f(1) = 1, non-decreasing.
CURVES: Mapping[str, Callable] = {
    "linear": _linear,
    "ease-in-out": _smoothstep,  # smoothstep 3u^2 - 2u^3
    "smootherstep": _smootherstep,  # Perlin's quintic
    "cubic": _cubic,  # cubic ease-in-out (4u^3, mirrored)
    "ease-in": _ease_in,  # slow start, abrupt arrival
    "ease-out": _ease_out,  # abrupt start, settles into the pose
    "sine": _sine,
}
CURVE_ALIASES: Mapping[str, str] = {"smoothstep": "ease-in-out", "easeinout": "ease-in-out",
                                    "ease_in_out": "ease-in-out", "ease_in": "ease-in",
                                    "ease_out": "ease-out"}
DEFAULT_CURVE = "ease-in-out"


def curve_name(name: str) -> str:
    """The canonical name of an easing curve, or :class:`UsageError` listing them."""
    key = str(name).strip().lower()
    key = CURVE_ALIASES.get(key, key)
    if key not in CURVES:
        raise UsageError(f"unknown easing curve {name!r}; choose from {', '.join(CURVES)}")
    return key


def ease(name: str, u) -> np.ndarray:
    """The progress (same shape as ``u``) of curve ``name`` at ``u``, clipped to [0, 1]."""
    u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
    return np.clip(np.asarray(CURVES[curve_name(name)](u), dtype=np.float64), 0.0, 1.0)


# ----------------------------------------------------------------- envelopes


@dataclass(frozen=True)
class Envelope:
    """How long a smile takes to arrive and to leave (seconds) and how it moves.

    onset : neutral -> apex; offset : apex -> neutral (0: the segment ends at the
    apex). The hold at the apex fills the rest of the segment. When the segment is
    shorter than onset + offset, both shrink in proportion (no hold).
    """

    onset: float = 0.5
    offset: float = 0.7
    curve: str = DEFAULT_CURVE
    offset_curve: str | None = None  # None: same as ``curve``

    def __post_init__(self) -> None:
        for name in ("onset", "offset"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise UsageError(f"{name} must be a finite number of seconds >= 0, got {value!r}")
        object.__setattr__(self, "curve", curve_name(self.curve))
        if self.offset_curve is not None:
            object.__setattr__(self, "offset_curve", curve_name(self.offset_curve))

    def with_(self, **changes) -> "Envelope":
        return replace(self, **{k: v for k, v in changes.items() if v is not None})


@dataclass(frozen=True)
class Phases:
    """An envelope placed on a segment, in frame offsets from its start (integers)."""

    length: int  # end - start (frames)
    onset: int  # frames from start to the apex
    offset: int  # frames from the end of the hold to the end

    @property
    def apex(self) -> int:
        return self.onset

    @property
    def hold_end(self) -> int:
        return self.length - self.offset

    @property
    def hold(self) -> int:
        return self.hold_end - self.apex


def phases(envelope: Envelope, length: int, fps: float) -> Phases:
    """Snap the envelope to whole frames on a segment of ``length`` frame intervals.

    The apex and the end of the hold fall on frames, so some frame shows the apex
    exactly (weight 1).
    """
    if length < 1:
        raise ValueError(f"a segment needs at least two frames, got length {length}")
    on = envelope.onset * fps
    off = envelope.offset * fps
    if on + off > length:  # shrink both in proportion
        scale = length / (on + off)
        on, off = on * scale, off * scale
    n_on = max(int(round(on)), 1 if envelope.onset > 0 else 0)
    n_off = max(int(round(off)), 1 if envelope.offset > 0 else 0)
    if n_on + n_off > length:  # rounding up overshot: keep a frame for each phase if possible
        if n_on and n_off and length >= 2:
            n_on = min(n_on, length - 1)
        n_on = min(n_on, length)
        n_off = min(n_off, length - n_on)
    return Phases(length, n_on, max(n_off, 0))


def envelope_weights(envelope: Envelope, length: int, fps: float) -> np.ndarray:
    """(length + 1,) weights in [0, 1] at the segment's frames (0 = its start)."""
    ph = phases(envelope, length, fps)
    k = np.arange(length + 1, dtype=np.float64)
    w = np.ones(length + 1)
    if ph.onset > 0:
        rising = k < ph.onset
        w[rising] = ease(envelope.curve, k[rising] / ph.onset)
    if ph.offset > 0:
        falling = k > ph.hold_end
        u = (k[falling] - ph.hold_end) / ph.offset
        w[falling] = 1.0 - ease(envelope.offset_curve or envelope.curve, u)
    return w


# ----------------------------------------------------------------- per-type defaults


@dataclass(frozen=True)
class TypeTiming:
    envelope: Envelope
    rationale: str


_GENERAL = ("General default. Krumhuber & Kappas (2005, J. Nonverbal Behav. 29:3-24) found smiles "
            "with longer onsets (about 0.5 s) and offsets judged more genuine; Frank, Ekman & Friesen "
            "(1993) describe enjoyment smiles as smooth. Ease-in-out, onset 0.5 s, offset 0.7 s.")
_ENJOY = ("Enjoyment/felt smile: smooth, with a longer offset than onset (Ekman & Friesen 1982, "
          "'Felt, false and miserable smiles'; Krumhuber & Kappas 2005).")
_AMUSED = ("Amused smile: Ambadar, Cohn & Reed (2009, J. Nonverbal Behav. 33:17-34) found amused "
           "smiles had more abrupt onsets (and larger amplitude, more often an open mouth; the "
           "amplitude and the mouth come from the smile set, not from timing) than polite ones.")
_POSED = ("Deliberate/false smile: faster onset than spontaneous smiles (Schmidt, Ambadar, Cohn & "
          "Reed 2006, J. Nonverbal Behav. 30:37-52); false smiles start and stop abruptly (Ekman & "
          "Friesen 1982).")
_POLITE = ("Polite/social smile: smaller and less abrupt than amused smiles (Ambadar et al. 2009); "
           "the general smooth default.")

#: The general default for any smile type the table does not list (and custom types).
DEFAULT_TIMING = TypeTiming(Envelope(0.5, 0.7, "ease-in-out"), _GENERAL)

#: Per-type defaults keyed by catalogue id (:mod:`usdsmile.core.catalogue`). Types not
#: listed get :data:`DEFAULT_TIMING`: the literature gives no type-specific timing.
TYPE_TIMING: Mapping[str, TypeTiming] = {
    # abrupt, fast rise: amused/laughing smiles
    "hearty": TypeTiming(Envelope(0.3, 0.6, "ease-out"), _AMUSED),
    "excited": TypeTiming(Envelope(0.3, 0.6, "ease-out"), _AMUSED),
    "harsh": TypeTiming(Envelope(0.3, 0.6, "ease-out"), _AMUSED),
    "silvery": TypeTiming(Envelope(0.3, 0.6, "ease-out"), _AMUSED),
    # smooth felt smiles: longer offset
    "warm": TypeTiming(Envelope(0.5, 0.9, "ease-in-out"), _ENJOY),
    "satisfied": TypeTiming(Envelope(0.5, 0.9, "ease-in-out"), _ENJOY),
    "naive": TypeTiming(Envelope(0.5, 0.9, "ease-in-out"), _ENJOY),
    # polite
    "friendly": TypeTiming(Envelope(0.5, 0.7, "ease-in-out"), _POLITE),
    # deliberate / false smiles: quick, abrupt
    "forced": TypeTiming(Envelope(0.25, 0.3, "linear"), _POSED),
    "hypocrite": TypeTiming(Envelope(0.25, 0.3, "linear"), _POSED),
    "dummy": TypeTiming(Envelope(0.25, 0.3, "linear"), _POSED),
}


def type_timing(smile: str) -> TypeTiming:
    """The default timing of a smile type (catalogue id or a custom name)."""
    return TYPE_TIMING.get(smile, DEFAULT_TIMING)


# ----------------------------------------------------------------- parsing


_FRAMES = re.compile(r"^\s*(-?\d+)\s*:\s*(-?\d+)\s*$")
_SEGMENT = re.compile(r"^(?P<name>[^:]+?)\s*(?::\s*(?P<a>\d+)\s*-\s*(?P<b>\d+))?\s*$")


def parse_frames(text: str) -> tuple[int, int]:
    """``"1:48"`` -> (1, 48), inclusive; at least two frames, start before end."""
    m = _FRAMES.match(str(text))
    if not m:
        raise UsageError(f"--frames must be START:END in whole frames (e.g. 1:48), got {text!r}")
    return check_range(int(m.group(1)), int(m.group(2)), what="--frames")


#: the longest bake, in frames (about 69 minutes at 24 fps): a documented bound, so a typo
#: such as ``knowing:1-1000000000`` is refused instead of filling memory
MAX_FRAMES = 100_000


def check_range(start: int, end: int, *, what: str = "frame range") -> tuple[int, int]:
    if end - start + 1 > MAX_FRAMES:
        raise UsageError(f"{what} {start}:{end} spans {end - start + 1:,} frames; at most {MAX_FRAMES:,}")
    if end < start:
        raise UsageError(f"{what} {start}:{end} is reversed (END before START)")
    if end == start:
        raise UsageError(f"{what} {start}:{end} is empty: a smile needs at least two frames")
    return start, end


def check_fps(fps) -> float:
    try:
        value = float(fps)
    except (TypeError, ValueError):
        raise UsageError(f"--fps must be a number, got {fps!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise UsageError(f"--fps must be > 0, got {fps!r}")
    return value


def parse_smiles(text: str) -> list[tuple[str, tuple[int, int] | None]]:
    """``"knowing:1-24,warm:25-60"`` -> [("knowing", (1, 24)), ("warm", (25, 60))];
    ``"knowing"`` -> [("knowing", None)] (the whole frame range)."""
    items = [s.strip() for s in str(text).split(",")]
    if not items or any(not s for s in items):
        raise UsageError(f"--smile must be TYPE or TYPE:START-END[,TYPE:START-END...], got {text!r}")
    out = []
    for item in items:
        m = _SEGMENT.match(item)
        if not m:
            raise UsageError(f"cannot read {item!r} in --smile: write TYPE or TYPE:START-END")
        rng = None
        if m.group("a") is not None:
            rng = check_range(int(m.group("a")), int(m.group("b")), what=f"--smile {m.group('name')}")
        out.append((m.group("name").strip(), rng))
    if len(out) > 1 and any(r is None for _, r in out):
        raise UsageError("give every smile its frame range when sequencing several "
                         "(e.g. knowing:1-24,warm:25-60)")
    return out


# ----------------------------------------------------------------- timeline


@dataclass(frozen=True)
class Segment:
    smile: str
    start: int
    end: int
    envelope: Envelope

    def phases(self, fps: float) -> Phases:
        return phases(self.envelope, self.end - self.start, fps)

    def to_json(self, fps: float) -> dict:
        ph = self.phases(fps)
        return {"smile": self.smile, "start": self.start, "end": self.end,
                "apex": self.start + ph.apex, "hold_end": self.start + ph.hold_end,
                "onset_s": self.envelope.onset, "offset_s": self.envelope.offset,
                "curve": self.envelope.curve,
                "offset_curve": self.envelope.offset_curve or self.envelope.curve}


@dataclass(frozen=True)
class Timeline:
    frames: np.ndarray  # (f,) int
    fps: float
    segments: tuple[Segment, ...]
    smiles: tuple[str, ...]  # distinct, in order of first appearance
    weights: np.ndarray  # (f, s) float64 in [0, 1], column j for smiles[j]
    active: np.ndarray  # (f,) int: index into segments of the segment covering the frame, -1 none

    @property
    def start(self) -> int:
        return int(self.frames[0])

    @property
    def end(self) -> int:
        return int(self.frames[-1])

    @property
    def times(self) -> np.ndarray:
        """Seconds from the first frame."""
        return (self.frames - self.frames[0]) / self.fps

    def apex_frames(self) -> list[int]:
        return [s.start + s.phases(self.fps).apex for s in self.segments]


def timeline(segments: Sequence[Segment], frames: tuple[int, int], fps: float) -> Timeline:
    """Place the segments on ``frames`` (inclusive); they must not overlap nor stick out."""
    fps = check_fps(fps)
    start, end = check_range(*frames)
    if not segments:
        raise UsageError("no smile to bake")
    ordered = sorted(segments, key=lambda s: s.start)
    for seg in ordered:
        check_range(seg.start, seg.end, what=f"--smile {seg.smile}")
        if seg.start < start or seg.end > end:
            raise UsageError(f"--smile {seg.smile}:{seg.start}-{seg.end} lies outside --frames {start}:{end}")
    for a, b in zip(ordered, ordered[1:]):
        if b.start <= a.end:
            raise UsageError(f"--smile segments overlap: {a.smile}:{a.start}-{a.end} and "
                             f"{b.smile}:{b.start}-{b.end} (a frame belongs to one smile)")
    smiles = tuple(dict.fromkeys(s.smile for s in ordered))
    frame_arr = np.arange(start, end + 1)
    weights = np.zeros((len(frame_arr), len(smiles)))
    active = np.full(len(frame_arr), -1)
    for i, seg in enumerate(ordered):
        lo, hi = seg.start - start, seg.end - start
        weights[lo:hi + 1, smiles.index(seg.smile)] = envelope_weights(seg.envelope, seg.end - seg.start, fps)
        active[lo:hi + 1] = i
    return Timeline(frame_arr, fps, tuple(ordered), smiles, weights, active)


def build(spec: str, *, frames: str | tuple[int, int] | None = None, fps: float = 24.0,
          curve: str | None = None, onset: float | None = None, offset: float | None = None,
          resolve: Callable[[str], str] = lambda s: s) -> Timeline:
    """The timeline of a ``--smile`` spec: per-type defaults, then the user's overrides.

    ``resolve`` maps each name of the spec to the smile set it means (catalogue ids).
    Without ``frames``, a sequence spans its segments and a single smile 1:48.
    """
    fps = check_fps(fps)
    items = parse_smiles(spec)
    if isinstance(frames, str):
        frames = parse_frames(frames)
    if frames is None:
        ranged = [r for _, r in items if r is not None]
        frames = (min(a for a, _ in ranged), max(b for _, b in ranged)) if ranged else (1, 48)
    start, end = check_range(*frames, what="--frames")
    if curve is not None:
        curve = curve_name(curve)
    segments = []
    for name, rng in items:
        smile = resolve(name)
        env = type_timing(smile).envelope.with_(onset=onset, offset=offset, curve=curve)
        a, b = rng if rng is not None else (start, end)
        segments.append(Segment(smile, a, b, env))
    return timeline(segments, (start, end), fps)
