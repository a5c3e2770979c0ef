"""Size estimates for synthetic trees, measured by writing a sample (``fdtools synth --full``)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any, Callable


def tree_bytes(root: str | Path) -> int:
    """Total size of the regular files under ``root`` (0 when it does not exist yet)."""
    total = 0
    for folder, _dirs, files in os.walk(root):
        for name in files:
            try:
                total += os.stat(os.path.join(folder, name), follow_symlinks=False).st_size
            except OSError:  # a temporary file renamed away while walking
                pass
    return total


def estimate_tree_bytes(write: Callable[..., dict], sizes: dict[str, Any]) -> int:
    """Bytes a tree of ``sizes`` will take, from two sample trees of one subject (1 and 2 sequences).

    Their difference is the cost of one sequence; the rest of the first is the cost of one subject
    (templates, scans, annotations), so the estimate scales both with the requested counts.
    """
    subjects, sentences = int(sizes["subjects"]), int(sizes["sentences"])
    measured = []
    with tempfile.TemporaryDirectory(prefix="fdtools-synth-estimate-") as scratch:
        for count in (1, min(2, sentences)):
            out = Path(scratch) / f"sample{count}"
            write(out, **{**sizes, "subjects": 1, "sentences": count})
            measured.append(tree_bytes(out))
    per_sequence = max(measured[1] - measured[0], 0) if sentences > 1 else measured[0]
    per_subject = max(measured[0] - per_sequence, 0)
    return subjects * per_subject + subjects * sentences * per_sequence


def human_bytes(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB", "TB"):
        if n < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    raise AssertionError("unreachable")
