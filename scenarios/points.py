"""The point runner of studies: one scenario's command at one design point.

:func:`run_point` takes a picklable task (the point's scenario as a plain dict and the
command) and returns its row; it is the runner that :func:`atvsteer.studies.run_study`
and :func:`~atvsteer.studies.run_study_dask` are given. Inside a worker process the
built model, or the built NLP, of each structure is kept and every later point of the
same structure runs through its parameter vector p (the NLP through
:meth:`ocp.transcription.Transcribed.rebind`, which refuses another structure), so
nothing is rebuilt per point.
"""

from __future__ import annotations

import hashlib
import json
import time

from atvsteer.dynamics.interrupt import check

__all__ = ["run_point", "scenario_hash", "COMMANDS"]

COMMANDS = ("simulate", "steady", "optimize")

#: Built models and NLPs of this process, by structure (see module docstring).
_BUILT: dict = {}


def _model(v):
    from atvsteer.dynamics.model import build_model, structure

    key = ("model", structure(v))
    if key not in _BUILT:
        _BUILT[key] = build_model(v)
    return _BUILT[key]


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flat(v, name + "."))
        elif isinstance(v, bool):
            out[name] = float(v)
        elif isinstance(v, (int, float)):
            out[name] = float(v)
    return out


def _simulate(s):
    from atvsteer.dynamics.simulate import summary

    from .run import run_simulation

    res, _ = run_simulation(s, _model(s.vehicle))
    m = _flat({k: v for k, v in summary(res).items() if k not in ("integrator", "final")})
    m.update(_flat(summary(res)["final"], "final."))
    return res.success, m, "" if res.success else res.stats["message"]


def _steady(s):
    from atvsteer.dynamics.steady import SteadySolver

    from .steady_run import steady_rows, sweep_values

    kind, values = sweep_values(s)
    solver = SteadySolver(_model(s.vehicle), s.doc.speed, vehicle=s.vehicle)
    row = steady_rows(solver.sweep(values), kind, s)[-1]  # the last swept input
    ok = row["status"] in ("ok", "unstable")
    m = {k: float(v) for k, v in row.items() if isinstance(v, (int, float))}
    return ok, m, "" if ok else f"steady turn: {row['status']}"


#: The last optimum of each NLP structure in this process (warm starts of a study).
_LAST: dict = {}


def _optimize(s, warm_start: bool = False):
    from atvsteer.dynamics.model import structure
    from atvsteer.ocp.solver import solve

    from .ocp_run import problem_from_scenario

    pr, tr, options = problem_from_scenario(s)
    model = _model(s.vehicle)
    key = ("nlp", structure(s.vehicle), tr, round(pr.path.length, 9),
           tuple(round(b, 9) for b in pr.path.breakpoints), pr.max_load_transfer is None)
    T = _BUILT.get(key)
    if T is None:
        T = _BUILT[key] = tr.build(pr, model)
    previous = _LAST.get(key) if warm_start else None
    res = solve(pr, options=options, transcribed=T, warm_from=previous)
    if warm_start and res.success:
        _LAST[key] = res
    sm = res.summary
    m = _flat({k: sm[k] for k in ("optimal", "baseline")}, "")
    # no "objective": it is each point's own baseline-normalised value, so it would rank
    # points by their baselines; the terms themselves are optimal.slip, optimal.torque, ...
    m.update({"slip_energy_J": sm["slip_energy_J"], "iterations": float(sm["iterations"]),
              "resim_error_m": sm["resim_error_m"],
              "max_corridor_deviation_m": sm["max_corridor_deviation_m"]})
    return res.success, m, "" if res.success else sm["status"]


def _track(s, task):
    from atvsteer.closedloop.tracking import track
    from atvsteer.ocp.baseline import PurePursuit

    from .ocp_run import problem_from_scenario

    truth, _, _ = problem_from_scenario(s, check=False)
    out = track(truth, _model(s.vehicle), task["reference"], PurePursuit(**{
        k: v for k, v in task["controller"].items() if v is not None}),
        disturbance=task.get("disturbance"), mpc=task.get("mpc"))
    m = {}
    for name, (_, met) in out.items():
        m.update(_flat(met, f"{name}."))
    # a run that did not reach the path's end (an open-loop profile that ends short of
    # it) is a result, in its metrics; an integration that failed is a failed sample
    bad = {n: run.stats.get("message", "") for n, (run, _) in out.items()
           if "failed" in str(run.stats.get("message", ""))}
    return not bad, m, "; ".join(f"{n}: {msg}" for n, msg in bad.items())


#: The runner of each study command: scenario -> (ok, metrics, message).
_RUNNERS = {"simulate": _simulate, "steady": _steady, "optimize": _optimize}


def scenario_hash(s) -> str:
    """SHA-256 of a scenario as resolved (every parameter as used, defaults included).

    A study's row belongs to a design point *and* this hash: a row of a changed base
    scenario is not taken for the current one.
    """
    return hashlib.sha256(json.dumps(s.resolved(), sort_keys=True,
                                     default=str).encode()).hexdigest()


def run_point(task: dict) -> dict:
    """Run one design point; return its row (never raises: an error is in the row).

    ``task``: ``key``, ``idx``, ``point``, ``command``, ``scenario`` (the scenario as a
    dict, with the point applied) and ``source`` (for messages); a ``track`` task (a
    Monte Carlo sample of :mod:`closedloop.tracking`) also ``reference`` (the profile) and
    ``controller`` (the pure-pursuit settings).
    """
    from .loader import parse_scenario

    t0 = time.perf_counter()
    row = {k: task[k] for k in ("key", "idx", "point")}
    try:
        s = parse_scenario(task["scenario"], task["source"])
        row["scenario_hash"] = scenario_hash(s)
        if task["command"] == "track":  # a Monte Carlo sample: the profile is in the task
            ok, metrics, message = _track(s, task)
        else:
            ok, metrics, message = _optimize(s, True) if task.get("warm_start") else \
                _RUNNERS[task["command"]](s)
        row.update(status="ok" if ok else "failed", metrics=metrics, error=message)
    except KeyboardInterrupt:
        raise
    except Exception as err:  # the point's row says what went wrong
        check()  # a Ctrl-C or SIGTERM that a CasADi call turned into this error: no row
        row.setdefault("scenario_hash", "")
        row.update(status="error", metrics={},
                   error=f"{type(err).__name__}: {' '.join(str(err).split())[:300]}")
    row["wall_time_s"] = time.perf_counter() - t0
    return row


