"""CSV trajectory files: the header and the cells (the rest of parsing is formats.py's).

Columns are counted once (a header of 20,000 repeated names once cost 83 s), the header is
capped at `MAX_CSV_COLUMNS`, and every cell that is no finite float64 is named by its row,
line and column.
"""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import numpy as np

from voliro_core.trajectory.issues import IssueCollector, TrajectoryError, TrajectoryIssue
from voliro_core.trajectory.safe_load import listing, short_repr

CSV_REQUIRED = ("t", "x", "y", "z", "qw", "qx", "qy", "qz")
CSV_OPTIONAL_GROUPS = (("vx", "vy", "vz"), ("wx", "wy", "wz"))
# The known CSV columns are 14; a header far wider is not a trajectory file.
MAX_CSV_COLUMNS = 32


def csv_header(line: str) -> list[str]:
    n = line.count(",") + 1
    if n > MAX_CSV_COLUMNS:
        raise TrajectoryError(
            [
                TrajectoryIssue(
                    None,
                    "header",
                    f"the header has {n} columns, more than the {MAX_CSV_COLUMNS} accepted; "
                    f"columns are {','.join(CSV_REQUIRED)} and optional vx,vy,vz / wx,wy,wz",
                    f"<= {MAX_CSV_COLUMNS} columns",
                )
            ]
        )
    return [f.strip().lower() for f in line.split(",")]


def check_csv_columns(header: list[str], col: IssueCollector) -> None:
    """Unknown and repeated columns, each kind as one issue (every name counted once)."""
    known = set(CSV_REQUIRED) | {c for g in CSV_OPTIONAL_GROUPS for c in g}
    counts = Counter(header)
    unknown = [c for c in counts if c not in known]
    if unknown:
        col.add(
            None,
            "header",
            f"{listing('unknown columns', unknown)}; columns are {', '.join(CSV_REQUIRED)} "
            "and optional vx,vy,vz / wx,wy,wz",
        )
    repeated = [f"{c!r} x{n}" for c, n in counts.items() if n > 1 and c in known]
    if repeated:
        col.add(None, "header", listing("repeated columns", repeated, str))


def check_csv_finite(
    data: np.ndarray[Any, np.dtype[np.float64]],
    rows: list[tuple[int, str]],
    header: list[str],
    col: IssueCollector,
    bad_rows: set[int],
) -> None:
    """Name every cell that parsed to inf/nan (a 4,000-digit number parses to inf)."""
    bad = ~np.isfinite(data)
    for i, j in zip(*np.nonzero(bad), strict=True):
        if i in bad_rows:
            continue  # already reported as unreadable (its cells are nan placeholders)
        lineno, line = rows[i]
        cell = line.split(",")[j].strip()
        what = (
            f"a {len(cell)}-character number is beyond the float64 range (~1.8e308)"
            if math.isinf(float(data[i, j])) and "inf" not in cell.lower()
            else f"{short_repr(cell)} is not finite"
        )
        col.add(int(i), header[j], f"line {lineno}, column {j + 1}: {what}", "finite")
    bad_rows.update(int(i) for i in np.flatnonzero(bad.any(axis=1)))


def parse_csv_rows(
    rows: list[tuple[int, str]], header: list[str], col: IssueCollector, bad_rows: set[int]
) -> np.ndarray[Any, np.dtype[np.float64]]:
    """Row-by-row parse that names every unreadable field (row index, column, line)."""
    data = np.full((len(rows), len(header)), np.nan)
    for i, (lineno, line) in enumerate(rows):
        fields = [f.strip() for f in line.split(",")]
        if len(fields) != len(header):
            col.add(
                i, "row", f"line {lineno} has {len(fields)} fields, the header has {len(header)}"
            )
            bad_rows.add(i)
            continue
        for j, f in enumerate(fields):
            try:
                data[i, j] = float(f)
            except ValueError:
                what = "is empty" if f == "" else f"{f!r} is not a number"
                col.add(i, header[j], f"line {lineno}, column {j + 1}: {what}")
                bad_rows.add(i)
    return data


def is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True
