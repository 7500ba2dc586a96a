"""`cdoc diff`: what moved between two results folders (or two batch folders).

Every CSV table under both folders is compared cell by cell; cdoc's own bookkeeping (the
`archive/` of a results folder, hidden folders such as `.cache/`) is left out, and so are
timing columns (names ending in `_s`), which no two runs share. Numbers agree when they
are equal (inf, -inf and NaN only with themselves; NaN and an empty cell agree) or both
finite with |new - old| <= atol + rtol |old|; anything else when the text is the same.
Rows are paired by their keys (alpha, sample, name, ...; KEY_COLUMNS), not by position,
so a row only one table has is reported as added or removed, never compared with another
draw. A table or a column that only one folder has counts as moved, and so does a table that
cannot be compared: a link, a FIFO or a folder under a table's name, a file that is not
UTF-8 CSV, or one larger than MAX_TABLE_BYTES (nothing is read through a link, nothing
blocks). At most `limit` moved values are kept; `total` counts them all.
"""

from __future__ import annotations

import io
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import printable
from ..safefs import UnsafePath, kind, read_regular, walk_files

# Rows of two tables are paired by these columns (and by order among equal ones); t is
# compared as a value, so a table on another mesh shows its times moving.
KEY_COLUMNS = ("problem", "method", "alpha", "sample", "name", "bound")
ARCHIVE, MANIFEST = "archive", ".cdoc-manifest.json"
MAX_TABLE_BYTES = 256_000_000
MAX_CELL_TEXT = 60  # characters of a value shown in a line
# A line of a table longer than this is not read (cdoc's widest, a 10,000-column
# montecarlo.csv, has lines of about 250 kB); a 45 MB header took minutes and 3 GB
MAX_LINE_BYTES = 4_000_000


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
        return printable(f"{where}{column} {self.old} -> {self.new}")


@dataclass
class Found:
    """The first `limit` differences, how many there are in all, and tables compared."""

    moved: list[Moved]
    total: int
    compared: int
    limit: int

    def add(self, items) -> None:
        items = list(items)
        self.add_made(len(items), items.__getitem__)

    def add_made(self, count: int, make) -> None:
        """Count `count` differences, keeping make(i) for those that fit in the limit
        (the others are never made: a million moved values cost their count only)."""
        room = max(0, self.limit - len(self.moved))
        self.moved += [make(i) for i in range(min(count, room))]
        self.total += count


def is_timing(column: str) -> bool:
    return column.endswith("_s")


def tables(root: Path) -> tuple[dict[str, Path], dict[str, str]]:
    """(the CSV tables under `root` by relative path, the entries named *.csv that are not
    regular files, with what they are); bookkeeping left out."""
    root = Path(root)
    odd: dict[str, str] = {}

    def skipped(relative: Path) -> bool:
        if relative.name.startswith("."):
            return True  # .cache, .git: nobody's tables
        if relative.name.endswith(".csv"):
            odd[relative.as_posix()] = "folder"
        return relative.name == ARCHIVE and kind(root / relative.parent / MANIFEST) == "file"

    files, others = walk_files(root, skipped)
    found = {p.relative_to(root).as_posix(): p for p in files
             if p.suffix == ".csv" and not p.name.startswith(".")}
    odd.update({p.relative_to(root).as_posix(): kind(p) for p in others
                if p.name.endswith(".csv") and not p.name.startswith(".")})
    return found, odd


def compare_folders(results: Path, baseline: Path, rtol: float = 1e-6,
                    atol: float = 1e-12, limit: int = 1000) -> Found:
    """Every difference between the tables of two folders (the first `limit` kept)."""
    ours, our_odd = tables(results)
    theirs, their_odd = tables(baseline)
    found = Found([], 0, 0, limit)
    names = set(ours) | set(theirs) | set(our_odd) | set(their_odd)
    for name in sorted(names):
        odd = [(where, what[name]) for where, what in ((results, our_odd),
                                                       (baseline, their_odd)) if name in what]
        if odd:
            where, what = odd[0]
            found.add([Moved(name, None, "", "", "not compared",
                             f"a {'symbolic link' if what == 'link' else what} in {where}, "
                             "not a table")])
        elif name not in theirs:
            found.add([Moved(name, None, "", "", "missing", f"new in {results}")])
        elif name not in ours:
            found.add([Moved(name, None, "", "", f"in {baseline}", "missing")])
        else:
            found.compared += 1
            compare_tables(name, ours[name], theirs[name], rtol, atol, found)
    return found


def _read(path: Path):
    """The table at `path`, or the reason it cannot be read as one."""
    import pandas as pd

    try:
        raw = read_regular(path, MAX_TABLE_BYTES)
        longest = _longest_line(raw)
        if longest > MAX_LINE_BYTES:
            return f"not compared: a line of {longest:,} bytes, more than {MAX_LINE_BYTES:,}"
        text = raw.decode("utf-8")
        if not text.strip():
            return pd.DataFrame()
        with warnings.catch_warnings():
            warnings.simplefilter("error", pd.errors.ParserWarning)
            return pd.read_csv(io.StringIO(text), index_col=False)
    except pd.errors.ParserWarning:
        return "not a CSV table (rows longer than its header)"
    except UnicodeDecodeError as error:
        return f"not UTF-8 text (byte {error.start})"
    except (UnsafePath, OSError) as error:
        return str(error)
    except (ValueError, pd.errors.ParserError) as error:
        return f"not a CSV table ({str(error).splitlines()[0] if str(error) else error})"


