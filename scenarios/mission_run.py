"""``atvsteer design MISSION --out DIR``: a mission file, its design run and its files.

A mission file (TOML):

```toml
name = "duty"
[vehicle]                          # the vehicle of the inline tasks (a scenario's keys)
layout = "articulated"
preset = "full_size"
[[tasks]]
name = "lane_change"
scenario = "cases/ocp_lane_change_slip.toml"   # a scenario file (relative to this one),
weight = 2.0                                   # its vehicle, path, ground and [ocp]
[tasks.set]                                    # optional: keys of that scenario set
"ocp.intervals" = 60
[[tasks]]
name = "snow_turn"                  # an inline task: the mission's [vehicle] and
weight = 1.0                        # speed, path, ocp and terrain tables of its own
speed = 1.0
path = { kind = "turn90", radius = 12.0 }
ocp = { objective = "slip", tolerance = 0.1, intervals = 60 }
terrain = { preset = "snow" }
[design]                            # co-design keys of the tasks' vehicles, and the
"joint.front_to_joint" = { min = 2.5, max = 3.7 }        # start: the vehicle's value
"steering.torque_max" = { min = 5000.0, max = 40000.0 }  # N m, start: max
"steering.rate_max" = { min = 2.0, max = 20.0 }          # deg/s, start: max
[limits]                            # upper limits: a number, or {max = ..., tasks = [...]}
peak_sprocket_force = 6000.0        # N, every task (also peak_steering_torque in N m,
mass = 11500.0                      # peak_sinkage in m); the vehicle's total mass, kg
[pareto]                            # optional: the front of the objective against
second = "steering.torque_max"      # a design variable or "mass", at these values
values = [30000.0, 20000.0, 15000.0]  # (or points = 5: from the optimum to its min)
[check]
study_samples = 10                  # a Latin hypercube of the design, each point with
                                    # every task's optimal steering (0: none)
```

Every task is validated as a scenario file is (its errors prefixed with the task's name),
and every value of the mission before any work starts (one line, exit status 2).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Annotated, Any

import pydantic
from pydantic import BaseModel, ConfigDict, Field, Strict

from .errors import ScenarioError, validation_line
from .loader import parse_scenario, read_toml, refuse_unread

__all__ = ["MissionSpec", "MissionJob", "DesignRun", "load_mission", "run_design",
           "check_study", "write_design", "design_report", "DESIGN_METHODS"]

_F = ConfigDict(extra="forbid")
Real = Annotated[float, Strict(), Field(allow_inf_nan=False)]

#: How the design is optimised: one joint NLP, or the decomposition (outer design,
#: inner task solves on a pool). The joint NLP is the default: on the README's mission
#: it was the faster (benchmarks/bench_mission.py; docs/guide/mission.md).
DESIGN_METHODS = ("joint", "decomposition")


class _TaskSpec(BaseModel):
    model_config = _F
    name: Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")]
    weight: Annotated[float, Field(allow_inf_nan=True)] = 1.0
    scenario: str | None = None
    set: dict[str, Any] = {}
    speed: Real | None = None
    path: dict[str, Any] | None = None
    ocp: dict[str, Any] | None = None
    terrain: dict[str, Any] | None = None
    # the task's ground geometry (docs/model.md section 4a): a slope, a height map
    ground: dict[str, Any] | None = None


class _Var(BaseModel):
    model_config = _F
    min: Real
    max: Real
    start: Real | None = None


class _Lim(BaseModel):
    model_config = _F
    max: Real
    tasks: list[str] = []


class _Pareto(BaseModel):
    model_config = _F
    second: str
    values: Annotated[list[Real], Field(min_length=1, max_length=50)] | None = None
    points: Annotated[int, Strict(), Field(ge=2, le=50)] | None = None


class _Check(BaseModel):
    model_config = _F
    study_samples: Annotated[int, Strict(), Field(ge=0, le=500)] = 10
    seed: Annotated[int, Strict(), Field(ge=0)] = 0


class MissionSpec(BaseModel):
    """The content of a mission file (see the module docstring)."""

    model_config = _F
    name: str | None = None
    description: str | None = None
    vehicle: dict[str, Any] = {}
    tasks: Annotated[list[_TaskSpec], Field(min_length=1, max_length=20)]
    design: dict[str, _Var] = {}
    limits: dict[str, Real | _Lim] = {}
    pareto: _Pareto | None = None
    check: _Check = _Check()


@dataclasses.dataclass
class MissionJob:
    """A validated mission file: the library's :class:`~ocp.mission.Mission` and more.

    Attributes
    ----------
    mission : Mission
    scenarios : dict
        Task name -> its scenario as a plain dict (what ``replay`` reads, the design
        applied when written).
    spec : MissionSpec
    source : str
    """

    mission: Any
    scenarios: dict
    spec: MissionSpec
    source: str

    @property
    def name(self) -> str:
        """The mission's name (the file stem unless the file sets ``name``)."""
        return self.spec.name or Path(self.source).stem


