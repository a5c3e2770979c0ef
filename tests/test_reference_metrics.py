"""fdtools' metrics against the reference's own metric scripts, run on the same arrays.

The reference scripts are argparse programs that read ``.npy`` files and print rounded values, so
each is run as written on files written here, and its results are read at full precision from the
function's locals as it returns. Checkouts are given by environment variables; without them the
tests skip:

* ``FDTOOLS_FACEDIFFUSER_REF``: a uuembodiedsocialai/FaceDiffuser checkout
  (``evaluation/compute_objective_metrics.py``, ``evaluation/compute_objective_metrics_blendshape.py``);
* ``FDTOOLS_CODETALKER_REF``: a Doubiiu/CodeTalker checkout (``main/cal_metric.py``).

The region files and soft masks are the real ones in the shared data folder.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import os
import pickle
import shutil
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np
import pytest

from fdtools.evaluate.protocol import GroundTruth
from fdtools.evaluate.regions import resolve_regions
from fdtools.evaluate.score import Scorer
from fdtools.formats.regions import load_regions
from fdtools.metrics import diversity
from fdtools.rigs import F51_ORDER

BIWI_VERTICES, MULTIFACE_VERTICES = 23370, 6172
# float64 throughout; the two sides only sum in different orders
TOLERANCE = 1e-12


def reference_checkout(variable: str, script: str) -> Path:
    root = os.environ.get(variable)
    if not root:
        pytest.skip(f"{variable} is not set (a reference checkout holding {script})")
    path = Path(root) / script
    if not path.is_file():
        pytest.fail(f"{variable}={root}: no {script} there")
    return path


def load_script(path: Path) -> ModuleType:
    spec = importlib.util.spec_from_file_location(f"reference_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_reference(path: Path, function: str, args: list[str]) -> dict[str, Any]:
    """Run ``function`` of script ``path`` with command-line ``args``; its locals as it returns."""
    code = getattr(load_script(path), function)
    captured: dict[str, Any] = {}

    def profiler(frame, event, _arg):
        if event == "return" and frame.f_code is code.__code__:
            captured.update(frame.f_locals)

    old_argv, old_profile = sys.argv, sys.getprofile()
    sys.argv = [str(path), *args]
    sys.setprofile(profiler)
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            code()
    finally:
        sys.setprofile(old_profile)
        sys.argv = old_argv
    assert captured, f"{path.name}:{function} did not return"
    return captured


def assert_same(ours: float, theirs: float, what: str) -> None:
    assert abs(ours - float(theirs)) <= TOLERANCE * max(1.0, abs(float(theirs))), f"{what}: fdtools {ours!r}, reference {float(theirs)!r}"


def moving_face(rng: np.random.Generator, template: np.ndarray, n_frames: int) -> np.ndarray:
    """Non-uniform motion around a template: every vertex moves differently in every frame."""
    return template[None] + 0.01 * rng.normal(size=(n_frames, *template.shape)) * rng.uniform(0.2, 2.0, size=(1, len(template), 1))


def write_vertex_case(root: Path, rng: np.random.Generator, subjects: list[str], sentences: list[str], n_vertices: int,
                      pred_extra: tuple[int, ...]) -> dict[str, Any]:
    """GT / prediction files in the reference's layout; prediction lengths = GT length + ``pred_extra`` (cycled)."""
    (root / "gt").mkdir(parents=True)
    (root / "pred").mkdir()
    templates = {s: rng.normal(size=(n_vertices, 3)) for s in subjects}  # non-zero templates
    with open(root / "templates.pkl", "wb") as f:
        pickle.dump({s: t.reshape(-1) for s, t in templates.items()}, f)
    case = {"templates": templates, "pairs": []}
    for i, (subject, sentence) in enumerate((s, e) for s in subjects for e in sentences):
        n = 4 + (3 * i) % 5  # uneven lengths
        gt = moving_face(rng, templates[subject], n)
        pred = moving_face(rng, templates[subject], n + pred_extra[i % len(pred_extra)])
        np.save(root / "gt" / f"{subject}_{sentence}.npy", gt.reshape(n, -1))
        np.save(root / "pred" / f"{subject}_{sentence}_condition_{subject}.npy", pred.reshape(len(pred), -1))
        case["pairs"].append((subject, pred, gt))
    return case


