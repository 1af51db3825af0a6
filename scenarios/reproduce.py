"""``atvsteer reproduce --out results``: the paper's figures, their data and the report.

Runs every case of :mod:`scenarios.paper`, draws the figures of
:mod:`scenarios.figures`, writes the CSV behind each figure and ``README.md``: each
figure beside a paragraph on what the paper shows and what the model gives, with the
numbers measured in this run, and a table of the paper's claims as measured.
"""

from __future__ import annotations

from tqdm import tqdm

from atvsteer.dynamics.io import write_rows

from . import closedloop, figures, paper, report, soil
from .output import save_figure, staged_output, write_json

__all__ = ["cmd_reproduce", "reproduce"]


def _write_runs(path, runs: dict, columns):
    """Several runs in one table: a ``run`` column, the time and ``columns``."""
    write_rows(path, [{"run": name, "t": r.t[k], **{c: r[c][k] for c in columns}}
                      for name, r in runs.items() for k in range(len(r.t))],
               ["run", "t", *columns])


#: Monte Carlo samples of the tracking case with ``--quick`` (the file's number otherwise).
QUICK_SAMPLES = 4


def reproduce(out_dir, quick: bool = False) -> list[paper.Claim]:
    """Run all cases and write the results into ``out_dir`` (staged, then moved).

    ``quick`` leaves out the sensitivity study, the optimal-steering examples, the
    layout comparisons, the design studies, the soft-ground and closed-loop sections, and
    runs the
    tracking Monte Carlo with :data:`QUICK_SAMPLES` samples.
    """
    from .output import check_output_place, note_input

    note_input(paper.CASES)  # every case is read from there
    check_output_place(out_dir)
    steps = ["fig06", "fig07_08", "fig10", "fig11", "fig12"]
    n_sens = 1 + 2 * len(paper.SENSITIVITY)
    extra = n_sens + len(paper.OCP_CASES) + len(paper.COMPARE_CASES) + len(
        paper.STUDY_CASES) + 1 + 1 + 1
    total = len(steps) + 1 + len(paper.RESPONSE_CASES) + 1 + (0 if quick else extra)
    bar = tqdm(total=total, desc="reproduce", unit="step", leave=False)
    data = {}
    with staged_output(out_dir) as out:
        for name in steps:
            bar.set_postfix_str(name)
            data[name] = getattr(paper, name)()
            bar.update()
        bar.set_postfix_str("sensitivity")
        sens = [] if quick else paper.sensitivity(progress=bar.update)
        ocp_rows = [] if quick else _ocp_examples(out, bar)
        comparisons = {} if quick else _compare_examples(out, bar)
        studies = {} if quick else _study_examples(out, bar)
        soil_data = {} if quick else _soil_section(out, bar, studies)
        response = _response_examples(out, bar)
        tracking = _tracking_example(out, bar, QUICK_SAMPLES if quick else None)
        loop = {} if quick else closedloop.run_section(out, progress=bar.set_postfix_str)
        bar.update(0 if quick else 1)
        bar.set_postfix_str("report")
        _write_all(out, data, sens, ocp_rows, comparisons, studies)
        with open(out / "README.md", "a") as fh:
            fh.write(report.response_report(response) + report.tracking_report(tracking)
                     + closedloop.closedloop_report(loop) + soil.soil_report(soil_data))
        bar.update()
    bar.close()
    return [c for d in data.values() for c in d["claims"]]


