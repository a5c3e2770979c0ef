"""FACEGOOD-Audio2Face training data: ``wav/<take>.wav`` + ``bs_value/bs_value_<take>.npy`` + name lists.

::

    <root>/wav/<take>.wav                   16 kHz mono PCM speech
    <root>/bs_value/bs_value_<take>.npy     float64 (T, 116) rig-control weights in [0, 1], 30 fps,
                                            frame i at i / 30 s, T = floor(duration x 30)
    <root>/shirley_1015_bs_name.npy         the 116 control names in column order
    <root>/shirley_1119_bs_name.npy         the same names in another order (not the columns' order)

**Column order.** The ``bs_value`` columns follow the *1015* name list, not the 1119 one: under the
1015 order the channels that move are symmetric ``_l``/``_r`` mouth and jaw pairs with equal curves
and the jaw opener ``mouth_stretch_c`` follows the speech loudness; FACEGOOD's own
``bs_name_1015_to_1119.py`` re-indexes 1015-ordered data to 1119 (:mod:`fdtools.rigs.facegood`).
The reader therefore uses ``<character>_1015_bs_name.npy`` by default; ``--names FILE`` overrides.

The ``.npy`` files were written by Python 2 (``3295L`` in the header): numpy reads them without
unpickling. Frames are stored as float32 of the source values, channel names in file order, with
channel groups from the names. The subject is the rig's character (``shirley``, from the name
list's file name). A take needs both its wav and its ``bs_value`` file, as many columns as names,
finite values, and as many rows as the audio's duration gives at 30 fps (within one frame).
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from fdtools.audio.io import load_audio_16k
from fdtools.errors import FormatError, SourceNotFoundError
from fdtools.formats.base import DatasetDescription, FormatOption, FormatReader, SourceItem, SourceSequence, check_finite, sha256_file
from fdtools.formats.common import open_npy
from fdtools.rigs.facegood import FACEGOOD_FPS, facegood_channel_groups

WAV_DIR, VALUE_DIR, VALUE_PREFIX = "wav", "bs_value", "bs_value_"
NAME_LIST = re.compile(r"^(?P<character>.+)_(?P<order>\d+)_bs_name\.npy$")
COLUMN_ORDER = "1015"  # see the module docstring
# rows may differ from floor(audio duration x fps) by at most this many frames
MAX_ROW_MISMATCH_FRAMES = 1.0


def _read_npy(path: Path) -> np.ndarray:
    """A ``.npy`` of the release (Python-2 headers read without unpickling: numpy warns, nothing else differs)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*created on Python 2.*")
        return open_npy(path)


def read_name_list(path: Path) -> list[str]:
    """The control names of a ``*_bs_name.npy`` file (a 1-d array of unique strings)."""
    if not path.is_file():
        raise FormatError(path, "channel name list not found (FACEGOOD trees hold <character>_1015_bs_name.npy; or give --names FILE)")
    names = _read_npy(path)
    if names.ndim != 1 or names.dtype.kind not in "US" or len(names) == 0:
        raise FormatError(path, f"expected a 1-d array of names, got dtype {names.dtype} shape {names.shape}")
    decoded = [n.decode("utf-8") if isinstance(n, bytes) else str(n) for n in names.tolist()]
    repeated = sorted({n for n in decoded if decoded.count(n) > 1})
    if repeated:
        raise FormatError(path, f"name(s) listed twice: {repeated[:5]}")
    return decoded


