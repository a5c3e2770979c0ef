"""Procedural blinks and eye darts: their rate and duration statistics, seeding, and that channels a
model drives are never overridden."""

from __future__ import annotations

import numpy as np
import pytest

from fdtools.errors import ConfigError
from fdtools.rigs.arkit import ARKIT_52
from fdtools.rigs.blinks import GAZE_CHANNELS, UpperFace, UpperFaceStatistics, sequence_seed, upper_face_track

FPS = 30.0
MINUTES = 30


@pytest.fixture(scope="module")
def long_track():
    return upper_face_track(int(MINUTES * 60 * FPS), FPS, sequence_seed(7, "take"))


def test_rate_duration_and_shape_follow_the_statistics(long_track):
    stats = UpperFaceStatistics()
    blinks = long_track.blinks
    rate = len(blinks) / MINUTES
    assert abs(rate - stats.blinks_per_minute) < 0.1 * stats.blinks_per_minute, rate
    durations = np.array([b.duration_s for b in blinks])
    assert durations.min() >= 0.1 and durations.max() <= 0.4
    assert 0.17 < np.median(durations) < 0.23 and durations.std() > 0.03  # spread, not one fixed length
    assert all(b.closing_s < b.opening_s for b in blinks)
    doubles = np.mean([b.second_of_double for b in blinks])
    assert 0.03 < doubles < 0.13, doubles
    episodes = np.array([b.start_s for b in blinks if not b.second_of_double])
    gaps = np.diff(episodes)
    assert gaps.min() >= stats.min_interval_s and gaps.std() > 0.5  # irregular, never back to back
    ends = np.array([b.start_s + b.duration_s for b in blinks])
    assert (np.array([b.start_s for b in blinks[1:]]) > ends[:-1]).all()  # no blink starts before the last has ended
    # the frames show every blink: one rise through half closure per blink, each reaching full closure
    curve = long_track.blink
    rises = np.flatnonzero((curve[1:] >= 0.5) & (curve[:-1] < 0.5))
    assert len(rises) == len(blinks) and curve.max() == 1.0
    # closing is faster on the frames too: frames from onset to the closed frame vs closed frame to open
    down, up = [], []
    for b in blinks[:200]:
        first, last = int(np.ceil(b.start_s * FPS)), int(np.floor((b.start_s + b.duration_s) * FPS))
        segment = curve[first:last + 1]
        peak = int(np.argmax(segment))
        down.append(peak), up.append(len(segment) - 1 - peak)
    assert np.mean(down) < np.mean(up)
    # darts: fixations of about 1.5 s on average, gaze within the limits, both eyes the same way
    assert 0.5 < MINUTES * 60 / long_track.darts < 2.5
    gaze = long_track.gaze
    assert all(0 <= gaze[c].min() and gaze[c].max() <= UpperFaceStatistics().gaze_max for c in GAZE_CHANNELS)
    assert np.array_equal(gaze["eyeLookInLeft"], gaze["eyeLookOutRight"])
    assert not (gaze["eyeLookInLeft"] > 0)[gaze["eyeLookOutLeft"] > 0].any()


def test_a_seed_reproduces_the_blinks_and_another_changes_them():
    n = int(60 * FPS)
    a, b = (upper_face_track(n, FPS, sequence_seed(3, "clip")) for _ in range(2))
    assert a.blinks == b.blinks and np.array_equal(a.blink, b.blink) and all(np.array_equal(a.gaze[c], b.gaze[c]) for c in GAZE_CHANNELS)
    for other in (sequence_seed(4, "clip"), sequence_seed(3, "other clip")):
        assert upper_face_track(n, FPS, other).blinks != a.blinks


def test_channels_the_model_drives_are_left_alone():
    names = list(ARKIT_52)
    t = np.arange(300) / FPS
    frames = np.zeros((300, len(names)), np.float32)
    frames[:, names.index("jawOpen")] = 0.5 + 0.4 * np.sin(2 * np.pi * 3 * t)
    frames[:, names.index("eyeBlinkRight")] = 0.3 + 0.3 * np.sin(2 * np.pi * 0.5 * t)  # the model blinks this eye
    frames[:, names.index("eyeLookUpLeft")] = 0.2  # held still, not at 0
    face = UpperFace(names, FPS, seed=1)
    out = face.apply("seq", frames)
    driven = [n for n in names if not n.startswith(("eyeBlink", "eyeLook"))] + ["eyeBlinkRight"]
    for name in driven:
        assert np.array_equal(out[:, names.index(name)], frames[:, names.index(name)]), name
    left = out[:, names.index("eyeBlinkLeft")]
    assert left.max() == 1.0 and face.report["seq"]["blinks"] > 0 and "eyeBlinkRight" in face.report["seq"]["left_to_model"]
    assert out[:, names.index("eyeLookUpLeft")].min() >= 0.2 and out.min() >= 0 and out.max() <= 1
    # the same sequence in two windows gives the same frames as in one
    again = UpperFace(names, FPS, seed=1)
    halves = np.concatenate([again.apply("seq", frames[:150], 0, 300), again.apply("seq", frames[150:], 150, 300)])
    np.testing.assert_array_equal(halves, out)


def test_blinks_need_arkit_eye_channels():
    with pytest.raises(ConfigError, match="ARKit channel names"):
        UpperFace.for_channels(["mouth_stretch_c", "jawOpen"], FPS, 0, "run")
    with pytest.raises(ConfigError, match="eyeBlinkLeft"):
        UpperFace.for_channels(["jawOpen", "mouthClose"], FPS, 0, "run")
    with pytest.raises(ConfigError, match="out of range"):
        UpperFaceStatistics(blinks_per_minute=float("nan"))
