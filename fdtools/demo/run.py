"""The steps of ``fdtools demo`` in order, and :func:`run_demo` that runs them.

For each demo pipeline (``pipelines/*-demo.yaml``: one vertex and one rig dataset) it runs the
pipeline's own recipe, so the demo exercises exactly what a user would run by hand::

    synth -> ingest -> split -> info/validate -> train (short) -> lip error vs baseline -> sample into a store
          -> retarget the rig predictions to a custom rig -> export to every format

Every step is idempotent: a re-run skips the data steps already done and resumes training.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any, Callable

from fdtools.errors import ConfigError, FdtoolsDataWarning, ValidationError

DEMO_PIPELINES = ("biwi-demo", "beat-demo")
JOINT_PIPELINE = "joint-demo"  # its heads train on the datasets of DEMO_PIPELINES


def prepare_dataset(doc: dict[str, Any], out: Path, store: Path, log: Callable[[str], None]) -> str:
    """Synthesize, ingest and split the dataset of pipeline document ``doc``; returns the dataset name."""
    from fdtools import open_store
    from fdtools.ingest import ingest
    from fdtools.splits import split_dataset
    from fdtools.synth import get_synth

    dataset = doc["dataset"]
    synth, ingest_spec, split = doc["synth"], doc["ingest"], doc["split"]
    src = out / "sources" / doc["name"]
    if not (src / ".fdtools-synth-done").exists():
        write, defaults = get_synth(synth["format"])
        summary = write(src, **{**defaults, **synth.get("options", {})})
        (src / ".fdtools-synth-done").write_text("ok\n")
        count = summary.get("sequences", summary.get("takes", "?"))
        log(f"synth {synth['format']}: {len(count) if isinstance(count, list) else count} sequences -> {src}"
            + (f" (face: {summary['base_mesh']})" if "base_mesh" in summary else ""))
        note = base_mesh_note(summary)
        if note:
            log(note)
    if not (store.exists() and dataset in open_store(store).datasets):
        regions = src / "regions" if (src / "regions").is_dir() else None
        report = ingest(ingest_spec["format"], src, store, name=dataset, options=ingest_spec.get("options", {}), regions=regions, command=f"fdtools demo ({doc['name']})")
        log(f"ingest {ingest_spec['format']}: {report.n_sequences} sequences, {report.n_frames} frames in {report.seconds:.1f} s")
    ds = open_store(store, mode="r+")[dataset]
    scheme = split["scheme"]
    if scheme not in ds.splits:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FdtoolsDataWarning)
            result = split_dataset(ds, scheme, params=split.get("params", {}), seed=split.get("seed"))
        log(f"split {scheme}: " + ", ".join(f"{k}={v}" for k, v in result.counts().items()))
    return dataset


def base_mesh_note(synth_summary: dict[str, Any]) -> str | None:
    """A note when a synthetic vertex dataset fell back to the procedural face for want of the shared data."""
    if synth_summary.get("base_mesh") != "procedural" or synth_summary.get("format") != "biwi":
        return None
    return ("note: no shared data folder (../shared/data or $FDTOOLS_SHARED_DATA), so the BIWI demo runs on the "
            "procedural stand-in face; with it, the demo's face is the real BIWI topology, decimated")


def _joint_step(store: Path, out: Path, datasets: dict[str, str], runs: dict[str, Any], epochs: int | None,
                log: Callable[[str], None]) -> dict[str, Any]:
    """Train and score the joint demo model, then sample every head into ``OUT/predictions-joint.zarr``."""
    from fdtools.demo.sample import sample_demo_heads
    from fdtools.demo.train import train_and_evaluate_joint
    from fdtools.pipeline import load_pipeline

    pipe = load_pipeline(JOINT_PIPELINE, [f"train.epochs={epochs}"] if epochs else [])
    wanted = [head["dataset"] for head in pipe.heads.values()]
    missing = [d for d in wanted if d not in datasets.values()]
    if missing:
        raise ConfigError(f"the joint demo needs the datasets {', '.join(wanted)}; this demo prepared {', '.join(datasets.values())}")
    singles = {datasets[name]: run for name, run in runs.items()}
    run_dir = out / "runs" / JOINT_PIPELINE
    result = train_and_evaluate_joint(pipe, store, run_dir, singles=singles, log=log)
    predictions = sample_demo_heads(run_dir, list(pipe.heads), out / "predictions-joint.zarr", log=log)
    if predictions is not None:
        result["predictions"] = predictions
    return result


def _retarget_and_export_step(store: Path, datasets: list[dict[str, Any]], out: Path, log: Callable[[str], None],
                              predictions: Path | None) -> dict[str, Any] | None:
    """Retarget the rig predictions (ground truth without a trained run) to the demo's custom rig; export to every format."""
    from fdtools.demo.export import retarget_and_export

    rig = next((d["name"] for d in datasets if d["kind"] == "rig"), None)
    vertex = next((d["name"] for d in datasets if d["kind"] == "vertex"), None)
    if rig is None:
        return None
    from fdtools import open_store

    sampled = open_store(predictions).datasets if predictions is not None and predictions.exists() else []
    if rig not in sampled:
        log(f"export: no predictions of {rig}, so its ground truth is retargeted and exported")
    return retarget_and_export(predictions if rig in sampled else store, rig, out, log,
                               vertex_store=predictions if vertex in sampled else store, vertex_dataset=vertex)


