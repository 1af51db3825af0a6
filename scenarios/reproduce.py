"""``atvsteer reproduce --out results``: the paper's figures, every example and the report.

The work is cut into *jobs* (:class:`Job`: a paper figure, an optimal-steering case, a
comparison, a study, a soil sweep, a Monte Carlo chunk, ...), each a deterministic
function of its inputs (and of the returns of the jobs it needs: a chunk needs its
plan) that writes its own files into the staging folder and returns what its section's
report needs. The jobs run on every core through the studies' process pool
(:func:`atvsteer.studies.runner.pool_graph`), the longest chains first, or one after
another in this process with ``workers=1``: the files are the same to the last byte
either way (a test checks it), since no job reads another's state and the report is
assembled afterwards, in a fixed order, from the jobs' returns.

The report, ``README.md``, is one block per :class:`Section` between markers
(``<!-- atvsteer:section NAME -->`` ... ``<!-- atvsteer:end NAME -->``), so that
``--only SECTION`` remakes that section's files and its block of an earlier
reproduction's ``README.md``, leaving every other section's files and block as they were.

Progress names the jobs under way and the time left, from the jobs' measured costs
(:data:`COSTS`, seconds on the machine they were measured on, scaled by the rate this
machine goes at).
"""

from __future__ import annotations

import dataclasses
import os
import re
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .errors import ScenarioError
from .output import check_output_place, note_input, save_figure, staged_output, write_json

__all__ = ["cmd_reproduce", "reproduce", "Job", "Section", "SECTIONS", "jobs_of", "run_job",
           "COSTS", "QUICK_SAMPLES", "section_names"]

#: Monte Carlo samples of the tracking case with ``--quick`` (the file's number otherwise).
QUICK_SAMPLES = 4


@dataclasses.dataclass(frozen=True)
class Job:
    """One piece of the reproduction, run by :func:`run_job` (in a worker process).

    Attributes
    ----------
    section : str
        Its :class:`Section`.
    name : str
        Its name within the section (a case file's name, ``fig06``, ...).
    quick : bool
        Whether it runs with ``--quick`` (at its quick settings).
    after : tuple of str
        Keys of the jobs it needs (their returns are its inputs: a Monte Carlo chunk
        needs its plan).
    """

    section: str
    name: str
    quick: bool = False
    after: tuple[str, ...] = ()

    @property
    def key(self) -> str:
        """``section/name``: the job's name in progress lines and :data:`COSTS`."""
        return f"{self.section}/{self.name}"


@dataclasses.dataclass(frozen=True)
class Section:
    """A part of the reproduction: its jobs, its files and its block of the report.

    Attributes
    ----------
    name : str
        The name ``--only`` takes.
    folder : str
        Its folder in the output ("" for the paper's figures at the top).
    """

    name: str
    folder: str

    def needs(self) -> tuple[str, ...]:
        """Keys of other sections' jobs whose returns its report reads too.

        Under ``--only`` they run with it; their files are not kept.
        """
        from . import soil

        return (f"studies/{soil.HARD_STUDY}",) if self.name == "soil" else ()

    def owns(self, rel: str) -> bool:
        """Whether the output file ``rel`` (relative to the output folder) is this one's."""
        if self.folder:
            return rel.startswith(self.folder + "/")
        return "/" not in rel and rel != "README.md" and not rel.startswith(".")


#: The sections, in the order of the report.
SECTIONS = (Section("paper", ""), Section("ocp", "ocp"), Section("compare", "compare"),
            Section("studies", "studies"), Section("response", "response"),
            Section("tracking", "tracking"), Section("closedloop", "closedloop"),
            Section("soil", "soil"), Section("mission", "mission"), Section("trains", "trains"),
            Section("slopes", "slopes"), Section("estimation", "estimation"))


def section_names() -> tuple[str, ...]:
    """The names ``--only`` takes."""
    return tuple(s.name for s in SECTIONS)


def _section(name: str) -> Section:
    return next(s for s in SECTIONS if s.name == name)


_FIGURES = ("fig06", "fig07_08", "fig10", "fig11", "fig12")


#: Monte Carlo samples per job (a case's samples run in chunks of this many, in parallel).
CHUNK = 50
#: The closed-loop cases' chunks (their samples run the MPC, several seconds each).
CLOSED_LOOP_CHUNK = 10


