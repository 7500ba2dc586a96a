"""`cdoc diff`: what moved between two results folders (or two batch folders).

Every CSV table under both folders is compared cell by cell; cdoc's own bookkeeping
(`archive/`, `.cache/`) is left out, and so are timing columns (names ending in `_s`),
which no two runs share. Numbers agree when |new - old| <= atol + rtol |old| (NaN and an
empty cell agree with each other), anything else when the text is the same. A table or
a column that only one folder has counts as moved.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

KEY_COLUMNS = ("problem", "method", "alpha", "sample", "t", "name", "bound")
SKIPPED_FOLDERS = ("archive", ".cache")


@dataclass(frozen=True)
class Moved:
    """One difference: a table, a row (None for the whole table), a column, two values."""

    table: str
    row: int | None
    key: str
    column: str
    old: str
    new: str

    def __str__(self) -> str:
        where = self.table if self.row is None else f"{self.table} row {self.row}"
        if self.key:
            where += f" ({self.key})"
        column = f" {self.column}:" if self.column else ":"
        return f"{where}{column} {self.old} -> {self.new}"


def is_timing(column: str) -> bool:
    return column.endswith("_s")


def tables(root: Path) -> dict[str, Path]:
    """The CSV tables under `root` by their path relative to it, bookkeeping left out."""
    found = {}
    for path in sorted(Path(root).rglob("*.csv")):
        relative = path.relative_to(root)
        if any(part in SKIPPED_FOLDERS or part.startswith(".") for part in relative.parts):
            continue
        found[relative.as_posix()] = path
    return found


def compare_folders(results: Path, baseline: Path, rtol: float = 1e-6,
                    atol: float = 1e-12) -> tuple[list[Moved], int]:
    """(every difference, the number of tables compared)."""
    ours, theirs = tables(results), tables(baseline)
    moved: list[Moved] = []
    for name in sorted(set(ours) | set(theirs)):
        if name not in theirs:
            moved.append(Moved(name, None, "", "", "missing", f"new in {results}"))
        elif name not in ours:
            moved.append(Moved(name, None, "", "", f"in {baseline}", "missing"))
        else:
            moved += compare_tables(name, ours[name], theirs[name], rtol, atol)
    return moved, len(set(ours) & set(theirs))


def compare_tables(name: str, new_path: Path, old_path: Path, rtol: float,
                   atol: float) -> list[Moved]:
    import pandas as pd

    new, old = pd.read_csv(new_path), pd.read_csv(old_path)
    moved = []
    for column in old.columns.difference(new.columns, sort=False):
        moved.append(Moved(name, None, "", column, "a column", "missing"))
    for column in new.columns.difference(old.columns, sort=False):
        moved.append(Moved(name, None, "", column, "missing", "a column"))
    if len(new) != len(old):
        moved.append(Moved(name, None, "", "", f"{len(old)} rows", f"{len(new)} rows"))
    rows = min(len(new), len(old))
    new, old = new.iloc[:rows], old.iloc[:rows]
    keys = [c for c in KEY_COLUMNS if c in old.columns and c in new.columns]
    for column in [c for c in old.columns if c in new.columns and not is_timing(c)]:
        for row in _differing_rows(old[column], new[column], rtol, atol):
            key = ", ".join(f"{k}={_text(old[k].iloc[row])}" for k in keys if k != column)
            moved.append(Moved(name, row, key, column, _text(old[column].iloc[row]),
                               _text(new[column].iloc[row])))
    return moved


def _differing_rows(old, new, rtol: float, atol: float) -> np.ndarray:
    import pandas as pd

    if pd.api.types.is_numeric_dtype(old) and pd.api.types.is_numeric_dtype(new):
        a, b = old.to_numpy(dtype=float), new.to_numpy(dtype=float)
        both_missing = np.isnan(a) & np.isnan(b)
        with np.errstate(invalid="ignore"):
            close = np.abs(b - a) <= atol + rtol * np.abs(a)
        return np.flatnonzero(~(close | both_missing | (a == b)))
    a = old.astype(object).where(old.notna(), "").astype(str).to_numpy()
    b = new.astype(object).where(new.notna(), "").astype(str).to_numpy()
    return np.flatnonzero(a != b)


def _text(value) -> str:
    if isinstance(value, float):
        return "" if np.isnan(value) else f"{value:.17g}"
    return str(value)
