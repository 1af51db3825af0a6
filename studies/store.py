"""The results of a study in SQLite: one row per design point, failed points kept.

Columns: ``key`` (the point's hash, :func:`~studies.design.point_key`; unique),
``idx`` (its place in the design), ``point`` (the design values, JSON),
``scenario_hash`` (SHA-256 of the resolved scenario), ``status`` (``ok``, ``failed``: the
run ended but did not succeed, ``error``: it raised), ``metrics`` (JSON),
``wall_time_s`` and ``error`` (the error text). Every row is committed as it arrives,
so a killed study keeps what it finished and a rerun computes only the missing points
(and the ``error`` ones again).

The keying rule: a task (a dict with ``key`` and, from a study file, the
``scenario_hash`` of its resolved scenario) is done when the store holds a row of its
key *and* its hash. A row of the same point made from another scenario (the base or
the study file changed) is stale: the point is run again and its new row replaces the
old one. Rows of points no longer in the design stay in the database but are not
reported (:meth:`Store.rows` and :meth:`Store.export_csv` take the current tasks).
"""

from __future__ import annotations

import json
import math
import sqlite3
from collections.abc import Sequence
from pathlib import Path

from atvsteer.dynamics.io import write_rows

from .errors import StudyError

__all__ = ["Store", "as_stored"]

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


def as_stored(row: dict) -> dict:
    """``row`` as :meth:`Store.rows` gives it back.

    Non-finite metrics become None (NaN where they are read): for rows made without a
    store, so that both read the same.
    """
    return {**row, "point": json.loads(_json(row["point"])),
            "metrics": json.loads(_json(row["metrics"]))}


def _current(stored_hash: str | None, task: dict) -> bool:
    """Whether a row with ``stored_hash`` (None: no row) is current for ``task``."""
    return stored_hash is not None and task.get("scenario_hash", stored_hash) == stored_hash


def _done(stored: tuple[str, str] | None, task: dict) -> bool:
    """Whether a row of (scenario hash, status) ``stored`` is current and needs no rerun.

    An ``error`` row (the run raised: a bug since fixed, a killed worker) is reported
    until then, but a rerun tries its point again.
    """
    return stored is not None and stored[1] != "error" and _current(stored[0], task)


class Store:
    """A study's SQLite database (created if missing)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        try:
            self.db = sqlite3.connect(self.path)
            self.db.execute(_SCHEMA)
            self.db.commit()
        except sqlite3.DatabaseError as err:
            raise StudyError(f"{self.path}: not a study database ({err}); remove it or "
                             "choose another --out", status=2) from None

    def check_writable(self) -> None:
        """Raise :class:`StudyError` if no row can be recorded (a read-only database)."""
        try:
            self.db.execute("BEGIN IMMEDIATE")
            self.db.rollback()
        except sqlite3.OperationalError as err:
            raise StudyError(f"{self.path}: cannot record the study's points ({err})") \
                from None

    def done(self) -> set[str]:
        """Keys of the points that have a row."""
        return {r[0] for r in self.db.execute("SELECT key FROM points")}

    def todo(self, tasks: list[dict]) -> list[dict]:
        """The tasks without a current row (see the keying rule in the module docstring)."""
        have = {k: (h, st) for k, h, st in self.db.execute(
            "SELECT key, scenario_hash, status FROM points")}
        return [t for t in tasks if not _done(have.get(t["key"]), t)]

    def add(self, row: dict) -> None:
        """Record one point; a row of the same key (a stale one) is replaced."""
        try:
            self._add(row)
        except sqlite3.OperationalError as err:
            raise StudyError(f"{self.path}: cannot record the point {row['key']} ({err})") \
                from None

    def _add(self, row: dict) -> None:
        self.db.execute(
            "INSERT OR REPLACE INTO points (key, idx, point, scenario_hash, status, metrics, "
            "wall_time_s, error) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            (row["key"], row["idx"], _json(row["point"]), row["scenario_hash"],
             row["status"], _json(row["metrics"]), float(row["wall_time_s"]),
             row.get("error", "")))
        self.db.commit()

    def rows(self, tasks: list[dict] | None = None) -> list[dict]:
        """Every row, in design order, with ``point`` and ``metrics`` as dicts.

        ``tasks``: only the current rows of these tasks (their key, and their hash where
        they carry one), in the tasks' order.
        """
        out = []
        for key, idx, point, h, status, metrics, wall, err in self.db.execute(
                "SELECT key, idx, point, scenario_hash, status, metrics, wall_time_s, error "
                "FROM points ORDER BY idx"):
            out.append({"key": key, "idx": idx, "point": json.loads(point),
                        "scenario_hash": h, "status": status, "metrics": json.loads(metrics),
                        "wall_time_s": wall, "error": err})
        if tasks is not None:
            by_key = {r["key"]: r for r in out}
            out = [by_key[t["key"]] for t in tasks
                   if _current(by_key.get(t["key"], {}).get("scenario_hash"), t)]
        return out

    def export_csv(self, path: str | Path, variables: Sequence[str], metrics: Sequence[str],
                   timing: bool = True,
                   tasks: list[dict] | None = None) -> None:
        """``study.csv``: index, variables, status, the metrics, wall time, error.

        ``timing=False`` leaves the wall time out (a file that reruns reproduce exactly);
        ``tasks``: the rows of these tasks only (:meth:`rows`).
        """
        cols = ["idx", *variables, "status", *metrics, *(["wall_time_s"] if timing else []),
                "scenario_hash", "error"]
        write_rows(path, [{"idx": r["idx"], **r["point"], "status": r["status"],
                           **{m: r["metrics"].get(m) for m in metrics},
                           "wall_time_s": r["wall_time_s"], "scenario_hash": r["scenario_hash"],
                           "error": r["error"]} for r in self.rows(tasks)], cols, missing="")

    def close(self) -> None:
        """Close the database."""
        self.db.close()