def _ocp_examples(out, bar) -> list[dict]:
    """Solve the optimal-steering acceptance scenarios; path figures, GIFs and a table."""
    from atvsteer.dynamics.animation import save_animation
    from atvsteer.ocp.plots import plot_ocp_controls, plot_ocp_path, solution_label

    from .loader import load_scenario
    from .ocp_run import run_optimize

    rows = []
    (out / "ocp").mkdir(exist_ok=True)
    for name in paper.OCP_CASES:
        bar.set_postfix_str(name)
        s = load_scenario(paper.CASES / f"{name}.toml")
        pr, tr, r = run_optimize(s)
        sm = r.summary
        # a failed solve's figures say so (its last iterate is not a minimum)
        title = f"{name}: minimal {pr.objective_name}" + (
            "" if r.success else f" not found ({sm['solver_status']})")
        save_figure(plot_ocp_path(r, pr.path, pr.tolerance, title, patches=pr.patches),
                    out / "ocp" / f"{name}_path.png")
        save_figure(plot_ocp_controls(r, f"{name}: controls"),
                    out / "ocp" / f"{name}_controls.png")
        if r.resim is not None:
            label = f"{solution_label(r)} (re-simulated)"
            save_animation({label: r.resim}, {label: pr.vehicle}, out / "ocp" / f"{name}.gif",
                           corridor=(pr.path, pr.tolerance), title=title)
        rows.append({"scenario": name, "objective": pr.objective_name,
                     "success": sm["success"], "solver_status": sm["solver_status"],
                     "iterations": sm["iterations"], "intervals": tr.intervals,
                     "optimal": sm["objective"]["value_resim"],
                     "baseline": sm["objective"]["value_baseline"],
                     "improvement_percent": sm["objective"]["improvement_vs_baseline_percent"],
                     "slip_energy_J": sm["optimal"]["slip"],
                     "baseline_slip_energy_J": sm["baseline"]["slip"],
                     "peak_FG": sm["optimal"]["peak_FG"],
                     "baseline_peak_FG": sm["baseline"]["peak_FG"],
                     "max_dev_m": sm["max_corridor_deviation_m"],
                     "baseline_max_dev_m": sm["baseline"]["max_corridor_deviation_m"],
                     "baseline_in_corridor": sm["baseline_in_corridor"],
                     "optimal_in_corridor": sm["optimal_in_corridor"],
                     "tolerance_m": pr.tolerance, "resim_error_m": sm["resim_error_m"],
                     "patches": "; ".join(f"{q.start:g}-{q.end:g} m: " + ", ".join(
                         f"{k} {v:g}" for k, v in q.values.items()) for q in pr.patches),
                     "final_time_s": sm["final_time_s"],
                     "baseline_time_s": sm["baseline"]["time"]})
        bar.update()
    write_rows(out / "ocp" / "summary.csv", rows)
    return rows


def _compare_examples(out, bar) -> dict:
    """Every layout steered optimally on the three comparison tasks (results/compare/)."""
    from .compare_run import run_comparison, write_comparison

    done = {}
    for name in paper.COMPARE_CASES:
        bar.set_postfix_str(name)
        run = run_comparison(paper.CASES / f"{name}.toml")
        cmp, problems = run.comparison, run.problems
        folder = out / "compare" / name
        folder.mkdir(parents=True, exist_ok=True)
        write_comparison(folder, run, name)
        done[name] = (cmp, problems)
        bar.update()
    return done


def _study_examples(out, bar) -> dict:
    """The shipped design studies and the co-design (results/studies/)."""
    from .loader import load_scenario
    from .ocp_run import run_optimize
    from .study_run import load_study, run_study_folder

    done = {}
    for name in paper.STUDY_CASES:
        bar.set_postfix_str(name)
        study = load_study(paper.CASES / f"{name}.toml")
        folder = out / "studies" / name
        res = run_study_folder(study, folder, workers=2, timing=False)
        (folder / "study.sqlite").unlink()  # the table is study.csv; the database is a
        done[name] = (study, res["rows"])  # run's working file
        bar.update()
    bar.set_postfix_str(paper.CODESIGN_CASE)
    s = load_scenario(paper.CASES / f"{paper.CODESIGN_CASE}.toml")
    _, _, r = run_optimize(s)
    done[paper.CODESIGN_CASE] = r.summary
    bar.update()
    return done


def _soil_section(out, bar, studies: dict) -> dict:
    """The soft-ground section (results/soil/, :mod:`scenarios.soil`)."""
    data = soil.run_section(out, progress=bar.set_postfix_str, studies=studies)
    bar.update()
    return data


def _response_examples(out, bar) -> dict:
    """Steering response of the three layouts at full size (results/response/)."""
    from atvsteer.dynamics.response_plots import plot_layout_gains

    from .linearize_run import run_linearize, write_linearize
    from .loader import load_scenario

    done = {}
    for layout, name in paper.RESPONSE_CASES.items():
        bar.set_postfix_str(name)
        s = load_scenario(paper.CASES / f"{name}.toml")
        sweep = run_linearize(s)
        folder = out / "response" / layout
        folder.mkdir(parents=True, exist_ok=True)
        write_linearize(folder, sweep, name)
        done[layout] = sweep
        bar.update()
    save_figure(plot_layout_gains(done, "Full size, straight running: steering response"),
                out / "response" / "layouts.png")
    return done


