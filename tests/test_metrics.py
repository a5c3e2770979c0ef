"""Vertex (MVE, LVE, FDD) and rig (MBE, LBE, FDD) metrics on hand-checkable arrays."""

from __future__ import annotations

import numpy as np
import pytest

from fdtools.metrics import rig, vertex


def test_mve_is_frame_weighted_mean_l2():
    gt = [np.zeros((2, 2, 3)), np.zeros((1, 2, 3))]
    pred = [np.zeros((2, 2, 3)), np.zeros((1, 2, 3))]
    pred[0][0, 0] = [3, 4, 0]  # error 5 at one vertex of one frame
    pred[1][0, 1] = [0, 0, 1]  # error 1
    # 6 (frame, vertex) pairs in total
    assert vertex.mve(pred, gt) == pytest.approx(6 / 6)


def test_lve_is_mean_over_frames_of_max_squared_lip_error():
    gt = np.zeros((2, 3, 3))
    pred = np.zeros((2, 3, 3))
    pred[0, 0] = [1, 0, 0]  # lip vertex, sq error 1
    pred[0, 1] = [0, 2, 0]  # lip vertex, sq error 4 (the max in frame 0)
    pred[1, 2] = [9, 0, 0]  # not a lip vertex: ignored
    assert vertex.lve([pred], [gt], np.array([0, 1])) == pytest.approx((4 + 0) / 2)
    # flat (T, 3V) input gives the same value; lengths are cut to the shorter sequence
    assert vertex.lve([pred.reshape(2, -1)], [np.concatenate([gt, gt])], np.array([0, 1])) == pytest.approx(2.0)


def test_vertex_fdd_compares_upper_face_motion_std():
    template = np.zeros((2, 3))
    gt = np.zeros((4, 2, 3))
    gt[:, 0, 0] = [0, 1, 0, 1]  # squared displacement 0,1,0,1 -> std 0.5
    pred = np.zeros((4, 2, 3))
    assert vertex.fdd([pred], [gt], [template], np.array([0])) == pytest.approx(0.5)
    assert vertex.abs_fdd([gt], [pred], [template], np.array([0])) == pytest.approx(0.5)


def test_vertex_fdd_subtracts_each_sequences_template_and_averages_over_sequences():
    """Hand-computed FDD (CodeTalker): two sequences of different lengths and different, non-zero templates."""
    region = np.array([0, 1])  # vertex 2 is outside the upper face and moves a lot: ignored
    template_a = np.array([[1.0, 2.0, 3.0], [-1.0, 0.5, 2.0], [0.0, 0.0, 1.0]])
    template_b = np.array([[-5.0, 0.0, 1.0], [2.0, 2.0, 2.0], [1.0, 1.0, 1.0]])
    # sequence A, 4 frames: gt vertex 0 moves 0,1,0,1 along x (squared 0,1,0,1 -> std 0.5), vertex 1 moves
    # 0,2,0,2 along z (squared 0,4,0,4 -> std 2): s_gt = 1.25; the prediction holds the template: s_pred = 0
    gt_a = np.repeat(template_a[None], 4, axis=0)
    gt_a[:, 0, 0] += [0, 1, 0, 1]
    gt_a[:, 1, 2] += [0, 2, 0, 2]
    gt_a[:, 2, 1] += [0, 9, -9, 3]
    pred_a = np.repeat(template_a[None], 4, axis=0)
    # sequence B, 3 frames: gt holds the template (s_gt = 0); the prediction moves vertex 0 by 0,2,0 along y:
    # squared 0,4,0 -> std sqrt(32/9); s_pred = sqrt(32/9) / 2
    gt_b = np.repeat(template_b[None], 3, axis=0)
    pred_b = np.repeat(template_b[None], 3, axis=0)
    pred_b[:, 0, 1] += [0, 2, 0]
    pred_b[:, 2, 0] += [5, -5, 5]
    fdd_a, fdd_b = 1.25, -np.sqrt(32 / 9) / 2
    per_seq = vertex.fdd_per_sequence([pred_a, pred_b], [gt_a, gt_b], [template_a, template_b], region)
    np.testing.assert_allclose(per_seq, [fdd_a, fdd_b])
    # the mean over sequences, not over frames (A has 4 frames, B 3)
    assert vertex.fdd([pred_a, pred_b], [gt_a, gt_b], [template_a, template_b], region) == pytest.approx((fdd_a + fdd_b) / 2)
    assert vertex.abs_fdd([pred_a, pred_b], [gt_a, gt_b], [template_a, template_b], region) == pytest.approx((fdd_a - fdd_b) / 2)
    # flat (T, 3V) input and flat templates give the same
    flat = vertex.fdd([pred_a.reshape(4, -1), pred_b.reshape(3, -1)], [gt_a.reshape(4, -1), gt_b.reshape(3, -1)],
                      [template_a.reshape(-1), template_b.reshape(-1)], region)
    assert flat == pytest.approx((fdd_a + fdd_b) / 2)


