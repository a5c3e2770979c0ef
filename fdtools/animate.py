"""``fdtools animate``: audio in, a file for your rig out, in one call.

The same code paths as the three commands it replaces, in order:

1. ``fdtools sample``: :func:`fdtools.sample.run.load_run` (so ``--model`` takes whatever ``sample``
   takes: a run folder, an exported run, a bundled model name) and
   :func:`fdtools.sample.to_store.sample_heads_to_store`, into a store;
2. ``fdtools retarget apply``: :func:`fdtools.retarget.apply.plan_apply` / ``run_apply``, once per
   map of the rig plan (below), each into its own store;
3. ``fdtools export``: :func:`fdtools.export.plan_export` / ``run_export``.

**The rig plan** (:func:`plan_rig`) turns the model's channels into the ``--rig`` channels:

* a name set (default ``arkit52``): nothing when the channels already are that set (or, for
  ``arkit52``, are ARKit names); else a bundled map from exactly these channels to the set
  (``facegood116-to-arkit52`` for FACEGOOD's 116 controls); else such a map to ARKit-52 followed by
  a bundled ``arkit52-to-<set>`` map;
* a map file or bundled map name: that map, after the map to ARKit-52 when the map reads ARKit names
  the model does not have;
* a rig file (glTF/GLB, USD, text list, Maya control list): a map made by name matching, as
  ``fdtools retarget init`` makes it, from the model's channels (or their ARKit-52 names); every
  target no channel matched is reported and held at 0. With ``--format glb``/``gltf`` and a glTF rig,
  the output is that rig file with the animation on its own morph targets (``export --model``).

**Blinks** (:mod:`fdtools.rigs.blinks`) go into the last stage whose channels are ARKit names with
eye channels, so they reach the rig through the maps after it; on by default when such a stage
exists. Everything is written into a hidden staging folder beside ``OUT`` that becomes ``OUT`` only
when complete; the stores are dropped unless ``keep_store`` (then ``OUT/stores/``).
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from fdtools.errors import ConfigError
from fdtools.export.common import file_stem
from fdtools.retarget.mapfile import RetargetMap, bundled_maps, load_map, resolve_map_path
from fdtools.retarget.namesets import get_name_set, is_name_set
from fdtools.rigs.arkit import ARKIT_52, canonicalize_names

DEFAULT_MODEL = "facegood-starter"
DEFAULT_RIG = "arkit52"
DEFAULT_FORMAT = "livelink"
STORES_FOLDER = "stores"
MAP_SUFFIXES = (".yaml", ".yml", ".json")
MAX_SAMPLES = 64


def is_arkit(names: list[str]) -> bool:
    """Every name is an ARKit blendshape or head/eye rotation, in any spelling."""
    return bool(names) and not canonicalize_names(list(names), rotations=True)[1]


def reads_all(rmap: RetargetMap, channels: list[str]) -> bool:
    """``rmap`` finds every source it reads among ``channels`` (exact or canonical name)."""
    from fdtools.retarget.apply import bind_columns

    return not rmap.compile(bind_columns(list(channels), rmap.source_channels)).missing


def _bundled(predicate: Callable[[RetargetMap], bool]) -> RetargetMap | None:
    for path in bundled_maps().values():
        rmap = load_map(path)
        if predicate(rmap):
            return rmap
    return None


def holds_back(rmap: RetargetMap, channels: list[str]) -> list[str]:
    """Targets ``rmap`` holds constant although ``channels`` have one of that name the map does not know
    (BEAT's map holds tongueOut at 0 for want of it; FACEGOOD's holds rows it knows and calls Invalid)."""
    from fdtools.retarget.apply import bind_columns
    from fdtools.retarget.matching import canonical_key

    known = set(rmap.source_channels)
    have = {canonical_key(c) for c, bound in zip(channels, bind_columns(list(channels), rmap.source_channels)) if bound not in known}
    return [m.target for m in rmap.mappings if not m.sources and canonical_key(m.target) in have]


def map_to(channels: list[str], targets: list[str]) -> RetargetMap | None:
    """A bundled map that reads only ``channels``, drops none of them and writes exactly ``targets``."""
    return _bundled(lambda m: m.target_channels == list(targets) and reads_all(m, channels) and not holds_back(m, channels))


@dataclass
class RigPlan:
    """How the model's channels become the rig's: the maps in order, and what to tell the user."""

    rig: str
    maps: list[RetargetMap]
    stage_channels: list[list[str]]  # stage 0: the model's channels; stage i: after maps[i - 1]
    export_model: Path | None = None
    unmatched: list[str] = field(default_factory=list)
    matching: dict[str, Any] | None = None

    @property
    def channels(self) -> list[str]:
        return self.stage_channels[-1]

    def blink_stage(self) -> int | None:
        """The last stage with ARKit names and a blink channel (blinks flow through the maps after it)."""
        for i in range(len(self.stage_channels) - 1, -1, -1):
            names = self.stage_channels[i]
            if is_arkit(names) and {"eyeBlinkLeft", "eyeBlinkRight"} & set(canonicalize_names(names, rotations=True)[0]):
                return i
        return None


def _with_premap(channels: list[str]) -> tuple[list[RetargetMap], list[str]]:
    """([the bundled map to ARKit-52] or [], the channels after it) for channels that are not ARKit names."""
    if is_arkit(channels):
        return [], list(channels)
    premap = map_to(channels, list(ARKIT_52))
    return ([premap], list(ARKIT_52)) if premap is not None else ([], list(channels))


def _stages(channels: list[str], maps: list[RetargetMap]) -> list[list[str]]:
    return [list(channels)] + [list(m.target_channels) for m in maps]


def plan_rig(channels: list[str], rig: str = DEFAULT_RIG) -> RigPlan:
    """The maps from ``channels`` to ``rig`` (a name set, a map file or bundled map, or a rig file)."""
    from fdtools.retarget.rigfiles import read_rig_channels

    channels = list(channels)
    shown = ", ".join(channels[:6]) + (" ..." if len(channels) > 6 else "")
    path = Path(rig)
    if (path.is_file() and path.suffix.lower() in MAP_SUFFIXES) or (not path.exists() and rig in bundled_maps()):
        rmap = load_map(resolve_map_path(rig))
        if reads_all(rmap, channels):
            return RigPlan(rig, [rmap], _stages(channels, [rmap]))
        premaps, arkit = _with_premap(channels)
        if premaps and reads_all(rmap, arkit):
            return RigPlan(rig, premaps + [rmap], _stages(channels, premaps + [rmap]))
        raise ConfigError(f"{rig}: map {rmap.name!r} reads channels the model does not have ({len(channels)} channels: {shown})")
    if not path.exists() and is_name_set(rig):
        names = list(get_name_set(rig).names)
        if channels == names:
            return RigPlan(rig, [], _stages(channels, []))
        direct = map_to(channels, names)
        if direct is not None:
            return RigPlan(rig, [direct], _stages(channels, [direct]))
        if names == list(ARKIT_52) and is_arkit(channels):
            return RigPlan(rig, [], _stages(channels, []))  # ARKit names already: exporters match them by name
        premaps, arkit = _with_premap(channels)
        onward = map_to(arkit, names) if premaps or is_arkit(channels) else None
        if onward is not None:
            return RigPlan(rig, premaps + [onward], _stages(channels, premaps + [onward]))
        raise ConfigError(f"--rig {rig}: no bundled map leads from the model's {len(channels)} channels ({shown}) to {rig}; "
                          "write one (fdtools retarget init) and pass it as --rig MAP")
    if not path.exists():
        raise ConfigError(f"--rig {rig}: not a rig file, map file, bundled map ({', '.join(bundled_maps())}) or name set")
    from fdtools.retarget.init import SourceChannels, init_map, summarize_matches

    target = read_rig_channels(path)  # FormatError naming the file: no morph targets, unreadable ...
    candidates = [([], list(channels), "model")]
    premaps, arkit = _with_premap(channels)
    if premaps:
        candidates.append((premaps, arkit, "arkit52"))
    best = None
    for before, source, label in candidates:  # the model's own names, or their ARKit-52 names: the better match wins
        rmap, matches = init_map(SourceChannels(source, None, label), target, name=f"{label}-to-{path.stem}")
        quality = (sum(m.method in ("exact", "canonical") for m in matches), sum(m.method == "fuzzy" for m in matches))
        if best is None or quality >= best[0]:  # ties go to the ARKit names, the later candidate
            best = (quality, before, rmap, matches)
    _, before, rmap, matches = best
    summary = summarize_matches(matches)
    maps = before + [rmap]
    plan = RigPlan(rig, maps, _stages(channels, maps), unmatched=[m["target"] for m in summary["unmapped"]], matching=summary)
    if path.suffix.lower() in (".glb", ".gltf"):
        plan.export_model = path
    return plan


def find_clips(paths: list[Path]) -> list[Path]:
    """The audio files of every path (a file, or a folder's audio files); clip names must not repeat."""
    from fdtools.sample.sources import find_audio_files

    if not paths:
        raise ConfigError("no audio given")
    files: list[Path] = []
    seen: dict[str, Path] = {}
    for path in paths:
        for f in find_audio_files(path):
            other = seen.setdefault(file_stem(f.stem), f)
            if other != f:
                raise ConfigError(f"{f}: same clip name as {other} (the output files would collide); rename one")
            files.append(f)
    return files


def check_output(out: Path, overwrite: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise ConfigError(f"{out}: exists and is not empty (use --overwrite to replace it)")


@dataclass
class AnimatePlan:
    """A checked animate call: every input read and checked, nothing written yet."""

    run: Any
    clips: list[Path]
    out: Path
    fmt: str
    rig: RigPlan | None  # None for vertex runs
    conditions: list[str] | None
    num_samples: int
    seed: int | None
    blinks: bool
    keep_store: bool
    overwrite: bool
    export_options: dict[str, Any]
    notes: list[str] = field(default_factory=list)

    @property
    def n_sequences(self) -> int:
        return len(self.clips) * len(self.conditions or [None]) * self.num_samples

    @property
    def work_units(self) -> int:
        """Progress units: one per clip sampled, then one per sequence per retarget and export."""
        return len(self.clips) + self.n_sequences * (len(self.rig.maps) if self.rig else 0) + self.n_sequences


def plan_animate(audio: list[Path], out: Path, *, model: str = DEFAULT_MODEL, rig: str | None = None, fmt: str = DEFAULT_FORMAT,
                 subject: str | None = None, num_samples: int = 1, seed: int | None = None, blinks: bool | None = None,
                 keep_store: bool = False, overwrite: bool = False, device: str = "cpu", head: str | None = None) -> AnimatePlan:
    """Read and check everything ``animate`` needs; raises before anything is written."""
    from fdtools.export import EXPORTERS, formats_for
    from fdtools.sample.run import load_run

    if fmt not in EXPORTERS:
        raise ConfigError(f"unknown format {fmt!r} (formats: {', '.join(EXPORTERS)})")
    if not 1 <= num_samples <= MAX_SAMPLES:
        raise ConfigError(f"--num-samples must be 1 to {MAX_SAMPLES}, got {num_samples}")
    if seed is not None and not 0 <= seed < 2**32:
        raise ConfigError(f"--seed must be 0 to {2**32 - 1}, got {seed}")
    out = Path(out)
    check_output(out, overwrite)
    clips = find_clips([Path(a) for a in audio])
    run = load_run(model, device=device, head=head)  # the one run-resolution path, as fdtools sample
    kinds = EXPORTERS[fmt][1]
    if run.kind not in kinds:
        raise ConfigError(f"--format {fmt}: exports {' or '.join(kinds)} data; model {model} animates {run.kind} data "
                          f"(formats for it: {', '.join(formats_for(run.kind))})")
    conditions = [run.check_subject(subject)] if subject is not None else None
    rig_plan = None
    if run.kind == "rig":
        rig_plan = plan_rig(list(run.channel_names or []), rig or DEFAULT_RIG)
    elif rig is not None:
        raise ConfigError(f"--rig: model {model} animates vertices (a mesh), not rig channels; leave --rig out")
    plan = AnimatePlan(run, clips, out, fmt, rig_plan, conditions, num_samples, seed, False, keep_store, overwrite, {})
    if rig_plan is not None:
        if fmt == "livelink" and not is_arkit(rig_plan.channels):
            raise ConfigError(f"--format livelink writes ARKit blendshapes; --rig {rig_plan.rig} gives other channels "
                              f"({', '.join(rig_plan.channels[:6])} ...): choose another --format")
        if rig_plan.export_model is not None and fmt in ("glb", "gltf"):
            plan.export_options["model"] = rig_plan.export_model
        plan.blinks = blinks if blinks is not None else rig_plan.blink_stage() is not None
        if plan.blinks and rig_plan.blink_stage() is None:
            raise ConfigError(f"--blinks: neither the model's channels nor --rig {rig_plan.rig} are ARKit names with eye channels")
    elif blinks:
        raise ConfigError(f"--blinks: model {model} animates vertices; blinks are written into ARKit rig channels")
    return plan


def run_animate(plan: AnimatePlan, *, on_unit: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Sample, retarget and export ``plan`` into ``plan.out`` (atomically); returns what was written."""
    from fdtools.export import plan_export, run_export
    from fdtools.export.common import atomic_folder
    from fdtools.retarget.apply import plan_apply, run_apply
    from fdtools.rigs.blinks import UpperFace
    from fdtools.sample.engine import SamplerSettings
    from fdtools.sample.sources import ClipSource
    from fdtools.sample.to_store import sample_heads_to_store
    from fdtools.store.reader import open_store

    run, rig = plan.run, plan.rig
    tick = on_unit or (lambda _label: None)
    blink_seed = SamplerSettings.resolve(run, None, None, None, plan.seed).seed
    stage = rig.blink_stage() if (rig is not None and plan.blinks) else None
    faces: dict[int, UpperFace] = {}
    if stage is not None:
        faces[stage] = UpperFace(rig.stage_channels[stage], run.fps, blink_seed)
    if plan.out.exists() and not plan.overwrite:
        check_output(plan.out, False)  # still empty? (it was when planned)
    with atomic_folder(plan.out) as staging:
        stores = staging / STORES_FOLDER
        store = stores / "sampled.zarr"
        sampled = sample_heads_to_store([run], (ClipSource.from_file(f) for f in plan.clips), store, conditions=plan.conditions,
                                        num_samples=plan.num_samples, seed=plan.seed, upper_faces=[faces.get(0)],
                                        on_clip=lambda clip: tick(f"sampling {clip.name}"))[0]
        dataset = sampled.dataset
        for i, rmap in enumerate(rig.maps if rig is not None else [], start=1):
            target = stores / f"{i}-{rmap.name}.zarr"
            apply_plan = plan_apply(store, rmap, dataset=dataset, missing="error")
            run_apply(apply_plan, target, on_sequence=lambda name: tick(f"retarget ({rmap.name})"), upper_face=faces.get(i))
            store = target
        handle = open_store(store)
        export_plan = plan_export(handle[dataset], plan.fmt, options=dict(plan.export_options))
        report = run_export(export_plan, staging, on_sequence=lambda name: tick(f"export {plan.fmt}"), final_dir=plan.out)
        if not plan.keep_store:
            shutil.rmtree(stores)
    files = [f for entry in report["sequences"] for f in entry["files"]]
    result: dict[str, Any] = {
        "out": str(plan.out), "format": plan.fmt, "model": str(run.run_dir), "dataset": dataset,
        "clips": [str(c) for c in plan.clips], "sequences": report["sequences"], "files": files,
        "channels": report["channels"], "fps": run.fps, "sampler": sampled.settings,
        "rig": None if rig is None else {"rig": rig.rig, "maps": [m.name for m in rig.maps], "unmatched_targets": rig.unmatched,
                                         "matching": rig.matching},
        "blinks": {"stage": stage, "sequences": faces[stage].report} if stage is not None else None,
        "stores": sorted(str(plan.out / STORES_FOLDER / p.name) for p in (plan.out / STORES_FOLDER).iterdir()) if plan.keep_store else [],
        "notes": list(plan.notes) + list(report["notes"]),
        "audio_seconds": round(sampled.audio_seconds, 3), "compute_seconds": round(sampled.compute_seconds, 3),
    }
    return result


def animate(audio: list[Path], out: Path, **options: Any) -> dict[str, Any]:
    """:func:`plan_animate` then :func:`run_animate` (``on_unit`` is passed to the latter)."""
    on_unit = options.pop("on_unit", None)
    return run_animate(plan_animate(audio, out, **options), on_unit=on_unit)


__all__ = ["AnimatePlan", "RigPlan", "animate", "plan_animate", "plan_rig", "run_animate"]
