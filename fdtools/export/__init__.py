"""``fdtools export``: write store sequences in the formats engines and DCC tools read.

One module per format family; :data:`EXPORTERS` maps a format name to its per-sequence writer:

=============  ===========  ==========================================================================
format         data         files per sequence
=============  ===========  ==========================================================================
``livelink``   rig (ARKit)  ``<seq>.csv``: the 63-column Live Link Face CSV (:mod:`.livelink`)
``gltf``       rig, vertex  ``<seq>.gltf`` + ``<seq>.bin``: morph-target weight animation (:mod:`.gltf`)
``glb``        rig, vertex  ``<seq>.glb``: the same, one binary file
``usd``        rig, vertex  ``<seq>.usda`` (a bound BlendShape mesh + SkelAnimation) / ``<seq>.usdc`` (points)
``maya``       rig          ``<seq>.anim``: keyed curves, Maya ASCII anim format (:mod:`.maya`)
``maya-csv``   rig          ``<seq>.csv``: Ray-rig control CSV (+ RayControls lists, or channels.txt)
``obj``/``ply``  vertex     ``<seq>/frame_NNNNNN.obj|ply`` + ``templates/`` (the meshseq layout)
``npy``        rig, vertex  ``<seq>.npy`` + ``<seq>.json`` (fps, shape, channel names)
=============  ===========  ==========================================================================

Every format writes the sequence's audio as ``<seq>.wav`` (16 kHz, 16-bit) beside the animation,
and ``fdtools-export.json`` in the output folder lists every file with fps, frame count and channels
(``ingest meshseq`` reads it back for an OBJ/PLY export). An exporter may return
:class:`.common.SequenceFiles`, whose ``report`` facts (values clamped, a Maya resampling) join the
sequence's entry.
Sequences are read and written one at a time.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from fdtools.errors import ConfigError
from fdtools.finite import require_finite
from fdtools.export.arrays import export_npy, export_obj, export_ply
from fdtools.export.common import ExportInfo, atomic_file, file_stem, option_or
from fdtools.export.gltf import export_glb, export_gltf
from fdtools.export.livelink import export_livelink
from fdtools.export.maya import export_maya_anim, export_maya_csv
from fdtools.export.timing import ResampledSequence, check_export_fps, resample_sequence
from fdtools.export.usd import export_usd

Exporter = Callable[[Any, ExportInfo, Path, dict[str, Any]], list[Path]]
EXPORTERS: dict[str, tuple[Exporter, tuple[str, ...]]] = {
    "livelink": (export_livelink, ("rig",)),
    "gltf": (export_gltf, ("rig", "vertex")),
    "glb": (export_glb, ("rig", "vertex")),
    "usd": (export_usd, ("rig", "vertex")),
    "maya": (export_maya_anim, ("rig",)),
    "maya-csv": (export_maya_csv, ("rig",)),
    "obj": (export_obj, ("vertex",)),
    "ply": (export_ply, ("vertex",)),
    "npy": (export_npy, ("rig", "vertex")),
}
MANIFEST = "fdtools-export.json"


def formats_for(kind: str) -> list[str]:
    """Export formats that accept a dataset of ``kind``."""
    return [name for name, (_, kinds) in EXPORTERS.items() if kind in kinds]


def export_info(ds: Any) -> ExportInfo:
    names = ds.channel_names if ds.kind == "rig" else None
    return ExportInfo(store=str(ds.store.path), dataset=ds.name, kind=ds.kind, fps=ds.fps,
                      channel_names=tuple(names) if names else None, faces=ds.faces, extra=dict(ds.attrs.get("extra", {})),
                      units=str(ds.units))


@dataclass
class ExportPlan:
    """A checked export: the writer, the dataset facts, the sequences and any notes for the user."""

    ds: Any
    fmt: str
    exporter: Exporter
    info: ExportInfo
    names: list[str]
    options: dict[str, Any]
    notes: list[str] = field(default_factory=list)
    entry_fields: dict[str, Any] = field(default_factory=dict)  # format-specific facts for every manifest entry


def plan_export(ds: Any, fmt: str, *, sequences: list[str] | None = None, options: dict[str, Any] | None = None) -> ExportPlan:
    """Check that ``fmt`` can hold dataset ``ds`` and the sequences exist (before any file is written)."""
    if fmt not in EXPORTERS:
        raise ConfigError(f"unknown export format {fmt!r} (formats: {', '.join(EXPORTERS)})")
    exporter, kinds = EXPORTERS[fmt]
    if ds.kind not in kinds:
        raise ConfigError(f"{ds.store.path}/{ds.name}: format {fmt!r} exports {' or '.join(kinds)} data; this dataset is {ds.kind} "
                          f"(formats for it: {', '.join(formats_for(ds.kind))})")
    names = list(sequences) if sequences else ds.sequences
    unknown = [n for n in names if n not in set(ds.sequences)]
    if unknown:
        raise ConfigError(f"{ds.store.path}/{ds.name}: no sequence(s) {', '.join(unknown[:10])}")
    stems: dict[str, str] = {}
    for name in names:
        other = stems.setdefault(file_stem(name), name)
        if other != name:
            raise ConfigError(f"{ds.store.path}/{ds.name}: sequences {other!r} and {name!r} would write the same file name {file_stem(name)!r}")
    info = export_info(ds)
    plan = ExportPlan(ds, fmt, exporter, info, names, dict(options or {}))
    if plan.options.get("fps") is not None:
        plan.options["fps"] = check_export_fps(plan.options["fps"])
        if plan.options["fps"] != ds.fps:
            plan.notes.append(f"resampled from {ds.fps:g} to {plan.options['fps']:g} fps (linear interpolation of the frames; audio as it is)")
        else:
            plan.options["fps"] = None  # already at that rate: the frames as stored
    if fmt == "maya":
        from fdtools.export.maya import anim_channels, resample_note

        anim_channels(info, plan.options)  # every name checked before the output folder is made
        note = resample_note(plan.options.get("fps") or ds.fps)
        if note:
            plan.notes.append(note)
    if fmt == "livelink":
        from fdtools.export.livelink import column_index

        _, missing = column_index(info)  # fails early for non-ARKit channels
        if missing:
            plan.notes.append(f"Live Link Face columns written as 0 (not in the dataset): {', '.join(missing)}")
    if fmt == "usd" and plan.options.get("model") is not None:  # a USD stage carries the model's mesh as a basis
        if plan.options.get("basis") is not None:
            raise ConfigError(f"{ds.store.path}/{ds.name}: --model and --basis both name the mesh of a USD export; give one")
        if ds.kind != "rig":
            raise ConfigError(f"{ds.store.path}/{ds.name}: --model binds rig channels to a model's blend shapes; this dataset is {ds.kind}")
        plan.options["basis"] = plan.options.pop("model")
    if plan.options.get("basis") is not None:
        from fdtools.basis import bind_channels, read_basis

        if fmt not in ("gltf", "glb", "usd") or ds.kind != "rig" or plan.options.get("model"):
            raise ConfigError(f"{ds.store.path}/{ds.name}: --basis exports rig data as gltf, glb or usd (not with --model); "
                              f"this is {ds.kind} data as {fmt}")
        basis = read_basis(plan.options["basis"])
        binding = bind_channels(list(info.channel_names or []), basis, where=f"{ds.store.path}/{ds.name}")
        plan.options["basis"] = basis
        if binding.unbound_shapes:
            plan.notes.append(f"shapes of {basis.source} held at 0 (no channel of their name): {', '.join(binding.unbound_shapes)}")
        if binding.unused_channels:
            plan.notes.append(f"channels no shape of {basis.source} takes: {', '.join(binding.unused_channels)}")
    if fmt == "usd":
        plan.notes += _usd_notes(plan)
    if fmt in ("gltf", "glb") and ds.kind == "vertex":
        from fdtools.export.motion_basis import DEFAULT_MAX_TARGETS, DEFAULT_TOLERANCE, check_basis_options

        check_basis_options(float(option_or(plan.options, "vertex_tolerance", DEFAULT_TOLERANCE)),
                            int(option_or(plan.options, "max_morph_targets", DEFAULT_MAX_TARGETS)))
    if fmt in ("gltf", "glb"):
        plan.entry_fields["animation"] = {"index": 0}  # the clip's name is the sequence's, filled per entry
    if fmt in ("gltf", "glb") and plan.options.get("model"):
        from fdtools.export.gltf import model_animation_names, model_coverage

        if ds.kind != "rig":
            raise ConfigError(f"{ds.store.path}/{ds.name}: --model animates a model's morph targets; this dataset is {ds.kind}")
        model = Path(plan.options["model"])
        plan.notes += model_coverage(info, model)
        own = model_animation_names(model)
        if own and plan.options.get("replace_animations"):
            plan.notes.append(f"{model.name}: its own animations dropped (--replace-animations): {', '.join(own)}")
            plan.entry_fields["animation"]["dropped_model_animations"] = own
        elif own:
            plan.notes.append(f"{model.name}: its own animations kept after ours (ours is the first): {', '.join(own)}")
            plan.entry_fields["animation"]["model_animations"] = own
    elif plan.options.get("replace_animations"):
        raise ConfigError("--replace-animations drops the animations of a --model glTF/GLB; give --model (formats gltf, glb)")
    return plan


def _usd_notes(plan: ExportPlan) -> list[str]:
    """Pick the mesh of a rig USD stage when none was given, and say what the stage's units rest on."""
    from fdtools.export.usd import UNKNOWN_METERS_PER_UNIT, meters_per_unit, recorded_basis

    notes = []
    if plan.ds.kind == "rig" and plan.options.get("basis") is None:
        basis = recorded_basis(plan.info)
        if basis is not None:
            plan.options["basis"] = basis
            notes.append(f"mesh: the basis the dataset was solved on, {basis.source}")
        else:
            notes.append("no --model: the stage's mesh is a one-triangle placeholder whose blend shapes (one per channel, "
                         "zero offsets) carry the names; give --model RIG (.usd, .glb/.gltf, OBJ folder) for the rig's own mesh")
            return notes
    units = plan.options["basis"].units if plan.ds.kind == "rig" else plan.info.units
    if meters_per_unit(units) is None:
        notes.append(f"units {units!r} are not a length: metersPerUnit written as {UNKNOWN_METERS_PER_UNIT:g} (USD's default), coordinates as stored")
    return notes


