"""``atvsteer optimize SCENARIO --out DIR``: optimal steering on the scenario's path.

Writes ``solution.csv`` (the simulate columns and the controls at the optimiser's
nodes, plus ``s``, ``e_y``, ``e_psi``), ``summary.json``, ``resim.csv`` (the
independent re-simulation), ``baseline.csv``, ``nlp_solution.npz`` and the plots
``path.png``, ``controls.png``, ``forces.png``, ``slip_power.png``. Exit status 1 when
the solver did not converge or the re-simulation disagrees (everything is still
written, with the diagnostics in ``summary.json``).
"""

from __future__ import annotations

import sys

import numpy as np

from .console import SIM_COLUMNS, SIM_COLUMNS_TWO, stage_printer, write_animation
from .loader import load_scenario, read_toml
from .ocp_run import run_optimize
from .output import save_figure, staged_output, write_json

__all__ = ["cmd_optimize"]


def _times(sm, start: float) -> str:
    """The whole command's wall time and its split, in words."""
    import time

    total = time.perf_counter() - start
    rest = sm["wall_time_s"] - sm["build_wall_time_s"] - sm["baseline_wall_time_s"] - \
        sm["solve_wall_time_s"]
    return (f"{total:.1f} s in all (NLP build {sm['build_wall_time_s']:.1f} s, baseline "
            f"{sm['baseline_wall_time_s']:.1f} s, solver {sm['solve_wall_time_s']:.1f} s, "
            f"re-simulation and checks {rest:.1f} s, writing "
            f"{total - sm['wall_time_s']:.1f} s)")


def cmd_optimize(args) -> int:
    """Entry of ``atvsteer optimize``."""
    import time

    start = time.perf_counter()
    from atvsteer.ocp.plots import (
        plot_ocp_controls,
        plot_ocp_forces,
        plot_ocp_path,
        plot_ocp_slip,
        solution_label,
    )
    from atvsteer.ocp.problem import min_turn_radius, reach_text

    s = load_scenario(args.scenario)
    say = stage_printer(s.name)
    problem, _, res = run_optimize(s, progress=say)  # bad input exits 2 before any work
    first = ["s", "t", *[c for c in SIM_COLUMNS + SIM_COLUMNS_TWO if c != "t"],
             "e_y", "e_psi"]
    first += [c for c in res.columns if c.startswith("u_")]
    order = first + [c for c in res.columns if c not in first]
    res.columns = {c: res.columns[c] for c in order if c in res.columns}
    with staged_output(args.out) as out:
        res.save(out)
        write_json(out / "scenario.json", read_toml(args.scenario))  # for atvsteer replay
        summ = dict(res.summary)
        summ["scenario"] = s.resolved()
        summ["scenario_file"] = str(s.source)
        summ["path"] = problem.path.description
        write_json(out / "summary.json", summ)
        save_figure(plot_ocp_path(res, problem.path, problem.tolerance,
                                  f"{s.name}: {problem.objective_name}",
                                  patches=problem.patches), out / "path.png")
        save_figure(plot_ocp_controls(res, f"{s.name}: controls"), out / "controls.png")
        save_figure(plot_ocp_forces(res, f"{s.name}: sprocket forces"), out / "forces.png")
        save_figure(plot_ocp_slip(res, f"{s.name}: slip power", patches=problem.patches),
                    out / "slip_power.png")
        if args.animate and res.resim is not None:
            label = f"{solution_label(res)} (re-simulated)"
            write_animation(out, {label: res.resim}, {label: problem.vehicle},
                            corridor=(problem.path, problem.tolerance),
                            title=f"{s.name}: {problem.objective_name}", say=say)
    sm = res.summary
    if not res.success:
        print(f"error: {s.name}: {sm['status']}; solver status {sm['solver_status']}, "
              f"{sm['iterations']} iterations, constraint violation "
              f"{sm['constraint_violation']:.2e}, resim_error_m = {sm['resim_error_m']:.2e}; "
              f"{_times(sm, start)}; diagnostics written to {args.out}", file=sys.stderr)
        if sm["solver_status"] in ("Infeasible_Problem_Detected", "Restoration_Failed"):
            r_path = 1 / max(float(abs(problem.path.kappa).max()), 1e-12)
            bound = f"ocp.{problem.spec.reach_option}"
            print(f"hint: the path's smallest radius is {r_path:.3g} m, the vehicle's smallest "
                  f"no-slip turning radius {min_turn_radius(problem):.3g} m "
                  f"({reach_text(problem)}); a wider corridor (ocp.tolerance), a larger "
                  f"{bound} or an easier path may help", file=sys.stderr)
            lt = problem.max_load_transfer
            if lt is not None:
                base = res.baseline.columns if res.baseline is not None else {}
                seen = max((float(np.max(base[k])) for k in base
                            if k.startswith("load_transfer_")), default=float("nan"))
                print(f"hint: ocp.max_load_transfer = {lt:g} bounds every unit's load-"
                      f"transfer ratio; the baseline run reaches {seen:.3g}: a larger limit "
                      "may be needed on this ground", file=sys.stderr)
        return 1
    ob = sm["objective"]
    tol = sm["tolerance_m"]
    dev_b = sm["baseline"].get("max_corridor_deviation_m", float("nan"))
    if res.baseline is None:
        against = "no baseline run (ocp.baseline = false), started from the kinematic guess"
    elif not sm["baseline_reached_end"]:
        against = (f"the baseline did not reach the end of the path "
                   f"({res.baseline.stats.get('message')}): started from the kinematic "
                   "guess, no baseline to compare with")
    else:
        base_note = ("" if dev_b <= tol * (1 + 1e-6) else
                     f"; the baseline left the +-{tol:g} m corridor by {dev_b - tol:.3g} m, "
                     "so it is no feasible reference")
        against = (f"baseline {ob['value_baseline']:.4g}, "
                   f"{ob['improvement_vs_baseline_percent']:.1f} % lower{base_note}")
    line = (f"{s.name}: {sm['status']}; {ob['name']} = {ob['value_resim']:.4g} "
            f"({against}), "
            f"{sm['iterations']} iterations, resim_error_m = {sm['resim_error_m']:.2e}; "
            f"{_times(sm, start)}; wrote {args.out}")
    print(line)
    return 0
