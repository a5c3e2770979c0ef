"""Property tests of the metrics: the invariances each definition really has, and the ones it must not.

* every error metric is zero on identical inputs and symmetric in (prediction, truth);
* MVE, LVE, MBE, LBE and Diversity do not change under a common translation of everything compared,
  nor does FDD when the template moves with the frames (moving the prediction alone does change it);
* MVE, MBE, LBE and Diversity scale with |c| and LVE, FDD with c² when all coordinates are scaled by c;
* reordering the sequences changes none of them (frame-weighted sums and sequence means alike);
* FDD is a statistic over time, so reversing time changes nothing; a rig's FDD (both formulas) does not
  change under reordering or sign flips of the upper-face channels;
* Diversity does not depend on the order of the conditions.
"""

from __future__ import annotations

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from fdtools.metrics import diversity, rig, vertex  # noqa: E402

SETTINGS = settings(max_examples=40, deadline=None)
N_VERTICES, N_CHANNELS = 6, 5
LIPS, UPPER = np.array([0, 2, 3]), np.array([1, 4, 5])
MOUTH, UPPER_CHANNELS = np.array([0, 1]), np.array([2, 3, 4])


@st.composite
def vertex_cases(draw):
    """Two to three (pred, gt, template) triples with lengths 2..6 and a prediction of its own length."""
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    cases = []
    for _ in range(draw(st.integers(2, 3))):
        n_gt, n_pred = draw(st.integers(2, 6)), draw(st.integers(2, 6))
        template = rng.normal(size=(N_VERTICES, 3))
        cases.append((template + rng.normal(scale=0.3, size=(n_pred, N_VERTICES, 3)),
                      template + rng.normal(scale=0.3, size=(n_gt, N_VERTICES, 3)), template))
    return cases


@st.composite
def rig_cases(draw):
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    return [(rng.normal(size=(draw(st.integers(2, 6)), N_CHANNELS)), rng.normal(size=(draw(st.integers(2, 6)), N_CHANNELS)))
            for _ in range(draw(st.integers(2, 3)))]


def vertex_metrics(cases) -> dict[str, float]:
    return vertex.reduce_terms(vertex.sequence_terms(p, g, lip_vertices=LIPS, upper_vertices=UPPER, template=t) for p, g, t in cases)


def rig_metrics(cases, formula: str = "summed", upper=UPPER_CHANNELS) -> dict[str, float]:
    return rig.reduce_terms(rig.sequence_terms(p, g, mouth_channels=MOUTH, upper_channels=upper, fdd_formula=formula) for p, g in cases)


scales = st.floats(0.1, 10.0) | st.floats(-10.0, -0.1)
shifts = st.tuples(*[st.floats(-5.0, 5.0)] * 3)


@SETTINGS
@given(vertex_cases())
def test_vertex_metrics_are_zero_on_identical_inputs(cases):
    values = vertex_metrics([(g, g, t) for _, g, t in cases])
    assert values == {"MVE": 0.0, "LVE": 0.0, "FDD": 0.0, "ABS_FDD": 0.0}


@SETTINGS
@given(vertex_cases())
def test_vertex_errors_are_symmetric_and_fdd_changes_sign(cases):
    ours, swapped = vertex_metrics(cases), vertex_metrics([(g, p, t) for p, g, t in cases])
    assert swapped["MVE"] == pytest.approx(ours["MVE"], rel=1e-12) and swapped["LVE"] == pytest.approx(ours["LVE"], rel=1e-12)
    assert swapped["FDD"] == pytest.approx(-ours["FDD"], rel=1e-9, abs=1e-12)
    assert swapped["ABS_FDD"] == pytest.approx(ours["ABS_FDD"], rel=1e-9, abs=1e-12)


@SETTINGS
@given(vertex_cases(), shifts)
def test_vertex_metrics_ignore_a_common_translation(cases, shift):
    moved = vertex_metrics([(p + shift, g + shift, t + shift) for p, g, t in cases])
    for name, value in vertex_metrics(cases).items():
        assert moved[name] == pytest.approx(value, rel=1e-7, abs=1e-9), name


@SETTINGS
@given(vertex_cases(), scales)
def test_vertex_metrics_scale_with_the_coordinates(cases, c):
    scaled, ours = vertex_metrics([(c * p, c * g, c * t) for p, g, t in cases]), vertex_metrics(cases)
    assert scaled["MVE"] == pytest.approx(abs(c) * ours["MVE"], rel=1e-9)
    for name in ("LVE", "FDD", "ABS_FDD"):  # squared quantities
        assert scaled[name] == pytest.approx(c * c * ours[name], rel=1e-9, abs=1e-12), name