def _task_scenario(spec: MissionSpec, t: _TaskSpec, folder: Path, src: str) -> dict:
    """A task's scenario as a dict: its file's (with ``set``) or the inline tables."""
    from atvsteer.studies.design import apply_point

    if t.scenario is not None:
        data = read_toml(folder / t.scenario)
        for key in ("path", "ocp", "terrain", "ground"):
            if getattr(t, key) is not None:
                data[key] = getattr(t, key)
        if t.speed is not None:
            data["speed"] = t.speed
    else:
        if not spec.vehicle:
            raise ScenarioError(f"{src}: tasks.{t.name}: no scenario file and no [vehicle] "
                                "table for an inline task")
        data = {**spec.vehicle}
        for key in ("path", "ocp", "terrain", "ground"):
            if getattr(t, key) is not None:
                data[key] = getattr(t, key)
        if t.speed is not None:
            data["speed"] = t.speed
    data.pop("name", None)
    return apply_point(data, t.set)


#: The units a mission file gives a sizing key in, and the factor to SI.
_SIZING_UNITS = {"steering.rate_max": ("deg/s", math.pi / 180), "steering.torque_max": ("N m",
                                                                                        1.0)}


def load_mission(path) -> MissionJob:
    """Read and validate a mission file and every task (one line, exit 2, on bad input).

    Raises
    ------
    ScenarioError
        One line naming the task, key or value.
    """
    from atvsteer.dynamics.params import vehicle_with
    from atvsteer.ocp.mission import (
        LIMIT_METRICS,
        SIZING_KEYS,
        DesignVariable,
        Limit,
        Mission,
        MissionError,
        Task,
        task_keys,
    )
    from atvsteer.ocp.problem import design_target
    from atvsteer.ocp.transcription import design_value

    from .ocp_run import problem_from_scenario

    path = Path(path)
    src = str(path)
    data = read_toml(path)
    try:
        spec = MissionSpec.model_validate(data)
    except pydantic.ValidationError as err:
        raise ScenarioError(f"{src}: {validation_line(err)}") from None
    names = [t.name for t in spec.tasks]
    dup = next((n for k, n in enumerate(names) if n in names[:k]), None)
    if dup is not None:
        raise ScenarioError(f"{src}: tasks: two tasks are named {dup!r}")
    tasks, scenarios = [], {}
    for t in spec.tasks:
        where = f"{src}: tasks.{t.name}"
        if not (math.isfinite(t.weight) and t.weight >= 0):
            raise ScenarioError(f"{where}.weight = {t.weight!r}: must be a finite number >= 0")
        try:
            scen = _task_scenario(spec, t, path.parent, src)
            s = parse_scenario(scen, f"{t.name}")
            refuse_unread(s, "optimize")
            if s.doc.design:
                raise ScenarioError(f"{t.name}: design: a task's design is the mission's "
                                    "[design]; remove its own")
            pr, tr, _ = problem_from_scenario(s)
        except ScenarioError as err:
            msg = str(err)
            raise ScenarioError(msg if msg.startswith(src) else f"{where}: {msg}") from None
        tasks.append(Task(t.name, pr, float(t.weight), tr))
        scenarios[t.name] = scen
    design = []
    for key, v in spec.design.items():
        where = f"{src}: design.{key}"
        if key in SIZING_KEYS:
            unit, factor = _SIZING_UNITS[key]
            start = v.start if v.start is not None else v.max
            vals = (v.min * factor, v.max * factor, start * factor)
        else:
            owner = None
            for task in tasks:
                try:
                    design_target(task.problem.vehicle, key)
                    owner = task
                    break
                except ValueError:
                    continue
            if owner is None:
                why = "unknown key"
                try:
                    design_target(tasks[0].problem.vehicle, key)
                except ValueError as err:
                    why = str(err).removeprefix(f"design.{key}: ")
                raise ScenarioError(f"{where}: no task's vehicle has it ({why})")
            start = v.start if v.start is not None else design_value(
                owner.problem.vehicle, key)
            vals = (v.min, v.max, start)
        try:
            design.append(DesignVariable(key, *vals))
        except MissionError as err:
            raise ScenarioError(f"{src}: {err}") from None
    limits = []
    for metric, given in spec.limits.items():
        if metric not in LIMIT_METRICS:
            raise ScenarioError(f"{src}: limits.{metric}: allowed are "
                                f"{', '.join(LIMIT_METRICS)}")
        lim = given if isinstance(given, _Lim) else _Lim(max=given)
        try:
            limits.append(Limit(metric, lim.max, tuple(lim.tasks)))
        except MissionError as err:
            raise ScenarioError(f"{src}: {err}") from None
    try:
        mission = Mission(tuple(tasks), tuple(design), tuple(limits))
    except MissionError as err:
        raise ScenarioError(f"{src}: {err}") from None
    for task in tasks:  # every co-design key must be valid on every task that has it
        for key in task_keys(task, mission.design):
            dv = mission.variable(key)
            try:
                for value in (dv.lower, dv.upper, dv.start):  # type: ignore[union-attr]
                    vehicle_with(task.problem.vehicle, {key: value})
            except ValueError as err:
                raise ScenarioError(f"{src}: design.{key}: {err} (task {task.name})") from None
    if spec.pareto is not None:
        p = spec.pareto
        if p.second != "mass" and mission.variable(p.second) is None:
            raise ScenarioError(f"{src}: pareto.second = {p.second!r}: a design variable of "
                                "the mission or 'mass'")
        if (p.values is None) == (p.points is None):
            raise ScenarioError(f"{src}: pareto: give values = [...] or points = N (one)")
        if p.second == "mass" and not any(k.endswith(".mass") for k in spec.design):
            raise ScenarioError(f"{src}: pareto.second = 'mass': no unit's mass is a design "
                                "variable, so the mass cannot move")
    return MissionJob(mission, scenarios, spec, src)


