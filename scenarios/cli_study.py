"""``atvsteer study STUDY --out DIR [--workers N | --dask ADDRESS]``: a design study.

See :mod:`studies`.

Writes ``study.sqlite`` (one row per design point, committed as it finishes: a killed
study, run again, computes only the missing points), ``study.csv`` and the figures.
Exit status 0 when every point has its row (failed points included, with their
reason), 2 on a bad study file (nothing written), 130 on Ctrl-C (the finished rows
stay).
"""

from __future__ import annotations

import sys

__all__ = ["cmd_study"]


def cmd_study(args) -> int:
    """Entry of ``atvsteer study``."""
    from .console import progress_bar
    from .study_run import load_study, run_study_folder

    study = load_study(args.scenario)
    with progress_bar(total=len(study.tasks), desc="study", unit="pt", delay=2.0,
                      leave=False) as bar:
        res = run_study_folder(study, args.out, workers=args.workers, progress=bar.update,
                               dask=args.dask)
    bad = res["failed"] + res["error"]
    if bad:
        print(f"warning: {bad} of {res['points']} points did not succeed ({res['failed']} "
              f"failed, {res['error']} raised); their rows say why", file=sys.stderr)
    print(f"study: {res['points']} points ({res['run_now']} run now, {res['ok']} ok); "
          f"wrote {args.out}")
    return 0
