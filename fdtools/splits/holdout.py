"""``take-holdout``: whole takes held out for test, the tail of every other take for validation.

For datasets of a few long takes (FACEGOOD: five takes of about 112 s), where a take-level
train/val/test split would leave one take per split. Test takes are kept whole and never seen in
training; validation is the last ``val_seconds`` of each training take, as a window (training uses
the rest of it), so validation audio is never trained on either. ``exclude`` leaves takes out of
every split (e.g. a take kept back for a final measurement while settings are chosen on another).
Deterministic: no seed.
"""

from __future__ import annotations

from typing import Any

import pandas as pd

from fdtools.errors import SplitError
from fdtools.splits.members import format_member
from fdtools.splits.registry import SchemeOutcome
from fdtools.splits.rows import iter_rows, natural_sorted, row_duration

LAST, NONE = "last", "none"


def _scheme_take_holdout(table: pd.DataFrame, params: dict[str, Any], seed: int | None) -> SchemeOutcome:
    durations = {str(row["name"]): row_duration(row) for row in iter_rows(table)}
    excluded = [str(t) for t in params["exclude"]]
    names = natural_sorted(n for n in durations if n not in excluded)
    wanted = [str(t) for t in params["test_takes"]]
    if wanted == [LAST]:
        test = names[-1:]
    elif wanted in ([NONE], []):
        test = []
    else:
        test = [t for t in wanted if t in durations]
    missing = [t for t in wanted if t not in (LAST, NONE) and t not in durations]
    if missing and not test and wanted not in ([LAST], [NONE], []):
        raise SplitError(f"scheme 'take-holdout': no test take {missing} in the dataset (its takes: {', '.join(names[:8])})")
    if set(test) & set(excluded):
        raise SplitError(f"scheme 'take-holdout': {sorted(set(test) & set(excluded))} both held out for test and excluded")
    val_seconds = float(params["val_seconds"])
    if not val_seconds >= 0:
        raise SplitError(f"scheme 'take-holdout': val_seconds must be >= 0, got {params['val_seconds']}")
    train, val, problems = [], [], []
    for name in names:
        if name in test:
            continue
        duration = durations[name]
        if val_seconds == 0:
            train.append(name)
        elif duration is None or duration <= 2 * val_seconds:
            problems.append(f"{name}: {duration} s is too short to give {val_seconds:g} s to validation; trained on whole")
            train.append(name)
        else:
            cut = round(duration - val_seconds, 3)
            train.append(format_member(name, None, cut))
            val.append(format_member(name, cut, None))
    splits = {"train": train}
    if val:
        splits["val"] = val
    if test:
        splits["test"] = test
    notes = {"test_takes": test, "val_seconds": val_seconds, "excluded": [t for t in excluded if t in durations]}
    absent = [t for t in excluded if t not in durations]
    if absent:
        problems.append(f"excluded take(s) not in the dataset: {absent}")
    return SchemeOutcome(splits, missing={"test": missing} if missing else {}, problems=problems, notes=notes)
