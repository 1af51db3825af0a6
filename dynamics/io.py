"""Plain-file helpers shared by the results of every layer."""

from __future__ import annotations

import numpy as np

__all__ = ["to_jsonable"]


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
