"""Reading a sequence table's rows: labels first, then the sequence name.

Readers differ in which labels they record, and names follow the sources, so every scheme reads a
row through these helpers instead of assuming one column layout.
"""

from __future__ import annotations

import json
import math
import re
from typing import Any, Iterable, Mapping

import pandas as pd



def row_labels(row: Any) -> dict[str, Any]:
    value = row.get("labels") if hasattr(row, "get") else None
    if isinstance(value, Mapping):
        return dict(value)
    if isinstance(value, str) and value.strip().startswith("{"):
        try:
            parsed = json.loads(value)
        except ValueError:
            return {}
        return parsed if isinstance(parsed, dict) else {}
    return {}


def clean_text(value: Any) -> str | None:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    text = str(value).strip()
    return text or None


def row_subject(row: Any) -> str:
    subject = clean_text(row.get("subject"))
    if subject:
        return subject
    name = str(row["name"])
    return name.rsplit("_", 1)[0] if "_" in name else name


def iter_rows(table: pd.DataFrame) -> Iterable[Any]:
    for _, row in table.iterrows():
        yield row


def row_duration(row: Any) -> float | None:
    count, fps = row.get("frame_count"), row.get("fps")
    try:
        count, fps = float(count), float(fps)
    except (TypeError, ValueError):
        return None
    if not (math.isfinite(count) and math.isfinite(fps)) or fps <= 0:
        return None
    return count / fps


_DIGITS = re.compile(r"(\d+)")


def natural_key(name: str) -> tuple[Any, ...]:
    """Sort key that orders ``x_9`` before ``x_10`` (members are listed in this order)."""
    return tuple(int(part) if i % 2 else part for i, part in enumerate(_DIGITS.split(name)))


def natural_sorted(names: Iterable[str]) -> list[str]:
    return sorted(names, key=natural_key)


__all__ = ["clean_text", "iter_rows", "natural_key", "natural_sorted", "row_duration", "row_labels", "row_subject"]
