"""``atvsteer replay DIR --out OUT``: an optimal solution played back on its vehicle.

``DIR`` is a folder written by ``atvsteer optimize`` or, per layout, by ``atvsteer
compare`` (``scenario.json`` and ``solution.csv``, both checked as they are read:
:func:`.ocp_run.run_replay`). The node controls are integrated as the re-simulation
check does (:func:`atvsteer.ocp.solver.replay`: IDAS over each interval, output at 10
points per Radau step of the solve, the actuator ramps of the layout; Radau IIA steps
where IDAS fails). Writes ``timeseries.csv`` (the simulate columns with ``s_path`` and
``e_y``), ``summary.json`` (the largest distance from the solution's nodes, the peak
corridor offset and whether it stayed inside, read as the solve's own check does, with
a slack of 5 % of the corridor; whether it reached the end) and ``path.png``. Exit status 1 if the
integration failed.
"""

from __future__ import annotations

import sys

from .output import save_figure, staged_output, write_json

__all__ = ["cmd_replay"]


def cmd_replay(args) -> int:
    """Entry of ``atvsteer replay``."""
    import numpy as np

    from atvsteer.dynamics.plots import plot_paths
    from atvsteer.ocp.solver import RESIM_LIMIT

    from .console import sim_columns
    from .ocp_run import run_replay

    s, problem, nodes, run = run_replay(args.folder)
    steps = len(run.t) // max(len(nodes["t"]) - 1, 1)
    idx = np.arange(0, len(run.t), steps)
    dist = float(np.max(np.hypot(run["x_front"][idx] - nodes["x_front"],
                                 run["y_front"][idx] - nodes["y_front"]))) \
        if run.success and len(idx) == len(nodes["t"]) else float("nan")
    peak = float(np.max(np.abs(run["e_y"])))
    reached = bool(run.success and run["s_path"][-1] >= problem.path.length - 0.05)
    with staged_output(args.out) as out:
        run.save(out / "timeseries.csv", [*sim_columns(run.names), "s_path", "e_y"])
        write_json(out / "summary.json", {
            "success": bool(run.success), "folder": str(args.folder),
            "scenario": s.resolved(), "layout": problem.layout_name,
            "max_distance_from_nodes_m": dist, "max_corridor_offset_m": peak,
            # the corridor as the solve's own check reads it (the re-simulation may
            # differ from the nodes by up to RESIM_LIMIT of the corridor)
            "tolerance_m": problem.tolerance,
            "in_corridor": peak <= problem.tolerance * (1 + RESIM_LIMIT),
            "reached_end": reached, "message": run.stats.get("message", "")})
        save_figure(plot_paths(run, f"{s.name}: replayed"), out / "path.png")
    if not run.success:
        print(f"error: {s.name}: the replay failed ({run.stats.get('message')}); wrote "
              f"{args.out}", file=sys.stderr)
        return 1
    print(f"{s.name}: replayed {len(nodes['t']) - 1} intervals; largest distance from the "
          f"solution's nodes {dist:.3g} m, peak |e_y| {peak:.4g} m (corridor "
          f"+-{problem.tolerance:g} m); wrote {args.out}")
    return 0
