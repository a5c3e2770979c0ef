"""Reading, resampling and writing audio.

The store keeps mono float32 PCM at 16 kHz, the rate every speech encoder expects. Resampling uses
soxr (the resampler librosa defaults to) rather than anything hand-written.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fdtools.errors import AudioDecodeError, FormatError, SourceNotFoundError

TARGET_SAMPLE_RATE = 16_000


def load_wav(path: str | Path) -> tuple[np.ndarray, int]:
    """Read an audio file as mono float32 in [-1, 1] at its own sample rate.

    Multi-channel audio is averaged to mono. Raises FormatError naming the file when it is missing,
    unreadable or empty.
    """
    import soundfile as sf

    path = Path(path)
    if not path.is_file():
        raise SourceNotFoundError(f"{path}: audio file not found")
    if path.stat().st_size == 0:
        raise FormatError(path, "empty audio file (0 bytes)")
    if path.suffix.lower() == ".wav":
        _check_wav_complete(path)
    try:
        data, rate = sf.read(str(path), dtype="float32", always_2d=True)
    except Exception as err:  # soundfile raises LibsndfileError, RuntimeError, ...
        raise AudioDecodeError(path, f"unreadable audio ({err})") from err
    if data.shape[0] == 0:
        raise FormatError(path, "audio file holds no samples")
    mono = data.mean(axis=1) if data.shape[1] > 1 else data[:, 0]
    if not np.isfinite(mono).all():
        raise FormatError(path, "audio contains NaN or Inf samples")
    return np.ascontiguousarray(mono, dtype=np.float32), int(rate)


def _check_wav_complete(path: Path) -> None:
    """FormatError when a RIFF/WAVE file is shorter than its data chunk declares (a truncated copy
    would otherwise read as shorter audio, silently)."""
    import struct

    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(1 << 16)
    if len(head) < 12 or head[:4] not in (b"RIFF", b"RIFX") or head[8:12] != b"WAVE":
        return  # not plain RIFF WAVE (RF64, W64, ...): libsndfile judges it
    order = "<" if head[:4] == b"RIFF" else ">"
    offset = 12
    while offset + 8 <= len(head):
        chunk, length = head[offset:offset + 4], struct.unpack(order + "I", head[offset + 4:offset + 8])[0]
        if chunk == b"data":
            if length not in (0, 0xFFFFFFFF) and offset + 8 + length > size:  # 0 / -1: streamed, length unknown
                raise FormatError(path, f"truncated: the data chunk declares {length} bytes but the file holds {size - offset - 8}")
            return
        offset += 8 + length + (length & 1)


def to_float_pcm(samples: np.ndarray) -> np.ndarray:
    """Convert integer PCM (int16/int32/uint8) or float samples to float32 in [-1, 1]."""
    samples = np.asarray(samples)
    if samples.dtype == np.int16:
        return samples.astype(np.float32) / 32768.0
    if samples.dtype == np.int32:
        return samples.astype(np.float32) / 2147483648.0
    if samples.dtype == np.uint8:
        return (samples.astype(np.float32) - 128.0) / 128.0
    return samples.astype(np.float32)


def resample(samples: np.ndarray, source_rate: int, target_rate: int = TARGET_SAMPLE_RATE) -> np.ndarray:
    """Resample mono audio with soxr's high-quality filter; a no-op when the rates agree."""
    samples = np.asarray(samples, dtype=np.float32)
    if int(source_rate) == int(target_rate):
        return samples
    import soxr

    return np.asarray(soxr.resample(samples, int(source_rate), int(target_rate), quality="HQ"), dtype=np.float32)


def load_audio_16k(path: str | Path) -> tuple[np.ndarray, int]:
    """Read a file and return (mono float32 at 16 kHz, the file's own sample rate)."""
    samples, rate = load_wav(path)
    return resample(samples, rate), rate


def write_wav(path: str | Path, samples: np.ndarray, rate: int, subtype: str = "PCM_16") -> None:
    """Write mono audio (float in [-1, 1]) as a WAV file, 16-bit PCM by default."""
    import soundfile as sf

    Path(path).parent.mkdir(parents=True, exist_ok=True)
    sf.write(str(path), np.clip(np.asarray(samples, dtype=np.float32), -1.0, 1.0), int(rate), subtype=subtype)
