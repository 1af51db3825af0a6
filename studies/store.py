"""The results of a study in SQLite: one row per design point, failed points kept.

Columns: ``key`` (the point's hash, :func:`~studies.design.point_key`; unique),
``idx`` (its place in the design), ``point`` (the design values, JSON),
``scenario_hash`` (SHA-256 of the resolved scenario), ``status`` (``ok``, ``failed``: the
run ended but did not succeed, ``error``: it raised), ``metrics`` (JSON),
``wall_time_s`` and ``error`` (the error text). Every row is committed as it arrives,
so a killed study keeps what it finished and a rerun computes only the missing points.
"""

from __future__ import annotations

import json
import math
import sqlite3
from pathlib import Path

from atvsteer.dynamics.io import write_rows

__all__ = ["Store"]

_SCHEMA = """
CREATE TABLE IF NOT EXISTS points (
    key TEXT PRIMARY KEY,
    idx INTEGER NOT NULL,
    point TEXT NOT NULL,
    scenario_hash TEXT NOT NULL,
    status TEXT NOT NULL,
    metrics TEXT NOT NULL,
    wall_time_s REAL NOT NULL,
    error TEXT NOT NULL
)
"""


def _json(obj) -> str:
    def clean(v):
        if isinstance(v, float) and not math.isfinite(v):
            return None
        return v
    return json.dumps({k: clean(v) for k, v in obj.items()}, sort_keys=True)


class Store:
    """A study's SQLite database (created if missing)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.db = sqlite3.connect(self.path)
        self.db.execute(_SCHEMA)
        self.db.commit()

    def done(self) -> set[str]:
        """Keys of the points that have a row."""
        return {r[0] for r in self.db.execute("SELECT key FROM points")}

    def add(self, row: dict) -> None:
        """Record one point (a second row for the same key is refused by SQLite)."""
        self.db.execute(
            "INSERT INTO points (key, idx, point, scenario_hash, status, metrics, "
            "wall_time_s, error) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            (row["key"], row["idx"], _json(row["point"]), row["scenario_hash"],
             row["status"], _json(row["metrics"]), float(row["wall_time_s"]),
             row.get("error", "")))
        self.db.commit()

    def rows(self) -> list[dict]:
        """Every row, in design order, with ``point`` and ``metrics`` as dicts."""
        out = []
        for key, idx, point, h, status, metrics, wall, err in self.db.execute(
                "SELECT key, idx, point, scenario_hash, status, metrics, wall_time_s, error "
                "FROM points ORDER BY idx"):
            out.append({"key": key, "idx": idx, "point": json.loads(point),
                        "scenario_hash": h, "status": status, "metrics": json.loads(metrics),
                        "wall_time_s": wall, "error": err})
        return out

    def export_csv(self, path: str | Path, variables, metrics, timing: bool = True) -> None:
        """``study.csv``: index, variables, status, the metrics, wall time, error.

        ``timing=False`` leaves the wall time out (a file that reruns reproduce exactly).
        """
        cols = ["idx", *variables, "status", *metrics, *(["wall_time_s"] if timing else []),
                "scenario_hash", "error"]
        write_rows(path, [{"idx": r["idx"], **r["point"], "status": r["status"],
                           **{m: r["metrics"].get(m) for m in metrics},
                           "wall_time_s": r["wall_time_s"], "scenario_hash": r["scenario_hash"],
                           "error": r["error"]} for r in self.rows()], cols, missing="")

    def close(self) -> None:
        """Close the database."""
        self.db.close()
