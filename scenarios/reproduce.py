"""``atvsteer reproduce --out results``: the paper's figures, every example and the report.

The work is cut into *jobs* (:class:`Job`: a paper figure, an optimal-steering case, a
comparison, a study, a soil sweep, a closed-loop case, ...), each a deterministic
function of its inputs that writes its own files into the staging folder and returns
what its section's report needs. The jobs run on every core through the studies'
process pool (:func:`atvsteer.studies.runner.pool_map`), longest first, or one after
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
    """

    section: str
    name: str
    quick: bool = False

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
            Section("soil", "soil"))


def section_names() -> tuple[str, ...]:
    """The names ``--only`` takes."""
    return tuple(s.name for s in SECTIONS)


def _section(name: str) -> Section:
    return next(s for s in SECTIONS if s.name == name)


_FIGURES = ("fig06", "fig07_08", "fig10", "fig11", "fig12")


def jobs_of(section: str, quick: bool = False) -> list[Job]:
    """The jobs of a section (``quick``: those of ``--quick`` only)."""
    from . import closedloop, paper, soil

    if section == "paper":
        names = [*_FIGURES, "sensitivity"]
    elif section == "ocp":
        names = list(paper.OCP_CASES)
    elif section == "compare":
        names = list(paper.COMPARE_CASES)
    elif section == "studies":
        names = [*paper.STUDY_CASES, paper.CODESIGN_CASE]
    elif section == "response":
        names = ["layouts"]
    elif section == "tracking":
        names = [paper.TRACK_CASE]
    elif section == "closedloop":
        names = [*closedloop.CASES, "robust"]
    elif section == "soil":
        names = ["steady", "validation", soil.SOIL_STUDY]
        names += [f"mobility/{p}/{s}" for p in soil.STEADY_SWEEPS for s in soil.SOILS]
        names += [f"compare/{t}/{s}" for t in soil.TASKS for s in soil.SOILS]
    else:
        raise ValueError(f"section {section!r}: allowed are {', '.join(section_names())}")
    quick_sections = {"paper": set(_FIGURES), "response": {"layouts"},
                      "tracking": {paper.TRACK_CASE}}
    jobs = [Job(section, n, quick and n in quick_sections.get(section, ())) for n in names]
    return [j for j in jobs if j.quick] if quick else jobs


#: Measured cost of each job, seconds (one job at a time on a 2-core machine, a warm
#: compile cache; ``python benchmarks/bench_reproduce.py`` measures them): the order the
#: pool takes them in (longest first) and the time left. A job missing here counts 10 s.
COSTS: dict[str, float] = {}


def _cost(job: Job) -> float:
    return COSTS.get(job.key, 10.0)


# --- the jobs ---------------------------------------------------------------------------

def run_job(item: tuple[Job, str]) -> tuple[Any, float]:
    """Run one job into the staging folder; return (what its report needs, seconds).

    ``item`` is (job, staging folder): picklable, for the pool.
    """
    job, stage = item
    t0 = time.perf_counter()
    data = _RUNNERS[job.section](job, Path(stage))
    return data, time.perf_counter() - t0


def _paper_job(job: Job, stage: Path):
    from . import paper

    if job.name == "sensitivity":
        return paper.sensitivity()
    return getattr(paper, job.name)()


def _ocp_job(job: Job, stage: Path) -> dict:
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


def _compare_job(job: Job, stage: Path):
    """Every layout steered optimally on one task (``compare/<case>/``)."""
    from . import paper
    from .compare_run import run_comparison, write_comparison

    run = run_comparison(paper.CASES / f"{job.name}.toml")
    folder = stage / "compare" / job.name
    folder.mkdir(parents=True, exist_ok=True)
    write_comparison(folder, run, job.name)
    return run.comparison, run.problems


def _study_job(job: Job, stage: Path):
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


def _response_job(job: Job, stage: Path) -> str:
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


def _tracking_job(job: Job, stage: Path) -> str:
    """The lane change tracked on a slipperier terrain, and its Monte Carlo; its block.

    The run and the tables of ``atvsteer track`` (:func:`.track_run.run_track`,
    :func:`.track_run.write_track_tables`); the command's other files (time series,
    gains, the planning solve, ``summary.json``) hold wall times and paths, so that a
    rerun would not give the same files, and are left out of ``results/``.
    """
    from atvsteer.studies.robustness import STORE_NAME

    from . import paper, report
    from .track_run import load_track, run_track, write_track_tables

    tj = load_track(paper.CASES / f"{paper.TRACK_CASE}.toml")
    if job.quick:
        tj = dataclasses.replace(tj, samples=tj.samples[:QUICK_SAMPLES],
                                 points=tj.points[:QUICK_SAMPLES])
    folder = stage / "tracking"
    folder.mkdir(parents=True, exist_ok=True)
    run = run_track(tj, folder, workers=1)
    if (folder / STORE_NAME).exists():
        (folder / STORE_NAME).unlink()  # a working file of the run, not a result
    if run.success:
        write_track_tables(folder, run, f"{paper.TRACK_CASE}: mu0 = "
                           f"{tj.truth.vehicle.terrain.mu0:g} (planned at "
                           f"{tj.plan.vehicle.terrain.mu0:g})")
    return report.tracking_report({"job": tj, "result": run.result, "rows": run.rows,
                                   "summary": run.summary})


