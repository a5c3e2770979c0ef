"""Timing that survives a shared machine: the benchmarks' common harness.

A figure taken while other work runs on the same cores is a figure of that load, not of the code.
Every timed block therefore records

* ``wall_s``: wall time (with whatever torch threads the caller configured);
* ``cpu_s``: CPU seconds of this process (user + system, from ``os.times``; ``children=True`` adds
  finished child processes and their descendants, ``extra_cpu`` processes that outlive the block, such
  as Dask workers). With one torch thread this hardly moves under load, so it is the figure to compare
  across runs on a shared machine;
* ``others``: the share of the machine's CPU capacity that *other* processes used during the block,
  from ``/proc/stat`` (all CPUs' busy jiffies minus this process's own). 0.5 on a 2-core machine
  means another process kept one core busy the whole time;
* ``flagged``: ``others`` above the limit (default :data:`DEFAULT_OTHERS_LIMIT`). Summaries use
  only unflagged blocks and say how many were dropped; when every block is flagged, they use all of
  them and say so.

Sides that are compared run interleaved in ABBA order (:func:`abba`, :func:`abba_rounds`), so a slow
drift of the machine's load hits every side alike. :func:`summarize` takes one side's medians (per
unit of work with ``per``), :func:`format_table` lines them up.
"""

from __future__ import annotations

import ctypes
import json
import os
import statistics
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from typing import Any, Callable, Iterator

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


_PR_SET_CHILD_SUBREAPER = 36


def adopt_orphans() -> None:
    """Make this process the reaper of its orphaned descendants (Linux; elsewhere a no-op).

    A child's own children that outlive it (a ``forkserver`` and the pool workers it forked) are
    otherwise re-parented to init and their CPU seconds never reach ``os.times``' children fields.
    """
    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0)
    except (OSError, AttributeError):
        pass


def _child_pids() -> set[int]:
    pids: set[int] = set()
    try:
        for task in os.listdir("/proc/self/task"):
            with open(f"/proc/self/task/{task}/children") as fh:
                pids.update(int(p) for p in fh.read().split())
    except OSError:
        pass
    return pids


def _reap_new_children(before: set[int], timeout: float = 10.0) -> None:
    """Wait for children that appeared during a block (adopted orphans exit soon after their parent)."""
    pending, deadline = _child_pids() - before, time.monotonic() + timeout
    while pending and time.monotonic() < deadline:
        for pid in list(pending):
            try:
                done = os.waitpid(pid, os.WNOHANG)[0]
            except ChildProcessError:
                done = pid
            if done:
                pending.discard(pid)
        if pending:
            time.sleep(0.01)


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
                extra_cpu: Callable[[], float] | None = None, **info: Any) -> Iterator[dict[str, Any]]:
    """Time the body; append a :class:`Block` to ``blocks``. The yielded dict may receive extra info.

    ``children=True``: the block's CPU includes the child processes it waited for and their
    descendants (orphans are adopted, :func:`adopt_orphans`, and waited for when the block ends; so
    start no child inside the block that should outlive it). ``extra_cpu``: a function giving the
    cumulative CPU seconds of processes that do the block's work but live on (e.g. Dask workers);
    their share is added to ``cpu_s`` and recorded as ``info["extra_cpu_s"]``.
    """
    extra = dict(info)
    if children:
        adopt_orphans()
        children_before = _child_pids()
    extra_before = extra_cpu() if extra_cpu is not None else 0.0
    before_machine, before_cpu, started = machine_jiffies(), process_cpu_seconds(children), time.perf_counter()
    yield extra
    wall = time.perf_counter() - started
    if children:
        _reap_new_children(children_before)
    cpu = process_cpu_seconds(children) - before_cpu
    if extra_cpu is not None:
        extra["extra_cpu_s"] = extra_cpu() - extra_before
        cpu += extra["extra_cpu_s"]
    after_machine = machine_jiffies()
    others = None
    if before_machine is not None and after_machine is not None and after_machine[1] > before_machine[1]:
        busy, total = after_machine[0] - before_machine[0], after_machine[1] - before_machine[1]
        others = max(0.0, busy - cpu * _TICK) / total
    block = Block(label, wall, cpu, others, others is not None and others > limit, extra)
    if blocks is not None:
        blocks.append(block)