def run_demo(out: str | Path, *, pipelines: tuple[str, ...] = DEMO_PIPELINES, train: bool = True, epochs: int | None = None,
             joint: bool = False, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Run the demo into folder ``out``; returns a JSON-able summary.

    ``joint``: also train :data:`JOINT_PIPELINE` (one trunk with a head per demo dataset) on the same
    store, score each head next to its single-dataset run and sample the real speech with every head.
    """
    from fdtools.pipeline import load_pipeline_document
    from fdtools.store.info import store_summary
    from fdtools.store.validate import validate_store

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    store = out / "store.zarr"
    docs = {name: load_pipeline_document(name) for name in pipelines}
    datasets = {name: prepare_dataset(doc, out, store, log) for name, doc in docs.items()}
    problems = validate_store(store)
    if problems:
        raise ValidationError(store, problems)
    summary: dict[str, Any] = {"store": str(store), "datasets": store_summary(store)["datasets"], "valid": True, "runs": {}}
    for ds in summary["datasets"]:
        shape = f"{ds['vertices']} vertices" if ds["kind"] == "vertex" else f"{ds['channels']} channels"
        log(f"info {ds['name']}: {ds['kind']}, {ds['sequences']} sequences, {ds['frames']} frames ({ds['duration_s'] / 60:.1f} min) "
            f"at {ds['fps']:g} fps, {len(ds['subjects'])} subjects, {shape}, splits {', '.join(ds['splits'])}")
    log(f"validate {store}: valid ({len(datasets)} datasets)")
    from fdtools.render.preview import write_dataset_previews

    summary["previews"] = write_dataset_previews(store, out / "previews", log=log)
    log(f"look at it: fdtools view {store}   (then open the printed address)")
    if train:
        from fdtools.demo.train import train_and_evaluate

        from fdtools.demo.sample import sample_demo_run

        for name in pipelines:
            summary["runs"][name] = train_and_evaluate(name, store, out / "runs" / name, dataset=datasets[name], epochs=epochs, log=log)
        predictions = out / "predictions.zarr"
        summary["predictions"] = {"store": str(predictions)}
        for name in pipelines:
            summary["predictions"][datasets[name]] = sample_demo_run(out / "runs" / name, store, datasets[name], predictions, log=log)
        log(f"animation store: {predictions} (try: fdtools info {predictions})")
        if joint:
            summary["joint"] = _joint_step(store, out, datasets, summary["runs"], epochs, log)
    summary["export"] = _retarget_and_export_step(store, summary["datasets"], out / "export", log,
                                                  predictions=out / "predictions.zarr")
    return summary