def fdtools_vertex(case: dict[str, Any], region_dir: Path, n_vertices: int) -> dict[str, float]:
    """MVE, LVE, FDD, ABS_FDD through fdtools evaluate's scorer, with the regions read by fdtools."""
    regions = {k: v.indices for k, v in load_regions(region_dir, n_vertices).items()}
    scorer = Scorer("vertex", resolve_regions("vertex", "reference", regions=regions))
    rows = [scorer.terms(pred.reshape(len(pred), -1), GroundTruth(s, s, s, None, gt.reshape(len(gt), -1), np.zeros(1), case["templates"][s]))
            for s, pred, gt in case["pairs"]]
    return scorer.reduce(rows)


@pytest.fixture
def biwi_case(tmp_path, shared_data) -> tuple[Path, dict[str, Any]]:
    root = tmp_path / "biwi"
    case = write_vertex_case(root, np.random.default_rng(25), ["F2", "M3"], [f"e{i}" for i in range(37, 41)], BIWI_VERTICES,
                             pred_extra=(0, 2, 1, 3))  # cal_metric needs predictions at least as long as the truth
    (root / "regions").mkdir()
    for name in ("lve.txt", "fdd.txt"):
        shutil.copy(shared_data / "regions" / "biwi" / name, root / "regions" / name)
    return root, case


def vertex_args(root: Path, subjects: str, dataset: str) -> list[str]:
    return ["--train_subjects", subjects, "--pred_path", str(root / "pred"), "--gt_path", str(root / "gt"),
            "--region_path", str(root / "regions"), "--templates_path", str(root / "templates.pkl"), "--dataset", dataset]


def check_vertex_metrics(found: dict[str, Any], ours: dict[str, float]) -> None:
    assert_same(ours["MVE"], found["mean_distance"], "MVE")
    assert_same(ours["LVE"], np.mean(found["L2_dis_mouth_max"]), "LVE")
    assert_same(ours["FDD"], sum(found["motion_std_difference"]) / len(found["motion_std_difference"]), "FDD")
    assert_same(ours["ABS_FDD"], sum(found["abs_motion_std_difference"]) / len(found["abs_motion_std_difference"]), "ABS_FDD")


def test_biwi_vertex_metrics_equal_the_reference_script(biwi_case):
    script = reference_checkout("FDTOOLS_FACEDIFFUSER_REF", "evaluation/compute_objective_metrics.py")
    root, case = biwi_case
    found = run_reference(script, "main", vertex_args(root, "F2 M3", "BIWI"))
    check_vertex_metrics(found, fdtools_vertex(case, root / "regions", BIWI_VERTICES))


def test_biwi_lve_and_fdd_equal_codetalker_cal_metric(biwi_case):
    script = reference_checkout("FDTOOLS_CODETALKER_REF", "main/cal_metric.py")
    root, case = biwi_case
    args = [a for a in vertex_args(root, "F2 M3", "BIWI") if a not in ("--dataset", "BIWI")]
    assert all(len(pred) >= len(gt) for _, pred, gt in case["pairs"])  # cal_metric cuts only the prediction
    found = run_reference(script, "main", args)
    ours = fdtools_vertex(case, root / "regions", BIWI_VERTICES)
    assert_same(ours["LVE"], np.mean(found["L2_dis_mouth_max"]), "LVE")
    assert_same(ours["FDD"], sum(found["motion_std_difference"]) / len(found["motion_std_difference"]), "FDD")


def test_multiface_vertex_metrics_with_soft_masks_equal_the_reference_script(tmp_path, shared_data):
    script = reference_checkout("FDTOOLS_FACEDIFFUSER_REF", "evaluation/compute_objective_metrics.py")
    root = tmp_path / "multiface"
    case = write_vertex_case(root, np.random.default_rng(26), ["2", "3", "6"], [str(i) for i in range(46, 51)], MULTIFACE_VERTICES,
                             pred_extra=(-2, 0, 1, -1))  # predictions shorter than their truth too
    (root / "regions").mkdir()
    for name in ("weighted_mouth_mask.txt", "forehead_mask.txt"):
        shutil.copy(shared_data / "masks" / name, root / "regions" / name)
    found = run_reference(script, "main", vertex_args(root, "2 3 6", "multiface"))
    assert (len(found["mouth_map"]), len(found["upper_map"])) == (1438, 656)
    check_vertex_metrics(found, fdtools_vertex(case, root / "regions", MULTIFACE_VERTICES))