def test_rig_mbe_and_lbe_are_sequence_weighted_mean_l2():
    gt = [np.zeros((2, 3)), np.zeros((4, 3))]
    pred = [np.array([[3.0, 4.0, 0.0], [0.0, 0.0, 0.0]]), np.zeros((4, 3))]
    # sequence 1: per-frame L2 5 and 0 -> 2.5; sequence 2: 0 -> mean over sequences 1.25
    assert rig.mbe(pred, gt) == pytest.approx(1.25)
    # mouth = channel 1 only: sequence 1 per-frame 4, 0 -> 2; sequence 2: 0
    assert rig.lbe(pred, gt, np.array([1])) == pytest.approx(1.0)


def test_rig_fdd_and_input_checks():
    gt = [np.array([[0.0], [1.0], [0.0], [1.0]])]
    assert rig.fdd([np.zeros((4, 1))], gt, np.array([0])) == pytest.approx(0.5)
    with pytest.raises(ValueError):
        rig.mbe([np.zeros((2, 3))], [])
    with pytest.raises(ValueError):
        vertex.lve([np.zeros((2, 2, 3))], [np.zeros((2, 2, 3))], np.array([], dtype=int))


def test_vertex_fdd_with_a_template_and_several_sequences():
    template = np.array([[1.0, 1.0, 1.0], [5.0, 5.0, 5.0]])
    gt_a = np.repeat(template[None], 4, axis=0)
    gt_a[:, 0, 0] += [0, 2, 0, 2]  # squared displacement 0, 4, 0, 4 -> std 2
    gt_b = np.repeat(template[None], 2, axis=0)
    gt_b[1, 0, 1] += 1  # squared displacement 0, 1 -> std 0.5
    pred_a = np.repeat(template[None], 4, axis=0)  # no motion: s = 0
    pred_b = gt_b.copy()
    pred_b[:, 0, 2] += [1, 1]  # constant extra offset: squared displacement 1, 2 -> std 0.5 as well
    preds, gts, templates = [pred_a, pred_b], [gt_a, gt_b], [template, template]
    assert vertex.fdd_per_sequence(preds, gts, templates, np.array([0])) == pytest.approx([2.0, 0.0])
    assert vertex.fdd(preds, gts, templates, np.array([0])) == pytest.approx(1.0)  # mean over sequences
    # vertex 1 never moves: both s are 0; ABS_FDD averages |s_gt - s_pred|
    assert vertex.abs_fdd([gt_a, gt_b], [pred_a, pred_b], templates, np.array([0, 1])) == pytest.approx((1.0 + 0.0) / 2)


def test_vertex_and_blendshape_definitions_differ_as_in_the_reference():
    # the same numbers read as a 1-vertex mesh (T, 1, 3) and as a 3-channel rig (T, 3)
    gt = [np.zeros((1, 3)), np.zeros((3, 3))]
    pred = [np.array([[3.0, 4.0, 0.0]]), np.zeros((3, 3))]
    # vertex MVE is frame-weighted: one error of 5 over 4 frames
    assert vertex.mve([p.reshape(-1, 1, 3) for p in pred], [g.reshape(-1, 1, 3) for g in gt]) == pytest.approx(5 / 4)
    # rig MBE is sequence-weighted: sequence means 5 and 0
    assert rig.mbe(pred, gt) == pytest.approx(5 / 2)
    # LVE is the squared error of the worst lip vertex; LBE the L2 norm over the mouth channels
    gt1, pred1 = np.zeros((1, 2, 3)), np.zeros((1, 2, 3))
    pred1[0, 0, 0], pred1[0, 1, 0] = 1.0, 2.0
    assert vertex.lve([pred1], [gt1], np.array([0, 1])) == pytest.approx(4.0)
    assert rig.lbe([np.array([[1.0, 2.0]])], [np.zeros((1, 2))], np.array([0, 1])) == pytest.approx(np.sqrt(5.0))
    # rig FDD uses raw values (no template): a constant offset changes it, unlike the vertex FDD with its template
    moving = np.array([[0.0], [1.0], [0.0], [1.0]])
    assert rig.fdd([moving + 1.0], [moving], np.array([0])) == pytest.approx(0.5 - 1.5)


