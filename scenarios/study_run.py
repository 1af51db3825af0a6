"""A study file, its design points as tasks, and a study run into a folder.

A study file (TOML):

```toml
base = "../scenarios/cases/ocp_lane_change_slip.toml"  # relative to this file
command = "optimize"                    # simulate | steady | optimize (default: by the
                                        # base: [path] optimize, [sweep] steady, else simulate)
metrics = ["slip_energy_J", "optimal.peak_FG"]  # kept in study.csv (default: all)
pareto = ["slip_energy_J", "optimal.peak_FG"]   # optional: two metrics, both minimised
[design]
kind = "grid"                           # grid | list | lhs
samples = 20                            # lhs only
seed = 0                                # lhs only
[design.variables]
"drivetrain.torque_split" = [0.4, 0.5, 0.6]
"front.bias" = [-0.05, 0.0, 0.05]       # lhs: [min, max]
```

Every point's scenario is validated before any point runs, so a bad key or value of
any point is refused at once (one line, exit status 2).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Literal

import pydantic
from pydantic import BaseModel, ConfigDict, Field

from atvsteer.studies.design import Design, apply_point, point_key
from atvsteer.studies.runner import dask_client, run_study, run_study_dask
from atvsteer.studies.store import Store

from .errors import ScenarioError, validation_line
from .loader import parse_scenario, read_toml, require_steering
from .points import run_point, scenario_hash

__all__ = ["study_tasks", "command_of", "StudySpec", "Study", "load_study", "run_study_folder"]


class _DesignSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")
    kind: Literal["grid", "list", "lhs"] = "grid"
    samples: Annotated[int, Field(ge=1, le=100_000)] = 10
    seed: int = 0
    variables: dict[str, list[float | int | str | bool]]


class StudySpec(BaseModel):
    """The content of a study file (see the module docstring)."""

    model_config = ConfigDict(extra="forbid")
    base: str
    command: Literal["simulate", "steady", "optimize"] | None = None
    metrics: list[str] | None = None
    pareto: Annotated[list[str], Field(min_length=2, max_length=2)] | None = None
    #: optimize studies: start each point from the last optimum its worker found (the
    #: ``neighbour`` warm start of :data:`ocp.strategies.WARM_OPTIONS`; fewer iterations,
    #: but a point's iterations, and its optimum within the solver's tolerance, then
    #: depend on which points its worker solved before)
    warm_start: bool = False
    design: _DesignSpec


@dataclasses.dataclass
class Study:
    """A validated study: its tasks (one per design point) and what to keep."""

    spec: StudySpec
    design: Design
    command: str
    tasks: list
    source: str


def load_study(path: str | Path) -> Study:
    """Read and validate a study file and every point's scenario.

    Raises
    ------
    ScenarioError
        One line naming the offending key or value.
    """
    path = Path(path)
    data = read_toml(path)
    try:
        spec = StudySpec.model_validate(data)
    except pydantic.ValidationError as err:
        raise ScenarioError(f"{path}: {validation_line(err)}") from None
    try:
        design = Design(spec.design.kind, dict(spec.design.variables), spec.design.samples,
                        spec.design.seed)
    except ValueError as err:
        raise ScenarioError(f"{path}: design.{err}") from None
    base_path = (path.parent / spec.base).resolve()
    base = read_toml(base_path)
    command = spec.command or command_of(base)
    try:
        tasks = study_tasks(base, design, command, str(base_path))
    except ScenarioError as err:
        raise ScenarioError(f"{path}: {err}") from None
    if spec.warm_start:
        if command != "optimize":
            raise ScenarioError(f"{path}: warm_start: for optimize studies only (this one "
                                f"runs {command})")
        for t in tasks:
            t["warm_start"] = True
    return Study(spec, design, command, tasks, str(path))


def command_of(base: dict) -> str:
    """The command a base scenario asks for: optimize with a path, steady with a sweep."""
    return "optimize" if "path" in base else "steady" if "sweep" in base else "simulate"


def _check_optimize(s):
    from .loader import refuse_unread
    from .ocp_run import problem_from_scenario

    refuse_unread(s, "optimize")
    problem_from_scenario(s)


def _check_steady(s):
    from .steady_run import sweep_values

    sweep_values(s)


#: What each command needs of a point's scenario (a one-line ScenarioError if it lacks it).
_COMMAND_CHECK = {"simulate": require_steering, "steady": _check_steady,
                  "optimize": _check_optimize}


def study_tasks(base: dict, design: Design, command: str | None = None,
                source: str = "<study>") -> list[dict]:
    """The tasks of a study: ``base`` (a scenario as a dict) at every point of ``design``.

    Every point's scenario is validated before any runs. ``command`` defaults to
    :func:`command_of` ``(base)``; ``source`` names the base in messages. The tasks go
    to :func:`~atvsteer.studies.run_study` (or ``run_study_dask``, with :func:`run_point`) with a
    :class:`~studies.store.Store`.

    Raises
    ------
    ScenarioError
        A point whose scenario is invalid, or two equal points.
    """
    command = command or command_of(base)
    tasks = []
    for idx, point in enumerate(design.points()):
        scen = apply_point(base, point)
        try:
            s = parse_scenario(scen, source)  # every point valid before any runs
            _COMMAND_CHECK[command](s)  # and valid for its command
        except ScenarioError as err:
            raise ScenarioError(f"design point {idx} {point}: {err}") from None
        tasks.append({"key": point_key(point), "idx": idx, "point": point,
                      "command": command, "scenario": scen, "source": source,
                      "scenario_hash": scenario_hash(s)})
    if len({t["key"] for t in tasks}) != len(tasks):
        raise ScenarioError("design: two points are the same")
    return tasks


def run_study_folder(study: Study, out: str | Path, workers: int = 1,
                     progress: Callable[[], object] | None = None,
                     dask: str | None = None, timing: bool = True) -> dict:
    """Run the study into ``out``: ``study.sqlite`` (resumable), ``study.csv``, figures.

    ``workers`` processes of a local pool, or with ``dask`` the scheduler address of a
    Dask distributed cluster (``"local"``: a LocalCluster of two workers). Returns
    counts: points, run now, ok, failed, error.
    """
    from .output import check_output_place

    out = check_output_place(out)  # not over the study file nor its base
    with dask_client(dask) as client:  # connected before anything is written
        created = not out.exists()
        out.mkdir(parents=True, exist_ok=True)
        store = Store(out / "study.sqlite")
        try:
            if study.spec.metrics or study.spec.pareto:
                _check_metrics(study, store, out, created)
            if client is not None:
                n_run = run_study_dask(study.tasks, store, client, run_point, progress)
            else:
                n_run = run_study(study.tasks, store, run_point, workers, progress)
            rows = store.rows(study.tasks)  # the current design's rows only
            variables = list(study.design.variables)
            names = sorted({m for r in rows for m in r["metrics"]})
            keep = study.spec.metrics or names
            store.export_csv(out / "study.csv", variables, keep, timing, study.tasks)
        finally:
            store.close()
    from atvsteer.studies.plots import write_study_figures

    write_study_figures(out, rows, variables, keep, study.spec.pareto, study.design.kind)
    counts = {s: sum(r["status"] == s for r in rows) for s in ("ok", "failed", "error")}
    return {"points": len(study.tasks), "run_now": n_run, **counts, "rows": rows}


def _check_metrics(study: Study, store: Store, out: Path, created: bool) -> None:
    """Refuse a kept metric that the base's runs do not have (before the study runs).

    The metric names come from a finished row, or from the first point, run now and
    stored; if a name is unknown, a folder this run created is removed again.
    """
    rows = [r for r in store.rows(study.tasks) if r["status"] != "error"]
    if not rows:
        row = run_point(study.tasks[0])
        if row["status"] == "error":
            return  # the point's error is its row; the names cannot be checked yet
        store.add(row)
        rows = [row]
    names = set(rows[0]["metrics"])
    wanted = [*(study.spec.metrics or []), *(study.spec.pareto or [])]
    bad = [m for m in wanted if m not in names]
    if bad:
        store.close()
        if created:
            import shutil

            shutil.rmtree(out, ignore_errors=True)
        close = sorted(names, key=lambda n: (bad[0].split(".")[-1] not in n, n))[:6]
        key = "metrics" if bad[0] in (study.spec.metrics or []) else "pareto"
        hint = ("; baseline metrics need the base scenario's [ocp] baseline = true (the "
                "default)" if bad[0].startswith("baseline.") else "")
        raise ScenarioError(f"{study.source}: {key}: {bad[0]!r} is no metric of a "
                            f"{study.command} run (for example: {', '.join(close)}){hint}")
