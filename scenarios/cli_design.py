"""``atvsteer design MISSION --out DIR``: one vehicle design for every task of a mission.

See :mod:`.mission_run` (the mission file) and :mod:`atvsteer.ocp.mission` (the
problem). Writes ``design.json``, ``tasks/<name>/`` (each task's files as ``optimize``
writes them, for ``replay``), ``design.png`` and, with a ``[pareto]`` table or a check
study, ``pareto.csv``/``pareto.png`` and ``study.csv``. Exit status 1 if the optimum was
not found (its diagnostics written), 2 on bad input (nothing written).
"""

from __future__ import annotations

import sys

from .mission_run import load_mission, run_design, write_design
from .output import check_output_place, staged_output

__all__ = ["cmd_design"]


def cmd_design(args) -> int:
    """Entry of ``atvsteer design``."""
    from .console import stage_printer
    from .errors import ScenarioError

    job = load_mission(args.scenario)
    if args.method == "joint" and (args.workers != 1 or args.dask):
        flag = "--dask" if args.dask else "--workers"
        raise ScenarioError(f"{flag}: the joint method solves one NLP in this process; "
                            "give --method decomposition to solve the tasks apart")
    check_output_place(args.out)  # not over the mission or its tasks' files
    say = stage_printer(job.name)
    run = run_design(job, method=args.method, workers=args.workers, dask=args.dask,
                     progress=say)
    res = run.result
    with staged_output(args.out) as out:
        write_design(out, run)
    design = ", ".join(f"{k} = {v:.5g}" for k, v in res.design.items()) or "no design variables"
    if not res.success:
        print(f"error: {job.name}: the mission's optimum was not found ({res.status}; "
              f"{res.solver.get('iterations')} iterations, constraint violation "
              f"{res.solver.get('constraint_violation', float('nan')):.2e}); diagnostics "
              f"written to {args.out}", file=sys.stderr)
        return 1
    start = res.objective_start
    gain = f", the starting design {start:.5g}" if start is not None else ""
    print(f"{job.name}: {res.status}; objective {res.objective:.5g}{gain}; {design}; "
          f"{len(res.tasks)} tasks re-simulated; wrote {args.out}")
    return 0
