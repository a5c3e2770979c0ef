"""The bundled map ``facegood116-to-arkit52``, generated from FACEGOOD's own ARKit table.

FACEGOOD-Audio2Face ships ``doc/Voice2Face_blendshape2ARkit.xlsx`` (MIT): one row per ARKit
blendshape with the rig control feeding it, either a control name or ``max(a, b, ...)``, and a
status, ``valid`` or ``Invalid`` (their note: the training animation only moves the mouth, so the
other outputs are useless). This module turns that table into a retarget map: valid rows as written
(``max`` rows use ``combine: max``), invalid rows held at 0 with a note quoting the row, so the map
says what FACEGOOD says and no more. The 116 source channels are the columns of FACEGOOD's
``bs_value`` arrays, in the order of ``shirley_1015_bs_name.npy``.

Regenerate the bundled file (needs openpyxl, in the ``dev`` extra)::

    python -m fdtools.retarget.facegood_table Voice2Face_blendshape2ARkit.xlsx shirley_1015_bs_name.npy \\
        fdtools/retarget/maps/facegood116-to-arkit52.yaml
"""

from __future__ import annotations

import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fdtools.errors import FormatError, MissingDependencyError
from fdtools.retarget.mapfile import ChannelMapping, RetargetMap, save_map
from fdtools.retarget.matching import canonical_key
from fdtools.rigs.arkit import ARKIT_52

MAP_NAME = "facegood116-to-arkit52"
SOURCE_NAME = "facegood116"
_MAX = re.compile(r"^\s*max\s*\((.*)\)\s*$", re.IGNORECASE)
_CONTROL = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class TableRow:
    """One row of the table: the ARKit name as spelled there, the expression, the status."""

    row: int  # 1-based spreadsheet row
    arkit: str
    expression: str | None
    valid: bool

    @property
    def controls(self) -> list[str]:
        """The controls the expression names (``max(a,b)`` -> ``[a, b]``)."""
        if not self.expression:
            return []
        match = _MAX.match(self.expression)
        parts = match.group(1).split(",") if match else [self.expression]
        return [p.strip() for p in parts if p.strip()]

    @property
    def combine(self) -> str:
        return "max" if self.expression and _MAX.match(self.expression) else "sum"


def read_table(path: str | Path) -> list[TableRow]:
    """The ARKit rows of the xlsx (first sheet: ARKit name in column A, expression in C, status in G)."""
    try:
        import openpyxl
    except ImportError as err:
        raise MissingDependencyError("reading the FACEGOOD table needs openpyxl (pip install 'fdtools[dev]')") from err
    path = Path(path)
    try:
        sheet = openpyxl.load_workbook(path, read_only=True, data_only=True).worksheets[0]
    except Exception as err:  # openpyxl raises whatever its zip/xml parsing hits
        raise FormatError(path, f"not a readable xlsx workbook ({type(err).__name__}: {err})") from err
    known = {canonical_key(n): n for n in ARKIT_52}
    rows = []
    for number, cells in enumerate(sheet.iter_rows(values_only=True), start=1):
        cells = tuple(cells) + (None,) * 7
        name, expression, status = cells[0], cells[2], cells[6]
        if isinstance(name, str) and canonical_key(name.strip()) in known:
            rows.append(TableRow(number, name.strip(), str(expression).strip() if expression else None,
                                 isinstance(status, str) and status.strip().lower() == "valid"))
    if len(rows) != len(ARKIT_52):
        raise FormatError(path, f"{len(rows)} ARKit rows found, expected {len(ARKIT_52)}")
    return rows


def read_control_names(path: str | Path) -> list[str]:
    """The 116 control names (a numpy unicode array; no pickle)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # written by Python 2: numpy warns while parsing the header
        names = np.load(path, allow_pickle=False)
    return [str(n) for n in names.reshape(-1)]


def build_map(rows: list[TableRow], controls: list[str]) -> RetargetMap:
    """The retarget map of the table's rows, from ``controls`` to ARKit-52 in Apple order."""
    arkit = {canonical_key(n): n for n in ARKIT_52}
    known = set(controls)
    mappings = []
    for r in rows:
        target = arkit[canonical_key(r.arkit)]
        spelled = f" (spelled {r.arkit!r} there)" if r.arkit != target else ""
        absent = [c for c in r.controls if c not in known]
        if r.valid and r.controls and not absent:
            mappings.append(ChannelMapping(target, [(c, 1.0) for c in r.controls], combine=r.combine, clamp=(0.0, 1.0),
                                           note=f"FACEGOOD table row {r.row}: {r.expression}, valid{spelled}"))
            continue
        why = "marked Invalid" if not r.valid else "valid but names controls the rig lacks"
        lacking = f"; not rig controls: {', '.join(absent)}" if absent else ""
        mappings.append(ChannelMapping(target, [], clamp=(0.0, 1.0),
                                       note=f"held at 0: FACEGOOD table row {r.row}: {r.expression or 'no control'}, {why}{lacking}{spelled}"))
    order = {n: i for i, n in enumerate(ARKIT_52)}
    return RetargetMap(
        name=MAP_NAME, source_channels=list(controls), target_channels=list(ARKIT_52),
        mappings=sorted(mappings, key=lambda m: order[m.target]), source_name=SOURCE_NAME, target_name="arkit52",
        description=("FACEGOOD's 116 rig controls (bs_value columns, shirley_1015_bs_name order) -> ARKit-52 in Apple order, "
                     "as FACEGOOD's Voice2Face_blendshape2ARkit.xlsx gives it: the rows it marks valid (jaw and mouth) as written, "
                     "max(...) rows with combine max; the rows it marks Invalid (eyes, brows, cheeks, nose, tongue) held at 0."),
    )


HEADER = """Bundled fdtools retarget map: FACEGOOD 116 rig controls -> ARKit-52.
Generated by `python -m fdtools.retarget.facegood_table` (do not edit by hand) from
Voice2Face_blendshape2ARkit.xlsx and shirley_1015_bs_name.npy of FACEGOOD-Audio2Face
(https://github.com/FACEGOOD/FACEGOOD-Audio2Face, commit e6d41b6, MIT licence, (c) The FACEGOOD Authors)."""


def generate(xlsx: str | Path, names: str | Path, out: str | Path) -> Path:
    rmap = build_map(read_table(xlsx), read_control_names(names))
    return save_map(rmap, out, header=HEADER)


def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 3:
        print("usage: python -m fdtools.retarget.facegood_table TABLE.xlsx BS_NAMES.npy OUT.yaml", file=sys.stderr)
        return 2
    print(generate(*args))
    return 0


if __name__ == "__main__":
    sys.exit(main())
