"""Monte Carlo robustness of tracking: the samples run as study points.

Each sample (:mod:`studies.montecarlo`) is one task of the point runner it is given
(the application's: :func:`atvsteer.scenarios.points.run_point`, command ``track``):
the truth's scenario and the profile to track. The rows go to a SQLite store,
committed as they finish, so a killed run resumes where it stopped; a sample's key
includes a digest of the profile, so rows of another profile are never taken for this
one's.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .runner import dask_client, run_study, run_study_dask
from .store import Store

__all__ = ["run_robustness", "STORE_NAME"]

#: The store's file name in the output folder.
STORE_NAME = "robustness.sqlite"


def run_robustness(tasks: list[dict], folder: str | Path, runner: Callable[[dict], dict],
                   workers: int = 1, dask: str | None = None,
                   progress: Callable[[], object] | None = None,
                   client: Any = None) -> list[dict]:
    """Run the samples without a row in ``folder``'s store; return this profile's rows.

    ``runner(task) -> row`` runs one sample (the application's point runner);
    ``workers`` local processes, or a Dask scheduler address (``"local"``: a
    LocalCluster of two workers), or ``client``: a Dask client the caller connected
    (:func:`~studies.runner.dask_client`; ``dask`` is then not used).
    """
    folder = Path(folder)
    with contextlib.nullcontext(client) if client is not None else dask_client(dask) \
            as client:  # connected before anything is written
        folder.mkdir(parents=True, exist_ok=True)
        store = Store(folder / STORE_NAME)
        try:
            if client is not None:
                run_study_dask(tasks, store, client, runner, progress)
            else:
                run_study(tasks, store, runner, workers, progress)
            rows = store.rows(tasks)
        finally:
            store.close()
    return sorted(rows, key=lambda r: r["idx"])