def _pareto_values(job: MissionJob, result) -> list[float]:
    """The second objective's bounds of the front: given, or from the optimum down."""
    p = job.spec.pareto
    assert p is not None
    if p.values is not None:
        factor = _SIZING_UNITS.get(p.second, ("", 1.0))[1]
        return [v * factor for v in p.values]
    if p.second == "mass":
        units = job.mission.tasks[0].problem.vehicle.units
        hi = sum(result.design.get(f"{u}.mass", job.mission.tasks[0].problem.vehicle.unit(
            u).mass) for u in units)
        lo = 0.0
        for u in units:
            dv = job.mission.variable(f"{u}.mass")
            lo += dv.lower if dv is not None else job.mission.tasks[0].problem.vehicle.unit(
                u).mass
    else:
        hi = result.design[p.second]
        dv = job.mission.variable(p.second)
        assert dv is not None  # load_mission checked it
        lo = dv.lower
    import numpy as np

    n = p.points or 2
    return [float(v) for v in np.linspace(hi, lo, n + 1)[1:]]


@dataclasses.dataclass
class DesignRun:
    """What ``atvsteer design`` computed (its writer :func:`write_design` takes it)."""

    job: MissionJob
    result: Any
    method: str
    front: list
    study: list


def check_study(job: MissionJob, joint=None, start=None, progress=None) -> list[dict]:
    """The check study: a Latin hypercube of the design, every task steered optimally.

    ``[check] study_samples`` points (seed ``[check] seed``), each the mission's
    objective at that design held (:func:`~ocp.mission.objective_at`; nan where a
    task cannot be done), on ``joint`` (the design run's NLP; :func:`~ocp.mission.prepare`
    makes one if None) from ``start``'s solution if given, else from the baselines.
    """
    from atvsteer.ocp.mission import objective_at, prepare
    from atvsteer.studies.design import Design

    say = progress or (lambda stage: None)
    mission, n = job.mission, job.spec.check.study_samples
    if not (n and mission.design):
        return []
    if joint is None:
        joint = prepare(mission, progress=say)
    d = Design("lhs", {dv.key: [dv.lower, dv.upper] for dv in mission.design}, n,
               job.spec.check.seed)
    out = []
    for k, point in enumerate(d.points()):
        say(f"check study: point {k + 1} of {n}")
        out.append({"point": point, "objective": objective_at(joint, point, start)})
    return out


