"""Audio input/output and (later) speech encoders."""

from fdtools.audio.io import TARGET_SAMPLE_RATE, load_wav, resample, write_wav

__all__ = ["TARGET_SAMPLE_RATE", "load_wav", "resample", "write_wav"]
