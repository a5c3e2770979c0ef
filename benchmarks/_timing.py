"""Timing that survives a shared machine: the benchmarks' common harness.

A figure taken while other work runs on the same cores is a figure of that load, not of the code.
Every timed block therefore records

* ``wall_s``: wall time (with whatever torch threads the caller configured);
* ``cpu_s``: CPU seconds of this process (user + system, from ``os.times``; ``children=True`` adds
  finished child processes). With one torch thread this hardly moves under load, so it is the figure
  to compare across runs on a shared machine;
* ``others``: the share of the machine's CPU capacity that *other* processes used during the block,
  from ``/proc/stat`` (all CPUs' busy jiffies minus this process's own). 0.5 on a 2-core machine
  means another process kept one core busy the whole time;
* ``flagged``: ``others`` above the limit (default :data:`DEFAULT_OTHERS_LIMIT`). Summaries use
  only unflagged blocks and say how many were dropped; when every block is flagged, they use all of
  them and say so.

Sides that are compared run interleaved in ABBA order (:func:`abba`), so a slow drift of the
machine's load hits every side alike.
"""

from __future__ import annotations

import json
import os
import statistics
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from typing import Any, Iterator

DEFAULT_OTHERS_LIMIT = 0.25
_TICK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def machine_jiffies() -> tuple[int, int] | None:
    """(busy, total) jiffies over all CPUs since boot, or None where ``/proc/stat`` is missing."""
    try:
        with open("/proc/stat") as fh:
            fields = [int(v) for v in fh.readline().split()[1:]]
    except (OSError, ValueError):
        return None
    user, nice, system, idle, iowait, irq, softirq, steal = (fields + [0] * 8)[:8]
    busy = user + nice + system + irq + softirq + steal  # guest time is already inside user/nice
    return busy, busy + idle + iowait


def process_cpu_seconds(children: bool = False) -> float:
    t = os.times()
    return t.user + t.system + ((t.children_user + t.children_system) if children else 0.0)


@dataclass
class Block:
    """One timed block: what was timed, wall and CPU seconds, other processes' share of the machine."""

    label: str
    wall_s: float
    cpu_s: float
    others: float | None
    flagged: bool
    info: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> str:
        return json.dumps(asdict(self))

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "Block":
        return cls(**d)


@contextmanager
def timed_block(label: str, blocks: list[Block] | None = None, limit: float = DEFAULT_OTHERS_LIMIT, children: bool = False,
                **info: Any) -> Iterator[dict[str, Any]]:
    """Time the body; append a :class:`Block` to ``blocks``. The yielded dict may receive extra info."""
    extra = dict(info)
    before_machine, before_cpu, started = machine_jiffies(), process_cpu_seconds(children), time.perf_counter()
    yield extra
    wall = time.perf_counter() - started
    cpu = process_cpu_seconds(children) - before_cpu
    after_machine = machine_jiffies()
    others = None
    if before_machine is not None and after_machine is not None and after_machine[1] > before_machine[1]:
        busy, total = after_machine[0] - before_machine[0], after_machine[1] - before_machine[1]
        others = max(0.0, busy - cpu * _TICK) / total
    block = Block(label, wall, cpu, others, others is not None and others > limit, extra)
    if blocks is not None:
        blocks.append(block)


def abba(sides: list[str], rounds: int) -> list[str]:
    """Run order A B B A A B ... over ``rounds`` rounds (each round visits every side once)."""
    return [s for r in range(rounds) for s in (sides if r % 2 == 0 else sides[::-1])]


@dataclass
class Summary:
    """Median wall / CPU seconds of one side's blocks, clean blocks only where there are any."""

    label: str
    wall_s: float
    cpu_s: float
    others_median: float | None
    used: int
    flagged: int
    contaminated: bool  # every block was flagged: the medians include loaded blocks

    def note(self) -> str:
        """How the median was taken: ``median of 3 block(s), 1 flagged and dropped; others' load 0.05``."""
        load = "n/a" if self.others_median is None else f"{self.others_median:.2f}"
        if self.contaminated:
            used = f"median of {self.used} block(s), ALL over the load limit"
        else:
            used = f"median of {self.used} clean block(s)" + (f", {self.flagged} flagged and dropped" if self.flagged else "")
        return f"{used}; others' load {load}"


def summarize(label: str, blocks: list[Block]) -> Summary:
    mine = [b for b in blocks if b.label == label]
    if not mine:
        raise ValueError(f"no blocks labelled {label!r}")
    clean = [b for b in mine if not b.flagged]
    used = clean or mine
    loads = [b.others for b in used if b.others is not None]
    return Summary(label, statistics.median(b.wall_s for b in used), statistics.median(b.cpu_s for b in used),
                   statistics.median(loads) if loads else None, len(used), len(mine) - len(clean), not clean)


def load_line(limit: float = DEFAULT_OTHERS_LIMIT) -> str:
    """The machine's load averages and CPU count, for a benchmark's header."""
    one, five, _ = os.getloadavg()
    return f"load average {one:.1f} (5 min {five:.1f}) on {os.cpu_count()} CPUs; blocks flagged where others used > {limit:.2f} of the machine"