def _tracking_example(out, bar, samples=None) -> dict:
    """The lane change tracked on a slipperier terrain, and its Monte Carlo (tracking/).

    The run and the tables of ``atvsteer track`` (:func:`.track_run.run_track`,
    :func:`.track_run.write_track_tables`); the command's other files (time series,
    gains, the planning solve, ``summary.json``) hold wall times and paths, so that a
    rerun would not give the same files, and are left out of ``results/``.
    """
    import dataclasses

    from atvsteer.studies.robustness import STORE_NAME

    from .track_run import load_track, run_track, write_track_tables

    bar.set_postfix_str(paper.TRACK_CASE)
    job = load_track(paper.CASES / f"{paper.TRACK_CASE}.toml")
    if samples is not None:
        job = dataclasses.replace(job, samples=job.samples[:samples],
                                  points=job.points[:samples])
    folder = out / "tracking"
    folder.mkdir(parents=True, exist_ok=True)
    run = run_track(job, folder, workers=2)
    if (folder / STORE_NAME).exists():
        (folder / STORE_NAME).unlink()  # a working file of the run, not a result
    if run.success:
        write_track_tables(folder, run, f"{paper.TRACK_CASE}: mu0 = "
                           f"{job.truth.vehicle.terrain.mu0:g} (planned at "
                           f"{job.plan.vehicle.terrain.mu0:g})")
    bar.update()
    return {"job": job, "result": run.result, "rows": run.rows, "summary": run.summary}

def _write_all(out, data, sens, ocp_rows=(), comparisons=None, studies=None):
    from .steady_run import STEADY_COLUMNS

    d6, d7, d10, d11, d12 = (data[k] for k in ("fig06", "fig07_08", "fig10", "fig11", "fig12"))
    save_figure(figures.draw_fig06(d6), out / "fig06.png")
    runs6 = {f"articulated_delta{k}": r for k, r in d6["articulated"].items()}
    runs6 |= {f"coupled_free_Ts{k}": r for k, r in d6["coupled"].items()}
    runs6 |= {f"coupled_{k}_Ts2": r for k, r in d6["coupled_drives"].items()}
    _write_runs(out / "fig06.csv", runs6, ["x_front", "y_front", "yaw_front",
                                            "yaw_rate_front", "zeta"])
    save_figure(figures.draw_fig07(d7), out / "fig07.png")
    save_figure(figures.draw_fig08(d7), out / "fig08.png")
    runs7 = {"articulated": d7["articulated"]} | {f"coupled_{k}": r for k, r in
                                                  d7["coupled"].items()}
    _write_runs(out / "fig07.csv", runs7, ["FG_front_left", "FG_front_right", "FG_rear_left",
                                            "FG_rear_right", "yaw_rate_front", "zeta"])
    _write_runs(out / "fig08.csv", runs7, ["slip_speed_front_left", "slip_speed_front_right",
                                            "slip_speed_rear_left", "slip_speed_rear_right"])
    save_figure(figures.draw_fig10(d10), out / "fig10.png")
    series = [("articulated", d10["articulated"]), ("single", d10["single"])]
    series += [(f"coupled_{k}", rows) for k, rows in d10["coupled"].items()]
    write_rows(out / "fig10.csv", [{"series": label, **r} for label, rows in series
                                   for r in rows], ["series", *STEADY_COLUMNS])
    save_figure(figures.draw_fig11(d11), out / "fig11.png")
    _write_runs(out / "fig11.csv", {"delta3.6": d11["result"]},
                ["x_front", "y_front", "x_rear", "y_rear", "zeta"])
    save_figure(figures.draw_fig12(d12), out / "fig12.png")
    _write_runs(out / "fig12.csv", {f"delta{k}": r for k, r in d12["runs"].items()},
                ["FG_front_left", "FG_front_right", "FG_rear_left", "FG_rear_right"])
    if sens:
        save_figure(figures.draw_sensitivity(sens, paper.SENSITIVITY_METRICS),
                    out / "sensitivity.png")
        write_rows(out / "sensitivity.csv", sens,
                   ["parameter", "level", "value", *paper.SENSITIVITY_METRICS])
    claims = [c for d in data.values() for c in d["claims"]]
    write_json(out / "claims.json", {"claims": [c.__dict__ for c in claims]})
    (out / "README.md").write_text(report.paper_report(data, sens, claims)
                                   + report.ocp_report(ocp_rows)
                                   + report.compare_report(comparisons or {})
                                   + report.study_report(studies or {}))


def cmd_reproduce(args) -> int:
    """Entry of ``atvsteer reproduce``."""
    claims = reproduce(args.out, quick=getattr(args, "quick", False))
    n_no = sum(not c.holds for c in claims)
    print(f"wrote {args.out}: {len(claims)} claims of the paper measured, {n_no} known "
          "difference(s) (see README.md there)")
    return 0
