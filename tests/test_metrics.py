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
