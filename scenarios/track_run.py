"""``[track]`` and ``[robustness]`` of an optimize scenario: tracking an optimal profile.

```toml
[track]
margin = 0.05           # share of the corridor half-width kept free when planning
dt = 0.05               # control period of the LQR, s
weights = { e_y = 1.0, e_psi = 1.0, motion = 0.01, control = 1.0 }  # x Bryson's rule
[track.truth]           # the vehicle as it is, where the optimiser assumed otherwise
"terrain.mu0" = 0.49    # scenario keys -> values (also "speed")

[robustness]            # a Monte Carlo over the truth, run by the study machinery
samples = 200
seed = 0
[robustness.vary]       # factors on the nominal values (see studies.montecarlo)
"terrain.mu0" = { uniform = [0.6, 1.1] }
"terrain.slip_constant" = { normal = 0.15 }
mass = { normal = 0.1 }
cg_height = { uniform = [0.9, 1.2] }
speed = { normal = 0.05 }
```

The optimal profile is planned on the scenario's vehicle in the corridor narrowed by
``margin`` and judged on the full corridor. The truth of ``[track.truth]`` and every
Monte Carlo sample are validated as scenarios before any work.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, Strict

from atvsteer.closedloop.estimation import EstimatorOptions
from atvsteer.closedloop.mpc import MpcOptions
from atvsteer.closedloop.tracking import STRATEGIES, LqrWeights, TrackResult, plan_and_track
from atvsteer.dynamics.io import write_rows
from atvsteer.ocp.disturbance import Disturbance
from atvsteer.ocp.options import SolveOptions
from atvsteer.ocp.problem import Problem
from atvsteer.ocp.transcription import MultipleShooting

from .errors import ScenarioError, validate_table
from .loader import Scenario, parse_scenario, read_toml, refuse_unread
from .ocp_run import problem_from_scenario, refuse_ground

__all__ = ["TrackSpec", "RobustnessSpec", "TrackJob", "load_track", "robustness_tasks",
           "plan_job", "save_track_figures", "ROBUSTNESS_METRICS", "TRACK_COLUMNS", "track_table",
           "summarise", "write_csv", "TrackRun", "run_track", "write_track_tables",
           "plan_samples", "run_samples", "track_run_of"]

_W: dict[str, Any] = {f.name: f.default for f in dataclasses.fields(LqrWeights)}
Weight = Annotated[float, Strict(), Field(gt=0, le=1e6, allow_inf_nan=False)]
_F = ConfigDict(extra="forbid")

#: Per-strategy figures summarised over a Monte Carlo (see :func:`summarise`).
ROBUSTNESS_METRICS = ("max_abs_e_y_m", "p95_abs_e_y_m", "outside_share", "slip",
                      "peak_sprocket_force_N")


class _Weights(BaseModel):
    model_config = _F
    e_y: Weight = _W["e_y"]
    e_psi: Weight = _W["e_psi"]
    motion: Weight = _W["motion"]
    control: Weight = _W["control"]


class TrackSpec(BaseModel):
    """``[track]`` (see the module docstring)."""

    model_config = _F
    margin: Annotated[float, Strict(), Field(ge=0, le=0.5, allow_inf_nan=False)] = 0.05
    dt: Annotated[float, Strict(), Field(ge=0.005, le=0.5, allow_inf_nan=False)] = _W["dt"]
    weights: _Weights = _Weights()
    truth: dict[str, float | int] = {}


class RobustnessSpec(BaseModel):
    """``[robustness]`` (see the module docstring)."""

    model_config = _F
    samples: Annotated[int, Strict(), Field(ge=1, le=100_000)] = 200
    seed: Annotated[int, Strict(), Field(ge=0)] = 0
    vary: dict[str, dict]


@dataclasses.dataclass
class TrackJob:
    """A validated tracking scenario: the planning problem, the truth, the samples."""

    scenario: Scenario
    plan: Problem  # corridor narrowed by the margin
    truth: Problem  # the vehicle as it is, full corridor
    transcription: MultipleShooting
    options: SolveOptions  # of the scenario's [ocp]
    spec: TrackSpec
    weights: LqrWeights
    robustness: RobustnessSpec | None
    samples: list  # scenario dicts of the Monte Carlo samples (validated)
    points: list  # their sampled values
    data: dict  # the scenario file's dict
    mpc: MpcOptions | None = None  # of [mpc]: the mpc strategy is added
    disturbance: Disturbance | None = None  # of [disturbance]: on every strategy's plant
    estimator: EstimatorOptions | None = None  # of [estimator]: the MPC's


def _apply(data: dict, values: dict) -> dict:
    from atvsteer.studies.design import apply_point

    out = apply_point(data, values)
    for k in ("track", "robustness", "mpc", "disturbance", "estimator"):
        out.pop(k, None)
    return out


def _nominal(s: Scenario):
    res = s.resolved()

    def value(key: str):
        if key == "speed":
            return s.doc.speed
        section, _, leaf = key.partition(".")
        if section not in (*s.vehicle.units, *s.vehicle.joint_names, "terrain", "smoothing"):
            return None
        v = (res.get(section) or {}).get(leaf)
        return v if isinstance(v, (int, float)) and not isinstance(v, bool) else None

    return value


def load_track(path) -> TrackJob:
    """Read and validate a tracking scenario, its truth and its Monte Carlo samples.

    Raises
    ------
    ScenarioError
        One line naming the offending key or value.
    """
    from atvsteer.studies.montecarlo import GROUPS, MonteCarlo

    data = read_toml(path)
    src = str(path)
    s = parse_scenario(data, src)
    if s.doc.track is None and s.doc.robustness is None:
        raise ScenarioError(f"{src}: track: missing required table [track] (or "
                            "[robustness])")
    if s.doc.design:
        raise ScenarioError(f"{src}: design: a co-design profile is not tracked here; "
                            "optimise the design first, set its values in the scenario, "
                            "then track")
    refuse_unread(s, "track")
    spec = validate_table(TrackSpec, s.doc.track or {}, src, "track")
    base_pr, tr, options = problem_from_scenario(s)
    refuse_ground(base_pr, src)
    plan = dataclasses.replace(base_pr, tolerance=base_pr.tolerance * (1 - spec.margin))
    weights = LqrWeights(**spec.weights.model_dump(), dt=spec.dt)
    truth, nominal = load_truth(s, data, src)
    from .mpc_spec import estimator_options, load_disturbance, mpc_options

    mpc = mpc_options(s, base_pr.path.length)
    estimator = estimator_options(s)
    disturbance = load_disturbance(s, data, nominal, base_pr.path.length)
    rob, samples, points = None, [], []
    if s.doc.robustness is not None:
        rob = validate_table(RobustnessSpec, s.doc.robustness, src, "robustness")
        for key in rob.vary:
            if key not in GROUPS and nominal(key) is None:
                raise ScenarioError(f"{src}: robustness.vary.{key}: no numeric parameter "
                                    "of this vehicle (allowed: scenario keys such as "
                                    "front.mass, speed, and the groups "
                                    f"{', '.join(GROUPS)})")
        try:
            mc = MonteCarlo(dict(rob.vary), rob.samples, rob.seed)
        except ValueError as err:
            raise ScenarioError(f"{src}: robustness.{err}") from None
        for k, pt in enumerate(mc.points(nominal, s.vehicle.units)):
            scen = _apply(data, pt)
            try:
                parse_scenario(scen, src)
            except ScenarioError as err:
                raise ScenarioError(f"robustness sample {k} {pt}: {err}") from None
            samples.append(scen)
            points.append(pt)
    return TrackJob(s, plan, truth, tr, options, spec, weights, rob, samples, points, data,
                    mpc, disturbance, estimator)


def load_truth(s: Scenario, data: dict, src: str):
    """The truth of ``[track.truth]`` (the scenario itself without it) and ``nominal``.

    Returns (truth Problem, ``nominal(key)``: the scenario's numeric value of a key).
    """
    spec = validate_table(TrackSpec, s.doc.track or {}, src, "track")
    nominal = _nominal(s)
    for key in spec.truth:
        if key in ("layout", "preset") or (key != "speed" and nominal(key) is None):
            raise ScenarioError(f"{src}: track.truth.{key}: no numeric parameter of this "
                                "vehicle (e.g. front.mass, joint.height, speed)")
    try:
        truth_s = parse_scenario(_apply(data, spec.truth), src)
    except ScenarioError as err:
        raise ScenarioError(f"track.truth: {err}") from None
    truth, _, _ = problem_from_scenario(truth_s, check=False)
    return truth, nominal


def plan_job(job: TrackJob, progress=None):
    """Plan the job's profile and track it on its truth, with the scenario's settings.

    :func:`closedloop.tracking.plan_and_track` with the baseline controller, the LQR weights
    and the solver options of the scenario.
    """
    return plan_and_track(job.plan, job.truth, job.transcription, job.options,
                          weights=job.weights, progress=progress,
                          disturbance=job.disturbance, mpc=job.mpc,
                          estimator=job.estimator)


@dataclasses.dataclass
class TrackRun:
    """What ``atvsteer track`` measured: the planning solve, the runs, the Monte Carlo.

    Attributes
    ----------
    job : TrackJob
    result : TrackResult
        The planning solve, the profile and each strategy's run on the truth.
    rows : list of dict
        The Monte Carlo rows, one per sample (empty without ``[robustness]`` or when
        the planning solve failed).
    summary : list of dict
        Per strategy over the samples (:func:`summarise`).
    """

    job: TrackJob
    result: TrackResult
    rows: list
    summary: list

    @property
    def success(self) -> bool:
        """Whether the planning solve gave a profile to track."""
        return self.result.reference is not None


def run_track(job: TrackJob, store_dir, workers: int = 1, dask: str | None = None,
              progress=None, sample_progress=None) -> TrackRun:
    """``atvsteer track``'s run: plan, track, and the Monte Carlo samples if any.

    The samples' rows go to the resumable store in ``store_dir``
    (:func:`atvsteer.studies.run_robustness` with the point runner of
    :mod:`.points`); ``progress(stage)`` per stage, ``sample_progress()`` per sample.
    The command and ``reproduce`` both call this and :func:`write_track_tables`.
    """
    from atvsteer.studies.robustness import run_robustness
    from atvsteer.studies.runner import dask_client

    from .points import run_point

    say = progress or (lambda stage: None)
    # the cluster is asked first: one that does not answer stops the run before it plans
    with dask_client(dask if job.robustness is not None else None) as client:
        res = plan_job(job, progress=progress)
        rows, summary = [], []
        if res.reference is not None and job.robustness is not None:
            tasks = robustness_tasks(job, res)
            say(f"Monte Carlo: {len(tasks)} samples x {len(strategies_of(job))} strategies")
            rows = run_robustness(tasks, store_dir, run_point, workers=workers,
                                  progress=sample_progress, client=client)
            summary = summarise(rows, job.truth.tolerance, strategies_of(job))
    return TrackRun(job, res, rows, summary)


def plan_samples(job: TrackJob, progress=None):
    """The plan of a tracking job and its Monte Carlo tasks: (TrackResult, tasks).

    The first half of :func:`run_track`, for a caller that runs the tasks itself
    (``reproduce``, in chunks on its pool): the tasks pickle; no tasks without
    ``[robustness]`` or when the plan failed.
    """
    res = plan_job(job, progress=progress)
    ok = res.reference is not None and job.robustness is not None
    return res, robustness_tasks(job, res) if ok else []


def run_samples(tasks: list[dict]) -> list[dict]:
    """Run Monte Carlo tasks in this process (the point runner); their rows.

    As a store gives them back (:func:`~atvsteer.studies.store.as_stored`).
    """
    from atvsteer.studies.store import as_stored

    from .points import run_point

    return [as_stored(run_point(t)) for t in tasks]


def track_run_of(job: TrackJob, res, rows: list[dict]) -> TrackRun:
    """A :class:`TrackRun` from a plan and its samples' rows (in any order)."""
    rows = sorted(rows, key=lambda r: r["idx"])
    summary = summarise(rows, job.truth.tolerance, strategies_of(job)) if rows else []
    return TrackRun(job, res, rows, summary)


def write_track_tables(out: Path, run: TrackRun, title: str) -> None:
    """The deterministic part of a tracking run's files (no times, no paths).

    ``track.csv`` (:data:`TRACK_COLUMNS` per strategy), ``offsets.png`` (titled
    ``title``), ``controls.png``, ``forces.png``; with a Monte Carlo also
    ``robustness_summary.csv`` and ``robustness.png``.
    """
    from atvsteer.closedloop.tracking_plots import plot_robustness

    from .output import save_figure

    job, res = run.job, run.result
    save_track_figures(out, job, res, title)
    if run.rows:
        save_figure(plot_robustness(run.rows, strategies_of(job), job.truth.tolerance,
                                    f"{job.scenario.name}: robustness over {len(run.rows)} "
                                    "samples"), out / "robustness.png")
        write_csv(out / "robustness_summary.csv", run.summary)
    write_csv(out / "track.csv", track_table(res))


def save_track_figures(out: Path, job: TrackJob, res, title: str) -> None:
    """``offsets.png`` (titled ``title``), ``controls.png`` and ``forces.png`` of a result."""
    from atvsteer.closedloop.tracking_plots import (
        plot_track_controls,
        plot_track_forces,
        plot_track_offsets,
    )

    from .output import save_figure

    runs = {n: run for n, (run, _) in res.runs.items()}
    patches = job.disturbance.patches if job.disturbance is not None else ()
    save_figure(plot_track_offsets(runs, res.reference, job.truth.tolerance,
                                   job.plan.tolerance, title, patches=patches),
                out / "offsets.png")
    save_figure(plot_track_controls(runs, res.reference), out / "controls.png")
    save_figure(plot_track_forces(runs, job.truth.vehicle.units), out / "forces.png")


def reference_digest(ref) -> str:
    """A short hash of a profile and its gains (a sample's row belongs to one profile)."""
    h = hashlib.sha256()
    for a in (ref.s, ref.X, ref.U, ref.gains):
        h.update(np.ascontiguousarray(a, float).tobytes())
    return h.hexdigest()[:12]


def strategies_of(job: TrackJob) -> tuple:
    """The strategies a tracking job compares (``mpc`` with an ``[mpc]`` table)."""
    return STRATEGIES + (("mpc",) if job.mpc is not None else ())


def robustness_tasks(job: TrackJob, res) -> list[dict]:
    """One study task per Monte Carlo sample, each carrying the profile (it pickles).

    ``res``: the :class:`~closedloop.tracking.TrackResult` of the plan. With ``[mpc]`` a task
    also carries the MPC's set-up (the plan and its optimum), with ``[disturbance]`` the
    disturbance; both are part of the sample's key.
    """
    from atvsteer.closedloop.mpc import MpcSetup
    from atvsteer.studies.design import point_key

    ref = res.reference
    digest = reference_digest(ref)
    extra: dict[str, Any] = {"disturbance": job.disturbance}
    if job.mpc is not None:
        extra["mpc"] = MpcSetup(dataclasses.replace(job.plan, tolerance=job.truth.tolerance),
                                res.optimal, job.mpc, job.estimator)
        h = hashlib.sha256(digest.encode())
        # the estimator enters the key only where there is one: the keys without it stay
        h.update(repr((job.mpc, job.disturbance, *([job.estimator] if job.estimator else
                                                    []))).encode())
        digest = h.hexdigest()[:12]
    elif job.disturbance is not None:
        digest = hashlib.sha256((digest + repr(job.disturbance)).encode()).hexdigest()[:12]
    ctl = {"lookahead": job.options.controller.lookahead, "gain": job.options.controller.gain}
    from .points import scenario_hash

    src = job.scenario.source
    return [{"key": f"{point_key(pt)}-{digest}", "idx": k, "point": pt, "command": "track",
             "scenario": scen, "source": src, "reference": ref, "controller": ctl,
             "scenario_hash": scenario_hash(parse_scenario(scen, src)), **extra}
            for k, (pt, scen) in enumerate(zip(job.points, job.samples, strict=True))]


def summarise(rows, tolerance: float, strategies=STRATEGIES) -> list[dict]:
    """Per strategy over the samples: corridor violation rate and percentiles.

    ``violation_rate``: share of the samples whose run left the corridor (or did not
    reach the path's end); ``p95_max_abs_e_y_m``: the 95th percentile over the samples
    of each run's peak |e_y|; mean and 95th percentile of the slip energy.
    """
    ok = [r for r in rows if r["status"] != "error"]
    out = []
    for st in strategies:
        def col(m, st=st):
            return np.array([r["metrics"].get(f"{st}.{m}", math.nan) for r in ok], float)

        inside = col("in_corridor")
        reached = col("reached_end")
        bad = (inside < 0.5) | (reached < 0.5) | ~np.isfinite(inside)
        e = col("max_abs_e_y_m")
        slip = col("slip")
        fin = np.isfinite(e)
        out.append({"strategy": st, "samples": len(ok),
                    "violation_rate": float(np.mean(bad)) if len(ok) else math.nan,
                    "not_reached_end": int(np.sum(reached < 0.5)),
                    "p95_max_abs_e_y_m": float(np.percentile(e[fin], 95)) if fin.any()
                    else math.nan,
                    "mean_max_abs_e_y_m": float(np.mean(e[fin])) if fin.any() else math.nan,
                    "mean_slip_J": float(np.nanmean(slip)) if fin.any() else math.nan,
                    "p95_slip_J": float(np.nanpercentile(slip, 95)) if fin.any() else math.nan,
                    "corridor_m": tolerance})
    return out


#: The columns of ``track.csv`` (one row per strategy), for the command and the report.
TRACK_COLUMNS = ("max_abs_e_y_m", "p95_abs_e_y_m", "outside_share", "in_corridor",
                 "reached_end", "slip", "peak_sprocket_force_N", "peak_FG", "time")


def track_table(res) -> list[dict]:
    """The rows of ``track.csv``: each strategy's :data:`TRACK_COLUMNS`."""
    return [{"strategy": n, **{k: met[k] for k in TRACK_COLUMNS}}
            for n, (_, met) in res.runs.items()]


def write_csv(path: Path, rows: list[dict]) -> None:
    """Rows of dicts as CSV (every key, first-seen order; a missing value empty)."""
    write_rows(path, rows, missing="")