def run_design(job: MissionJob, method: str = "joint", workers: int = 1,
               dask: str | None = None, progress=None, study: bool = True) -> DesignRun:
    """Optimise the mission's design; its Pareto front and the check study.

    ``method``: one of :data:`DESIGN_METHODS`; ``workers``/``dask``: where the
    decomposition's task solves run. The starting design, the front and the study's
    points are solved on the joint NLP with the design held or bounded
    (:func:`~ocp.mission.objective_at`, :func:`~ocp.mission.pareto`); ``study=False``
    leaves the check study out (:func:`check_study` runs it apart: ``reproduce`` runs it
    beside the design). The returned run holds no CasADi object (it pickles).
    """
    from atvsteer.ocp.mission import objective_at, pareto, prepare, solve_mission
    from atvsteer.studies.mission import solve_decomposed
    from atvsteer.studies.runner import dask_client

    say = progress or (lambda stage: None)
    mission = job.mission
    second = job.spec.pareto.second if job.spec.pareto else None
    start = None  # the joint NLP's optimum (the front starts from it)
    if method == "decomposition":
        with dask_client(dask) as client:
            res = solve_decomposed(mission, workers=workers, client=client, progress=say)
        if second:  # the front is the joint NLP's, from its own optimum
            start = solve_mission(mission, second=second, resimulate=False, progress=say)
            joint = start.joint
        else:
            joint = prepare(mission, progress=say) if mission.design else None
    else:
        res = start = solve_mission(mission, second=second, progress=say)
        joint = res.joint
    if mission.design and joint is not None:
        say("the starting design with every task's own optimal steering")
        res.objective_start = objective_at(joint, {dv.key: dv.start for dv in mission.design},
                                           start)
    front = []
    if job.spec.pareto is not None and start is not None and start.success:
        front = pareto(joint, mission, start, _pareto_values(job, res), progress=say)
    points = check_study(job, joint, start, say) if study and joint is not None else []
    for r in (res, start, *front):
        if r is not None:
            r.joint = None  # CasADi's objects stay here: the run pickles
    return DesignRun(job, res, method, front, points)