def _closedloop_job(job: Job, stage: Path) -> str:
    """A closed-loop case or the robust profile (``closedloop/``); its part of the block."""
    from . import closedloop

    if job.name == "robust":
        return closedloop.robust_part(stage)
    return closedloop.case_part(stage, job.name)


def _soil_job(job: Job, stage: Path):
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


_RUNNERS: dict[str, Callable[[Job, Path], Any]] = {
    "paper": _paper_job, "ocp": _ocp_job, "compare": _compare_job, "studies": _study_job,
    "response": _response_job, "tracking": _tracking_job, "closedloop": _closedloop_job,
    "soil": _soil_job}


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


def _studies_block(out: Path, got: dict, quick: bool) -> str:
    from . import paper, report

    return report.study_report({n: got[f"studies/{n}"] for n in
                                [*paper.STUDY_CASES, paper.CODESIGN_CASE]})


def _closedloop_block(out: Path, got: dict, quick: bool) -> str:
    from . import closedloop

    return closedloop.closedloop_report([got[f"closedloop/{n}"] for n in
                                         [*closedloop.CASES, "robust"]])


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


_BLOCKS: dict[str, Callable[[Path, dict, bool], str]] = {
    "paper": _paper_block, "ocp": _ocp_block, "compare": _compare_block,
    "studies": _studies_block, "response": lambda out, got, q: got["response/layouts"],
    "tracking": lambda out, got, q: next(v for k, v in got.items() if k.startswith(
        "tracking/")),
    "closedloop": _closedloop_block, "soil": _soil_block}


def _marked(name: str, text: str) -> str:
    return f"<!-- atvsteer:section {name} -->\n{text}<!-- atvsteer:end {name} -->\n"


def _blocks_of(readme: str) -> dict[str, str]:
    """The marked blocks of an earlier ``README.md`` (name -> block with its markers)."""
    pattern = r"<!-- atvsteer:section (\w+) -->\n.*?<!-- atvsteer:end \1 -->\n"
    return {m.group(1): m.group(0) for m in re.finditer(pattern, readme, flags=re.S)}


# --- the run ----------------------------------------------------------------------------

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
    from atvsteer.studies.runner import pool_map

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
        missing = [s for s in section_names() if s not in old]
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
    order = sorted(range(len(jobs)), key=lambda k: -_cost(jobs[k]))  # longest first
    n = workers if workers is not None else len(os.sched_getaffinity(0))
    n = max(1, min(n, len(jobs)))
    total = sum(_cost(j) for j in jobs)
    owns = None if only is None else (lambda rel: rel == "README.md"
                                      or _section(only).owns(rel))
    got: dict[str, Any] = {}
    with staged_output(out, owns=owns) as stage:
        todo = [(jobs[k], str(stage)) for k in order]
        done, finished = 0.0, set()
        if progress is not None:
            progress(0.0, total, [j.key for j, _ in todo[:n]])
        for idx, (data, seconds) in pool_map(run_job, todo, n):
            job = todo[idx][0]
            got[job.key] = data
            if timings is not None:
                timings[job.key] = seconds
            finished.add(idx)
            done += _cost(job)
            if progress is not None:
                running = [todo[k][0].key for k in range(len(todo)) if k not in finished][:n]
                progress(done, total, running)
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
    bar = progress_bar(total=1.0, desc="reproduce", leave=False, smoothing=0.0,
                       bar_format="{desc}: {percentage:3.0f}%|{bar}| {elapsed} elapsed, "
                       "{remaining} left{postfix}")

    def progress(done: float, total: float, running: list[str]) -> None:
        bar.total = total
        bar.update(done - bar.n)  # the rate, and so the time left, of the costs done
        bar.set_postfix_str(", ".join(running)[:60])

    try:
        claims = reproduce(args.out, quick=getattr(args, "quick", False), only=only,
                           workers=getattr(args, "workers", None), progress=progress)
    finally:
        bar.close()
    if only not in (None, "paper"):
        print(f"wrote {args.out}: section {only} remade (its files and its part of README.md)")
        return 0
    n_no = sum(not c.holds for c in claims)
    print(f"wrote {args.out}: {len(claims)} claims of the paper measured, {n_no} known "
          "difference(s) (see README.md there)")
    return 0
