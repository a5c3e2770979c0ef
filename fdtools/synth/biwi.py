"""Synthetic BIWI trees: the raw release layout and the FaceFormer/CodeTalker processed layout.

Raw (:func:`write`)::

    faces/<SUBJ>/<SEQ>/frame_NNN.vl    uint32 N + N*3 float32 LE, written in shuffled order
    rigid_scans/<SUBJ>.obj             the subject's neutral template (v + 1-based f lines)
    audio/<SUBJ>_<SEQ>_cut.wav         44.1 kHz mono int16
    regions/lve.txt, regions/fdd.txt   ", "-separated vertex ids (the published BIWI layout)

with ``<SEQ>`` = ``e01``.. (emotional) and ``01``.. (neutral). Raw coordinates are millimetre-like
scanner units rotated by pi about X, so the CodeTalker recipe brings them back upright.

Processed (:func:`write_processed`): ``wav/F2_e01.wav``, ``vertices_npy/F2_e01.npy`` float64
(T, 3V) CodeTalker-normalised, ``templates.pkl`` (protocol 2, {subject: (V, 3) float64}),
``templates/BIWI.ply`` and ``regions/``. Only the emotional subset, as in the released layout. For
one seed the processed frames equal the CodeTalker-normalised raw frames.
"""

from __future__ import annotations

import pickle
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fdtools.audio.io import write_wav
from fdtools.formats.biwi import BIWI_FPS, BIWI_SENTENCES_PER_MODE, BIWI_SUBJECTS, BIWI_VERTICES, codetalker_normalize, write_vl
from fdtools.formats.meshes import write_obj, write_ply
from fdtools.formats.regions import write_region_file
from fdtools.synth.face_model import FaceModel, face_model_for
from fdtools.synth.signals import SpeakerStyle, perform

SUBJECTS = BIWI_SUBJECTS
FPS = BIWI_FPS
AUDIO_RATE = 44_100
N_VERTICES = BIWI_VERTICES
# Real topology, a small number of sequences: the full corpus (1120 sequences) would be ~40 GB of .vl.
DEFAULTS = dict(subjects=2, sentences=3, seconds=3.0, vertices=N_VERTICES, seed=0)
# the release's size (`fdtools synth biwi --full`): 14 subjects x 40 sentences of about 4 s
FULL = dict(subjects=len(SUBJECTS), sentences=BIWI_SENTENCES_PER_MODE, seconds=4.0, vertices=N_VERTICES, seed=0)

RAW_HEAD_HEIGHT = 220.0  # scanner-like units (about mm) for the head's vertical extent
RAW_OFFSET = np.array([1.5, -4.0, 12.0])  # head pose removed, but not centred


@dataclass
class _Sequence:
    subject: str
    token: str
    frames: np.ndarray  # (T, V, 3) raw units
    audio: np.ndarray
    template: np.ndarray  # (V, 3) raw units


def _to_raw(model: FaceModel, vertices: np.ndarray) -> np.ndarray:
    """Model coordinates (y up, z to the viewer) -> raw scanner-like coordinates (rotated pi about X)."""
    scale = RAW_HEAD_HEIGHT / float(np.ptp(model.vertices[:, 1]))
    return (vertices * scale * np.array([1.0, -1.0, -1.0]) + RAW_OFFSET).astype(np.float32)


def _sequences(
    subjects: int,
    sentences: int,
    seconds: float,
    vertices: int | None,
    seed: int,
    emotional_only: bool,
) -> tuple[FaceModel, str, list[str], Iterator[_Sequence]]:
    if not 1 <= subjects <= len(SUBJECTS):
        raise ValueError(f"subjects must be 1..{len(SUBJECTS)}, got {subjects}")
    if not 1 <= sentences <= BIWI_SENTENCES_PER_MODE:
        raise ValueError(f"sentences must be 1..{BIWI_SENTENCES_PER_MODE}, got {sentences}")
    model, base = face_model_for("biwi", vertices, N_VERTICES)
    names = list(SUBJECTS[:subjects])

    def generate() -> Iterator[_Sequence]:
        for s_index, subject in enumerate(names):
            rng = np.random.default_rng([seed, 1, s_index])
            template = model.subject_template(rng)
            style = SpeakerStyle.random(rng)
            for sentence in range(1, sentences + 1):
                for emotional in (True,) if emotional_only else (True, False):
                    token = f"e{sentence:02d}" if emotional else f"{sentence:02d}"
                    seq_rng = np.random.default_rng([seed, 2, s_index, sentence, int(emotional)])
                    length = seconds * float(seq_rng.uniform(0.9, 1.1))
                    performance = perform(length, FPS, seq_rng, style, sample_rate=AUDIO_RATE)
                    frames = model.animate(template, performance.controls, gain=1.35 if emotional else 1.0)
                    yield _Sequence(subject, token, _to_raw(model, frames), performance.audio, _to_raw(model, template))

    return model, base, names, generate()