@SETTINGS
@given(vertex_cases(), st.randoms(use_true_random=False))
def test_vertex_metrics_ignore_the_order_of_sequences(cases, random):
    shuffled = list(cases)
    random.shuffle(shuffled)
    for name, value in vertex_metrics(cases).items():
        assert vertex_metrics(shuffled)[name] == pytest.approx(value, rel=1e-12, abs=1e-15), name


@SETTINGS
@given(vertex_cases())
def test_fdd_ignores_time_order_but_not_a_moved_prediction(cases):
    # cut to equal lengths first, so that reversing keeps the same frames in play
    cut = [(p[:min(len(p), len(g))], g[:min(len(p), len(g))], t) for p, g, t in cases]
    assert vertex_metrics([(p[::-1], g[::-1], t) for p, g, t in cut])["FDD"] == pytest.approx(vertex_metrics(cut)["FDD"], rel=1e-9, abs=1e-12)
    # FDD is measured against the template: moving the prediction alone changes it (a rigid shift of the
    # face is upper-face "motion"), while MVE's change is the shift itself
    shifted = [(p + np.array([1.0, 0.0, 0.0]), g, t) for p, g, t in cut]
    assert vertex_metrics(shifted)["FDD"] != pytest.approx(vertex_metrics(cut)["FDD"], rel=1e-6)


@SETTINGS
@given(rig_cases())
def test_rig_metrics_are_zero_on_identical_inputs_and_symmetric(cases):
    for formula in rig.RIG_FDD_FORMULAS:
        assert rig_metrics([(g, g) for _, g in cases], formula) == {"MBE": 0.0, "LBE": 0.0, "FDD": 0.0, "ABS_FDD": 0.0}
        ours, swapped = rig_metrics(cases, formula), rig_metrics([(g, p) for p, g in cases], formula)
        assert swapped["MBE"] == pytest.approx(ours["MBE"], rel=1e-12) and swapped["LBE"] == pytest.approx(ours["LBE"], rel=1e-12)
        assert swapped["FDD"] == pytest.approx(-ours["FDD"], rel=1e-9, abs=1e-12)


@SETTINGS
@given(rig_cases(), st.floats(-5.0, 5.0), st.randoms(use_true_random=False))
def test_rig_errors_ignore_a_common_offset_and_the_order_of_sequences(cases, offset, random):
    ours = rig_metrics(cases)
    moved = rig_metrics([(p + offset, g + offset) for p, g in cases])
    assert moved["MBE"] == pytest.approx(ours["MBE"], rel=1e-9) and moved["LBE"] == pytest.approx(ours["LBE"], rel=1e-9)
    shuffled = list(cases)
    random.shuffle(shuffled)
    for name, value in ours.items():
        assert rig_metrics(shuffled)[name] == pytest.approx(value, rel=1e-12, abs=1e-15), name


@SETTINGS
@given(rig_cases(), scales, st.permutations(list(UPPER_CHANNELS)), st.lists(st.sampled_from([-1.0, 1.0]), min_size=N_CHANNELS,
                                                                                  max_size=N_CHANNELS))
def test_rig_fdd_scales_and_ignores_channel_order_and_sign(cases, c, order, signs):
    for formula in rig.RIG_FDD_FORMULAS:
        ours = rig_metrics(cases, formula)
        scaled = rig_metrics([(c * p, c * g) for p, g in cases], formula)
        assert scaled["MBE"] == pytest.approx(abs(c) * ours["MBE"], rel=1e-9)
        assert scaled["FDD"] == pytest.approx(c * c * ours["FDD"], rel=1e-9, abs=1e-12)
        flipped = rig_metrics([(p * signs, g * signs) for p, g in cases], formula, upper=np.array(order))
        assert flipped["FDD"] == pytest.approx(ours["FDD"], rel=1e-9, abs=1e-12)


@SETTINGS
@given(st.integers(0, 2**32 - 1), st.integers(2, 4), shifts, scales)
def test_diversity_properties(seed, n_conditions, shift, c):
    rng = np.random.default_rng(seed)
    per_sequence = [rng.normal(size=(n_conditions, int(rng.integers(2, 5)), N_VERTICES, 3)) for _ in range(2)]
    value = diversity.condition_diversity(per_sequence)
    assert diversity.condition_diversity([np.repeat(s[:1], n_conditions, axis=0) for s in per_sequence]) == 0.0
    assert diversity.condition_diversity([s[::-1] for s in per_sequence]) == pytest.approx(value, rel=1e-12)
    assert diversity.condition_diversity([s + shift for s in per_sequence]) == pytest.approx(value, rel=1e-9)
    assert diversity.condition_diversity([c * s for s in per_sequence]) == pytest.approx(abs(c) * value, rel=1e-9)