def run_export(plan: ExportPlan, out_dir: str | Path, *, on_sequence: Callable[[str], None] | None = None,
               final_dir: str | Path | None = None) -> dict[str, Any]:
    """Write every sequence of ``plan`` into ``out_dir`` and update its manifest; returns a report.

    ``final_dir``: where ``out_dir``, a staging folder, is moved once complete (``fdtools animate``);
    the report and manifest name that folder, and a store inside the staging folder by its final path.
    """
    out_dir = Path(out_dir)
    shown = Path(final_dir) if final_dir is not None else out_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    entries = []
    for name in plan.names:
        seq = plan.ds.sequence(name)
        if plan.options.get("fps"):
            seq = resample_sequence(seq, float(plan.options["fps"]))
        # every format writes these frames (or values computed from them): none may carry NaN/Inf out
        require_finite(f"{plan.info.store}/{plan.info.dataset}/{name}: frames", seq.frames)
        files = plan.exporter(seq, plan.info, out_dir, plan.options)
        entry = {"sequence": name, "subject": seq.subject, "frames": seq.n_frames, "fps": seq.fps,
                 "audio": any(Path(f).suffix == ".wav" for f in files),
                 "files": [Path(f).relative_to(out_dir).as_posix() for f in files], **getattr(files, "report", {})}
        if isinstance(seq, ResampledSequence):
            entry["source_fps"], entry["source_frames"] = seq.source.fps, seq.source.n_frames
        for key, value in plan.entry_fields.items():
            entry[key] = {"name": name, **value} if key == "animation" else value
        entries.append(entry)
        if on_sequence is not None:
            on_sequence(name)
    clamped = [e["clamped"] for e in entries if "clamped" in e]  # livelink: values clamped into [0, 1]
    clamped_total = {k: sum(c[k] for c in clamped) for k in ("below", "above")} if clamped else None
    notes = list(plan.notes)
    if clamped_total:
        notes.append(f"blendshape values clamped to [0, 1]: {clamped_total['below']} below 0, {clamped_total['above']} above 1"
                     if any(clamped_total.values()) else "blendshape values all within [0, 1]: none clamped")
    info = plan.info
    store = info.store
    if final_dir is not None and Path(store).is_relative_to(out_dir):
        store = str(shown / Path(store).relative_to(out_dir))
    report = {"format": plan.fmt, "store": store, "dataset": info.dataset, "kind": info.kind, "out": str(shown),
              "channels": list(info.channel_names) if info.channel_names else None, "sequences": entries, "notes": notes}
    if clamped_total:
        report["clamped"] = clamped_total
    _update_manifest(out_dir, report)
    return report


def export_dataset(ds: Any, fmt: str, out_dir: str | Path, *, sequences: list[str] | None = None, options: dict[str, Any] | None = None,
                   on_sequence: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Export sequences (default: all) of dataset ``ds`` as ``fmt`` into ``out_dir``; returns a report."""
    return run_export(plan_export(ds, fmt, sequences=sequences, options=options), out_dir, on_sequence=on_sequence)


def _update_manifest(out_dir: Path, report: dict[str, Any]) -> None:
    path = out_dir / MANIFEST
    try:
        manifest = json.loads(path.read_text()) if path.is_file() else {}
    except (OSError, json.JSONDecodeError):
        manifest = {}
    exports = manifest.get("exports", {}) if isinstance(manifest.get("exports"), dict) else {}
    exports[report["format"]] = report
    with atomic_file(path) as tmp:
        tmp.write_text(json.dumps({"generator": "fdtools export", "exports": exports}, indent=2) + "\n", encoding="utf-8")


__all__ = ["EXPORTERS", "ExportInfo", "ExportPlan", "export_dataset", "formats_for", "plan_export", "run_export"]
