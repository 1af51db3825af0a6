"""Mission design by decomposition: the design alone outside, each task's steering inside.

The alternative to :func:`atvsteer.ocp.mission.solve_mission`'s one joint NLP: an outer
problem in the design variables only (SciPy's SLSQP: bounds, the mass limit as a linear
constraint), whose objective at a design is the weighted sum of every task's optimal
steering for that design. Each task's inner problem is its own mission of one task
(its design variables held at the outer iterate, its limits kept), solved in a worker
process or on a Dask cluster, warm-started from its last solution; the gradient of its
optimum with respect to the design is exact, the multipliers of the held design
variables (the parametric sensitivity of the NLP's solution). The outer problem then
gets exact first derivatives and builds its second ones (SLSQP's quasi-Newton update)
over a handful of variables.

Workers keep each task's assembled NLP and its last solution between the outer
iterations (``_BUILT``), so nothing is rebuilt per iterate.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from atvsteer.ocp.mission import (
    ACTIVE,
    Mission,
    MissionError,
    MissionResult,
    mission_result,
    nlp_solver,
    prepare,
    run_nlp,
    task_keys,
)

__all__ = ["solve_decomposed", "inner_mission", "task_optimum"]

#: Built inner problems of this process: task name -> (mission, joint, solver, last x, lam).
_BUILT: dict = {}


def inner_mission(mission: Mission, name: str) -> Mission:
    """The mission of one task, as the decomposition solves it inside.

    Its design variables (those its vehicle has, the sizing ones) and the limits that
    bind it (the mass limit is the outer problem's).
    """
    task = next(t for t in mission.tasks if t.name == name)
    keys = set(task_keys(task, mission.design))
    design = tuple(dv for dv in mission.design if dv.key in keys or (
        dv.sizing and (dv.key != "steering.rate_max"
                       or task.problem.spec.rated_controls(task.problem))))
    limits = tuple(dataclasses.replace(lim, tasks=()) for lim in mission.limits
                   if lim.metric != "mass" and task in mission.limited(lim))
    return Mission((dataclasses.replace(task, weight=1.0),), design, limits)


def task_optimum(item: tuple[Mission, str, dict, bool]) -> dict:
    """One task's optimal steering at a design: its objective and its gradient.

    ``item``: (the whole mission, the task's name, design key -> value, whether to
    return the task's checked result too). Returns ``objective`` (the task's, unweighted),
    ``gradient`` (key -> d objective / d value), ``converged``, ``status``,
    ``iterations`` and, when asked, ``result`` (its :class:`MissionResult`).
    """
    import hashlib

    from atvsteer.ocp.baseline import PurePursuit

    mission, name, design, final = item
    sub = inner_mission(mission, name)
    key = (name, hashlib.sha256(repr(sub).encode()).hexdigest())
    if key not in _BUILT:
        joint = prepare(sub, controller=PurePursuit())  # its derivatives compiled
        _BUILT[key] = [joint, nlp_solver(joint, 500, 3600.0, warm=False),
                       nlp_solver(joint, 500, 3600.0, warm=True), None]
    joint, cold, warm, last = _BUILT[key]
    fixed = {k: v for k, v in design.items() if k in joint.d_index}
    if last is None:
        sol, info = run_nlp(joint, cold, joint.x0, fixed=fixed)
    else:
        sol, info = run_nlp(joint, warm, last[0], (last[1], last[2]), fixed=fixed)
    if info["converged"]:
        _BUILT[key][3] = (np.asarray(sol["x"]).ravel(), np.asarray(sol["lam_x"]).ravel(),
                          np.asarray(sol["lam_g"]).ravel())
    lam_x = np.asarray(sol["lam_x"]).ravel()
    # d objective / d held value = -lambda of the held variable (scaled: / its scale)
    grad = {k: float(-lam_x[i] / joint.d_scale[k]) for k, i in joint.d_index.items()}
    out: dict[str, Any] = {"objective": float(sol["f"]), "gradient": grad,
                           "converged": info["converged"], "status": info["status"],
                           "iterations": info["iterations"]}
    if final:
        out["result"] = mission_result(sub, joint, sol, info, 0.0, True, lambda stage: None)
        out["result"].joint = None  # CasADi objects stay in the worker
    return out


def _client_map(client, items):
    futures = client.map(task_optimum, items, pure=False)
    return client.gather(futures)


def solve_decomposed(mission: Mission, *, workers: int = 1, client: Any = None,
                     max_iter: int = 100, tol: float = 1e-12,
                     progress: Callable[[str], object] | None = None) -> MissionResult:
    """Optimise the mission's design by decomposition (module docstring).

    Parameters
    ----------
    mission : Mission
        Tasks, design variables and limits.
    workers : int
        Processes that solve the tasks (1: this process).
    client : distributed.Client, optional
        A Dask client to solve the tasks on instead (``workers`` then unused).
    max_iter : int
        SLSQP's iteration cap.
    tol : float
        SLSQP's tolerance on the objective: tight, since a sizing variable's pull is
        :data:`~ocp.mission.SIZING_COST` of the objective (at 1e-7 the outer problem
        stopped with the torque rating at its start; at 1e-12 it found the joint NLP's
        optimum to 3e-11, in 20 outer iterations).
    progress : callable, optional
        ``progress(stage)`` at each outer iterate.
    """
    from scipy.optimize import minimize

    say = progress or (lambda stage: None)
    if not mission.design:
        raise MissionError("design: the decomposition needs design variables")
    t0 = time.perf_counter()
    keys = [dv.key for dv in mission.design]
    scale = np.array([max(abs(dv.lower), abs(dv.upper)) for dv in mission.design])
    names = [t.name for t in mission.tasks]
    weights = {t.name: t.weight for t in mission.tasks}
    pool = ProcessPoolExecutor(max_workers=min(workers, len(names))) if workers > 1 and \
        client is None else None
    cache: dict = {}
    count = {"evaluations": 0, "inner_iterations": 0}

    def evaluate(z, final=False):
        key = tuple(np.round(z, 15))
        if key in cache and not final:
            return cache[key]
        design = dict(zip(keys, (z * scale).tolist(), strict=True))
        items = [(mission, n, design, final) for n in names]
        if client is not None:
            outs = _client_map(client, items)
        elif pool is not None:
            outs = list(pool.map(task_optimum, items))
        else:
            outs = [task_optimum(it) for it in items]
        count["evaluations"] += 1
        count["inner_iterations"] += sum(o["iterations"] for o in outs)
        f = sum(weights[n] * o["objective"] for n, o in zip(names, outs, strict=True))
        g = np.array([sum(weights[n] * o["gradient"].get(k, 0.0)
                          for n, o in zip(names, outs, strict=True)) for k in keys]) * scale
        cache[key] = (f, g, outs)
        say(f"outer iterate {count['evaluations']}: objective {f:.6g}, design "
            + ", ".join(f"{k} {v:.5g}" for k, v in design.items()))
        return cache[key]

    z0 = np.array([dv.start for dv in mission.design]) / scale
    bounds = [(dv.lower / s, dv.upper / s) for dv, s in zip(mission.design, scale, strict=True)]
    cons = []
    for lim in mission.limits:
        if lim.metric != "mass":
            continue
        units = mission.tasks[0].problem.vehicle.units
        coef = np.array([s if k in {f"{u}.mass" for u in units} else 0.0
                         for k, s in zip(keys, scale, strict=True)])
        fixed = sum(mission.tasks[0].problem.vehicle.unit(u).mass for u in units
                    if f"{u}.mass" not in keys)
        cons.append({"type": "ineq", "fun": lambda z, c=coef, f0=fixed, L=lim.upper:
                     (L - f0 - c @ z) / L, "jac": lambda z, c=coef, L=lim.upper: -c / L})
    try:
        res = minimize(lambda z: evaluate(z)[0], z0, jac=lambda z: evaluate(z)[1],
                       bounds=bounds, constraints=cons, method="SLSQP",
                       options={"maxiter": max_iter, "ftol": tol})
        f, g, outs = evaluate(res.x, final=True)
    finally:
        if pool is not None:
            pool.shutdown(wait=True)
    design = dict(zip(keys, (res.x * scale).tolist(), strict=True))
    tasks = {n: o["result"].tasks[n] for n, o in zip(names, outs, strict=True)}
    total = sum(weights[n] * o["objective"] for n, o in zip(names, outs, strict=True))
    shares = {n: weights[n] * o["objective"] / total if total else math.nan
              for n, o in zip(names, outs, strict=True)}
    inner_ok = all(o["converged"] for o in outs)
    checks = {n: r.success for n, r in tasks.items()}
    success = bool(res.success) and inner_ok and all(checks.values())
    if not res.success:
        status = f"outer problem did not converge: {res.message}"
    elif not inner_ok:
        bad = next(n for n, o in zip(names, outs, strict=True) if not o["converged"])
        status = f"task {bad}: {next(o for o in outs if not o['converged'])['status']}"
    elif not all(checks.values()):
        bad = next(n for n, ok in checks.items() if not ok)
        status = f"task {bad}: {tasks[bad].summary['status']}"
    else:
        status = "ok"
    sens = []
    grad = dict(zip(keys, (g / scale).tolist(), strict=True))
    for dv in mission.design:
        v = design[dv.key]
        tol = ACTIVE * scale[keys.index(dv.key)]
        side = "upper" if v >= dv.upper - tol else "lower" if v <= dv.lower + tol else ""
        sens.append({"key": dv.key, "value": v, "lower": dv.lower, "upper": dv.upper,
                     "bound": side, "d_objective_d_bound": grad[dv.key] if side else 0.0,
                     "active": bool(side)})
    limits = [row for o in outs for row in o["result"].limits]
    solver = {"method": "decomposition", "status": str(res.message),
              "iterations": int(res.nit), "evaluations": count["evaluations"],
              "inner_iterations": count["inner_iterations"],
              "wall_s": time.perf_counter() - t0, "workers": workers,
              "variables": len(keys)}
    return MissionResult(success, status, design, {dv.key: dv.start for dv in mission.design},
                         float(f), None, shares, tasks, limits, sens, solver)
