"""Timing envelopes: easing curves, onset/apex/hold/offset on frames, sequences, defaults."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from usdsmile.core import catalogue, timing
from usdsmile.core.errors import UsageError

CURVES = sorted(timing.CURVES)


@given(st.sampled_from(CURVES), st.lists(st.floats(0, 1), min_size=2, max_size=30))
def test_every_curve_runs_from_0_to_1_without_turning_back(name, us):
    us = np.sort(np.asarray(us))
    values = timing.ease(name, us)
    assert timing.ease(name, 0.0) == pytest.approx(0.0, abs=1e-12)
    assert timing.ease(name, 1.0) == pytest.approx(1.0, abs=1e-12)
    assert np.all((values >= 0) & (values <= 1))
    assert np.all(np.diff(values) >= -1e-12)


@pytest.mark.parametrize("alias,name", [("smoothstep", "ease-in-out"), ("EASE_OUT", "ease-out")])
def test_curve_aliases_resolve(alias, name):
    assert timing.curve_name(alias) == name


def test_an_unknown_curve_is_a_usage_error_listing_the_curves():
    with pytest.raises(UsageError, match="linear"):
        timing.curve_name("bouncy")


@settings(max_examples=150, deadline=None)
@given(onset=st.floats(0.01, 3), offset=st.floats(0.01, 3), length=st.integers(2, 400),
       fps=st.sampled_from([12.0, 24.0, 25.0, 30.0, 60.0]), curve=st.sampled_from(CURVES))
def test_a_segment_starts_neutral_reaches_the_apex_and_returns(onset, offset, length, fps, curve):
    env = timing.Envelope(onset, offset, curve)
    ph = timing.phases(env, length, fps)
    w = timing.envelope_weights(env, length, fps)
    assert w.shape == (length + 1,)
    assert w[0] == 0.0 and w[-1] == 0.0
    assert w[ph.apex] == 1.0 and np.all(w[ph.apex:ph.hold_end + 1] == 1.0)
    assert np.all(np.diff(w[:ph.apex + 1]) >= -1e-12)  # rising
    assert np.all(np.diff(w[ph.hold_end:]) <= 1e-12)  # falling
    assert 1 <= ph.apex <= ph.hold_end <= length - 1
    if (onset + offset) * fps <= length:  # fits: the phases are the durations, snapped to frames
        assert abs(ph.onset - onset * fps) <= 0.5 + 1e-9 or ph.onset == 1  # at least a frame
        assert abs(ph.offset - offset * fps) <= 0.5 + 1e-9 or ph.offset == 1


def test_a_short_segment_shrinks_onset_and_offset_in_proportion():
    ph = timing.phases(timing.Envelope(1.0, 1.0), 12, 24.0)  # 0.5 s for 2 s of motion
    assert (ph.onset, ph.hold, ph.offset) == (6, 0, 6)


def test_offset_zero_ends_on_the_apex():
    w = timing.envelope_weights(timing.Envelope(0.5, 0.0), 47, 24.0)
    assert w[0] == 0 and w[12] == 1 and np.all(w[12:] == 1)


def test_default_knowing_on_1_48_at_24fps():
    tl = timing.build("knowing", fps=24)
    (seg,) = tl.segments
    assert (tl.start, tl.end) == (1, 48)
    ph = seg.phases(24)
    assert (seg.start + ph.apex, seg.start + ph.hold_end) == (13, 31)  # 0.5 s up, 0.7 s down
    assert tl.weights[0, 0] == 0 and tl.weights[12, 0] == 1 and tl.weights[-1, 0] == 0


def test_amused_smiles_rise_faster_than_polite_ones():
    hearty, friendly = timing.type_timing("hearty"), timing.type_timing("friendly")
    assert hearty.envelope.onset < friendly.envelope.onset
    w_h = timing.envelope_weights(hearty.envelope, 47, 24)
    w_f = timing.envelope_weights(friendly.envelope, 47, 24)
    assert np.all(w_h[1:8] > w_f[1:8])
    assert "Ambadar" in hearty.rationale


def test_every_per_type_default_is_a_catalogue_type_with_a_rationale():
    for type_id, t in timing.TYPE_TIMING.items():
        assert catalogue.is_known(type_id), type_id
        assert len(t.rationale) > 40
    assert timing.type_timing("studio_custom") is timing.DEFAULT_TIMING


def test_a_sequence_places_each_smile_on_its_segment():
    tl = timing.build("knowing:1-24,warm:25-60", fps=24)
    assert (tl.start, tl.end) == (1, 60)
    assert tl.smiles == ("knowing", "warm")
    k, w = tl.weights[:, 0], tl.weights[:, 1]
    assert np.all(k[24:] == 0) and np.all(w[:24] == 0)
    assert k.max() == 1 and w.max() == 1
    assert np.all(tl.active[:24] == 0) and np.all(tl.active[24:] == 1)
    assert tl.apex_frames() == [11, 25 + 12]  # 1-24 is shorter than 0.5 s + 0.7 s: shrunk


def test_user_overrides_beat_type_defaults():
    tl = timing.build("hearty", frames=(0, 99), fps=25, curve="linear", onset=1.0, offset=0.2)
    env = tl.segments[0].envelope
    assert (env.onset, env.offset, env.curve) == (1.0, 0.2, "linear")
    assert tl.segments[0].phases(25).apex == 25


@pytest.mark.parametrize("spec,frames,fps,message", [
    ("knowing", "10:5", 24, "reversed"),
    ("knowing", "5:5", 24, "empty"),
    ("knowing", "1-48", 24, "START:END"),
    ("knowing", "1:48", 0, "> 0"),
    ("knowing", "1:48", -24, "> 0"),
    ("knowing", "1:48", float("nan"), "> 0"),
    ("knowing:1-24,warm:24-48", None, 24, "overlap"),
    ("knowing:1-30,warm:20-48", None, 24, "overlap"),
    ("knowing:10-5", None, 24, "reversed"),
    ("knowing:1-24,warm", None, 24, "every smile its frame range"),
    ("knowing:1-60", "1:48", 24, "outside"),
    ("knowing,,warm", None, 24, "TYPE"),
])
def test_bad_timing_flags_are_usage_errors(spec, frames, fps, message):
    with pytest.raises(UsageError, match=message):
        timing.build(spec, frames=frames, fps=fps)


def test_negative_durations_are_refused():
    with pytest.raises(UsageError, match="onset"):
        timing.Envelope(-0.1, 0.5)