def abba_rounds(sides: list[str], rounds: int) -> list[list[str]]:
    """The order of each round: A B, then B A, then A B ... (for loops that do more per round)."""
    return [list(sides) if r % 2 == 0 else list(sides[::-1]) for r in range(rounds)]


def abba(sides: list[str], rounds: int) -> list[str]:
    """Run order A B B A A B ... over ``rounds`` rounds (each round visits every side once)."""
    return [s for order in abba_rounds(sides, rounds) for s in order]


@dataclass
class Summary:
    """Median wall / CPU seconds of one side's blocks (per unit of ``per``), clean blocks only where there are any."""

    label: str
    wall_s: float
    cpu_s: float
    others_median: float | None
    used: int
    flagged: int
    contaminated: bool  # every block was flagged: the medians include loaded blocks
    per: str | None = None  # the info key the seconds are divided by (None: seconds per block)

    def note(self) -> str:
        """How the median was taken: ``median of 3 block(s), 1 flagged and dropped; others' load 0.05``."""
        load = "n/a" if self.others_median is None else f"{self.others_median:.2f}"
        if self.contaminated:
            used = f"median of {self.used} block(s), ALL over the load limit"
        else:
            used = f"median of {self.used} clean block(s)" + (f", {self.flagged} flagged and dropped" if self.flagged else "")
        return f"{used}; others' load {load}"

    def cells(self) -> list[str]:
        """The note as two table cells, under :data:`NOTE_HEADER`: others' load, blocks used (and dropped)."""
        load = "n/a" if self.others_median is None else f"{self.others_median:.2f}"
        used = f"{self.used}, ALL flagged" if self.contaminated else f"{self.used}" + (f" ({self.flagged} dropped)" if self.flagged else "")
        return [load, used]


NOTE_HEADER = ["others", "clean blocks"]


def used_blocks(label: str, blocks: list[Block]) -> list[Block]:
    """The blocks labelled ``label`` that summaries use: the unflagged ones, or all of them when every one is flagged."""
    mine = [b for b in blocks if b.label == label]
    if not mine:
        raise ValueError(f"no blocks labelled {label!r}")
    return [b for b in mine if not b.flagged] or mine


def summarize(label: str, blocks: list[Block], per: str | None = None) -> Summary:
    """Medians of the blocks labelled ``label``; with ``per``, of each block's seconds divided by its
    ``info[per]`` (seconds per frame, per audio second...), for blocks that did different amounts of work."""
    used = used_blocks(label, blocks)
    flagged = sum(b.flagged for b in blocks if b.label == label)
    loads = [b.others for b in used if b.others is not None]
    units = [float(b.info[per]) if per else 1.0 for b in used]
    return Summary(label, statistics.median(b.wall_s / u for b, u in zip(used, units)),
                   statistics.median(b.cpu_s / u for b, u in zip(used, units)),
                   statistics.median(loads) if loads else None, len(used), flagged, all(b.flagged for b in used), per)


def format_table(header: list[str], rows: list[list[str]], align: str | None = None, indent: str = "  ") -> str:
    """Rows of cells as columns under ``header``; ``align``: one "l" or "r" per column (default: the first left, the rest right)."""
    cells = [[str(c) for c in row] for row in [header, *rows]]
    align = align or "l" + "r" * (len(header) - 1)
    widths = [max(len(row[i]) for row in cells) for i in range(len(header))]
    return "\n".join((indent + "  ".join(c.ljust(w) if a == "l" else c.rjust(w) for c, w, a in zip(row, widths, align))).rstrip()
                     for row in cells)


def load_line(limit: float = DEFAULT_OTHERS_LIMIT) -> str:
    """The machine's load averages and CPU count, for a benchmark's header."""
    one, five, _ = os.getloadavg()
    return f"load average {one:.1f} (5 min {five:.1f}) on {os.cpu_count()} CPUs; blocks flagged where others used > {limit:.2f} of the machine"