def _task_scenario_at(job: MissionJob, name: str, design: dict) -> dict:
    """A task's scenario with the optimal design applied (what ``replay`` reads)."""
    from atvsteer.ocp.mission import task_keys
    from atvsteer.studies.design import apply_point

    task = next(t for t in job.mission.tasks if t.name == name)
    point = {k: design[k] for k in task_keys(task, job.mission.design)}
    scen = apply_point(job.scenarios[name], point)
    if "steering.rate_max" in design and task.problem.spec.rated_controls(task.problem):
        scen = apply_point(scen, {"ocp.rate_max": math.degrees(design["steering.rate_max"])})
    return scen


def _peak_steering(job: MissionJob, name: str, result) -> float:
    """A task's peak |steering torque| in its re-simulation, N m (nan without one).

    The mission bounds the steering torque at the NLP's stage points; between them the
    re-simulated torque can exceed a rating by the transcription's error (the figure
    of ``docs/guide/mission.md``), so the file states both.
    """
    import numpy as np

    from atvsteer.dynamics.model import build_model
    from atvsteer.dynamics.params import vehicle_with
    from atvsteer.ocp.mission import task_keys

    task = next(t for t in job.mission.tasks if t.name == name)
    if result.resim is None:
        return math.nan
    design = result.summary["design"] or {}
    model = build_model(vehicle_with(task.problem.vehicle, {
        k: design[k] for k in task_keys(task, job.mission.design) if k in design}))
    par = dict(zip(model.param_names, np.asarray(model.p_value()).ravel(), strict=True))
    torques = task.problem.spec.steering_torques(result.resim.columns.__getitem__,
                                                 par.__getitem__)
    return float(max(np.max(np.abs(t)) for t in torques))


def _without_walls(value):
    """``value`` without the entries that hold wall times (keys with ``wall`` in them)."""
    if isinstance(value, dict):
        return {k: _without_walls(v) for k, v in value.items() if "wall" not in str(k)}
    if isinstance(value, list):
        return [_without_walls(v) for v in value]
    return value


def write_design(out: Path, run: DesignRun, timings: bool = True) -> None:
    """The files of a design run into ``out`` (the command and ``reproduce`` call this).

    ``design.json``, ``design.md``, ``tasks/<name>/`` (the files of ``optimize``:
    ``replay`` plays each back), ``pareto.csv`` and ``pareto.png`` with a front,
    ``study.csv`` with the check study, ``design.png`` (the sensitivities and the tasks'
    shares). ``timings=False`` leaves the wall times out of the JSON files (what
    ``reproduce`` writes: a rerun gives the same files).
    """
    from atvsteer.dynamics.io import to_jsonable, write_rows

    from .output import save_figure, write_json

    res, job = run.result, run.job
    for name, r in res.tasks.items():
        folder = out / "tasks" / name
        folder.mkdir(parents=True, exist_ok=True)
        r.save(folder, nlp=False, summary=timings)
        if not timings:
            (folder / "summary.json").write_text(json.dumps(_without_walls(to_jsonable(
                r.summary)), indent=2, allow_nan=False) + "\n")
        (folder / "scenario.json").write_text(json.dumps(to_jsonable(
            _task_scenario_at(job, name, res.design)), indent=2) + "\n")
    best = min((s for s in run.study if math.isfinite(s["objective"])),
               key=lambda s: s["objective"], default=None)
    write_json(out / "design.json", {
        "mission": job.name, "method": run.method, "success": res.success,
        "status": res.status, "design": res.design, "start": res.start,
        "objective": res.objective, "objective_start": res.objective_start,
        "study_best": best, "shares": res.shares, "limits": res.limits,
        "sensitivities": res.sensitivities,
        "solver": {k: v for k, v in res.solver.items() if timings or "wall" not in k},
        "tasks": {n: {"success": r.success, "status": r.summary["status"],
                      "weight": next(t.weight for t in job.mission.tasks if t.name == n),
                      "objective": r.summary["objective"]["value_nlp"],
                      "slip_energy_J": r.summary["slip_energy_J"],
                      "peak_sprocket_force_N": r.summary["peak_sprocket_force_N"],
                      "peak_steering_torque_Nm": _peak_steering(job, n, r),
                      "resim_error_m": r.summary["resim_error_m"]}
                  for n, r in res.tasks.items()}})
    if run.front:
        second = job.spec.pareto.second  # type: ignore[union-attr]
        rows = [{"second": f.solver.get("second"), "objective": f.objective,
                 "success": f.success, **{f"design.{k}": v for k, v in f.design.items()}}
                for f in run.front]
        write_rows(out / "pareto.csv", rows)
        from atvsteer.ocp.mission_plots import plot_pareto

        save_figure(plot_pareto(res, run.front, second, job.name), out / "pareto.png")
    if run.study:
        write_rows(out / "study.csv", [{**s["point"], "objective": s["objective"]}
                                       for s in run.study])
    from atvsteer.ocp.mission_plots import plot_design

    save_figure(plot_design(res, job.name), out / "design.png")
    (out / "design.md").write_text(f"# Mission design: {job.name}\n\n" + design_report(run))