def _longest_line(raw: bytes) -> int:
    """The length in bytes of the longest line of `raw` (a vector scan, no copy of it)."""
    ends = np.flatnonzero(np.frombuffer(raw, dtype=np.uint8) == 10)
    starts = np.concatenate([[0], ends + 1])
    stops = np.concatenate([ends, [len(raw)]])
    return int(np.max(stops - starts)) if len(raw) else 0


def compare_tables(name: str, new_path: Path, old_path: Path, rtol: float, atol: float,
                   found: Found) -> None:
    new, old = _read(new_path), _read(old_path)
    for table, where in ((old, old_path), (new, new_path)):
        if isinstance(table, str):
            found.add([Moved(name, None, "", "", "not compared", f"{where}: {table}")])
            return
    moved = []
    for column in old.columns.difference(new.columns, sort=False):
        moved.append(Moved(name, None, "", str(column), "a column", "missing"))
    for column in new.columns.difference(old.columns, sort=False):
        moved.append(Moved(name, None, "", str(column), "missing", "a column"))
    keys = [c for c in KEY_COLUMNS if c in old.columns and c in new.columns]
    old_at, new_at, only_old, only_new = _pair_rows(old, new, keys)
    found.add(moved)
    for table, rows, was, now in ((old, only_old, "a row", "missing"),
                                  (new, only_new, "missing", "a row")):
        def unpaired(i, table=table, rows=rows, was=was, now=now):
            row = int(rows[i])
            return Moved(name, row, _keys_text(table, keys, row), "", was, now)

        found.add_made(rows.size, unpaired)  # made only for the rows that are kept
    old, new = old.iloc[old_at].reset_index(drop=True), new.iloc[new_at].reset_index(drop=True)
    for column in [c for c in old.columns if c in new.columns and not is_timing(str(c))
                   and c not in keys]:
        differing = _differing_rows(old[column], new[column], rtol, atol)

        def moved_at(i, column=column, differing=differing):
            row = int(differing[i])
            return Moved(name, int(old_at[row]), _keys_text(old, keys, row), str(column),
                         _text(old[column].iloc[row]), _text(new[column].iloc[row]))

        found.add_made(differing.size, moved_at)


def _keys_text(table, keys: list[str], row: int) -> str:
    return ", ".join(f"{k}={_text(table[k].iloc[row])}" for k in keys)


def _pair_rows(old, new, keys: list[str]):
    """(old rows, new rows) paired by their key columns (ROW_KEYS: the same alpha, sample,
    name, ...) and, within equal keys, by order; and the rows of each with no partner.
    Without key columns rows pair by position."""
    if not keys:
        rows = min(len(old), len(new))
        return (np.arange(rows), np.arange(rows), np.arange(rows, len(old)),
                np.arange(rows, len(new)))

    import pandas as pd

    # a key that is a number in every row of both tables pairs as a float (0, 0.0 and
    # -0.0 one key); any other as text in which equal numbers are equal
    numeric = {key for key in keys if _all_numbers(old[key]) and _all_numbers(new[key])}

    def labelled(table, row: str):
        labels = pd.DataFrame({key: table[key].to_numpy(dtype=float) + 0.0 if key in numeric
                               else _key_labels(table[key]) for key in keys})
        labels["#"] = labels.groupby(keys, sort=False).cumcount()
        labels[row] = np.arange(len(table))
        return labels

    paired = pd.merge(labelled(old, "old"), labelled(new, "new"), on=[*keys, "#"],
                      how="outer", sort=False)
    both = paired["old"].notna() & paired["new"].notna()
    matched = paired[both].sort_values("old")
    return (matched["old"].to_numpy(dtype=int), matched["new"].to_numpy(dtype=int),
            np.sort(paired.loc[paired["new"].isna(), "old"].to_numpy(dtype=int)),
            np.sort(paired.loc[paired["old"].isna(), "new"].to_numpy(dtype=int)))


def _all_numbers(column) -> bool:
    import pandas as pd

    return bool(pd.api.types.is_numeric_dtype(column) and
                not pd.api.types.is_bool_dtype(column))


def _key_labels(column):
    """A key column as text in which equal values are equal: a number by its value (0,
    0.0 and -0.0 one key, 1e2 and 100 another), anything else as written."""
    import pandas as pd

    numbers = pd.to_numeric(column, errors="coerce")
    text = column.astype(object).where(column.notna(), "").astype(str)
    values = numbers.to_numpy(dtype=float) + 0.0  # -0.0 + 0.0 is 0.0
    as_numbers = pd.Series([repr(v) for v in values.tolist()], index=column.index)
    return as_numbers.where(numbers.notna(), text)


def _differing_rows(old, new, rtol: float, atol: float) -> np.ndarray:
    import pandas as pd

    if pd.api.types.is_numeric_dtype(old) and pd.api.types.is_numeric_dtype(new):
        a, b = old.to_numpy(dtype=float), new.to_numpy(dtype=float)
        both_missing = np.isnan(a) & np.isnan(b)
        finite = np.isfinite(a) & np.isfinite(b)
        with np.errstate(invalid="ignore", over="ignore"):
            close = finite & (np.abs(b - a) <= atol + rtol * np.abs(a))
        return np.flatnonzero(~(close | both_missing | (a == b)))
    a = old.astype(object).where(old.notna(), "").astype(str).to_numpy()
    b = new.astype(object).where(new.notna(), "").astype(str).to_numpy()
    return np.flatnonzero(a != b)


def _text(value) -> str:
    if isinstance(value, float):
        return "" if np.isnan(value) else f"{value:.17g}"
    text = str(value)
    return text if len(text) <= MAX_CELL_TEXT else text[:MAX_CELL_TEXT] + "..."
