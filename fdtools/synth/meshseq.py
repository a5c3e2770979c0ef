"""Synthetic generic mesh-sequence trees (the ``meshseq`` layout).

Writes ``template.obj`` (the shared base face), ``templates/<subject>.obj`` (per subject),
``<subject>_takeNN/<k>.obj`` or ``.ply`` frames with unpadded numbers (``1.obj`` .. ``10.obj``, so
lexicographic order is wrong) written in shuffled order, and the audio alternately as
``<sequence>.wav`` and ``<sequence>/audio.wav`` (24 kHz) to cover both accepted places, plus
``regions/lve.txt`` and ``regions/fdd.txt``. Frames are at 30 fps in metres.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fdtools.audio.io import write_wav
from fdtools.formats.meshes import write_obj, write_ply
from fdtools.formats.regions import write_region_file
from fdtools.synth.face_model import procedural_face_model
from fdtools.synth.signals import SpeakerStyle, perform

FPS = 30.0
AUDIO_RATE = 24_000
DEFAULTS = dict(subjects=2, sentences=3, seconds=3.0, vertices=1000, seed=0)


def write(out: Path, *, subjects: int, sentences: int, seconds: float, vertices: int | None, seed: int) -> dict:
    """Write a mesh-sequence tree under ``out``; returns a summary of what was written."""
    if subjects < 1 or sentences < 1:
        raise ValueError("subjects and sentences must be at least 1")
    out = Path(out)
    model = procedural_face_model(int(vertices or DEFAULTS["vertices"]))
    write_obj(out / "template.obj", model.vertices, model.faces)
    order_rng = np.random.default_rng([seed, 3])
    names, n_sequences, n_frames = [], 0, 0
    for s_index in range(subjects):
        subject = f"speaker{s_index + 1:02d}"
        names.append(subject)
        rng = np.random.default_rng([seed, 1, s_index])
        template = model.subject_template(rng)
        style = SpeakerStyle.random(rng)
        write_obj(out / "templates" / f"{subject}.obj", template, model.faces)
        for take in range(1, sentences + 1):
            sequence = f"{subject}_take{take:02d}"
            seq_rng = np.random.default_rng([seed, 2, s_index, take])
            performance = perform(seconds * float(seq_rng.uniform(0.9, 1.1)), FPS, seq_rng, style, sample_rate=AUDIO_RATE)
            frames = model.animate(template, performance.controls)
            folder = out / sequence
            folder.mkdir(parents=True, exist_ok=True)
            use_ply = take % 2 == 0
            for k in order_rng.permutation(len(frames)):
                if use_ply:
                    write_ply(folder / f"{k + 1}.ply", frames[k], model.faces)
                else:
                    write_obj(folder / f"{k + 1}.obj", frames[k], model.faces)
            audio_path = folder / "audio.wav" if take % 2 == 0 else out / f"{sequence}.wav"
            write_wav(audio_path, performance.audio, AUDIO_RATE)
            n_sequences += 1
            n_frames += len(frames)
    write_region_file(out / "regions" / "lve.txt", model.lips, ", ")
    write_region_file(out / "regions" / "fdd.txt", model.upper_face, ", ")
    return {
        "format": "meshseq",
        "root": str(out),
        "subjects": names,
        "sequences": n_sequences,
        "frames": n_frames,
        "vertices": model.n_vertices,
        "base_mesh": "procedural",
        "fps": FPS,
        "audio_rate": AUDIO_RATE,
        "regions": str(out / "regions"),
    }