def test_sequence_terms_reduce_to_the_list_metrics():
    rng = np.random.default_rng(0)
    template = rng.normal(size=(5, 3))
    gts = [template[None] + rng.normal(size=(n, 5, 3)) for n in (3, 7)]
    preds = [template[None] + rng.normal(size=(n, 5, 3)) for n in (4, 7)]  # the first pair is cut to 3 frames
    lips, upper = np.array([0, 1]), np.array([2, 3, 4])
    terms = [vertex.sequence_terms(p, g, lip_vertices=lips, upper_vertices=upper, template=template) for p, g in zip(preds, gts)]
    reduced = vertex.reduce_terms(terms)
    assert terms[0]["frames"] == 3
    assert reduced["MVE"] == pytest.approx(vertex.mve(preds, gts))
    assert reduced["LVE"] == pytest.approx(vertex.lve(preds, gts, lips))
    assert reduced["FDD"] == pytest.approx(vertex.fdd(preds, gts, [template] * 2, upper))
    rig_terms = [rig.sequence_terms(p.reshape(len(p), -1), g.reshape(len(g), -1), mouth_channels=np.array([0, 4]), upper_channels=np.array([7]))
                 for p, g in zip(preds, gts)]
    flat_p, flat_g = [p.reshape(len(p), -1) for p in preds], [g.reshape(len(g), -1) for g in gts]
    assert rig.reduce_terms(rig_terms)["MBE"] == pytest.approx(rig.mbe(flat_p, flat_g))
    assert rig.reduce_terms(rig_terms)["LBE"] == pytest.approx(rig.lbe(flat_p, flat_g, np.array([0, 4])))
    assert rig.reduce_terms(rig_terms)["FDD"] == pytest.approx(rig.fdd(flat_p, flat_g, np.array([7])))


def test_condition_diversity_is_pairwise_over_conditions_then_mean_over_sequences():
    from fdtools.metrics import diversity

    # sequence 1: three conditions, one frame, one vertex: distances 5, 1 and sqrt(26)
    seq1 = np.array([[[[0.0, 0, 0]]], [[[3.0, 4, 0]]], [[[0.0, 0, 1]]]])
    # sequence 2: two conditions, two frames, two vertices, every vertex 2 apart
    seq2 = np.stack([np.zeros((2, 2, 3)), np.full((2, 2, 3), 2 / np.sqrt(3))])
    first = (5 + 1 + np.sqrt(26)) / 3
    assert diversity.pairwise_distance(seq1, "vertex") == pytest.approx(first)
    assert diversity.condition_diversity([seq1, seq2]) == pytest.approx((first + 2.0) / 2)
    # rig data: per-frame L2 over the channels; a region selects channels
    rig_preds = np.array([[[0.0, 0.0, 7.0]], [[3.0, 4.0, 7.0]]])
    assert diversity.pairwise_distance(rig_preds, "rig") == pytest.approx(5.0)
    assert diversity.pairwise_distance(rig_preds, "rig", np.array([1])) == pytest.approx(4.0)
    # spread: std across predictions, averaged over frames and channels ((1.5 + 2 + 0) / 3)
    assert diversity.spread(rig_preds, "rig") == pytest.approx(3.5 / 3)
    with pytest.raises(ValueError, match="at least two"):
        diversity.pairwise_distance(rig_preds[:1], "rig")


def test_mean_over_replicates_averages_each_condition_once():
    from fdtools.metrics import mean_over_replicates

    per_condition = {"F2": {"MVE": 1.0, "LVE": 2.0}, "F3": {"MVE": 3.0, "LVE": 6.0}, "M3": {"MVE": 5.0, "LVE": 1.0, "FDD": 9.0}}
    assert mean_over_replicates(per_condition) == {"MVE": pytest.approx(3.0), "LVE": pytest.approx(3.0)}
    with pytest.raises(ValueError):
        mean_over_replicates({})
