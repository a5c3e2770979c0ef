"""The demo's last step: retarget a rig dataset to a small custom rig and export to every format.

``retarget_and_export`` (run by ``fdtools demo`` on the sampled predictions) writes a starter map
from the dataset's ARKit channels to the rig shipped in ``demo_rig.txt`` (Snake_Case names with ``_L``/``_R`` sides), checks it, writes the retargeted store,
and exports a few sequences: the custom rig as glTF, GLB, USD, Maya ``.anim``, Maya control CSV and
npy; the ARKit dataset itself as a Live Link Face CSV (the format is ARKit-only); and, when a vertex
dataset is given, one of its sequences as OBJ, PLY, glTF, USD and npy.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

DEMO_RIG = Path(__file__).resolve().parent / "demo_rig.txt"
RIG_FORMATS = ("gltf", "glb", "usd", "maya", "maya-csv", "npy")
VERTEX_FORMATS = ("obj", "ply", "glb", "usd", "npy")


def _pick_sequences(ds: Any, count: int) -> list[str]:
    """Test-split sequences first (held-out material is what a user would export), then the rest."""
    preferred: list[str] = []
    for splits in ds.splits.values():
        preferred += [n for n in splits.get("test", []) if "@" not in n]
    ordered = list(dict.fromkeys(preferred + ds.sequences))
    return [n for n in ordered if n in set(ds.sequences)][:count]


def retarget_and_export(store: str | Path, dataset: str, out_dir: str | Path, log: Callable[[str], None] = print, *,
                        vertex_store: str | Path | None = None, vertex_dataset: str | None = None, sequences: int = 2) -> dict[str, Any]:
    """Retarget rig ``dataset`` of ``store`` to the demo rig and export it (and a vertex dataset) to every format."""
    from fdtools.export import export_dataset
    from fdtools.retarget.apply import apply_map
    from fdtools.retarget.init import init_map, source_channels, summarize_matches
    from fdtools.retarget.mapfile import load_map, save_map
    from fdtools.retarget.rigfiles import read_rig_channels
    from fdtools.store.reader import open_store

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rig = read_rig_channels(DEMO_RIG)
    rmap, matches = init_map(source_channels(str(store), dataset=dataset), rig, name=f"{dataset}-to-demo-rig")
    counts = summarize_matches(matches)["counts"]
    map_path = save_map(rmap, out_dir / "demo-rig.map.yaml", header="Written by the fdtools demo: `fdtools retarget init` onto demo_rig.txt.")
    rmap = load_map(map_path)  # the written file passes `retarget check`
    log(f"retarget init {dataset} -> demo rig ({len(rig.names)} channels): "
        + ", ".join(f"{counts.get(k, 0)} {k}" for k in ("exact", "canonical", "fuzzy", "none")) + f" -> {map_path}")
    retargeted = out_dir / "demo-rig.zarr"
    report = apply_map(store, rmap, retargeted, dataset=dataset, overwrite=True)
    log(f"retarget apply: {report['sequences']} sequences of {dataset} -> {retargeted} ({report['channels']} channels)")
    summary: dict[str, Any] = {"source_store": str(store), "map": str(map_path), "matches": counts, "retargeted_store": str(retargeted), "exports": {}}

    def export(ds: Any, fmt: str, names: list[str], folder: Path) -> None:
        result = export_dataset(ds, fmt, folder, sequences=names)
        files = [f for entry in result["sequences"] for f in entry["files"]]
        summary["exports"][f"{ds.name}:{fmt}"] = {"folder": str(folder), "files": files}
        log(f"export {fmt}: {len(names)} sequence(s) of {ds.name} -> {folder} ({len(files)} files)")

    custom = open_store(retargeted)[dataset]
    names = _pick_sequences(custom, sequences)
    for fmt in RIG_FORMATS:
        export(custom, fmt, names, out_dir / "demo-rig" / fmt)
    source = open_store(store)[dataset]
    export(source, "livelink", names, out_dir / f"{dataset}-arkit" / "livelink")
    if vertex_dataset is not None:
        vds = open_store(vertex_store or store)[vertex_dataset]
        vnames = _pick_sequences(vds, 1)
        for fmt in VERTEX_FORMATS:
            export(vds, fmt, vnames, out_dir / vertex_dataset / fmt)
    return summary
