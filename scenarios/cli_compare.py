"""``atvsteer compare SCENARIO --out DIR``: every layout steered optimally on one task.

Writes ``compare.csv`` (one row per layout and kind, ``optimal`` or ``baseline``, with
its status, never dropped), ``compare.md`` (the table and the winner per metric),
``summary.json`` (each layout's optimisation summary) and the figures
``compare_paths.png``, ``compare_controls.png``, ``compare_forces.png`` and
``compare_slip.png``. Exit status 0 when every layout has its answer (``ok`` or
``infeasible`` with its reason), 1 when an optimisation did not converge (the table is
still written).
"""

from __future__ import annotations

import sys
from pathlib import Path

from .compare_run import run_comparison, write_comparison
from .console import stage_printer, write_animation
from .output import staged_output, write_json

__all__ = ["cmd_compare"]


def cmd_compare(args) -> int:
    """Entry of ``atvsteer compare``."""
    from atvsteer.ocp.plots import layout_label

    name = Path(args.scenario).stem
    say = stage_printer(name)
    run = run_comparison(args.scenario, progress=say)
    cmp, problems = run.comparison, run.problems
    with staged_output(args.out) as out:
        write_comparison(out, run, name)
        # named as in the comparison's figures: a failed solve's curves are no solution
        shown = {layout_label(k, r): k for k, r in cmp.results.items() if r.resim is not None}
        runs = {label: cmp.results[k].resim for label, k in shown.items()}
        vehicles = {label: problems[k].vehicle for label, k in shown.items()}
        if args.animate and runs:
            first = next(iter(problems.values()))
            write_animation(out, runs, vehicles,
                            corridor=(first.path, first.tolerance),
                            title=f"{name}: every layout's optimum", say=say)
        write_json(out / "summary.json", {
            "scenario_file": str(args.scenario),
            "rows": cmp.rows, "winners": cmp.winners(),
            "summaries": {k: r.summary for k, r in cmp.results.items()}})
    failed = [r["layout"] for r in cmp.rows if r["kind"] == "optimal"
              and r["status"] == "not_converged"]
    for r in cmp.rows:
        if r["kind"] == "optimal" and r["status"] != "ok":
            print(f"warning: {r['layout']}: {r['status']}: {r['reason']}", file=sys.stderr)
    win = cmp.winners()
    print(f"{name}: {len(problems)} layouts compared; winner on slip energy: "
          f"{win.get('slip_energy_per_weight_m', 'none')}, on (F/G)^2: "
          f"{win.get('torque', 'none')}; wrote {args.out}")
    if failed:
        print(f"error: not converged: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0
