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

import contextlib
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import TYPE_CHECKING, Any

from atvsteer.dynamics.codegen import build_policy, set_build_policy

from .errors import StudyError

if TYPE_CHECKING:
    from distributed import Client

    from .store import Store

__all__ = ["run_study", "run_study_dask", "connect", "dask_client", "pool_map", "pool_graph"]


def run_study(tasks: list[dict], store: Store, runner: Callable[[dict], dict],
              workers: int = 1, progress: Callable[[], object] | None = None) -> int:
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
    store.check_writable()
    tick = progress or (lambda: None)
    for _, row in pool_map(runner, todo, workers):
        store.add(row)
        tick()
    return len(todo)


def pool_map(fn: Callable[[Any], Any], items: Sequence[Any], workers: int = 1
             ) -> Iterator[tuple[int, Any]]:
    """``(index, fn(item))`` for every item, in the order they finish.

    One worker runs the items in this process, in their order; more run them in a pool
    of that many processes (at most one per item), which start them in their order and
    keep what ``fn`` keeps between items (built models and NLPs). ``fn`` and the items
    must pickle. A Ctrl-C, SIGTERM or error while waiting ends the workers at once (the
    items under way give no result) and is raised. The pool of studies, Monte Carlo
    runs and ``atvsteer reproduce``.
    """
    if workers <= 1:
        for k, item in enumerate(items):
            yield k, fn(item)
        return
    pool = _pool(min(workers, len(items)))
    try:
        futures = {pool.submit(fn, item): k for k, item in enumerate(items)}
        for f in as_completed(futures):
            yield futures[f], f.result()
    except BaseException:
        _abort(pool)
        raise
    pool.shutdown(wait=True)


def pool_graph(fn: Callable[[Any, list], Any], items: Sequence[Any],
               after: Sequence[Sequence[int]], workers: int = 1
               ) -> Iterator[tuple[int, Any]]:
    """``(index, fn(item, inputs))`` for items that depend on others, as they finish.

    ``after[k]`` lists the items item k needs; ``inputs`` is their results, in that
    order. Items are started in their order as soon as what they need is done: with
    one worker in this process, one after another; with more, at most that many at a
    time in a pool of processes (so that an item that becomes ready is not queued behind
    others, and an order by cost is kept). Errors, Ctrl-C and SIGTERM as for
    :func:`pool_map`. The order of ``items`` must let every item's needs come first.
    """
    from concurrent.futures import FIRST_COMPLETED, wait

    need = [list(a) for a in after]
    done: dict[int, Any] = {}
    waiting = list(range(len(items)))

    def ready() -> list[int]:
        return [k for k in waiting if set(need[k]) <= done.keys()]

    if workers <= 1:
        while waiting:
            if not ready():
                raise ValueError("pool_graph: items wait for each other (a cycle)")
            k = ready()[0]
            waiting.remove(k)
            done[k] = fn(items[k], [done[j] for j in need[k]])
            yield k, done[k]
        return
    pool = _pool(min(workers, len(items)))
    running: dict = {}
    try:
        while waiting or running:
            for k in ready()[:max(0, workers - len(running))]:
                waiting.remove(k)
                running[pool.submit(fn, items[k], [done[j] for j in need[k]])] = k
            if not running:
                raise ValueError("pool_graph: items wait for each other (a cycle)")
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for f in finished:
                k = running.pop(f)
                done[k] = f.result()
                yield k, done[k]
    except BaseException:
        _abort(pool)
        raise
    pool.shutdown(wait=True)


def _abort(pool: ProcessPoolExecutor) -> None:
    """End a pool's workers now (a Ctrl-C, SIGTERM or failure in the parent).

    The items under way leave no result; the workers are ended rather than waited for.
    """
    for p in list(getattr(pool, "_processes", {}).values()):
        p.terminate()
    pool.shutdown(wait=True, cancel_futures=True)


def _pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` processes, each set up by :func:`_worker_init`."""
    return ProcessPoolExecutor(max_workers=workers, initializer=_worker_init,
                               initargs=(build_policy(),))


def _worker_init(policy: str) -> None:
    """Ignore SIGINT in a pool worker: the parent handles a Ctrl-C and ends the workers.

    So no worker turns a Ctrl-C at the terminal into an error row. The worker builds
    missing libraries as its parent does (``policy``,
    :func:`~atvsteer.dynamics.codegen.build_policy`).
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    set_build_policy(policy)


@contextlib.contextmanager
def dask_client(address: str | None):
    """A Dask client of ``address`` for the block (None without an address), then closed.

    :func:`connect` opens it (before anything is written); the client and a LocalCluster
    are closed when the block ends, however it ends.
    """
    if not address:
        yield None
        return
    client, cluster = connect(address)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def connect(address: str, timeout: float = 10.0):
    """A Dask client of ``address`` (``"local"``: a LocalCluster of two worker processes).

    Returns (client, cluster or None). Raises :class:`StudyError` in one line: status 2
    for an address that is no scheduler address, 1 for a scheduler that does not answer
    within ``timeout`` s. Connect before anything is written, so that a study that
    cannot run leaves nothing behind.
    """
    from distributed import Client, LocalCluster

    if address == "local":
        cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        return Client(cluster), cluster
    try:
        return Client(address, timeout=timeout), None
    except ValueError as err:
        raise StudyError(f"--dask {address!r}: no scheduler address (tcp://HOST:PORT, or "
                         f"'local' for a LocalCluster): {' '.join(str(err).split())[:120]}",
                         status=2) from None
    except (OSError, TimeoutError) as err:
        raise StudyError(f"--dask {address}: no scheduler answered within {timeout:g} s "
                         f"({' '.join(str(err).split())[:120]}); nothing written") from None


def run_study_dask(tasks: list[dict], store: Store, address: str | Client,
                   runner: Callable[[dict], dict],
                   progress: Callable[[], object] | None = None, retries: int = 3) -> int:
    """Run the tasks without a row on a Dask distributed cluster; return how many ran.

    ``address``: a scheduler address, ``"local"``, or a ``distributed.Client`` already
    connected (:func:`connect`; it stays open).

    ``address`` is a scheduler address, or ``"local"`` for a LocalCluster of two worker
    processes on this machine. Each point is one task, retried up to ``retries`` times
    if its worker dies (Dask's default is no retry); its row is written here, once, when
    it arrives, so a retried point still gets exactly one row. Each worker process keeps
    its built models and NLPs as a pool worker does.
    """
    from distributed import as_completed as dask_completed

    todo = store.todo(tasks)
    if not todo:
        return 0
    store.check_writable()
    tick = progress or (lambda: None)
    own = isinstance(address, str)
    if isinstance(address, str):
        client, cluster = connect(address)
    else:
        client, cluster = address, None
    try:
        futures = [client.submit(runner, t, key=f"point-{t['key']}", retries=retries,
                                 pure=False) for t in todo]
        for f in dask_completed(futures):
            store.add(f.result())
            tick()
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()
    return len(todo)
