"""Split members: a sequence name, or a time window ``NAME@START:STOP`` of one (seconds).

::

    NAME@START:STOP     seconds from the start of the sequence, e.g. ``2_scott_0_65_65@0:30``
    NAME@START:         from START to the end, e.g. ``2_scott_0_65_65@30:``
    NAME@:STOP          from the start to STOP

The store keeps whole takes, never cut into files; a window selects frames
``[round(START * fps), round(STOP * fps))`` of its sequence and the audio aligned to them (frame i
sits at sample ``i * 16000 / fps``; :func:`member_frame_range`, :func:`member_sample_range`).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from fdtools.errors import SplitError

AUDIO_RATE = 16000



@dataclass(frozen=True)
class Member:
    """A split member: a sequence, or a ``[start, stop)`` window of it in seconds (None = open end)."""

    name: str
    start: float | None = None
    stop: float | None = None

    @property
    def is_window(self) -> bool:
        return self.start is not None or self.stop is not None

    def __str__(self) -> str:
        return format_member(self.name, self.start, self.stop)


_WINDOW_RE = re.compile(r"(?P<start>\d+(?:\.\d+)?)?:(?P<stop>\d+(?:\.\d+)?)?")


def parse_member(entry: str) -> Member:
    """Parse ``NAME`` or ``NAME@START:STOP`` (seconds; either bound may be empty).

    Raises:
        SplitError: the window part is malformed or empty (``START >= STOP``).
    """
    name, sep, window = entry.rpartition("@")
    if not sep:
        return Member(entry)
    match = _WINDOW_RE.fullmatch(window)
    if not name or match is None:
        raise SplitError(f"bad split member {entry!r}: expected NAME or NAME@START:STOP (seconds)")
    start = float(match["start"]) if match["start"] is not None else None
    stop = float(match["stop"]) if match["stop"] is not None else None
    if start is not None and stop is not None and stop <= start:
        raise SplitError(f"bad split member {entry!r}: window stop must be after its start")
    if start == 0.0 and stop is None:
        return Member(name)  # "NAME@0:" is the whole sequence
    return Member(name, start, stop)


def member_name(member: str) -> str:
    """The sequence name of a split member (``NAME`` or ``NAME@START:STOP``)."""
    return parse_member(member).name


def format_member(name: str, start: float | None = None, stop: float | None = None) -> str:
    """Inverse of :func:`parse_member`: ``NAME`` or ``NAME@START:STOP`` with compact numbers."""
    if start is None and stop is None:
        return name
    return f"{name}@{_fmt_seconds(start)}:{_fmt_seconds(stop)}"


def _fmt_seconds(value: float | None) -> str:
    if value is None:
        return ""
    return f"{value:g}" if value == round(value, 6) else repr(value)


def member_frame_range(member: Member | str, fps: float, n_frames: int) -> tuple[int, int]:
    """Frames ``[start, stop)`` of a sequence that a member covers, clipped to ``n_frames``."""
    m = parse_member(member) if isinstance(member, str) else member
    start = 0 if m.start is None else int(round(m.start * fps))
    stop = n_frames if m.stop is None else int(round(m.stop * fps))
    return min(start, n_frames), min(max(stop, start), n_frames)


def member_sample_range(member: Member | str, fps: float, n_frames: int, n_samples: int, rate: int = AUDIO_RATE) -> tuple[int, int]:
    """Audio samples ``[start, stop)`` aligned to the member's frames (frame i <-> sample i * rate / fps).

    A whole sequence covers all ``n_samples``; a window's audio starts at its first frame's sample
    and ends at its end frame's (or the end of the audio for an open end).
    """
    m = parse_member(member) if isinstance(member, str) else member
    f0, f1 = member_frame_range(m, fps, n_frames)
    start = 0 if m.start is None else int(round(f0 * rate / fps))
    stop = n_samples if m.stop is None else int(round(f1 * rate / fps))
    return min(start, n_samples), min(max(stop, start), n_samples)


__all__ = ["AUDIO_RATE", "Member", "format_member", "member_frame_range", "member_sample_range", "parse_member"]