def _chunks(case: str, size: int, quick: bool) -> int:
    """How many sample chunks a tracking case file's Monte Carlo makes."""
    from .loader import read_toml
    from .paper import CASES

    samples = QUICK_SAMPLES if quick else read_toml(CASES / f"{case}.toml")["robustness"][
        "samples"]
    return -(-samples // size)


def _monte_carlo(section: str, case: str, size: int, quick: bool) -> list[Job]:
    """A tracking case as jobs: its plan, then its sample chunks after it."""
    plan = Job(section, f"{case}/plan", quick)
    return [plan, *(Job(section, f"{case}/samples/{k}", quick, (plan.key,))
                    for k in range(_chunks(case, size, quick)))]


def jobs_of(section: str, quick: bool = False) -> list[Job]:
    """The jobs of a section (``quick``: those of ``--quick`` only), each after its needs."""
    from . import closedloop, paper, soil

    if quick and section not in ("paper", "response", "tracking"):
        return []
    if section == "paper":
        return [Job(section, n, quick) for n in _FIGURES] + (
            [] if quick else [Job(section, "sensitivity")])
    if section == "tracking":
        return _monte_carlo(section, paper.TRACK_CASE, CHUNK, quick)
    if section == "closedloop":
        jobs = [j for case in closedloop.CASES
                for j in _monte_carlo(section, case, CLOSED_LOOP_CHUNK, False)]
        rob = Job(section, "robust/plan")
        return [*jobs, rob, Job(section, "robust/check", after=(rob.key,)),
                *(Job(section, f"robust/trade/{k}", after=(rob.key,))
                  for k in range(len(closedloop.TRADE_SHARES)))]
    if section == "mission":  # the design and its check study side by side
        return [Job(section, "design"), Job(section, "study")]
    if section == "ocp":
        names = list(paper.OCP_CASES)
    elif section == "compare":
        names = list(paper.COMPARE_CASES)
    elif section == "trains":
        from . import train

        names = list(train.CASES)
    elif section == "studies":
        names = [*paper.STUDY_CASES, paper.CODESIGN_CASE]
    elif section == "response":
        names = ["layouts"]
    elif section == "slopes":
        from . import slopes

        names = [f"limits/{t}/{lay}" for t in slopes.TERRAINS for lay in slopes.LAYOUTS]
        names += [f"compare/{c}" for c in slopes.COMPARE_CASES]
    elif section == "estimation":
        from . import estimation

        names = estimation.job_names()
    elif section == "soil":
        names = ["steady", "validation", soil.SOIL_STUDY]
        names += [f"mobility/{p}/{s}" for p in soil.STEADY_SWEEPS for s in soil.SOILS]
        names += [f"compare/{t}/{s}" for t in soil.TASKS for s in soil.SOILS]
    else:
        raise ValueError(f"section {section!r}: allowed are {', '.join(section_names())}")
    return [Job(section, n, quick) for n in names]


#: Measured cost of each job, seconds (its wall time in its worker, two workers on a
#: 2-core machine, an empty compile cache; ``python benchmarks/bench_reproduce.py``
#: measures them): the order the pool takes them in and the time left. A job missing
#: here counts 10 s.
COSTS: dict[str, float] = {
    "soil/compare/soil_tight_turn/snow": 129.6,
    "compare/compare_turn90": 101.0,
    "closedloop/closedloop_turn90/samples/0": 95.9,
    "mission/design": 95.3,
    "closedloop/closedloop_turn90/samples/1": 79.1,
    "closedloop/closedloop_lane_change/samples/1": 72.4,
    "closedloop/closedloop_lane_change/samples/0": 62.9,
    "compare/compare_uturn": 47.2,
    "soil/study_split_bias_snow": 46.6,
    "trains/train_lane_change": 45.8,
    "slopes/compare/slope_lane_change": 43.4,
    "closedloop/robust/plan": 43.1,
    "tracking/track_lane_change/samples/0": 39.8,
    "tracking/track_lane_change/samples/3": 38.9,
    "tracking/track_lane_change/samples/2": 38.7,
    "tracking/track_lane_change/samples/1": 37.9,
    "closedloop/robust/trade/1": 36.7,
    "slopes/limits/sandy_loam/coupled": 36.1,
    "closedloop/robust/trade/0": 35.6,
    "closedloop/robust/check": 35.1,
    "closedloop/robust/trade/2": 34.2,
    "closedloop/robust/trade/3": 33.0,
    "studies/study_split_bias": 23.8,
    "slopes/compare/slope_turn_grade": 23.5,
    "paper/sensitivity": 22.6,
    "mission/study": 17.6,
    "studies/codesign_split_bias": 12.2,
    "response/layouts": 10.9,
    "tracking/track_lane_change/plan": 10.9,
    "closedloop/closedloop_turn90/plan": 9.0,
    "slopes/limits/sandy_loam/articulated": 7.7,
    "soil/steady": 7.2,
    "slopes/limits/hard/coupled": 7.0,
    "closedloop/closedloop_lane_change/plan": 6.6,
    "studies/study_joint_position": 6.1,
    "paper/fig06": 5.7,
    "slopes/limits/hard/articulated": 5.3,
    "soil/compare/soil_tight_turn/clayey_soil": 5.2,
    "ocp/ocp_lane_change_ice": 5.0,
    "soil/compare/soil_tight_turn/dry_sand": 5.0,
    "ocp/ocp_lane_change_slip": 5.0,
    "soil/mobility/full_size/snow": 4.8,
    "ocp/ocp_turn90_slip": 4.7,
    "ocp/ocp_lane_change_torque": 4.6,
    "soil/mobility/full_size/clayey_soil": 4.5,
    "ocp/ocp_turn90_torque": 4.3,
    "soil/mobility/full_size/dry_sand": 4.2,
    "soil/compare/soil_turn90/clayey_soil": 4.1,
    "soil/mobility/scale_model/snow": 4.0,
    "soil/compare/soil_lane_change/clayey_soil": 4.0,
    "soil/mobility/scale_model/dry_sand": 3.9,
    "compare/compare_lane_change": 3.8,
    "trains/train_turn90": 3.7,
    "soil/mobility/scale_model/clayey_soil": 3.6,
    "soil/compare/soil_lane_change/dry_sand": 3.6,
    "ocp/ocp_uturn_torque": 3.5,
    "soil/compare/soil_turn90/dry_sand": 3.5,
    "ocp/ocp_uturn_slip": 3.4,
    "soil/compare/soil_turn90/snow": 3.3,
    "soil/compare/soil_lane_change/snow": 3.3,
    "paper/fig10": 2.7,
    "slopes/limits/sandy_loam/single": 1.8,
    "slopes/limits/hard/single": 1.3,
    "paper/fig07_08": 0.4,
    "soil/validation": 0.2,
    "paper/fig12": 0.1,
    "paper/fig11": 0.1,
    # the estimation section (bench_reproduce.py --only estimation, 2026-12-25)
    "estimation/estimation_turn90/ice/mhe": 49.3,
    "estimation/estimation_turn90/snow/mhe": 47.8,
    "estimation/estimation_lane_change/snow/mhe": 40.2,
    "estimation/estimation_lane_change/payload/mhe": 38.9,
    "estimation/estimation_lane_change/ice/mhe": 36.5,
    "estimation/estimation_turn90/payload/mhe": 33.5,
    "estimation/estimation_turn90/snow/none": 19.2,
    "estimation/estimation_turn90/snow/ekf": 16.2,
    "estimation/estimation_turn90/ice/ekf": 15.4,
    "estimation/estimation_turn90/payload/ekf": 14.5,
    "estimation/estimation_lane_change/payload/ekf": 14.3,
    "estimation/estimation_lane_change/snow/ekf": 13.9,
    "estimation/estimation_turn90/ice/none": 13.4,
    "estimation/estimation_turn90/snow/observer": 13.2,
    "estimation/estimation_turn90/payload/none": 13.2,
    "estimation/estimation_turn90/ice/observer": 12.6,
    "estimation/estimation_turn90/payload/observer": 12.0,
    "estimation/estimation_lane_change/snow/none": 11.7,
    "estimation/estimation_lane_change/payload/none": 11.4,
    "estimation/estimation_lane_change/ice/ekf": 11.2,
    "estimation/estimation_lane_change/payload/observer": 11.0,
    "estimation/estimation_lane_change/ice/none": 9.8,
    "estimation/estimation_lane_change/snow/observer": 9.8,
    "estimation/estimation_lane_change/ice/observer": 9.1,
    "estimation/estimation_turn90/ice/clairvoyant": 4.0,
    "estimation/estimation_turn90/snow/clairvoyant": 3.0,
    "estimation/estimation_lane_change/payload/clairvoyant": 2.9,
    "estimation/estimation_turn90/payload/clairvoyant": 2.2,
    "estimation/estimation_lane_change/ice/clairvoyant": 1.9,
    "estimation/estimation_lane_change/snow/clairvoyant": 1.7,
    "estimation/observability": 1.5,
}


def _cost(job: Job) -> float:
    return COSTS.get(job.key, 10.0)


# --- the jobs ---------------------------------------------------------------------------

def run_job(item: tuple[Job, str], inputs: list | None = None) -> tuple[Any, float]:
    """Run one job into the staging folder; return (what its report needs, seconds).

    ``item`` is (job, staging folder), ``inputs`` the returns of the jobs it needs
    (:attr:`Job.after`, in order): picklable, for the pool.
    """
    job, stage = item
    t0 = time.perf_counter()
    data = _RUNNERS[job.section](job, Path(stage), [d for d, _ in inputs or []])
    return data, time.perf_counter() - t0


def _paper_job(job: Job, stage: Path, inputs: list):
    from . import paper

    if job.name == "sensitivity":
        return paper.sensitivity()
    return getattr(paper, job.name)()


def _ocp_job(job: Job, stage: Path, inputs: list) -> dict:
    """One optimal-steering acceptance scenario: path figures, GIF and its table row."""
    from atvsteer.dynamics.animation import save_animation
    from atvsteer.ocp.plots import plot_ocp_controls, plot_ocp_path, solution_label

    from . import paper
    from .loader import load_scenario
    from .ocp_run import run_optimize

    name = job.name
    folder = stage / "ocp"
    folder.mkdir(exist_ok=True)
    s = load_scenario(paper.CASES / f"{name}.toml")
    pr, tr, r = run_optimize(s)
    sm = r.summary
    # a failed solve's figures say so (its last iterate is not a minimum)
    title = f"{name}: minimal {pr.objective_name}" + (
        "" if r.success else f" not found ({sm['solver_status']})")
    save_figure(plot_ocp_path(r, pr.path, pr.tolerance, title, patches=pr.patches),
                folder / f"{name}_path.png")
    save_figure(plot_ocp_controls(r, f"{name}: controls"), folder / f"{name}_controls.png")
    if r.resim is not None:
        label = f"{solution_label(r)} (re-simulated)"
        save_animation({label: r.resim}, {label: pr.vehicle}, folder / f"{name}.gif",
                       corridor=(pr.path, pr.tolerance), title=title)
    return {"scenario": name, "objective": pr.objective_name,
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
            "baseline_time_s": sm["baseline"]["time"]}


def _compare_job(job: Job, stage: Path, inputs: list):
    """Every layout of a comparison file steered optimally on one task.

    Into ``<section>/<case>/``: ``compare/<case>/``, the train's ``trains/<case>/``.
    """
    from . import paper
    from .compare_run import run_comparison, write_comparison

    run = run_comparison(paper.CASES / f"{job.name}.toml")
    folder = stage / job.section / job.name
    folder.mkdir(parents=True, exist_ok=True)
    write_comparison(folder, run, job.name)
    return run.comparison, run.problems


def _study_job(job: Job, stage: Path, inputs: list):
    """A shipped design study (``studies/<case>/``), or the co-design's summary."""
    from . import paper
    from .loader import load_scenario
    from .ocp_run import run_optimize
    from .study_run import load_study, run_study_folder

    if job.name == paper.CODESIGN_CASE:
        _, _, r = run_optimize(load_scenario(paper.CASES / f"{job.name}.toml"))
        return r.summary
    study = load_study(paper.CASES / f"{job.name}.toml")
    folder = stage / "studies" / job.name
    res = run_study_folder(study, folder, workers=1, timing=False)
    (folder / "study.sqlite").unlink()  # the table is study.csv; the database is a
    return study, res["rows"]  # run's working file


def _response_job(job: Job, stage: Path, inputs: list) -> str:
    """Steering response of the three layouts at full size (``response/``); its block."""
    from atvsteer.dynamics.response_plots import plot_layout_gains

    from . import paper, report
    from .linearize_run import run_linearize, write_linearize
    from .loader import load_scenario

    done = {}
    for layout, name in paper.RESPONSE_CASES.items():
        sweep = run_linearize(load_scenario(paper.CASES / f"{name}.toml"))
        folder = stage / "response" / layout
        folder.mkdir(parents=True, exist_ok=True)
        write_linearize(folder, sweep, name)
        done[layout] = sweep
    save_figure(plot_layout_gains(done, "Full size, straight running: steering response"),
                stage / "response" / "layouts.png")
    return report.response_report(done)  # python-control's models do not pickle


def _tracking_job(job: Job, stage: Path, inputs: list):
    """The lane change tracked on a slipperier terrain: its plan, or a chunk of samples.

    ``track_lane_change/plan``: the plan and the Monte Carlo tasks
    (:func:`.track_run.plan_samples`); ``.../samples/k``: the k-th :data:`CHUNK` of them
    (with ``--quick``, :data:`QUICK_SAMPLES` in all). The section's block writes the
    tables (``atvsteer track``'s :func:`.track_run.write_track_tables`).
    """
    from . import paper
    from .track_run import load_track, plan_samples, run_samples

    case, _, part = job.name.partition("/")
    if part == "plan":
        tj = load_track(paper.CASES / f"{case}.toml")
        if job.quick:
            tj = dataclasses.replace(tj, samples=tj.samples[:QUICK_SAMPLES],
                                     points=tj.points[:QUICK_SAMPLES])
        res, tasks = plan_samples(tj)
        return tj, res, tasks
    k = int(part.rsplit("/", 1)[1])
    return run_samples(inputs[0][2][k * CHUNK:(k + 1) * CHUNK])


def _closedloop_job(job: Job, stage: Path, inputs: list):
    """A closed-loop case's plan or sample chunk, or a piece of the robust profile."""
    from . import closedloop
    from .track_run import run_samples

    case, _, part = job.name.partition("/")
    if case == "robust":
        if part == "plan":
            return closedloop.robust_plan()
        if part == "check":
            return closedloop.robust_check(inputs[0])
        return closedloop.robust_trade(inputs[0], closedloop.TRADE_SHARES[int(
            part.rsplit("/", 1)[1])])
    if part == "plan":
        return closedloop.case_plan(case)
    k = int(part.rsplit("/", 1)[1])
    return run_samples(inputs[0][2][k * CLOSED_LOOP_CHUNK:(k + 1) * CLOSED_LOOP_CHUNK])


def _soil_job(job: Job, stage: Path, inputs: list):
    """A piece of the soft-ground section (``soil/``, :mod:`.soil`)."""
    from . import paper, soil

    folder = stage / "soil"
    folder.mkdir(parents=True, exist_ok=True)
    kind, _, rest = job.name.partition("/")
    if kind == "steady":
        return soil.steady_turns()
    if kind == "validation":
        return soil.validation()
    if kind == "mobility":
        preset, name = rest.split("/")
        return soil.reach_of(preset, name)
    if kind == "compare":
        from .compare_run import write_comparison

        task, name = rest.split("/")
        run = soil.comparison(task, name)
        sub = folder / "compare" / task / name
        sub.mkdir(parents=True, exist_ok=True)
        write_comparison(sub, run, f"{task} on {name}")
        return run
    from .study_run import load_study, run_study_folder

    study = load_study(paper.CASES / f"{soil.SOIL_STUDY}.toml")
    sfolder = folder / soil.SOIL_STUDY
    res = run_study_folder(study, sfolder, workers=1, timing=False)
    (sfolder / "study.sqlite").unlink()  # the table is study.csv
    return study, res["rows"]


def _slopes_job(job: Job, stage: Path, inputs: list):
    """A piece of the slopes section (``slopes/``, :mod:`.slopes`)."""
    from . import paper

    kind, _, rest = job.name.partition("/")
    if kind == "limits":
        from atvsteer.studies.sideslope import limits

        terrain, layout = rest.split("/")
        return limits(terrain, layout)
    from .compare_run import run_comparison, write_comparison

    run = run_comparison(paper.CASES / f"{rest}.toml")
    folder = stage / "slopes" / "compare" / rest
    folder.mkdir(parents=True, exist_ok=True)
    write_comparison(folder, run, rest)
    return run


def _estimation_job(job: Job, stage: Path, inputs: list):
    """A piece of the estimation section (``estimation/``, :mod:`.estimation`)."""
    from . import estimation

    if job.name == "observability":
        return estimation.observability_rows()
    case, ground, est = job.name.split("/")
    if est == "clairvoyant":
        return estimation.clairvoyant_piece(case, ground)
    return estimation.run_piece(case, ground, est, stage / "estimation" / case / ground / est)


def _mission_job(job: Job, stage: Path, inputs: list):
    """The mission's design (optimum, starting design, front) or its check study."""
    from . import paper
    from .mission_run import check_study, load_mission, run_design

    mj = load_mission(paper.CASES / f"{paper.MISSION_CASE}.toml")
    if job.name == "study":
        return check_study(mj)
    return run_design(mj, study=False)


_RUNNERS: dict[str, Callable[[Job, Path, list], Any]] = {
    "paper": _paper_job, "ocp": _ocp_job, "compare": _compare_job, "studies": _study_job,
    "response": _response_job, "tracking": _tracking_job, "closedloop": _closedloop_job,
    "soil": _soil_job, "mission": _mission_job, "trains": _compare_job,
    "slopes": _slopes_job, "estimation": _estimation_job}


# --- the report blocks ------------------------------------------------------------------

def _write_runs(path, runs: dict, columns):
    """Several runs in one table: a ``run`` column, the time and ``columns``."""
    from atvsteer.dynamics.io import write_rows

    write_rows(path, [{"run": name, "t": r.t[k], **{c: r[c][k] for c in columns}}
                      for name, r in runs.items() for k in range(len(r.t))],
               ["run", "t", *columns])


def _paper_block(out: Path, got: dict, quick: bool) -> str:
    """The paper's figures, their CSVs, claims.json and the report's first block."""
    from atvsteer.dynamics.io import write_rows

    from . import figures, paper, report
    from .steady_run import STEADY_COLUMNS

    d6, d7, d10, d11, d12 = (got[f"paper/{k}"] for k in _FIGURES)
    sens = got.get("paper/sensitivity", [])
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
    data = {k: got[f"paper/{k}"] for k in _FIGURES}
    claims = [c for d in data.values() for c in d["claims"]]
    write_json(out / "claims.json", {"claims": [c.__dict__ for c in claims]})
    return report.paper_report(data, sens, claims)


def _ocp_block(out: Path, got: dict, quick: bool) -> str:
    from atvsteer.dynamics.io import write_rows

    from . import paper, report

    rows = [got[f"ocp/{n}"] for n in paper.OCP_CASES]
    write_rows(out / "ocp" / "summary.csv", rows)
    return report.ocp_report(rows)


def _compare_block(out: Path, got: dict, quick: bool) -> str:
    from . import paper, report

    return report.compare_report({n: got[f"compare/{n}"] for n in paper.COMPARE_CASES})


def _train_block(out: Path, got: dict, quick: bool) -> str:
    from . import train
    from .output import save_figure

    comparisons = {n: got[f"trains/{n}"] for n in train.CASES}
    save_figure(train.plot_train_paths(comparisons), out / "trains" / "paths.png")
    return train.train_report(comparisons)


def _studies_block(out: Path, got: dict, quick: bool) -> str:
    from . import paper, report

    return report.study_report({n: got[f"studies/{n}"] for n in
                                [*paper.STUDY_CASES, paper.CODESIGN_CASE]})


def _samples(got: dict, section: str, case: str) -> list[dict]:
    """Every chunk's rows of a case's Monte Carlo."""
    prefix = f"{section}/{case}/samples/"
    return [r for k, v in got.items() if k.startswith(prefix) for r in v]


def _closedloop_block(out: Path, got: dict, quick: bool) -> str:
    from . import closedloop

    parts = []
    for case in closedloop.CASES:
        job, res, _ = got[f"closedloop/{case}/plan"]
        parts.append(closedloop.case_part(out, case, job, res,
                                          _samples(got, "closedloop", case)))
    trade = [got[f"closedloop/robust/trade/{k}"] for k in range(len(closedloop.TRADE_SHARES))]
    parts.append(closedloop.robust_part(out, got["closedloop/robust/plan"],
                                        got["closedloop/robust/check"], trade))
    return closedloop.closedloop_report(parts)


def _tracking_block(out: Path, got: dict, quick: bool) -> str:
    from . import paper, report
    from .track_run import track_run_of, write_track_tables

    tj, res, _ = got[f"tracking/{paper.TRACK_CASE}/plan"]
    run = track_run_of(tj, res, _samples(got, "tracking", paper.TRACK_CASE))
    folder = out / "tracking"
    folder.mkdir(parents=True, exist_ok=True)
    if run.success:
        write_track_tables(folder, run, f"{paper.TRACK_CASE}: mu0 = "
                           f"{tj.truth.vehicle.terrain.mu0:g} (planned at "
                           f"{tj.plan.vehicle.terrain.mu0:g})")
    return report.tracking_report({"job": tj, "result": run.result, "rows": run.rows,
                                   "summary": run.summary})


def _mission_block(out: Path, got: dict, quick: bool) -> str:
    """The mission's files (``atvsteer design``'s writer) and its part of the report."""
    from . import paper
    from .mission_run import design_report, write_design

    run = dataclasses.replace(got["mission/design"], study=got["mission/study"])
    write_design(out / "mission", run, timings=False)
    return ("\n## Mission design (`atvsteer design`)\n\n"
            f"`scenarios/cases/{paper.MISSION_CASE}.toml`, written by the command's own "
            "writer into `mission/` (each task's folder replays with `atvsteer replay`). "
            "The starting design is the paper's Table 1 vehicle.\n\n"
            + design_report(run, "mission"))


def _soil_block(out: Path, got: dict, quick: bool) -> str:
    from . import soil

    steady, edges = got["soil/steady"]
    reach = {}
    for p in soil.STEADY_SWEEPS:
        for s in soil.SOILS:
            reach.update(got[f"soil/mobility/{p}/{s}"])
    runs = {(t, s): got[f"soil/compare/{t}/{s}"] for t in soil.TASKS for s in soil.SOILS}
    studies = {soil.HARD_STUDY: got[f"studies/{soil.HARD_STUDY}"],
               soil.SOIL_STUDY: got[f"soil/{soil.SOIL_STUDY}"]}
    data = soil.write_section(out, steady, edges, reach, got["soil/validation"], runs,
                              studies)
    return soil.soil_report(data)


def _slopes_block(out: Path, got: dict, quick: bool) -> str:
    from . import slopes

    limit_runs = {(t, lay): got[f"slopes/limits/{t}/{lay}"] for t in slopes.TERRAINS
                  for lay in slopes.LAYOUTS}
    comparisons = {c: got[f"slopes/compare/{c}"] for c in slopes.COMPARE_CASES}
    return slopes.slopes_report(slopes.write_section(out, limit_runs, comparisons))


def _estimation_block(out: Path, got: dict, quick: bool) -> str:
    from . import estimation

    pieces, clair = {}, {}
    for name in estimation.job_names()[1:]:
        case, ground, est = name.split("/")
        if est == "clairvoyant":
            clair[(case, ground)] = got[f"estimation/{name}"]
        else:
            pieces[(case, ground, est)] = got[f"estimation/{name}"]
    return estimation.estimation_report(estimation.write_section(
        out, pieces, clair, got["estimation/observability"]))


_BLOCKS: dict[str, Callable[[Path, dict, bool], str]] = {
    "paper": _paper_block, "ocp": _ocp_block, "compare": _compare_block,
    "studies": _studies_block, "response": lambda out, got, q: got["response/layouts"],
    "tracking": _tracking_block,
    "closedloop": _closedloop_block, "soil": _soil_block, "mission": _mission_block,
    "trains": _train_block, "slopes": _slopes_block, "estimation": _estimation_block}


def _marked(name: str, text: str) -> str:
    return f"<!-- atvsteer:section {name} -->\n{text}<!-- atvsteer:end {name} -->\n"


def _blocks_of(readme: str) -> dict[str, str]:
    """The marked blocks of an earlier ``README.md`` (name -> block with its markers)."""
    pattern = r"<!-- atvsteer:section (\w+) -->\n.*?<!-- atvsteer:end \1 -->\n"
    return {m.group(1): m.group(0) for m in re.finditer(pattern, readme, flags=re.S)}


# --- the run ----------------------------------------------------------------------------

def _schedule(jobs: list[Job]) -> list[int]:
    """The order the pool takes the jobs in: by the longest chain of costs each starts.

    A job's rank is its cost plus the largest rank of the jobs that need it (a plan
    before its Monte Carlo chunks, and before the long jobs that do not wait); every job
    then comes after the jobs it needs. Ties keep the jobs' own order.
    """
    keys = {j.key: k for k, j in enumerate(jobs)}
    users: dict[int, list[int]] = {k: [] for k in range(len(jobs))}
    for k, j in enumerate(jobs):
        for a in j.after:
            users[keys[a]].append(k)
    rank: dict[int, float] = {}

    def rank_of(k: int) -> float:
        if k not in rank:
            rank[k] = _cost(jobs[k]) + max((rank_of(u) for u in users[k]), default=0.0)
        return rank[k]

    return sorted(range(len(jobs)), key=lambda k: -rank_of(k))


def reproduce(out_dir, quick: bool = False, only: str | None = None,
              workers: int | None = None,
              progress: Callable[[float, float, list[str]], object] | None = None,
              timings: dict[str, float] | None = None) -> list:
    """Run the reproduction into ``out_dir`` (staged, then moved); return the paper's claims.

    Parameters
    ----------
    out_dir : path-like
        The output folder (``results``).
    quick : bool
        Only the paper's figures (no sensitivity study), the steering response and the
        tracking example with :data:`QUICK_SAMPLES` Monte Carlo samples.
    only : str, optional
        One section (:func:`section_names`) to remake in an earlier full reproduction in
        ``out_dir``: its files and its block of ``README.md``; the rest is kept.
    workers : int, optional
        Worker processes (default: one per core this process may use; 1 runs every job
        in this process).
    progress : callable, optional
        ``progress(done, total, running)``: the measured cost (s, :data:`COSTS`) done and
        in all, and the keys of the jobs under way, after each job.
    timings : dict, optional
        Receives each job's wall time in its process, s, by key.

    Raises
    ------
    ScenarioError
        ``only`` names no section, or ``out_dir`` holds no earlier reproduction to
        update (one line).
    """
    from atvsteer.dynamics.codegen import policy_set
    from atvsteer.studies.runner import pool_graph

    from . import paper

    out = Path(out_dir)
    note_input(paper.CASES)  # every case is read from there
    check_output_place(out)
    if only is not None and only not in section_names():
        raise ScenarioError(f"--only {only}: allowed are {', '.join(section_names())}")
    old: dict[str, str] = {}
    if only is not None:
        readme = out / "README.md"
        old = _blocks_of(readme.read_text()) if readme.is_file() else {}
        # the section run may be new (a block the earlier report lacks); every other one
        # must be there to be kept
        missing = [s for s in section_names() if s not in old and s != only]
        if missing:
            raise ScenarioError(f"--only {only}: {readme} holds no earlier full reproduction "
                                f"(no block for {missing[0]!r}); run 'atvsteer reproduce' "
                                "without --only first")
    sections = [s for s in SECTIONS if only is None or s.name == only]
    if quick:
        sections = [s for s in sections if jobs_of(s.name, quick=True)]
    jobs = [j for s in sections for j in jobs_of(s.name, quick)]
    needed = {k for s in sections for k in s.needs()}
    jobs += [j for s in SECTIONS for j in jobs_of(s.name)
             if j.key in needed and j.key not in {i.key for i in jobs}]
    order = _schedule(jobs)
    n = workers if workers is not None else len(os.sched_getaffinity(0))
    n = max(1, min(n, len(jobs)))
    total = sum(_cost(j) for j in jobs)
    owns = None if only is None else (lambda rel: rel == "README.md"
                                      or _section(only).owns(rel))
    got: dict[str, Any] = {}
    # a batch that meets each structure many times: every library it lacks is compiled
    # at once, optimised, by one worker, instead of quickly now and again in the background
    with staged_output(out, owns=owns) as stage, policy_set("now"):
        todo = [(jobs[k], str(stage)) for k in order]
        place = {j.key: k for k, (j, _) in enumerate(todo)}
        after = [[place[a] for a in j.after] for j, _ in todo]
        done, finished = 0.0, set[int]()

        def running() -> list[str]:  # what pool_graph has started: the first ready ones
            return [todo[k][0].key for k in range(len(todo)) if k not in finished
                    and set(after[k]) <= finished][:n]

        if progress is not None:
            progress(0.0, total, running())
        for idx, (data, seconds) in pool_graph(run_job, todo, after, n):
            job = todo[idx][0]
            got[job.key] = data
            if timings is not None:
                timings[job.key] = seconds
            finished.add(idx)
            # the last one ends exactly at the total (summed in another order, the costs
            # done could pass it by a rounding: a bar past 100 %, a negative time left)
            done = total if len(finished) == len(todo) else min(done + _cost(job), total)
            if progress is not None:
                progress(done, total, running())
        blocks = dict(old)
        for s in sections:
            blocks[s.name] = _marked(s.name, _BLOCKS[s.name](stage, got, quick))
        (stage / "README.md").write_text("".join(blocks[s.name] for s in SECTIONS
                                                 if s.name in blocks))
    if only not in (None, "paper"):
        return []
    return [c for k in _FIGURES for c in got[f"paper/{k}"]["claims"]]


def cmd_reproduce(args) -> int:
    """Entry of ``atvsteer reproduce``."""
    from .console import progress_bar

    only = getattr(args, "only", None)
    bars: list = []  # made at the first progress, after the input is checked

    def progress(done: float, total: float, running: list[str]) -> None:
        if not bars:
            bars.append(progress_bar(total=total, desc="reproduce", leave=False,
                                     smoothing=0.0, bar_format="{desc}: {percentage:3.0f}%|"
                                     "{bar}| {elapsed} elapsed, {remaining} left{postfix}"))
        bar = bars[0]
        bar.update(done - bar.n)  # the rate, and so the time left, of the costs done
        bar.set_postfix_str(", ".join(running)[:60])

    try:
        claims = reproduce(args.out, quick=getattr(args, "quick", False), only=only,
                           workers=getattr(args, "workers", None), progress=progress)
    finally:
        for bar in bars:
            bar.close()
    if only not in (None, "paper"):
        print(f"wrote {args.out}: section {only} remade (its files and its part of README.md)")
        return 0
    n_no = sum(not c.holds for c in claims)
    print(f"wrote {args.out}: {len(claims)} claims of the paper measured, {n_no} known "
          "difference(s) (see README.md there)")
    return 0
