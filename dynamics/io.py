"""Plain-file helpers shared by the results of every layer."""

from __future__ import annotations

import csv

import numpy as np

__all__ = ["to_jsonable", "format_value", "write_rows", "write_columns", "save_figure",
           "DIGITS", "TableError", "read_columns", "write_parquet", "read_parquet",
           "parquet_available", "PARQUET_EXTRA"]

#: How to install the Parquet writer (pyarrow, an optional dependency).
PARQUET_EXTRA = "pip install 'atvsteer[parquet]'"


def parquet_available() -> bool:
    """Whether pyarrow (the Parquet writer and reader) can be imported."""
    import importlib.util

    return importlib.util.find_spec("pyarrow") is not None


def write_parquet(path, columns: dict) -> None:
    """Equal-length numeric columns as a Parquet file (name -> array, float64, exact).

    The columnar format for long runs: written in binary, so every value is kept to the
    last bit (where CSV keeps :data:`DIGITS` digits) and read by pandas
    (``pandas.read_parquet``), polars (``polars.read_parquet``) and pyarrow. Needs pyarrow
    (:data:`PARQUET_EXTRA`).
    """
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({n: np.asarray(v, float) for n, v in columns.items()})
    pq.write_table(table, path, compression="zstd")


def read_parquet(path, *, required=()) -> dict[str, np.ndarray]:
    """The columns of a Parquet file of :func:`write_parquet` (name -> float64 array).

    Raises :class:`TableError` (one line naming the file) on a file pyarrow cannot read,
    a column that is not numeric, or a ``required`` column missing.
    """
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except (OSError, ValueError) as err:  # pyarrow's ArrowInvalid is a ValueError
        raise TableError(f"{path}: cannot read it as Parquet ({' '.join(str(err).split())[:120]})"
                         ) from None
    cols = {}
    for name in table.column_names:
        try:
            cols[name] = np.asarray(table.column(name).to_numpy(), float)
        except (TypeError, ValueError):
            raise TableError(f"{path}: column {name!r} is not numeric") from None
    missing = [n for n in required if n not in cols]
    if missing:
        raise TableError(f"{path}: column {missing[0]!r} missing")
    return cols


def to_jsonable(obj):
    """``obj`` with numpy scalars and arrays as Python types; non-finite floats as None.

    For ``json.dumps(..., allow_nan=False)``: JSON has no NaN or infinity, and a
    missing value (no steady state, no re-simulation) is written as null. A typed
    record with an ``as_dict()`` method (a summary) is written as that dict.
    """
    if hasattr(obj, "as_dict") and not isinstance(obj, type):
        return to_jsonable(obj.as_dict())
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if np.isfinite(f) else None
    return obj


#: Significant digits of every number in every CSV file the tool writes.
DIGITS = 10


def format_value(value, missing: str = "nan") -> str:
    """One CSV cell, in the tool's one number format.

    Text as it is, booleans as True/False, integers exactly, every other number with
    :data:`DIGITS` significant digits (``nan``, ``inf`` as such), None as ``missing``.
    """
    if value is None:
        return missing
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return f"{float(value):.{DIGITS}g}"


def write_rows(path, rows: list[dict], columns=None, missing: str = "nan") -> None:
    """Rows of dicts as CSV: the tool's one writer of tables (:func:`format_value`).

    ``columns``: the columns in order (default: every key that any row has, in
    first-seen order); a key a row lacks, or None, is written as ``missing``.
    """
    names = list(columns) if columns is not None else list(
        dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for r in rows:
            w.writerow([format_value(r.get(k), missing) for k in names])


def write_columns(path, columns: dict) -> None:
    """Equal-length numeric columns as CSV (name -> array), numbers as :func:`format_value`."""
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], float) for n in names])
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="",
               fmt=f"%.{DIGITS}g")


class TableError(ValueError):
    """A table file that is not what its reader needs; ``str(err)`` is one line naming it."""


def read_columns(path, *, required=(), allowed=None, finite=(), min_rows: int = 1,
                 increasing=()) -> dict[str, np.ndarray]:
    """A CSV table of numbers written by :func:`write_columns`, checked as it is read.

    Parameters
    ----------
    path : path-like
        The file: a header of names, then rows of numbers (``nan``, ``inf`` allowed
        where ``finite`` does not forbid them).
    required : sequence of str
        Columns that must be there.
    allowed : sequence of str, optional
        The only columns the table may have (default: any).
    finite : sequence of str
        Columns whose every value must be finite.
    min_rows : int
        Fewest rows of numbers.
    increasing : sequence of str
        Columns whose values must increase strictly (a time or arc-length grid).

    Raises
    ------
    TableError
        One line naming the file and what is wrong: unreadable, not UTF-8, no header,
        a name twice, a cell that is no number, rows of unequal length, a missing or an
        unexpected column, a non-finite value, too few rows, a grid that does not
        increase.
    """
    import io

    try:
        text = open(path, "rb").read().decode("utf-8")
    except OSError as err:
        raise TableError(f"{path}: cannot read ({err.strerror})") from None
    except UnicodeDecodeError:
        raise TableError(f"{path}: not a UTF-8 text file") from None
    head, _, body = text.partition("\n")
    names = [n.strip() for n in head.strip().split(",")] if head.strip() else []
    if not names or any(not n for n in names):
        raise TableError(f"{path}: no header of column names in its first line")
    dup = next((n for k, n in enumerate(names) if n in names[:k]), None)
    if dup is not None:
        raise TableError(f"{path}: column {dup!r} appears twice")
    lines = [ln for ln in body.splitlines() if ln.strip()]
    for k, ln in enumerate(lines):
        if ln.count(",") != len(names) - 1:
            raise TableError(f"{path}: row {k + 1} has {ln.count(',') + 1} values under "
                             f"{len(names)} names")
    try:
        data = np.loadtxt(io.StringIO("\n".join(lines)), delimiter=",", ndmin=2) \
            if lines else np.zeros((0, len(names)))
    except ValueError as err:
        raise TableError(f"{path}: not a table of numbers ({' '.join(str(err).split())[:120]})"
                         ) from None
    if len(data) < min_rows:
        raise TableError(f"{path}: {len(data)} rows of numbers; at least {min_rows} needed")
    missing = [n for n in required if n not in names]
    if missing:
        raise TableError(f"{path}: column {missing[0]!r} missing")
    if allowed is not None:
        extra = [n for n in names if n not in set(allowed)]
        if extra:
            raise TableError(f"{path}: column {extra[0]!r} is not one this table has")
    cols = {n: data[:, k] for k, n in enumerate(names)}
    for n in finite:
        if n in cols and not np.all(np.isfinite(cols[n])):
            k = int(np.argmin(np.isfinite(cols[n])))
            raise TableError(f"{path}: column {n!r}, row {k + 1}: {cols[n][k]}; every value "
                             "must be finite")
    for n in increasing:
        if n in cols and np.any(np.diff(cols[n]) <= 0):
            k = int(np.argmax(np.diff(cols[n]) <= 0))
            raise TableError(f"{path}: column {n!r} does not increase (rows {k + 1} and "
                             f"{k + 2}: {cols[n][k]:g}, {cols[n][k + 1]:g})")
    return cols


def save_figure(fig, path) -> None:
    """Save a matplotlib figure as PNG (fixed metadata, so reruns give equal files)."""
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