class FacegoodReader(FormatReader):
    """FACEGOOD Audio2Face takes: 116 rig controls at 30 fps beside 16 kHz speech."""

    name = "facegood"
    kind = "rig"
    description = "FACEGOOD-Audio2Face training data (wav/<take>.wav + bs_value/bs_value_<take>.npy), 116 rig controls at 30 fps"
    options = (
        FormatOption("names", Path, None, "channel name list (.npy) giving the bs_value column order; default: the tree's "
                                          "<character>_1015_bs_name.npy (the released columns follow the 1015 list, not 1119)"),
    )  # fmt: skip

    @classmethod
    def detect(cls, root: Path) -> bool:
        return (Path(root) / VALUE_DIR).is_dir() and any((Path(root) / VALUE_DIR).glob(f"{VALUE_PREFIX}*.npy"))

    def _name_file(self) -> Path:
        if self.opts["names"] is not None:
            return Path(self.opts["names"])
        candidates = sorted(p for p in self.root.glob("*_bs_name.npy") if (m := NAME_LIST.match(p.name)) and m["order"] == COLUMN_ORDER)
        if not candidates:
            raise FormatError(self.root / f"shirley_{COLUMN_ORDER}_bs_name.npy",
                              f"channel name list not found (no *_{COLUMN_ORDER}_bs_name.npy at the tree root; give --names FILE)")
        if len(candidates) > 1:
            raise FormatError(self.root, f"several name lists: {[p.name for p in candidates]}; give --names FILE")
        return candidates[0]

    def _character(self, name_file: Path) -> str:
        match = NAME_LIST.match(name_file.name)
        return match["character"] if match else "facegood"

    def _scan(self) -> list[str]:
        """Take names, after checking every wav has its bs_value file and the reverse."""
        if not self.root.is_dir():
            raise SourceNotFoundError(f"{self.root}: FACEGOOD root folder not found")
        if not (self.root / VALUE_DIR).is_dir():
            raise SourceNotFoundError(f"{self.root}: no {VALUE_DIR}/ folder (a FACEGOOD tree holds {WAV_DIR}/ and {VALUE_DIR}/)")
        values = {p.stem[len(VALUE_PREFIX):]: p for p in (self.root / VALUE_DIR).glob(f"{VALUE_PREFIX}*.npy")}
        wavs = {p.stem: p for p in (self.root / WAV_DIR).glob("*.wav")} if (self.root / WAV_DIR).is_dir() else {}
        unpaired_audio, unpaired_values = sorted(set(wavs) - set(values)), sorted(set(values) - set(wavs))
        if unpaired_audio:
            take = unpaired_audio[0]
            raise FormatError(wavs[take], f"take {take} has audio but no {VALUE_DIR}/{VALUE_PREFIX}{take}.npy")
        if unpaired_values:
            take = unpaired_values[0]
            raise FormatError(values[take], f"take {take} has animation but no {WAV_DIR}/{take}.wav")
        if not values:
            raise SourceNotFoundError(f"{self.root}: no takes ({VALUE_DIR}/{VALUE_PREFIX}<take>.npy)")
        return sorted(values)

    def describe(self) -> DatasetDescription:
        takes = self._scan()
        name_file = self._name_file()
        names = read_name_list(name_file)
        return DatasetDescription(
            kind="rig",
            fps=FACEGOOD_FPS,
            units="unitless",
            coordinates="FACEGOOD rig-control weights: 0 = neutral, 1 = full activation",
            source_format=self.name,
            channel_names=names,
            channel_groups=facegood_channel_groups(names),
            channel_ranges={n: (0.0, 1.0) for n in names},
            extra={
                "annotation_type": "facegood_rig_control_weight",
                "rig": self._character(name_file),
                "channel_names_file": name_file.name,
                "channel_order": f"file order of {name_file.name}",
                "takes_found": len(takes),
            },
        )

    def items(self) -> list[SourceItem]:
        subject = self._character(self._name_file())
        return [SourceItem(name=take, subject=subject, paths=(f"{VALUE_DIR}/{VALUE_PREFIX}{take}.npy", f"{WAV_DIR}/{take}.wav"))
                for take in self._scan()]

    def load(self, item: SourceItem) -> SourceSequence:
        value_path, wav_path = self.root / item.paths[0], self.root / item.paths[1]
        n_names = len(read_name_list(self._name_file()))
        values = _read_npy(value_path)
        if values.ndim != 2 or values.dtype.kind != "f":
            raise FormatError(value_path, f"expected a 2-d float array (frames x controls), got dtype {values.dtype} shape {values.shape}")
        if values.shape[1] != n_names:
            raise FormatError(value_path, f"{values.shape[1]} columns but the name list has {n_names} names")
        if values.shape[0] == 0:
            raise FormatError(value_path, "no frames")
        frames = np.asarray(values, dtype=np.float32)
        check_finite(value_path, frames, "control weights")
        audio, rate = load_audio_16k(wav_path)
        expected = len(audio) / 16_000 * FACEGOOD_FPS
        if abs(len(frames) - expected) > MAX_ROW_MISMATCH_FRAMES:
            raise FormatError(value_path, f"{len(frames)} rows but the audio ({len(audio) / 16_000:.3f} s) gives {expected:.1f} frames "
                                          f"at {FACEGOOD_FPS:g} fps (more than {MAX_ROW_MISMATCH_FRAMES:g} frame apart)")
        notes: dict[str, Any] = {}
        out_of_range = int(((frames < 0.0) | (frames > 1.0)).sum())
        if out_of_range:
            notes["weights_outside_0_1"] = out_of_range
        return SourceSequence(
            name=item.name,
            subject=item.subject,
            frames=frames,
            fps=FACEGOOD_FPS,
            source_file=item.paths[0],
            source_sha256=sha256_file(value_path),
            sentence=item.name,
            audio=audio,
            audio_source_rate=rate,
            audio_file=item.paths[1],
            labels={"take": item.name, "language": "zh"},
            notes=notes,
        )
