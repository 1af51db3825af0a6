"""Solving a transcribed problem: initial guess, IPOPT or FATROP, checks, result.

:func:`solve` runs the baseline controller on the path (the initial guess and the
reference), builds the NLP, solves it (IPOPT by default; FATROP as an option), and if
a cold solve fails tries a mesh continuation (the same problem on half the intervals,
its re-simulated optimum as the start of the fine one) and then a homotopy on the
friction smoothing speed eps_v; then it
checks the answer independently: the optimal controls are re-simulated (:func:`replay`:
CasADi's IDAS at :func:`~dynamics.simulate.simulate_zoh`'s tolerances, one call per
interval, with output at 10 times as many points as the optimiser's Radau steps; an
interval where IDAS fails is redone by Radau IIA steps) and the largest distance between the
re-simulated front CG and the optimiser's nodes is reported as ``resim_error_m``. A
solve counts as a success only if the solver converged and that error is below 5 %
of the corridor half-width.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import time
from collections.abc import Callable
from pathlib import Path as FsPath
from typing import Any

import numpy as np

from atvsteer.dynamics.interrupt import check, interruptible
from atvsteer.dynamics.io import read_columns, to_jsonable, write_columns
from atvsteer.dynamics.model import Model, build_model
from atvsteer.dynamics.simulate import SimResult, simulate_zoh

from .baseline import run_baseline
from .guess import guess_from_simulation, kinematic_run
from .layouts import layout_for
from .mesh import MESH_MIN_INTERVALS
from .options import MAX_ITER, MAX_WALL_TIME, SolveOptions
from .problem import (
    OBJECTIVES,
    Problem,
    check_reach,
    integrand_function,
    integrands,
    parameters_along,
    vehicle_with,
)
from .strategies import FALLBACKS, Attempts, cold, make_solver, warm
from .summary import Attempt, Objective, OcpSummary
from .transcription import TERMS, MultipleShooting, Transcribed

__all__ = ["OcpResult", "solve", "make_solver", "stage_code", "guess_from_simulation",
           "run_metrics", "replay", "solution_columns", "read_solution", "MAX_ITER",
           "MAX_WALL_TIME", "SolveOptions", "MESH_MIN_INTERVALS", "Solved", "assemble"]

RESIM_FACTOR = 10
RESIM_LIMIT = 0.05  # of the tolerance


@dataclasses.dataclass
class OcpResult:
    """An optimal steering solution at the optimiser's nodes.

    Attributes
    ----------
    columns : dict of str to ndarray
        Per node (N + 1 values): ``s`` (m), the spatial states (``e_y``, ``e_psi``, ``t``
        ...), every model output (``x_front``, ``F_front_left``, ...) and the controls
        ``u_<name>`` (the value on the interval starting at the node; the last node
        repeats the last interval's).
    success : bool
        Solver converged and the re-simulation agrees (see module docstring).
    summary : OcpSummary
        Status, objective, energies, corridor deviation, iterations, times, baseline
        values, ``resim_error_m`` (:class:`~ocp.summary.OcpSummary`, read like the dict
        of ``summary.json``).
    resim : SimResult or None
        The independent re-simulation of the optimal controls.
    baseline : SimResult or None
        The baseline controller's run on the same path.
    nlp_solution : dict
        Scaled primal and dual solution (``x``, ``lam_x``, ``lam_g``) for warm starts.
    """

    columns: dict
    success: bool
    summary: OcpSummary
    resim: SimResult | None = None
    baseline: SimResult | None = None
    nlp_solution: dict = dataclasses.field(default_factory=dict)

    def __getitem__(self, name):
        """Column ``name`` at the nodes."""
        return self.columns[name]

    def save(self, folder: str | FsPath, summary: bool = True, nlp: bool = True,
             resim: bool = True) -> None:
        """Write the result into ``folder``.

        Files: ``solution.csv``, ``summary.json`` (unless ``summary`` is false),
        ``resim.csv`` (unless ``resim`` is false: :func:`replay` makes it again from
        ``solution.csv``), ``baseline.csv`` and ``nlp_solution.npz`` (unless ``nlp`` is
        false).
        """
        folder = FsPath(folder)
        write_columns(folder / "solution.csv", self.columns)
        if summary:
            (folder / "summary.json").write_text(json.dumps(to_jsonable(self.summary),
                                                            indent=2, allow_nan=False) + "\n")
        if resim and self.resim is not None:
            self.resim.save(folder / "resim.csv")
        if self.baseline is not None:
            self.baseline.save(folder / "baseline.csv")
        if nlp and self.nlp_solution:
            np.savez(folder / "nlp_solution.npz", **self.nlp_solution)

    @classmethod
    def load(cls, folder: str | FsPath) -> OcpResult:
        """Read a folder written by :meth:`save`."""
        folder = FsPath(folder)
        cols = read_columns(folder / "solution.csv", required=("s", "t"), min_rows=2,
                            finite=("s",), increasing=("s",))
        summary = OcpSummary.from_dict(json.loads((folder / "summary.json").read_text()))
        resim = SimResult.load(folder / "resim.csv") if (folder / "resim.csv").exists() \
            else None
        base = SimResult.load(folder / "baseline.csv") if (folder / "baseline.csv").exists() \
            else None
        nlp = dict(np.load(folder / "nlp_solution.npz")) if (folder / "nlp_solution.npz") \
            .exists() else {}
        return cls(cols, bool(summary.get("success")), summary, resim, base, nlp)


def stage_code(T: Transcribed, solver: str = "ipopt", compile: bool = True):
    """The compiled stage derivatives for ``T`` (:mod:`ocp.compiled`), or None, and why.

    Kept on ``T`` (and shared by its rebound copies). Returns (CompiledStage or None,
    a dict for the summary: ``status``, ``key``, ``compile_s``).
    """
    if not compile:
        return None, {"status": "uncompiled (compile = false)"}
    if solver != "ipopt":
        return None, {"status": "uncompiled (compiled derivatives are given to IPOPT only)"}
    from .compiled import OPT_LEVEL, compiled_stage, upgrade

    if "compiled" in T.solvers:
        cs = T.solvers["compiled"]
        if cs is not None and cs.level != OPT_LEVEL:
            better = upgrade(cs)  # the background build has finished: use it from now on
            if better is not None:
                for k in [k for k in T.solvers if k == "compiled_nlp" or
                          (isinstance(k, tuple) and k[-1] is True)]:
                    del T.solvers[k]
                T.solvers["compiled"] = cs = better
        return cs, {"status": "loaded" if cs else "uncompiled (no C compiler found)",
                    "key": cs.key if cs else None, "compile_s": 0.0,
                    "level": cs.level if cs else None}

    try:
        cs = compiled_stage(T)
    except (OSError, subprocess.CalledProcessError) as err:
        msg = getattr(err, "stderr", b"") or str(err).encode()
        return None, {"status": f"uncompiled (the C compiler failed: "
                                f"{' '.join(msg.decode(errors='replace').split())[:120]})"}
    check()  # a Ctrl-C while the compiler ran: stop now
    T.solvers["compiled"] = cs
    if cs is None:
        return None, {"status": "uncompiled (no C compiler found)"}
    return cs, {"status": cs.status, "key": cs.key, "compile_s": cs.compile_s,
                "library": cs.path, "level": cs.level}


def run_metrics(sim: SimResult, problem: Problem, vehicle_weight: float) -> dict:
    """Objective terms of a time-domain run and its peaks.

    The integrals are the run's own (:attr:`~dynamics.simulate.SimResult.integrals`,
    integrated by IDAS along its steps: every re-simulation and every run of
    :func:`~ocp.drive.drive`), else the trapezoid on its samples (a run read from a file).

    The terms use the integrands of the NLP (:func:`~ocp.problem.integrands`). Per unit
    weight, for comparisons between layouts (G the total weight, L the front unit's
    contact length): ``slip_energy_per_weight_m`` (J/N), ``torque`` (the integral of
    sum (F/G)^2 is per unit weight already), ``peak_FG``, ``peak_dF_FG`` (largest
    |F2 - F1| / G of a unit), ``steering_effort_s`` (integral of (M / (G L))^2, M the
    steering torque), ``min_load_per_wheel_load`` (smallest road-wheel load over the mean
    one, m g / (2 n)), ``energy_per_weight_m`` (sprocket work / G, J/N). On soil also
    ``peak_sinkage_m`` and ``mean_sinkage_m`` (the deepest track's sinkage: its peak and
    time mean, m) and ``peak_compaction_per_weight`` (the compaction resistance of all
    tracks / G). On ground that is not level also ``peak_load_transfer`` (the largest
    load-transfer ratio of a unit), ``min_slide_margin`` (the smallest of a unit) and
    ``climb_m`` (the rise in potential energy over G: the mean height gained, m).
    """
    c, t = sim.columns, sim.t
    v = problem.vehicle
    units = v.units
    par = {"front.tread": v.front.tread}  # the one parameter the integrands read
    soil = v.terrain.is_soil
    integ = integrands(problem.spec, units, c.__getitem__, par.__getitem__, soil)
    forces = [k for k in c if k.startswith("F_") and not k.startswith("FG")]
    # the integrator's own quadratures where the run has them (as accurate as its
    # states), else the trapezoid on the samples
    trap = {k: sim.integrals[k] if k in sim.integrals else
            float(np.trapezoid(np.broadcast_to(val, t.shape), t)) for k, val in integ.items()}
    out = {"slip": trap["slip"], "torque": trap["torque"], "steering": trap["steering"],
           "time": float(t[-1] - t[0]), "energy": trap["energy"], "sinkage": trap["sinkage"],
           "peak_sprocket_force_N": float(max(np.max(np.abs(c[k])) for k in forces)),
           "peak_FG": float(max(np.max(np.abs(c[f"FG_{u}_{s}"])) for u in
                                problem.vehicle.units for s in ("left", "right"))),
           "min_load_N": float(np.min(c["min_load"]))}
    if "e_y" in c:
        out["max_corridor_deviation_m"] = float(np.max(np.abs(c["e_y"])))
    out["slip_energy_per_weight_m"] = out["slip"] / vehicle_weight
    out["energy_per_weight_m"] = out["energy"] / vehicle_weight
    if soil:
        out["peak_sinkage_m"] = float(np.max(c["sinkage_max"]))
        out["mean_sinkage_m"] = float(np.trapezoid(c["sinkage_max"], t) / (t[-1] - t[0]))
        out["peak_compaction_per_weight"] = float(np.max(sum(
            c[f"compaction_{u}_{sd}"] for u in units for sd in ("left", "right")))
            / vehicle_weight)
    out["peak_dF_FG"] = float(max(np.max(np.abs(c[f"FG_{u}_right"] - c[f"FG_{u}_left"]))
                                  for u in units))
    GL = vehicle_weight * v.front.contact_length
    out["steering_effort_s"] = out["steering"] / GL**2
    out["min_load_per_wheel_load"] = float(min(
        np.min(c[f"min_load_{u}"]) / (v.weight(u) / (2 * v.unit(u).road_wheels))
        for u in units))
    if not v.ground.is_level:  # docs/model.md section 4a: the slope's figures
        out["peak_load_transfer"] = float(max(np.max(c[f"load_transfer_{u}"]) for u in units))
        out["min_slide_margin"] = float(min(np.min(c[f"slide_margin_{u}"]) for u in units))
        out["climb_m"] = float(c["potential_energy"][-1] - c["potential_energy"][0]) \
            / vehicle_weight
    return out


def _objective(metrics: dict, problem: Problem, scales: np.ndarray) -> float:
    return float(sum(problem.objective.get(t, 0.0) * metrics[t] / scales[k]
                     for k, t in enumerate(TERMS)))


@interruptible()
def solve(problem: Problem, transcription: MultipleShooting | None = None,
          options: SolveOptions | None = None, *, warm_from: OcpResult | None = None,
          baseline: SimResult | None = None, model: Model | None = None,
          transcribed: Transcribed | None = None, progress: Callable[[str], object] | None = None
          ) -> OcpResult:
    """Solve ``problem`` under ``transcription`` and check the answer.

    Parameters
    ----------
    problem : Problem
        The path-following problem.
    transcription : MultipleShooting, optional
        Default ``MultipleShooting(intervals=100)``.
    options : SolveOptions, optional
        How to solve (solver, caps, compiled derivatives, baseline controller,
        fallbacks, re-simulation); default ``SolveOptions()``.
    warm_from : OcpResult, optional
        A solution of the same transcription to start from (primal and dual, with
        the solver's warm-start options).
    baseline : SimResult, optional
        A baseline run to reuse (else the options' pure-pursuit controller is run, if
        ``options.baseline``; without one there is no baseline in the result and the
        optimiser starts from the kinematic guess). If
        it did not reach the end of the path, the optimiser starts from the kinematic
        guess instead (:func:`ocp.guess.kinematic_run`); the summary's ``guess`` says
        which start was used and ``baseline_reached_end`` whether the baseline made it.
    model : Model, optional
        A built model of ``problem.vehicle`` to reuse.
    transcribed : Transcribed, optional
        A built NLP to reuse (its solver is cached on it), for ``problem`` or for
        another problem of the same structure (:meth:`Transcribed.rebind`).
    progress : callable, optional
        ``progress(stage)`` is called with a short text as each stage starts
        (baseline, build, solve, re-simulation).

    Notes
    -----
    The attempts are the strategies of :mod:`ocp.strategies`: a cold start from the
    baseline (or a warm start), then, while none has converged and the wall-time cap
    is not used up, the mesh continuation (:mod:`ocp.mesh`; the same problem on half
    the intervals, recursively down to :data:`~ocp.mesh.MESH_MIN_INTERVALS`) and the
    eps_v homotopy. Without a C compiler or with FATROP the NLP is
    solved uncompiled; the summary's ``stage_code`` says which and why.

    Raises
    ------
    PathReachError
        The path is tighter than the vehicle or the corridor allows
        (:func:`~ocp.problem.check_reach`), found before any work.
    """
    opts = options or SolveOptions()
    say = progress or (lambda stage: None)
    check_reach(problem)
    if problem.design and opts.solver != "ipopt":
        raise ValueError("co-design (Problem.design) needs solver = 'ipopt': its static "
                         "variables are outside FATROP's stage structure")
    t_start = time.perf_counter()
    say("building the NLP")
    model = model or (transcribed.model if transcribed else build_model(problem.vehicle))
    # a reused NLP solves the problem given here: its parameters and bounds, never the
    # ones it was built for (rebind checks that the structure is the same)
    T = transcribed.rebind(problem) if transcribed is not None else \
        (transcription or MultipleShooting()).build(problem, model)
    cs, code_info = stage_code(T, opts.solver, opts.compile)
    if cs is not None and code_info["status"] == "compiled":
        say(f"compiled the stage derivatives in {cs.compile_s:.1f} s ({cs.level}; an "
            "optimised build for later runs goes on in the background)")
    t_build = time.perf_counter() - t_start
    t0 = time.perf_counter()
    if baseline is None and opts.baseline:
        say("baseline controller driving the path")
        baseline = run_baseline(problem, model, opts.controller)
    base = baseline
    t_base = time.perf_counter() - t0
    if base is not None and base.success:
        start, guess = base, "baseline"
    else:  # a failed guess is not a failed problem: start from the path's geometry
        if base is not None:
            say(f"the baseline did not reach the end ({base.stats.get('message')}): "
                "starting from the kinematic guess")
        start, guess = kinematic_run(problem, model), "kinematic"
    w_guess = guess_from_simulation(T, start)
    raw = T.terms(w_guess, np.ones(len(TERMS)))
    scales = np.maximum(np.abs(raw), 1e-9)
    at = Attempts(T, T.parameters(scales), w_guess, opts, cs, problem, model, base, scales,
                  say, guess=guess, resolve=solve)
    say(f"solving with {opts.solver} (at most {opts.max_iter} iterations, "
        f"{opts.max_wall_time:g} s)")
    if warm_from is not None and warm_from.nlp_solution:
        sol, info = warm(at, warm_from)
    else:
        sol, info = cold(at)
        for fallback in FALLBACKS:
            if info["converged"] or not at.budget_left(info):
                break
            sol, info = fallback(at, sol, info)
    if opts.resimulate:
        say("re-simulating the optimal controls")
    # the nlpsol construction is part of the build (made when the first attempt runs)
    res = assemble(Solved(T, problem, model, sol, info, at.log, scales, base,
                          t_build + at.solver_build_s, t_base, opts.solver, opts.resimulate,
                          guess, at.P))
    res.summary.wall_time_s = time.perf_counter() - t_start
    res.summary.stage_code = code_info
    return res


def solution_columns(problem: Problem, model: Model) -> tuple[str, ...]:
    """The columns of a solution of ``problem`` (:attr:`OcpResult.columns`), in order.

    ``s`` (m) and ``t`` (s) of the nodes, every model output, the layout's states that
    are no output, the model inputs ``u_<name>`` and the layout's controls that are no
    model input (``u_<control>``).
    """
    lay = layout_for(problem, model)
    names = ["s", "t", *model.output_names]
    names += [n for n in lay.states if n not in names]
    names += [f"u_{n}" for n in model.input_names]
    names += [f"u_{c}" for c in lay.controls if f"u_{c}" not in names]
    return tuple(names)


def read_solution(path, problem: Problem, model: Model,
                  transcription: MultipleShooting) -> dict[str, np.ndarray]:
    """A ``solution.csv`` of ``problem`` read back and checked for :func:`replay`.

    Parameters
    ----------
    path : path-like
        The file (written by :meth:`OcpResult.save`).
    problem : Problem
        The problem it solves (its layout decides the columns, its path and ground the
        grid).
    model : Model
        The problem's vehicle model.
    transcription : MultipleShooting
        The grid it was solved on (its node positions, :meth:`MultipleShooting.nodes`).

    Raises
    ------
    TableError
        One line naming the file: a column missing or one the layout does not have
        (a layout that does not match the columns), a non-finite value in a column
        :func:`replay` uses, a row count that is not the grid's, ``s`` or ``t`` not
        increasing, or node positions that are not the grid's.
    """
    from atvsteer.dynamics.io import TableError

    names = solution_columns(problem, model)
    lay = layout_for(problem, model)
    used = ["s", "t", *lay.states, *(f"u_{n}" for n in model.input_names),
            *(f"u_{c}" for c in lay.controls)]
    nodes = transcription.nodes(problem)
    cols = read_columns(path, required=names, allowed=names, finite=used, min_rows=2,
                        increasing=("s", "t"))
    if len(cols["s"]) != len(nodes):
        raise TableError(f"{path}: {len(cols['s'])} rows; the grid of the scenario's [ocp] "
                         f"(intervals = {transcription.intervals}) has {len(nodes)} nodes")
    off = float(np.max(np.abs(cols["s"] - nodes)))
    if off > 1e-6 * max(problem.path.length, 1.0):
        raise TableError(f"{path}: column 's' is not the grid's node positions (off by "
                         f"{off:.3g} m on a path of {problem.path.length:.4g} m)")
    return cols


def replay(columns: dict, problem: Problem, model: Model, substeps: int = RESIM_FACTOR,
           vehicle=None) -> SimResult:
    """The node controls of a solution played back on the vehicle (the re-simulation).

    ``columns``: a solution's node columns (:attr:`OcpResult.columns`, or its
    ``solution.csv``): ``t``, ``s``, the layout's states and controls and the model's
    inputs ``u_<name>``. Each interval is one IDAS call on the compiled model code (output
    at ``substeps`` points; an interval where IDAS fails is redone by Radau IIA steps),
    an adaptive scheme independent of the NLP's fixed Radau collocation, from the inputs
    at its start node to those at its end, which differ where an actuator state ramps (the
    layout's
    :meth:`~ocp.layouts.Layout.model_inputs`). ``vehicle``: the vehicle driven (default
    the problem's; a co-designed one). Returns the run with the path columns ``s_path``
    and ``e_y`` and the layout's actuator states and their rates, as the baseline has
    them.
    """
    vehicle = problem.vehicle if vehicle is None else vehicle
    lay = layout_for(problem, model)
    t = np.asarray(columns["t"], float)
    X = np.column_stack([columns[n] for n in lay.states])
    U = np.column_stack([columns[f"u_{c}"] for c in lay.controls]) if lay.controls else \
        np.zeros((len(t), 0))
    ufix = model.default_inputs(problem.speed, vehicle)
    uf = np.column_stack([columns[f"u_{n}"] for n in model.input_names])[:-1]
    rows = []
    for k in range(len(t) - 1):  # at node k + 1, still under the controls of interval k
        st = dict(zip(lay.states, X[k + 1], strict=True))
        ct = dict(zip(lay.controls, U[k], strict=True))
        rows.append(lay.model_inputs(model, ufix, st.__getitem__, ct.__getitem__))
    u_end = np.array(rows, float).reshape(len(t) - 1, model.nu)
    path, s = problem.path, np.asarray(columns["s"], float)
    st0 = {n: X[0, k] for k, n in enumerate(lay.states)}
    px, py = path.to_cartesian(s[:1], X[:1, lay.index("e_y")])
    pose = {"X": px[0], "Y": py[0], "theta": path.pose(s[:1])[2][0] + st0["e_psi"]}
    x0 = np.array([pose[n] if n in pose else st0[n] for n in model.state_names], float)
    # each interval on its ground (the parameters at its start node)
    p = parameters_along(problem, model, s[:-1], vehicle)
    run = simulate_zoh(model, np.diff(t), uf, x0, p, method="idas",
                       substeps=substeps, warn=False, inputs_end=u_end,
                       quadrature=integrand_function(problem, model))
    s_r, e_r = path.to_frenet(run["x_front"], run["y_front"], s_hint=np.interp(run.t, t, s))
    run.columns["s_path"], run.columns["e_y"] = s_r, e_r
    acts = lay.spec.actuator_columns(run.columns)
    for a, c in lay.actuators.items():
        run.columns[a] = acts[a]
        run.columns[f"u_{c}"] = np.gradient(acts[a], run.t) if len(acts[a]) > 1 else 0 * acts[a]
    return run


def _inputs(T, model, X, U, vehicle):
    """Model inputs at each node from the states there and the controls of an interval."""
    ufix = model.default_inputs(T.problem.speed, vehicle)
    rows = []
    for k in range(len(X)):
        st = dict(zip(T.states, X[k], strict=True))
        ct = dict(zip(T.controls, U[k], strict=True))
        rows.append(T.layout.model_inputs(model, ufix, st.__getitem__, ct.__getitem__))
    return np.array(rows, float).reshape(len(X), model.nu)


def _node_outputs(T, model, X, U, vehicle):
    """Model outputs at the nodes (Newton solve of z; inputs of the interval ahead).

    Returns the model states, the inputs at the nodes (interval ahead; the last node
    repeats the last interval's) and the outputs. (The inputs at the end of each
    interval, which differ where an actuator ramps, are :func:`replay`'s.)
    """
    N = T.N
    Ue = np.vstack([U, U[-1:]]) if N else U
    uf = _inputs(T, model, X, Ue, vehicle)  # at node k with the controls of interval k
    path = T.problem.path
    s = T.node_s()
    st = {n: X[:, k] for k, n in enumerate(T.states)}
    px, py = path.to_cartesian(s, st["e_y"])
    pose = {"X": px, "Y": py, "theta": path.pose(s)[2] + st["e_psi"]}
    xm = np.column_stack([pose[n] if n in pose else st[n] for n in model.state_names])
    # the ground of the interval ahead (Problem.patches), the last node the last one's
    P = parameters_along(T.problem, model, np.append(s[:-1], s[-2]) if N else s, vehicle)
    out = model.closed.map(N + 1)(xm.T, uf.T, P.T)
    Y = np.array(out[1]).T
    return xm, uf, {n: Y[:, k] for k, n in enumerate(model.output_names)}


@dataclasses.dataclass
class Solved:
    """A solve's outcome before it is checked and written up as a result (:func:`assemble`).

    Attributes
    ----------
    T : Transcribed
        The NLP that was solved.
    problem : Problem
        The problem it solved (its parameters).
    model : Model
        The model of the problem's vehicle.
    sol : dict
        The solution: ``x``, ``f``, ``g``, ``lam_x``, ``lam_g`` (scaled, as the NLP's).
    info : dict
        The last attempt's ``status``, ``converged``, ``iterations``,
        ``constraint_violation``.
    attempts : list of dict
        Every attempt (:class:`~ocp.summary.Attempt` fields), in order.
    scales : numpy.ndarray
        The objective terms' scales (their values on the initial guess).
    base : SimResult or None
        The baseline run, if one was made.
    t_build : float
        Wall time of the NLP's build, s.
    t_base : float
        Wall time of the baseline, s.
    solver : str
        "ipopt" or "fatrop".
    resimulate : bool
        Re-simulate the optimal controls (the independent check).
    guess : str
        The start: "baseline" or "kinematic".
    P_nlp : array_like
        The NLP's parameter vector (kept for a warm start).
    """

    T: Transcribed
    problem: Problem
    model: Model
    sol: dict
    info: dict
    attempts: list
    scales: np.ndarray
    base: SimResult | None
    t_build: float
    t_base: float = 0.0
    solver: str = "ipopt"
    resimulate: bool = True
    guess: str = "baseline"
    P_nlp: Any = ()


def assemble(solved: Solved) -> OcpResult:
    """The checked result of a solve: node columns, the re-simulation, the summary.

    Parameters
    ----------
    solved : Solved
        The solve's outcome.
    """
    T, problem, model, sol, info = (solved.T, solved.problem, solved.model, solved.sol,
                                    solved.info)
    attempts, scales, base, resimulate = (solved.attempts, solved.scales, solved.base,
                                          solved.resimulate)
    X, U, V = T.unpack(sol["x"])
    design = T.design_values(sol["x"])
    vehicle = vehicle_with(problem.vehicle, design)  # the co-designed vehicle, if any
    xm, uf, ycols = _node_outputs(T, model, X, U, vehicle)
    t_nodes = X[:, T.layout.index("t")]
    cols = {"s": T.node_s(), "t": t_nodes}
    cols.update(ycols)
    for k, n in enumerate(T.states):
        if n not in cols:
            cols[n] = X[:, k]
    for k, n in enumerate(model.input_names):
        cols[f"u_{n}"] = uf[:, k]
    Ue = np.vstack([U, U[-1:]]) if T.N else U
    for k, n in enumerate(T.controls):
        if f"u_{n}" not in cols:  # a control that is no model input (an actuator rate)
            cols[f"u_{n}"] = Ue[:, k]
    terms = T.terms(sol["x"], scales)
    W = problem.vehicle.total_weight
    resim, resim_err, resim_dev = None, np.nan, np.nan
    durations = np.diff(t_nodes)
    if resimulate and not (np.all(np.isfinite(xm)) and np.all(durations > 0)):
        resimulate = False  # a diverged iterate: nothing meaningful to re-simulate
        resim_skipped = True
    else:
        resim_skipped = False
    if resimulate:
        resim = replay(cols, problem, model, RESIM_FACTOR * T.ms, vehicle)
        idx = np.arange(0, len(resim.t), RESIM_FACTOR * T.ms)
        if resim.success and len(idx) == T.N + 1:
            dx = resim["x_front"][idx] - cols["x_front"]
            dy = resim["y_front"][idx] - cols["y_front"]
            resim_err = float(np.max(np.hypot(dx, dy)))
        resim_dev = float(np.max(np.abs(resim["e_y"])))
    reached = base is not None and base.success
    base_m = run_metrics(base, problem, W) if base is not None else {}
    opt_m = run_metrics(resim, problem, W) if resim is not None else {}
    # a baseline that did not reach the end (or none) has no objective to compare with
    obj_base = _objective(base_m, problem, scales) if reached else np.nan
    obj_opt = _objective(opt_m, problem, scales) if opt_m else np.nan
    converged = info["converged"]
    resim_ok = bool(np.isfinite(resim_err) and resim_err < RESIM_LIMIT * problem.tolerance)
    success = converged and not resim_skipped and (resim_ok or not resimulate)
    if not converged:
        status_text = f"solver did not converge: {info['status']}"
    elif resim_skipped:
        status_text = "solution not finite or time not increasing: not re-simulated"
    elif resimulate and not resim_ok:
        status_text = (f"re-simulation disagrees: resim_error_m = {resim_err:.3g} m "
                       f"(limit {RESIM_LIMIT * problem.tolerance:.3g} m)")
    else:
        status_text = "ok"
    summary = OcpSummary(
        success=success, status=status_text, solver=solved.solver,
        solver_status=info["status"],
        iterations=info["iterations"], constraint_violation=info["constraint_violation"],
        solve_wall_time_s=sum(a["solve_wall_s"] for a in attempts),
        build_wall_time_s=solved.t_build, baseline_wall_time_s=solved.t_base,
        attempts=[Attempt.from_dict(a) for a in attempts],
        objective=Objective(
            name=problem.objective_name, terms=dict(problem.objective),
            value_nlp=float(sol["f"]), value_resim=obj_opt, value_baseline=obj_base,
            improvement_vs_baseline_percent=100 * (1 - obj_opt / obj_base)
            if obj_base and np.isfinite(obj_base) else np.nan,
            term_scales=dict(zip(TERMS, scales, strict=True)), units=OBJECTIVES),
        terms_nlp=dict(zip(TERMS, terms, strict=True)),
        optimal=opt_m, baseline=base_m,
        slip_energy_J=opt_m.get("slip", np.nan),
        peak_sprocket_force_N=opt_m.get("peak_sprocket_force_N", np.nan),
        max_corridor_deviation_m=float(np.max(np.abs(cols["e_y"]))),
        max_corridor_deviation_resim_m=resim_dev,
        resim_error_m=resim_err, resim_limit_m=RESIM_LIMIT * problem.tolerance,
        resim_steps_per_interval=RESIM_FACTOR * T.ms,
        tolerance_m=problem.tolerance, path_length_m=problem.path.length,
        terminal=problem.terminal,
        final_e_y_m=float(cols["e_y"][-1]),
        final_e_psi_rad=float(cols["e_psi"][-1]),
        # honest comparisons: does each side stay in the corridor? (the re-simulation
        # may differ from the nodes by up to resim_limit_m)
        baseline_in_corridor=bool(reached and base_m.get("max_corridor_deviation_m", np.inf)
                                  <= problem.tolerance * (1 + 1e-6)),
        optimal_in_corridor=bool(resim_dev <= problem.tolerance * (1 + RESIM_LIMIT)),
        final_time_s=float(t_nodes[-1]),
        layout=problem.layout_name,
        design=design,
        transcription=T.size,
        controls=list(T.controls),
        guess=solved.guess, baseline_reached_end=reached,
    )
    nlp = {"x": np.array(sol["x"]).ravel(), "lam_x": np.array(sol["lam_x"]).ravel(),
           "lam_g": np.array(sol["lam_g"]).ravel(), "p": np.asarray(solved.P_nlp, float)}
    return OcpResult(cols, success, summary, resim, base, nlp)
