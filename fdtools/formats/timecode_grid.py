"""Rows stamped with ``HH:MM:SS:FF.sss`` timecodes -> frame positions, the row rate found from the take.

A capture device (Live Link Face on an iPhone) records at a nominal rate (59.94, 60, 29.97, 30 ...)
against a timecode of its own base (60 frames a second in Live Link Face, ``FF.sss`` being the frame
and its sub-frame fraction), and the two clocks disagree slightly: a 59.94 fps capture against a
60 fps timecode advances ``FF.sss`` by about 1.001 per row, and a real 30 fps take by 1.9998. So rows
are placed by their full timecode, sub-frame part included, on the grid of the take's *measured*
period (a least-squares fit of time against frame number), never on the nominal rate's grid, on which
a long take drifts off by a whole frame.

Every pairing of a timecode reading (base 60/30/50/25/24, non-drop or drop-frame) and a nominal rate
(:data:`STANDARD_RATES`) is tried. A pairing fits when every row lies within ``jitter`` frames of its
grid position, the measured rate is within :data:`MAX_CLOCK_DRIFT` of the nominal one and at most
:data:`MAX_EMPTY_FRACTION` of the grid's frames hold no row. Of the
pairings that fit, the one needing the fewest frames wins (a 30 fps take also fits a 60 fps grid with
every other frame empty), then the preferred reading, then the nominal rate nearest the measured one.
Frames of the grid that no row holds are dropped rows, for the reader to fill and mark.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

TIMECODE = re.compile(r"^(?P<h>\d+):(?P<m>\d{1,2}):(?P<s>\d{1,2})(?P<sep>[:;])(?P<ff>\d+)(?P<sub>\.\d*)?$")
STANDARD_RATES = (23.976, 24.0, 25.0, 29.97, 30.0, 48.0, 50.0, 59.94, 60.0, 90.0, 100.0, 120.0, 240.0)
TIMECODE_BASES = (60, 30, 50, 25, 24)
DROP_FRAME_BASES = {30: 2, 60: 4}  # frame labels skipped at each minute not divisible by ten
DEFAULT_JITTER = 0.25  # frames: how far a row may sit from its grid position
MAX_JITTER = 0.4  # towards half a frame a row could belong to either neighbour
MAX_CLOCK_DRIFT = 0.005  # 0.5 %: capture clock against timecode clock (a 59.94 take measures 59.90-59.98)
MAX_EMPTY_FRACTION = 0.25  # a grid a quarter of whose frames no row holds is not the take's rate (real takes drop 0.1 %)
_SECONDS_PER_DAY = 86_400.0
_REPORTED_RATES = (59.94, 60.0, 29.97, 30.0)  # the Live Link Face rates, always named in a refusal


@dataclass(frozen=True)
class TimecodeLabels:
    """The parsed fields of a column of timecodes (one entry per row)."""

    seconds_of_day: np.ndarray  # h*3600 + m*60 + s, int64
    minutes_of_day: np.ndarray  # h*60 + m, int64
    frame: np.ndarray  # the FF field, int64
    subframe: np.ndarray  # the .sss fraction of a frame, float64
    drop_frame_marked: bool  # a ';' before FF: the SMPTE mark of drop-frame timecode


def timecode_problem(text: str) -> str | None:
    """Why ``text`` is not a ``HH:MM:SS:FF.sss`` timecode, or None when it is one."""
    match = TIMECODE.match(text.strip())
    if not match or int(match["m"]) > 59 or int(match["s"]) > 59:
        return f"timecode {text!r} is not HH:MM:SS:FF.mmm"
    return None


def parse_labels(texts: list[str]) -> TimecodeLabels:
    """Split ``HH:MM:SS:FF.sss`` strings; raises ValueError naming the 1-based entry that is not one."""
    hms, minutes, frames, subs = [], [], [], []
    marked = False
    for number, text in enumerate(texts, start=1):
        problem = timecode_problem(text)
        if problem:
            raise ValueError(f"entry {number}: {problem}")
        match = TIMECODE.match(text.strip())
        h, m, s = int(match["h"]), int(match["m"]), int(match["s"])
        hms.append(h * 3600 + m * 60 + s)
        minutes.append(h * 60 + m)
        frames.append(int(match["ff"]))
        subs.append(float(match["sub"]) if match["sub"] and match["sub"] != "." else 0.0)
        marked = marked or match["sep"] == ";"
    return TimecodeLabels(np.asarray(hms, np.int64), np.asarray(minutes, np.int64), np.asarray(frames, np.int64),
                          np.asarray(subs, np.float64), marked)


def label_seconds(labels: TimecodeLabels, base: int, drop_frame: bool) -> np.ndarray:
    """Seconds since the first row under one reading of the labels (a take past midnight keeps counting)."""
    if drop_frame:
        skipped = DROP_FRAME_BASES[base] * (labels.minutes_of_day - labels.minutes_of_day // 10)
        number = labels.seconds_of_day * base + labels.frame - skipped + labels.subframe
        seconds = number * 1.001 / base  # drop-frame counts frames of base*1000/1001 per second
    else:
        seconds = labels.seconds_of_day + (labels.frame + labels.subframe) / base
    seconds = seconds.astype(np.float64)
    for i in np.flatnonzero(np.diff(seconds) < -_SECONDS_PER_DAY / 2):  # midnight
        seconds[i + 1 :] += _SECONDS_PER_DAY * (1.001 if drop_frame else 1.0)
    return seconds - seconds[0]


@dataclass(frozen=True)
class GridFit:
    """One nominal rate tried on one reading of the timecodes."""

    rate: float  # nominal frames per second
    base: int
    drop_frame: bool
    fits: bool
    why: str  # how it missed ("" when it fits)
    positions: np.ndarray | None = None  # frame index of every row
    measured_rate: float = 0.0
    offset_s: float = 0.0  # where the fitted grid puts frame 0, relative to the first row
    max_offgrid: float = float("inf")  # frames

    @property
    def n_frames(self) -> int:
        return int(self.positions[-1]) + 1 if self.positions is not None else 0

    @property
    def drift(self) -> float:
        return self.measured_rate / self.rate - 1.0 if self.measured_rate else float("inf")


def fit_rate(seconds: np.ndarray, rate: float, base: int, drop_frame: bool, jitter: float) -> GridFit:
    """Place rows at ``seconds`` on the grid of a take recorded at nominal ``rate``."""
    steps = np.diff(seconds) * rate
    if steps.size and float(steps.min()) <= 0.0:
        row = int(np.argmin(steps)) + 2
        return GridFit(rate, base, drop_frame, False, f"data row {row} is not later than the row before it")
    # Grow the fitted grid over the take: the first rows on the nominal period, then each doubling of
    # the rows placed by the grid fitted so far, so slow drift between the two clocks is followed.
    period, offset, end = 1.0 / rate, 0.0, min(len(seconds), 16)
    while True:
        positions = np.rint((seconds[:end] - offset) / period).astype(np.int64)
        positions -= positions[0]
        if (np.diff(positions) <= 0).any():
            row = int(np.flatnonzero(np.diff(positions) <= 0)[0]) + 2
            return GridFit(rate, base, drop_frame, False, f"data row {row} lands on the frame of the row before it")
        period, offset = _line(positions, seconds[:end])
        if end == len(seconds):
            break
        end = min(len(seconds), 2 * end)
    period, offset = _line(positions, seconds)
    offgrid = float(np.abs((seconds - offset) / period - positions).max())
    measured = 1.0 / period
    fit = GridFit(rate, base, drop_frame, True, "", positions, measured, float(offset), offgrid)
    if abs(fit.drift) > MAX_CLOCK_DRIFT:
        return GridFit(rate, base, drop_frame, False, f"the rows run at {measured:.3f} fps, {100 * fit.drift:+.2f} %",
                       positions, measured, float(offset), offgrid)
    if offgrid > jitter:
        return GridFit(rate, base, drop_frame, False, f"a row is {offgrid:.2f} frames off", positions, measured, float(offset), offgrid)
    empty = fit.n_frames - len(seconds)
    if empty > MAX_EMPTY_FRACTION * fit.n_frames:
        return GridFit(rate, base, drop_frame, False, f"{empty} of its {fit.n_frames} frames would hold no row",
                       positions, measured, float(offset), offgrid)
    return fit


def _line(positions: np.ndarray, seconds: np.ndarray) -> tuple[float, float]:
    """Least-squares period and offset of ``seconds ~ offset + positions * period``."""
    if len(positions) < 2 or positions[-1] == positions[0]:
        return 1.0, 0.0
    x = positions.astype(np.float64) - positions.mean()
    period = float((x * (seconds - seconds.mean())).sum() / (x * x).sum())
    return period, float(seconds.mean() - period * positions.mean())


def readings(labels: TimecodeLabels, base: float | None) -> list[tuple[int, bool]]:
    """Timecode readings to try, preferred first: the given base, else every base above the largest FF."""
    if base is not None:
        bases = [int(base)]
    else:
        bases = [b for b in TIMECODE_BASES if b > int(labels.frame.max())]
    plain = [(b, False) for b in bases]
    dropped = [(b, True) for b in bases if b in DROP_FRAME_BASES]
    return dropped + plain if labels.drop_frame_marked else plain + dropped


class NoRateFits(ValueError):
    """The timecodes fit no nominal rate on any reading; the message says what each rate missed by."""


def place_rows(labels: TimecodeLabels, base: float | None = None, jitter: float = DEFAULT_JITTER) -> GridFit:
    """The best-fitting rate and reading for a take (at least two rows); raises NoRateFits otherwise."""
    tried = readings(labels, base)
    if not tried:
        raise NoRateFits(f"frame field FF reaches {int(labels.frame.max())}, above every timecode base {TIMECODE_BASES}")
    best: GridFit | None = None
    best_key: tuple | None = None
    first_reading: list[GridFit] = []
    for preference, (tc_base, drop) in enumerate(tried):
        seconds = label_seconds(labels, tc_base, drop)
        for rate in STANDARD_RATES:
            fit = fit_rate(seconds, rate, tc_base, drop, jitter)
            if preference == 0:
                first_reading.append(fit)
            if fit.fits:
                key = (fit.n_frames, preference, abs(fit.drift))
                if best_key is None or key < best_key:
                    best, best_key = fit, key
    if best is not None:
        return best
    reported = [f for f in first_reading if f.rate in _REPORTED_RATES]
    closest = min(first_reading, key=lambda f: (f.max_offgrid, abs(f.drift)))
    if closest.rate not in _REPORTED_RATES:
        reported.append(closest)
    reading = f"{tried[0][0]} fps{' drop-frame' if tried[0][1] else ''} timecode"
    misses = "; ".join(f"{f.rate:g} fps: {f.why}" for f in reported)
    raise NoRateFits(f"the timecodes fit no frame rate (read as {reading}, rows allowed {jitter:g} frames of jitter"
                     f" and {100 * MAX_CLOCK_DRIFT:g} % clock drift; {misses})")