def _ground(scen: dict) -> str:
    t = scen.get("terrain") or {}
    text = str(t.get("preset") or t.get("model") or "hard ground (the preset's)")
    g = scen.get("ground") or {}
    if g:  # a slope or a height map (level ground: the text as it was)
        text += ", " + ", ".join(f"{k} {v:g} deg" if isinstance(v, (int, float)) else
                                 f"{k} {v}" if k != "features" else f"{len(v)} features"
                                 for k, v in g.items())
    return text


def _path(scen: dict) -> str:
    p = scen.get("path") or {}
    rest = ", ".join(f"{k} {v:g}" for k, v in p.items() if isinstance(v, (int, float)))
    return f"{p.get('kind', '?')} ({rest})" if rest else str(p.get("kind", "?"))


def design_report(run: DesignRun, folder: str = "") -> str:
    """A design run in Markdown (``design.md``; ``reproduce``'s mission block).

    Its tasks, the design against its start, the objective against the start's and the
    check study's best, the limits, the sensitivities and the front.

    ``folder`` prefixes the figures' links (relative to the report's folder).
    """
    from atvsteer.ocp.mission import SIZING_KEYS

    res, job = run.result, run.job
    pre = f"{folder}/" if folder else ""
    start_v = {dv.key: dv.start for dv in job.mission.design}
    L = [f"Mission `{job.name}`" + (f": {job.spec.description}" if job.spec.description
                                    else "") + f" ({run.method} method).", ""]
    if not res.success:
        L += [f"**The mission's optimum was not found**: {res.status}.", ""]
    L += ["| task | ground | path | weight | objective | share | re-simulation error (m) "
          "| status |", "|---|---|---|---|---|---|---|---|"]
    for t in job.mission.tasks:
        r = res.tasks.get(t.name)
        scen = job.scenarios[t.name]
        if r is None:
            L.append(f"| {t.name} | {_ground(scen)} | {_path(scen)} | {t.weight:g} | - | - "
                     "| - | not solved |")
            continue
        L.append(f"| {t.name} | {_ground(scen)} | {_path(scen)} | {t.weight:g} | "
                 f"{r.summary['objective']['value_nlp']:.4f} | {res.shares[t.name]:.1%} | "
                 f"{r.summary['resim_error_m']:.2g} | {r.summary['status']} |")
    L += ["", "Each task's objective is scaled as `optimize` scales it (by its terms on its "
          "own initial guess at the starting design); the mission's objective is their "
          "weighted sum.", ""]
    if job.mission.design:
        L += ["| design variable | start | optimum | bounds | active bound | d objective / "
              "d bound |", "|---|---|---|---|---|---|"]
        for row in res.sensitivities:
            if "lower" not in row:
                continue
            k = row["key"]
            unit = f" {SIZING_KEYS[k]}" if k in SIZING_KEYS else ""
            worth = f"{row['d_objective_d_bound']:.4g}" if row["active"] else "0 (inactive)"
            L.append(f"| `{k}` | {start_v[k]:.5g}{unit} | {row['value']:.5g}{unit} | "
                     f"[{row['lower']:.5g}, {row['upper']:.5g}] | {row['bound'] or '-'} | "
                     f"{worth} |")
        best = min((s for s in run.study if math.isfinite(s["objective"])),
                   key=lambda s: s["objective"], default=None)
        L += ["", f"The mission's objective: **{res.objective:.5g}** at the optimum"]
        if res.objective_start is not None:
            gain = 1 - res.objective / res.objective_start
            L[-1] += (f", {res.objective_start:.5g} at the starting design (every task "
                      f"steered optimally for it: {gain:.1%} lower at the optimum)")
        if run.study:
            bad = sum(1 for s in run.study if not math.isfinite(s["objective"]))
            L[-1] += (f"; the best of a {len(run.study)}-point Latin hypercube over the "
                      f"same variables (each point every task's optimal steering"
                      + (f", {bad} point{'s' if bad > 1 else ''} with a task not done"
                         if bad else "") + ") is "
                      + (f"{best['objective']:.5g}" if best else "none") + ".")
        else:
            L[-1] += "."
    if res.limits:
        L += ["", "| limit | tasks | limit | value at the optimum | active | d objective / d "
              "limit |", "|---|---|---|---|---|---|"]
        for row in res.limits:
            tasks = row["tasks"] if isinstance(row["tasks"], str) else ", ".join(row["tasks"])
            L.append(f"| {row['metric']} | {tasks} | {row['limit']:.5g} | {row['value']:.5g} "
                     f"| {'yes' if row['active'] else 'no'} | {row['sensitivity']:.4g} |")
    L += ["", f"![the design, the tasks' shares and the active bounds]({pre}design.png)"]
    if run.front:
        second = job.spec.pareto.second  # type: ignore[union-attr]
        unit = SIZING_KEYS.get(second, "kg" if second == "mass" else "")
        L += ["", f"Pareto front of the objective against `{second}` (epsilon constraint, "
              "each point started from its neighbour):", "",
              f"| {second} <= ({unit}) | objective | " + " | ".join(
                  f"`{k}`" for k in res.design if k != second) + " | status |",
              "|---|---|" + "---|" * (len(res.design) - (second in res.design)) + "---|"]
        for f in run.front:
            if f.success:
                L.append(f"| {f.solver.get('second_bound', math.nan):.5g} | "
                         f"{f.objective:.5g} | " + " | ".join(
                             f"{v:.4g}" for k, v in f.design.items() if k != second)
                         + f" | {f.status} |")
            else:  # the last iterate of a failed solve is no design: not shown as one
                L.append(f"| {f.solver.get('second_bound', math.nan):.5g} | not found | "
                         + " | ".join("-" for k in f.design if k != second)
                         + f" | {f.status} |")
        asked = _pareto_values(job, res)
        skipped = [v for v in asked if v not in {f.solver.get("second_bound") for f in
                                                 run.front}]
        if skipped:
            L += ["", f"Not solved: `{second}` <= " + ", ".join(f"{v:.5g}" for v in skipped)
                  + " (tighter than a bound IPOPT found infeasible: the front ends there)."]
        L += ["", f"![Pareto front]({pre}pareto.png)"]
    sv = res.solver
    L += ["", f"Solver: {sv.get('status')}, {sv.get('iterations')} iterations"
          + (f", {sv['variables']} variables and {sv['constraints']} constraints"
             if "constraints" in sv else "")
          + (f"; derivatives {sv['stage_code']}" if "stage_code" in sv else "")
          + "; every task re-simulated on the optimal "
          "design with its optimal steering (the error column above)."]
    return "\n".join(L) + "\n"
