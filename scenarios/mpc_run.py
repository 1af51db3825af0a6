"""``[mpc]`` and ``[disturbance]`` of an optimize scenario: model-predictive steering.

```toml
[mpc]
mode = "converged"      # or "rti": one SQP iteration per sample
sample = 0.1            # s
intervals = 40          # shooting intervals of the horizon
horizon = 0.0           # preview, m (0: two vehicle lengths or 2 s at V0)
max_iter = 6            # converged mode: iteration cap of a step
tol = 1e-6              # converged mode: IPOPT's tolerance
margin = 0.1            # share of the corridor half-width kept free (soft limit)
corridor_weight = 100.0 # weight of the soft corridor's penalty
qp = "daqp"             # rti mode: CasADi's dense QP solver
measurement_gain = 0.5  # 1: the measurement as it is; < 1: noisy states pulled
                        # towards the last plan's prediction (a fixed-gain observer)

[disturbance]           # acts on the plant of every strategy (track and mpc)
seed = 0
noise = { e_y = 0.005, e_psi = 0.002 }   # standard deviations, SI units
[[disturbance.patches]]                  # front CG arc length, m; scenario keys inside
start = 8.0
end = 16.0
"terrain.mu0" = 0.45
speed = 0.9                              # factor on the track speeds the plant receives
```

The truth (parameter mismatch between the plan model and the plant) is
``[track.truth]``, as for ``atvsteer track``. Every value is validated before any work:
a patch's values as a scenario with them set.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from atvsteer.closedloop.estimation import EstimatorOptions
from atvsteer.closedloop.mpc import MpcOptions, MpcResult, plan_and_mpc
from atvsteer.ocp.disturbance import Disturbance
from atvsteer.ocp.options import SolveOptions
from atvsteer.ocp.problem import Problem
from atvsteer.ocp.transcription import MultipleShooting

from .errors import ScenarioError
from .loader import Scenario, parse_scenario, read_toml, refuse_unread
from .mpc_spec import estimator_options, load_disturbance, mpc_options
from .ocp_run import problem_from_scenario, refuse_ground

__all__ = ["MpcJob", "load_mpc", "run_mpc_job", "write_mpc", "mpc_rows", "STEP_COLUMNS",
           "estimator_columns"]

@dataclasses.dataclass
class MpcJob:
    """A validated mpc scenario: the plan, the truth, the options, the disturbance."""

    scenario: Scenario
    plan: Problem
    truth: Problem
    transcription: MultipleShooting
    options: SolveOptions
    mpc: MpcOptions
    disturbance: Disturbance | None
    estimator: EstimatorOptions | None = None


def load_mpc(path) -> MpcJob:
    """Read and validate a scenario for ``atvsteer mpc``.

    Raises
    ------
    ScenarioError
        One line naming the offending key or value.
    """
    from .track_run import load_truth

    data = read_toml(path)
    src = str(path)
    s = parse_scenario(data, src)
    if s.doc.mpc is None:
        raise ScenarioError(f"{src}: mpc: missing required table [mpc]")
    if s.doc.design:
        raise ScenarioError(f"{src}: design: co-design is not steered by MPC here; set the "
                            "design's values in the scenario")
    refuse_unread(s, "mpc")
    plan, tr, options = problem_from_scenario(s)
    refuse_ground(plan, src)
    truth, nominal = load_truth(s, data, src)
    mpc = mpc_options(s, plan.path.length)
    assert mpc is not None  # the [mpc] table was checked above
    return MpcJob(s, plan, truth, tr, options, mpc,
                  load_disturbance(s, data, nominal, plan.path.length), estimator_options(s))


def run_mpc_job(job: MpcJob, progress=None) -> MpcResult:
    """``atvsteer mpc``'s run (:func:`closedloop.mpc.plan_and_mpc` with the scenario's settings)."""
    return plan_and_mpc(job.plan, job.truth, job.transcription, job.options, job.mpc,
                        disturbance=job.disturbance, progress=progress,
                        estimator=job.estimator)


#: The deterministic columns of ``steps.csv`` (the times are in ``timing.csv``).
STEP_COLUMNS = ("t", "s", "e_y_measured", "status", "iterations", "violation", "recovered",
                "fallback", "startup")


def estimator_columns(parameters) -> tuple[str, ...]:
    """The deterministic columns an estimator adds to ``steps.csv`` (its time: timing.csv)."""
    return ("estimator_status", "estimator_fallback",
            *(f"{c}_{n}{t}" for n in parameters for c, t in (("est", ""), ("est", "_sd"),
                                                             ("true", ""))))


def mpc_rows(result: MpcResult) -> list[dict]:
    """One row per MPC step of :data:`STEP_COLUMNS` (and the estimator's columns)."""
    est = result.driven.summary.get("estimator")
    cols = STEP_COLUMNS + (estimator_columns(est["parameters"]) if est else ())
    return [{k: r[k] for k in cols} for r in result.driven.steps]


def write_mpc(out: Path, job: MpcJob, result: MpcResult, timing: bool = True,
              nominal: bool = True, figures: bool = True) -> None:
    """The files of an mpc run into ``out`` (the command and ``reproduce`` call this).

    ``mpc.csv`` (the plant's run), ``steps.csv`` (per step, deterministic),
    ``summary.json`` (no times); with ``nominal`` ``optimal/`` (the nominal solve, with
    its solver's wall times); with ``figures`` ``mpc.png`` and, with an estimator,
    ``estimate.png`` (its parameters along the path); with ``timing`` also
    ``timing.csv`` (per step: the solve's, the feedback's and the whole step's wall
    times) and ``timing.json`` (their percentiles). Two runs of the same seed differ
    only in the timing files and ``optimal/summary.json``'s times.
    """
    from atvsteer.closedloop.tracking_plots import plot_mpc

    from .console import SIM_COLUMNS, SIM_COLUMNS_TWO
    from .output import save_figure, write_json
    from .track_run import write_csv

    if nominal:
        (out / "optimal").mkdir(exist_ok=True)
        result.optimal.save(out / "optimal", nlp=False)
    run = result.driven.run
    cols = ["t", *[c for c in SIM_COLUMNS + SIM_COLUMNS_TWO if c != "t"], "s_path", "e_y"]
    keep = [c for c in cols if c in run.columns]
    keep += [c for c in run.columns if c.startswith("u_") and c not in keep]
    run.save(out / "mpc.csv", keep)
    write_csv(out / "steps.csv", mpc_rows(result))
    sm = result.driven.summary
    times = ("build_s", "startup_s", "step_p50_s", "step_p99_s", "step_max_s",
             "step_p99_over_sample", "feedback_p50_s", "feedback_p99_s", "estimator_p50_s",
             "estimator_p99_s", "estimator_prepare_p99_s")
    d = job.disturbance
    write_json(out / "summary.json", {
        "scenario": job.scenario.name, "mode": job.mpc.mode,
        "options": dataclasses.asdict(job.mpc), "horizon_m": sm["horizon_m"],
        "corridor_m": job.truth.tolerance, "reached_end": sm["reached_end"],
        "steps": sm["steps"], "fallbacks": sm["fallbacks"],
        "mean_iterations": sm["mean_iterations"], "max_iterations": sm["max_iterations"],
        "metrics": result.metrics,
        "nominal": {k: result.optimal.summary[k] for k in ("status", "iterations",
                                                           "slip_energy_J")},
        "disturbance": None if d is None else {
            "seed": d.seed, "noise": d.noise,
            "patches": [dataclasses.asdict(q) for q in d.patches]},
        **({"estimator": sm["estimator"], "estimator_fallbacks": sm["estimator_fallbacks"],
            "settling_m": sm.get("settling_m")} if "estimator" in sm else {})})
    if "estimator" in sm and figures:
        from atvsteer.closedloop.tracking_plots import plot_estimate

        save_figure(plot_estimate(result.driven.steps, sm["estimator"]["parameters"],
                                  d.patches if d else (), f"{job.scenario.name}: the "
                                  f"{sm['estimator']['kind'].upper()}'s estimate"),
                    out / "estimate.png")
    if figures:
        save_figure(plot_mpc(result, job.truth.tolerance, job.mpc.margin,
                             d.patches if d else (), f"{job.scenario.name}: MPC "
                             f"({job.mpc.mode}) on the truth"), out / "mpc.png")
    if timing:
        write_csv(out / "timing.csv", [{"t": r["t"], "solve_s": r["solve_s"],
                                        "feedback_s": r["feedback_s"], "step_s": r["step_s"],
                                        **({"estimator_s": r["estimator_s"],
                                            "estimator_prepare_s": r["estimator_prepare_s"]}
                                           if "estimator_s" in r else {})}
                                       for r in result.driven.steps])
        write_json(out / "timing.json", {k: sm[k] for k in times if k in sm})
