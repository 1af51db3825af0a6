"""Plain-file helpers shared by the results of every layer."""

from __future__ import annotations

import csv

import numpy as np

__all__ = ["to_jsonable", "format_value", "write_rows", "write_columns", "save_figure",
           "DIGITS"]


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


def save_figure(fig, path) -> None:
    """Save a matplotlib figure as PNG (fixed metadata, so reruns give equal files)."""
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
