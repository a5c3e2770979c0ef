"""Synthetic VOCASET trees laid out like the "Training Data" release (formats.md §2, §11).

Writes ``data_verts.npy`` (N, V, 3) float32 (all sequences concatenated), ``subj_seq_to_idx.pkl``
{subject: {"sentenceNN": {frame_idx: global_idx}}}, ``raw_audio_fixed.pkl`` {subject: {"sentenceNN":
{"audio": int16 1-D, "sample_rate": 22000}}}, ``templates.pkl`` {subject: (V, 3) float64} (all
pickles protocol 2, dicts of numpy arrays), ``templates/FLAME_sample.ply`` and ``regions/``
(``lve.txt``, ``fdd.txt``, ``neck.txt`` with ``","`` separators). Meshes are at 60 fps in metres;
each audio clip is a few frames longer or shorter than T/60 s, as in the release.
"""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np

from fdtools.formats.meshes import write_ply
from fdtools.formats.vocaset import FLAME_VERTICES, VOCASET_FPS, VOCASET_SENTENCES, VOCASET_SUBJECTS
from fdtools.formats.regions import write_region_file
from fdtools.synth.face_model import face_model_for
from fdtools.synth.signals import SpeakerStyle, perform

# The 12 subjects in the voca/FaceFormer split order: 8 train, 2 val, 2 test (formats.md §2.2).
SUBJECTS = VOCASET_SUBJECTS
FPS = VOCASET_FPS
AUDIO_RATE = 22_000
N_VERTICES = FLAME_VERTICES
DEFAULTS = dict(subjects=2, sentences=3, seconds=3.0, vertices=N_VERTICES, seed=0)
# the release's size (`--full`): 12 subjects x 40 sentences of about 4 s
FULL = dict(subjects=len(SUBJECTS), sentences=VOCASET_SENTENCES, seconds=4.0, vertices=N_VERTICES, seed=0)


def write(out: Path, *, subjects: int, sentences: int, seconds: float, vertices: int | None, seed: int) -> dict:
    """Write a VOCASET-layout tree under ``out``; returns a summary of what was written."""
    if not 1 <= subjects <= len(SUBJECTS):
        raise ValueError(f"subjects must be 1..{len(SUBJECTS)}, got {subjects}")
    if not 1 <= sentences <= VOCASET_SENTENCES:
        raise ValueError(f"sentences must be 1..{VOCASET_SENTENCES}, got {sentences}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    model, base = face_model_for("vocaset", vertices, N_VERTICES)
    names = list(SUBJECTS[:subjects])

    blocks: list[np.ndarray] = []
    seq_to_idx: dict[str, dict[str, dict[int, int]]] = {}
    raw_audio: dict[str, dict[str, dict[str, object]]] = {}
    templates: dict[str, np.ndarray] = {}
    total = 0
    for s_index, subject in enumerate(names):
        rng = np.random.default_rng([seed, 1, s_index])
        template = model.subject_template(rng)  # metres, as FLAME and the procedural face
        style = SpeakerStyle.random(rng)
        templates[subject] = template.astype(np.float64)
        seq_to_idx[subject], raw_audio[subject] = {}, {}
        for sentence in range(1, sentences + 1):
            key = f"sentence{sentence:02d}"
            seq_rng = np.random.default_rng([seed, 2, s_index, sentence])
            performance = perform(seconds * float(seq_rng.uniform(0.9, 1.1)), FPS, seq_rng, style, sample_rate=AUDIO_RATE)
            frames = model.animate(template, performance.controls)
            seq_to_idx[subject][key] = {k: total + k for k in range(len(frames))}
            total += len(frames)
            blocks.append(frames.astype(np.float32))
            # The release's audio is off by a few frames against T/60 s.
            skew = int(seq_rng.integers(-3, 4)) * AUDIO_RATE // int(FPS)
            audio = _fit_length(performance.audio, len(performance.audio) + skew)
            raw_audio[subject][key] = {"audio": np.round(audio * 32767).astype(np.int16), "sample_rate": AUDIO_RATE}

    np.save(out / "data_verts.npy", np.concatenate(blocks, axis=0))
    for file_name, payload in (("subj_seq_to_idx.pkl", seq_to_idx), ("raw_audio_fixed.pkl", raw_audio), ("templates.pkl", templates)):
        with open(out / file_name, "wb") as fh:
            pickle.dump(payload, fh, protocol=2)
    write_ply(out / "templates" / "FLAME_sample.ply", model.vertices, model.faces)
    write_region_file(out / "regions" / "lve.txt", model.lips, ",")
    write_region_file(out / "regions" / "fdd.txt", model.upper_face, ",")
    if model.neck is not None and len(model.neck):
        write_region_file(out / "regions" / "neck.txt", model.neck, ",")
    return {
        "format": "vocaset",
        "root": str(out),
        "subjects": names,
        "sequences": len(blocks),
        "frames": total,
        "vertices": model.n_vertices,
        "base_mesh": base,
        "fps": FPS,
        "audio_rate": AUDIO_RATE,
        "regions": str(out / "regions"),
    }


def _fit_length(audio: np.ndarray, n: int) -> np.ndarray:
    if n <= len(audio):
        return audio[:n]
    return np.concatenate([audio, np.zeros(n - len(audio), dtype=audio.dtype)])