def _write_regions(out: Path, model: FaceModel) -> None:
    write_region_file(out / "regions" / "lve.txt", model.lips, ", ")
    write_region_file(out / "regions" / "fdd.txt", model.upper_face, ", ")


def _summary(out: Path, layout: str, model: FaceModel, base: str, names: list[str], n_sequences: int, n_frames: int) -> dict:
    return {
        "format": "biwi",
        "layout": layout,
        "root": str(out),
        "subjects": names,
        "sequences": n_sequences,
        "frames": n_frames,
        "vertices": model.n_vertices,
        "base_mesh": base,
        "fps": FPS,
        "audio_rate": AUDIO_RATE,
        "regions": str(out / "regions"),
    }


def write(out: Path, *, subjects: int, sentences: int, seconds: float, vertices: int | None, seed: int) -> dict:
    """Write a raw BIWI tree (neutral and emotional sequences) under ``out``; returns a summary."""
    out = Path(out)
    model, base, names, sequences = _sequences(subjects, sentences, seconds, vertices, seed, emotional_only=False)
    order_rng = np.random.default_rng([seed, 3])
    written_templates: set[str] = set()
    n_sequences = n_frames = 0
    for seq in sequences:
        if seq.subject not in written_templates:
            write_obj(out / "rigid_scans" / f"{seq.subject}.obj", seq.template, model.faces)
            written_templates.add(seq.subject)
        folder = out / "faces" / seq.subject / seq.token
        folder.mkdir(parents=True, exist_ok=True)
        # Shuffled creation order, so a reader relying on directory order gets it wrong.
        for k in order_rng.permutation(len(seq.frames)):
            write_vl(folder / f"frame_{k + 1:03d}.vl", seq.frames[k])
        write_wav(out / "audio" / f"{seq.subject}_{seq.token}_cut.wav", seq.audio, AUDIO_RATE)
        n_sequences += 1
        n_frames += len(seq.frames)
    _write_regions(out, model)
    return _summary(out, "raw", model, base, names, n_sequences, n_frames)


def write_processed(out: Path, *, subjects: int, sentences: int, seconds: float, vertices: int | None, seed: int) -> dict:
    """Write the FaceFormer/CodeTalker processed layout (emotional subset) under ``out``."""
    out = Path(out)
    model, base, names, sequences = _sequences(subjects, sentences, seconds, vertices, seed, emotional_only=True)
    templates: dict[str, np.ndarray] = {}
    n_sequences = n_frames = 0
    (out / "vertices_npy").mkdir(parents=True, exist_ok=True)
    for seq in sequences:
        if seq.subject not in templates:
            templates[seq.subject] = codetalker_normalize(seq.template, model.faces).astype(np.float64)
        normalized = codetalker_normalize(seq.frames, model.faces).astype(np.float64)
        np.save(out / "vertices_npy" / f"{seq.subject}_{seq.token}.npy", normalized.reshape(len(normalized), -1))
        write_wav(out / "wav" / f"{seq.subject}_{seq.token}.wav", seq.audio, AUDIO_RATE)
        n_sequences += 1
        n_frames += len(normalized)
    with open(out / "templates.pkl", "wb") as fh:
        pickle.dump(templates, fh, protocol=2)
    first = next(iter(templates.values()))
    write_ply(out / "templates" / "BIWI.ply", first, model.faces)
    _write_regions(out, model)
    return _summary(out, "processed", model, base, names, n_sequences, n_frames)
