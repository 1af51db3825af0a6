"""Running the points of a study: a point runner over a local process pool or Dask.

A *point runner* is a picklable function ``runner(task) -> row`` that never raises (an
error is in its row): the application's (:func:`atvsteer.scenarios.points.run_point`
runs a scenario's command) or any other. :func:`run_study` runs the tasks that have no
row in the store yet, in a process pool (CasADi's linear solvers are not thread-safe)
or in this process for one worker, and commits each row as it arrives;
:func:`run_study_dask` does the same on a Dask distributed cluster. Nothing here knows
what a task holds but its ``key``.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor, as_completed

__all__ = ["run_study", "run_study_dask"]


def run_study(tasks: list[dict], store, runner, workers: int = 1, progress=None) -> int:
    """Run the tasks without a current row in ``store``; return how many were run.

    A task's row is current when its key and, if the task carries one, its
    ``scenario_hash`` match (:meth:`Store.todo`); a stale row is replaced.

    ``runner(task) -> row`` runs one task. ``progress()`` is called once per finished
    point. One worker runs in this process; more run in a pool of processes, each
    keeping what the runner keeps (built models and NLPs).
    """
    todo = store.todo(tasks)
    if not todo:
        return 0
    tick = progress or (lambda: None)
    if workers <= 1:
        for t in todo:
            store.add(runner(t))
            tick()
        return len(todo)
    with ProcessPoolExecutor(max_workers=min(workers, len(todo))) as pool:
        futures = [pool.submit(runner, t) for t in todo]
        try:
            for f in as_completed(futures):
                store.add(f.result())
                tick()
        except BaseException:
            for f in futures:
                f.cancel()
            raise
    return len(todo)


def run_study_dask(tasks: list[dict], store, address: str, runner, progress=None,
                   retries: int = 3) -> int:
    """Run the tasks without a row on a Dask distributed cluster; return how many ran.

    ``address`` is a scheduler address, or ``"local"`` for a LocalCluster of two worker
    processes on this machine. Each point is one task, retried up to ``retries`` times
    if its worker dies (Dask's default is no retry); its row is written here, once, when
    it arrives, so a retried point still gets exactly one row. Each worker process keeps
    its built models and NLPs as a pool worker does.
    """
    from distributed import Client, LocalCluster
    from distributed import as_completed as dask_completed

    todo = store.todo(tasks)
    if not todo:
        return 0
    tick = progress or (lambda: None)
    cluster = None
    if address == "local":
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    else:
        client = Client(address)
    try:
        futures = [client.submit(runner, t, key=f"point-{t['key']}", retries=retries,
                                 pure=False) for t in todo]
        for f in dask_completed(futures):
            store.add(f.result())
            tick()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return len(todo)
