"""Synthetic Multiface trees (formats.md §3, §11).

Per entity ``m--20180227--0000--<entity>--GHS/``::

    tracked_mesh/E001_Neutral_Eyes_Open/<id>.bin|.obj|_transform.txt   one neutral frame
    tracked_mesh/SEN_<words>/<id>.bin        V*3 float32 LE, no header, millimetres
    tracked_mesh/SEN_<words>/<id>.obj        v / vt / f a/a b/b c/c (1-based)
    tracked_mesh/SEN_<words>/<id>_transform.txt   3 x 4 [R|t]
    audio/SEN_<words>.wav                    48 kHz mono, exactly 1600 samples per frame id

Frame ids are 6-digit absolute capture indices that do not start at 0. The first sentence of the
first entity has ONE deliberately dropped frame (its audio still covers it). Next to the entities:

* ``regions/`` lve.txt + fdd.txt (", ") on the raw topology;
* ``meshtalk_assets/``: a MeshTalk-style reduced topology (about 84.5 % of the vertices, like
  6172/7306): ``face_template.obj`` (the first entity's neutral with measurement noise),
  ``ignored_vertices.txt``, and ``regions/`` with the soft masks (``weighted_mouth_mask.txt``,
  ``forehead_mask.txt``, ``neck_mask.txt``, ``weighted_eye_mask.txt``) and lve/fdd on that topology.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fdtools.audio.io import write_wav
from fdtools.formats.multiface import (
    ENTITIES,
    MESHTALK_VERTICES,
    MULTIFACE_FPS,
    MULTIFACE_VERTICES,
    NEUTRAL_SEGMENT,
    SAMPLES_PER_FRAME,
    SENTENCES,
)
from fdtools.formats.regions import write_region_file, write_soft_mask
from fdtools.synth.face_model import FaceModel, build_face_model, face_model_for
from fdtools.synth.signals import SpeakerStyle, perform

FPS = MULTIFACE_FPS
AUDIO_RATE = 48_000
MM = 1000.0  # the face model is in metres; Multiface is in millimetres
# Sentence order of the demo: the sentences of formats.md §3.4 as listed in download_config.json is
# unknown here, so the FaceDiffuser id order is used; --sentences M takes the first M.
DEFAULTS = dict(subjects=2, sentences=3, seconds=3.0, vertices=MULTIFACE_VERTICES, seed=0)
# the release's size (`--full`): every entity x every sentence of about 4 s
FULL = dict(subjects=len(ENTITIES), sentences=len(SENTENCES), seconds=4.0, vertices=MULTIFACE_VERTICES, seed=0)


def entity_folder(entity: str) -> str:
    """Root folder of an entity; the real date/time fields are per capture and not known here."""
    return f"m--20180227--0000--{entity}--GHS"


def _ignored_vertices(model: FaceModel) -> np.ndarray:
    """A boundary band (edges and neck, far from the mouth) of 1134/7306 of the vertices."""
    n_ignored = int(round(model.n_vertices * (MULTIFACE_VERTICES - MESHTALK_VERTICES) / MULTIFACE_VERTICES))
    rel = (model.vertices - model.vertices.mean(0)) / np.ptp(model.vertices, axis=0)
    distance = np.maximum(np.abs(rel[:, 0]) * 1.3, np.abs(rel[:, 1]))
    return np.sort(np.argsort(-distance, kind="stable")[:n_ignored])


def _obj_tail(uv: np.ndarray, faces: np.ndarray) -> str:
    """The ``vt`` and ``f v/vt`` lines shared by every frame of a topology (1-based)."""
    vt = ("vt %.6f %.6f\n" * len(uv)) % tuple(np.asarray(uv, dtype=np.float64).ravel())
    corners = np.repeat(np.asarray(faces, dtype=np.int64) + 1, 2, axis=1)  # v/vt with the same index
    return vt + ("f %d/%d %d/%d %d/%d\n" * len(corners)) % tuple(corners.ravel().tolist())


def _write_obj_text(path: Path, vertices: np.ndarray, tail: str) -> None:
    head = ("v %.6f %.6f %.6f\n" * len(vertices)) % tuple(np.asarray(vertices, dtype=np.float64).ravel())
    Path(path).write_text(head + tail, encoding="ascii")


def _write_frame(folder: Path, frame_id: int, vertices_mm: np.ndarray, tail: str, pose: np.ndarray) -> None:
    stem = folder / f"{frame_id:06d}"
    np.ascontiguousarray(vertices_mm, dtype="<f4").tofile(f"{stem}.bin")
    _write_obj_text(Path(f"{stem}.obj"), vertices_mm, tail)
    Path(f"{stem}_transform.txt").write_text(("%.6f %.6f %.6f %.6f\n" * 3) % tuple(pose.ravel()), encoding="ascii")


def write(out: Path, *, subjects: int, sentences: int, seconds: float, vertices: int | None, seed: int) -> dict:
    """Write a Multiface-layout tree under ``out``; returns a summary of what was written."""
    if not 1 <= subjects <= len(ENTITIES):
        raise ValueError(f"subjects must be 1..{len(ENTITIES)}, got {subjects}")
    if not 1 <= sentences <= len(SENTENCES):
        raise ValueError(f"sentences must be 1..{len(SENTENCES)}, got {sentences}")
    out = Path(out)
    model, base = face_model_for("multiface", vertices, MULTIFACE_VERTICES)
    rel = (model.vertices - model.vertices.min(0)) / np.ptp(model.vertices, axis=0)
    uv = rel[:, :2]
    tail = _obj_tail(uv, model.faces)
    entities = list(ENTITIES[:subjects])
    order_rng = np.random.default_rng([seed, 3])
    n_sequences = n_frames = 0
    dropped: dict[str, int] = {}
    for e_index, entity in enumerate(entities):
        root = out / entity_folder(entity)
        rng = np.random.default_rng([seed, 1, e_index])
        template = model.subject_template(rng)
        if e_index == 0:
            first_template = template
        style = SpeakerStyle.random(rng)
        neutral = root / "tracked_mesh" / NEUTRAL_SEGMENT
        neutral.mkdir(parents=True, exist_ok=True)
        _write_frame(neutral, 102, template * MM, tail, _pose(rng))
        for s_index, sentence in enumerate(SENTENCES[:sentences]):
            seq_rng = np.random.default_rng([seed, 2, e_index, s_index])
            performance = perform(seconds * float(seq_rng.uniform(0.9, 1.1)), FPS, seq_rng, style, sample_rate=AUDIO_RATE)
            frames = model.animate(template, performance.controls) * MM
            first_id = int(seq_rng.integers(100, 30000))
            ids = list(range(first_id, first_id + len(frames)))
            keep = list(range(len(frames)))
            if e_index == 0 and s_index == 0 and len(frames) > 4:
                gap = len(frames) // 2
                keep.remove(gap)  # the one deliberately dropped frame
                dropped[f"{entity}_{sentence}"] = ids[gap]
            folder = root / "tracked_mesh" / sentence
            folder.mkdir(parents=True, exist_ok=True)
            for k in order_rng.permutation(keep):
                _write_frame(folder, ids[k], frames[k], tail, _pose(seq_rng))
            audio = performance.audio[: SAMPLES_PER_FRAME * len(frames)]
            audio = np.pad(audio, (0, SAMPLES_PER_FRAME * len(frames) - len(audio)))
            write_wav(root / "audio" / f"{sentence}.wav", audio, AUDIO_RATE)
            n_sequences += 1
            n_frames += len(keep)
    write_region_file(out / "regions" / "lve.txt", model.lips, ", ")
    write_region_file(out / "regions" / "fdd.txt", model.upper_face, ", ")
    ignored = _write_meshtalk_assets(out / "meshtalk_assets", model, uv, first_template, seed)
    return {
        "format": "multiface",
        "root": str(out),
        "subjects": entities,
        "sequences": n_sequences,
        "frames": n_frames,
        "vertices": model.n_vertices,
        "meshtalk_vertices": model.n_vertices - len(ignored),
        "base_mesh": base,
        "fps": FPS,
        "audio_rate": AUDIO_RATE,
        "dropped_frames": dropped,
        "regions": str(out / "regions"),
        "meshtalk_assets": str(out / "meshtalk_assets"),
    }


def _pose(rng: np.random.Generator) -> np.ndarray:
    angle = float(rng.normal(0.0, 0.02))
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s, rng.normal(0, 2.0)], [0.0, 1.0, 0.0, rng.normal(0, 2.0)], [-s, 0.0, c, rng.normal(0, 2.0)]])


def _write_meshtalk_assets(folder: Path, model: FaceModel, uv: np.ndarray, neutral: np.ndarray, seed: int) -> np.ndarray:
    """A reduced topology like MeshTalk's, its template and masks; returns the ignored ids.

    Like MeshTalk's face_template.obj (one subject's neutral capture), the template is the first
    entity's neutral, re-measured with a little noise so the match is not byte-exact.
    """
    ignored = _ignored_vertices(model)
    kept = np.setdiff1d(np.arange(model.n_vertices), ignored)
    remap = -np.ones(model.n_vertices, dtype=np.int64)
    remap[kept] = np.arange(len(kept))
    faces = remap[model.faces]
    faces = faces[(faces >= 0).all(axis=1)]
    noise = np.random.default_rng([seed, 99]).normal(0.0, 0.01 * model.mouth_width, neutral.shape)
    template = (neutral + noise)[kept] * MM
    folder.mkdir(parents=True, exist_ok=True)
    _write_obj_text(folder / "face_template.obj", template, _obj_tail(uv[kept], faces))
    write_region_file(folder / "ignored_vertices.txt", ignored, ", ")
    reduced = build_face_model(
        model.vertices[kept],
        faces,
        mouth_center=model.mouth_center,
        mouth_width=model.mouth_width,
        front_sign=model.front_sign,
    )
    weights = reduced.mask_weights()
    for file_name, key in (
        ("weighted_mouth_mask.txt", "mouth"),
        ("forehead_mask.txt", "forehead"),
        ("neck_mask.txt", "neck"),
        ("weighted_eye_mask.txt", "eyes"),
    ):
        write_soft_mask(folder / "regions" / file_name, weights[key])
    write_region_file(folder / "regions" / "lve.txt", np.flatnonzero(weights["mouth"] > 0.5), ", ")
    write_region_file(folder / "regions" / "fdd.txt", np.flatnonzero(weights["forehead"] > 0.1), ", ")
    return ignored
