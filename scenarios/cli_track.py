"""``atvsteer track SCENARIO --out DIR [--workers N | --dask ADDRESS]``: closed-loop tracking.

Plans the optimal profile (``[path]``, ``[ocp]``, corridor narrowed by
``track.margin``), computes the LQR gains along it and drives the truth
(``[track.truth]``) with the open-loop profile, the profile plus LQR and the
pure-pursuit baseline (:mod:`closedloop.tracking`). With ``[robustness]`` every Monte Carlo
sample is driven by the three, through the study machinery (resumable store). With
``[mpc]`` the model-predictive strategy joins them (its step times are in
``robustness.csv``); ``[disturbance]`` acts on every strategy's plant.

Writes ``track.csv`` (one row per strategy), ``open_loop.csv``, ``lqr.csv``,
``pure_pursuit.csv`` (time series), ``gains.csv``, ``optimal/`` (the planning solve, as
``atvsteer optimize`` writes it), ``summary.json``, ``offsets.png``, ``controls.png``,
``forces.png``; with ``[robustness]`` also ``robustness.csv``,
``robustness_summary.csv``, ``robustness.png`` and ``robustness.sqlite``. Exit status 1
if the planning solve failed (its diagnostics are written).
"""

from __future__ import annotations

from .output import staged_output, write_failed_plan, write_json

__all__ = ["cmd_track"]



def cmd_track(args) -> int:
    """Entry of ``atvsteer track``."""
    import dataclasses

    from atvsteer.closedloop.tracking import MPC_METRICS
    from atvsteer.closedloop.tracking_plots import LABELS

    from .console import SIM_COLUMNS, SIM_COLUMNS_TWO, progress_bar, stage_printer
    from .output import check_output_place
    from .track_run import (
        ROBUSTNESS_METRICS,
        load_track,
        run_track,
        strategies_of,
        write_csv,
        write_track_tables,
    )

    job = load_track(args.scenario)
    s = job.scenario
    if job.robustness is None and (args.dask or args.workers != 1):
        from .errors import ScenarioError

        flag = "--dask" if args.dask else "--workers"
        raise ScenarioError(f"{flag}: {s.source} has no [robustness] Monte Carlo for it to "
                            "run; add one or drop the option")
    say = stage_printer(s.name)
    out_dir = check_output_place(args.out) if job.robustness is not None else None
    bar = {}  # the Monte Carlo's progress bar, from its first finished sample on

    def tick():
        if "bar" not in bar:
            bar["bar"] = progress_bar(total=len(job.samples), desc="robustness", unit="sample",
                              initial=0, leave=False)
        bar["bar"].update()

    try:
        run = run_track(job, out_dir, workers=args.workers, dask=args.dask, progress=say,
                        sample_progress=tick)
    finally:
        if "bar" in bar:
            bar["bar"].close()
    res = run.result
    head = {"scenario": s.resolved(), "scenario_file": str(s.source),
            "margin": job.spec.margin, "corridor_m": job.truth.tolerance,
            "planning_corridor_m": job.plan.tolerance, "truth": job.spec.truth}
    if not run.success:
        return write_failed_plan(args.out, s.name, res.optimal, head, "no profile to track")
    ref = res.reference
    assert ref is not None  # a successful plan has its reference
    rows_mc, summary_mc = run.rows, run.summary
    cols = ["t", *[c for c in SIM_COLUMNS + SIM_COLUMNS_TWO if c != "t"], "s_path", "e_y"]
    with staged_output(args.out) as out:
        (out / "optimal").mkdir()
        res.optimal.save(out / "optimal")
        for name, (series, _) in res.runs.items():
            keep = [c for c in cols if c in series.columns]
            keep += [c for c in series.columns if c.startswith("u_") and c not in keep]
            series.save(out / f"{name}.csv", keep)
        gains = [{"s": float(sv), **{f"K_{n}": float(ref.gains[k, j]) for j, n in
                                     enumerate(ref.states)}} for k, sv in enumerate(ref.s)]
        write_csv(out / "gains.csv", gains)
        write_track_tables(out, run, f"{s.name}: tracking on the truth")
        if job.robustness is not None:
            flat = []
            for r in rows_mc:
                row = {"idx": r["idx"], **r["point"], "status": r["status"]}
                for st in strategies_of(job):
                    extra = MPC_METRICS if st == "mpc" else ()
                    for m in (*ROBUSTNESS_METRICS, "in_corridor", "reached_end", *extra):
                        row[f"{st}.{m}"] = r["metrics"].get(f"{st}.{m}", float("nan"))
                row["error"] = r["error"]
                flat.append(row)
            write_csv(out / "robustness.csv", flat)
        write_json(out / "summary.json", {
            **head, "success": True, "lqr_failed_nodes": ref.lqr_failed,
            "weights": dataclasses.asdict(job.weights),
            "optimal": {k: res.optimal.summary[k] for k in
                        ("status", "iterations", "solve_wall_time_s", "slip_energy_J",
                         "max_corridor_deviation_resim_m")},
            "strategies": {n: met for n, (_, met) in res.runs.items()},
            "robustness": {"samples": len(rows_mc), "summary": summary_mc,
                           "vary": job.robustness.vary if job.robustness else None,
                           "seed": job.robustness.seed if job.robustness else None}})
    for n, (_, met) in res.runs.items():
        where = "inside" if met["in_corridor"] else "OUTSIDE"
        print(f"{s.name}: {LABELS[n]:18s} peak |e_y| = {met['max_abs_e_y_m']:.4f} m "
              f"({where} +-{job.truth.tolerance:g} m), slip {met['slip']:.4g} J, peak "
              f"sprocket force {met['peak_sprocket_force_N']:.4g} N")
    for row in summary_mc:
        print(f"{s.name}: robustness {LABELS[row['strategy']]:18s} violation rate "
              f"{row['violation_rate']:.1%}, p95 peak |e_y| {row['p95_max_abs_e_y_m']:.4f} m, "
              f"mean slip {row['mean_slip_J']:.4g} J")
    print(f"wrote {args.out}")
    return 0