def test_test_b_diversity_equals_the_reference_compute_diversity(tmp_path):
    script = reference_checkout("FDTOOLS_FACEDIFFUSER_REF", "evaluation/compute_objective_metrics.py")
    rng = np.random.default_rng(27)
    conditions, unseen, sentences = ["F2", "F3", "M3"], ["F1", "M6"], [f"e{i}" for i in range(37, 41)]
    (tmp_path / "pred").mkdir()
    per_sequence = []
    for i, (subject, sentence) in enumerate((s, e) for s in unseen for e in sentences):
        template = rng.normal(size=(BIWI_VERTICES, 3))
        preds = [moving_face(rng, template, 3 + i % 3) for _ in conditions]
        for cond, pred in zip(conditions, preds):
            np.save(tmp_path / "pred" / f"{subject}_{sentence}_condition_{cond}.npy", pred.reshape(len(pred), -1))
        per_sequence.append(np.stack(preds))
    found = run_reference(script, "compute_diversity", ["--train_subjects", " ".join(conditions), "--test_subjects", " ".join(unseen),
                                                        "--pred_path", str(tmp_path / "pred"), "--dataset", "BIWI"])
    assert found["num_seq"] == len(per_sequence)
    assert_same(diversity.condition_diversity(per_sequence, "vertex"), found["diversity"] / found["num_seq"], "Diversity")


def rig_case(root: Path, rng: np.random.Generator, names: list[str], n_channels: int) -> list[tuple[np.ndarray, np.ndarray]]:
    (root / "gt").mkdir(parents=True)
    (root / "pred").mkdir()
    pairs = []
    for i, name in enumerate(names):
        n = 20 + 7 * i
        gt, pred = rng.uniform(0, 1, size=(n, n_channels)), rng.uniform(0, 1, size=(n + (-3, 0, 4)[i % 3], n_channels))
        np.save(root / "gt" / f"{name}.npy", gt)
        np.save(root / "pred" / f"{name}.npy", pred)
        pairs.append((pred, gt))
    return pairs


def fdtools_rig(pairs: list[tuple[np.ndarray, np.ndarray]], channel_names: list[str], formula: str) -> dict[str, float]:
    scorer = Scorer("rig", resolve_regions("rig", "reference", channel_names=channel_names), formula)
    return scorer.reduce([scorer.terms(p, GroundTruth("m", "m", "s", None, g, np.zeros(1), None)) for p, g in pairs])


def check_rig_metrics(found: dict[str, Any], pairs: list[tuple[np.ndarray, np.ndarray]], channel_names: list[str]) -> None:
    ours = fdtools_rig(pairs, channel_names, "summed")
    assert found["num_seq"] == len(pairs)
    assert_same(ours["MBE"], found["mve"] / found["num_seq"], "MBE")
    assert_same(ours["LBE"], found["lve"] / found["num_seq"], "LBE")
    assert_same(ours["FDD"], sum(found["motion_std_difference"]) / len(found["motion_std_difference"]), "FDD")
    assert_same(ours["ABS_FDD"], sum(found["abs_motion_std_difference"]) / len(found["abs_motion_std_difference"]), "ABS_FDD")
    # fdtools' own per-channel formula is a different number (the two coincide for one channel only)
    assert abs(fdtools_rig(pairs, channel_names, "channel_mean")["ABS_FDD"] - ours["ABS_FDD"]) > 1e-3


def test_beat_rig_metrics_equal_the_reference_blendshape_script(tmp_path):
    script = reference_checkout("FDTOOLS_FACEDIFFUSER_REF", "evaluation/compute_objective_metrics_blendshape.py")
    pairs = rig_case(tmp_path, np.random.default_rng(28), ["2_3_17", "4_0_5", "6_8_1", "8_2_40"], len(F51_ORDER))
    found = run_reference(script, "main_beat", ["--pred_path", str(tmp_path / "pred"), "--gt_path", str(tmp_path / "gt")])
    check_rig_metrics(found, pairs, list(F51_ORDER))


def test_uudamm_rig_metrics_equal_the_reference_blendshape_script(tmp_path):
    script = reference_checkout("FDTOOLS_FACEDIFFUSER_REF", "evaluation/compute_objective_metrics_blendshape.py")
    pairs = rig_case(tmp_path, np.random.default_rng(29), ["a_12", "a_907", "b_3"], 192)
    found = run_reference(script, "main", ["--pred_path", str(tmp_path / "pred"), "--gt_path", str(tmp_path / "gt")])
    check_rig_metrics(found, pairs, [f"ctrl{i}" for i in range(192)])
