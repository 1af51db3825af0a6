"""Plain-file helpers shared by the results of every layer."""

from __future__ import annotations

import csv

import numpy as np

__all__ = ["to_jsonable", "write_rows", "save_figure"]


def to_jsonable(obj):
    """``obj`` with numpy scalars and arrays as Python types; non-finite floats as None.

    For ``json.dumps(..., allow_nan=False)``: JSON has no NaN or infinity, and a
    missing value (no steady state, no re-simulation) is written as null.
    """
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


def write_rows(path, rows: list[dict], digits: int = 10, missing: str = "nan") -> None:
    """Rows of dicts as CSV: every key that any row has, in first-seen order.

    Floats with ``digits`` significant digits; a key a row lacks is written as
    ``missing``.
    """
    names = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, names, restval=missing)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.{digits}g}" if isinstance(v, float) else v)
                        for k, v in r.items()})


def save_figure(fig, path) -> None:
    """Save a matplotlib figure as PNG (fixed metadata, so reruns give equal files)."""
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
