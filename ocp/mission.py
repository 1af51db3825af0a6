"""Mission design: one vehicle design optimised with the steering of every task it does.

A :class:`Mission` is a set of :class:`Task` (each an optimal steering problem: a path,
a ground, a speed, an objective and a corridor, with a weight: how much of the duty it
is), the :class:`DesignVariable` they share and the :class:`Limit` every task (or some)
must keep. Its design variables are

- any co-design key of a task's vehicle (:func:`~ocp.problem.design_target`: the
  joint position, a unit's mass, track length and tread, CG height, differential
  biases, the torque split, ...), a decision variable in each task that has it;
- the steering actuator's size: ``steering.rate_max`` (rad/s, the articulation servo's
  rate rating: every task's commanded rate is bounded by it) and
  ``steering.torque_max`` (N m, its torque rating: every task's steering torque, the
  joint torque of the articulated layout or the skid-steering yaw moment, is bounded
  by it at every stage point).

The mission's objective is the weighted sum of the tasks' objectives, each scaled as
``optimize`` scales it (by its terms' values on its own initial guess at the starting
design), so that a weight says how much of the duty a task is and two identical tasks
of weights w1, w2 give one task's optimum times w1 + w2. Limits bound a metric of the
tasks (:data:`LIMIT_METRICS`): the peak steering torque, the peak sprocket force, the
peak sinkage (soil) at every stage point, and the vehicle's total mass.

:func:`solve_mission` solves it as one NLP: every task's transcription (its own
decision variables) and the shared design vector, the mission's objective and limits
on top: exact first and second derivatives, each task's from its compiled stage code
(:func:`compile_derivatives`, the design's columns included) and the mission's own rows
through CasADi, the block structure (the tasks meet only in the design variables) left
to the linear solver. The answer is
checked as ``optimize`` checks one: every task's steering re-simulated on the optimal
design (:class:`MissionResult` holds each task's :class:`~ocp.solver.OcpResult`).
:func:`pareto` sweeps a second objective by an epsilon constraint, each point started
from its neighbour; :attr:`MissionResult.sensitivities` are the derivatives of the
optimum with respect to every active bound and limit, from the multipliers.
"""

from __future__ import annotations

import dataclasses
import math
import re
import time
from collections.abc import Callable, Sequence
from typing import Any

import casadi as ca
import numpy as np

from atvsteer.dynamics.model import Model, build_model
from atvsteer.dynamics.params import Vehicle, vehicle_with

from .baseline import PurePursuit, run_baseline
from .guess import kinematic_run
from .layouts import ArticulationOptions
from .problem import Problem, design_target
from .solver import Solved, assemble, guess_from_simulation
from .transcription import TERMS, MultipleShooting, Transcribed

__all__ = ["Task", "DesignVariable", "Limit", "Mission", "MissionResult", "solve_mission",
           "pareto", "prepare", "MissionNlp", "objective_at", "SIZING_KEYS", "LIMIT_METRICS",
           "SECOND_OBJECTIVES", "task_keys", "MissionError", "ACTIVE", "compile_derivatives",
           "nlp_solver", "run_nlp", "mission_result"]

#: The steering actuator's sizing keys and their units.
SIZING_KEYS = {"steering.rate_max": "rad/s", "steering.torque_max": "N m"}

#: The cost of a sizing variable over its full range, a share of the tasks' weights
#: (:func:`prepare`): small against any objective, large against IPOPT's tolerance.
SIZING_COST = 1e-5

#: IPOPT's tolerance of a mission's solves: tighter than ``optimize``'s 1e-8, since the
#: sensitivities are read from the multipliers (at 1e-8 they were 5e-5 off on the
#: test's mission, at 1e-10 within 2e-6 of central differences; two more iterations).
TOLERANCE = 1e-10

#: A bound or limit within this share of its scale (of the limit) is active.
ACTIVE = 1e-6

#: The metrics a limit bounds, with their units.
LIMIT_METRICS = {"peak_steering_torque": "N m", "peak_sprocket_force": "N",
                 "peak_sinkage": "m", "mass": "kg"}


class MissionError(ValueError):
    """A mission that cannot be set up (one line naming the task or key)."""


@dataclasses.dataclass(frozen=True)
class Task:
    """One job of the vehicle's duty.

    Attributes
    ----------
    name : str
        Its name in the outputs (unique in a mission).
    problem : Problem
        Its optimal steering problem (path, ground, speed, objective, corridor), its
        vehicle the starting design.
    weight : float
        Its share of the duty (>= 0).
    transcription : MultipleShooting
        Its grid.
    """

    name: str
    problem: Problem
    weight: float = 1.0
    transcription: MultipleShooting = MultipleShooting()

    def __post_init__(self):
        if not (isinstance(self.weight, (int, float)) and math.isfinite(self.weight)
                and self.weight >= 0):
            raise MissionError(f"task {self.name!r}: weight = {self.weight!r} must be a "
                               "finite number >= 0")
        if self.problem.design:
            raise MissionError(f"task {self.name!r}: its problem co-designs "
                               f"{sorted(self.problem.design)}; a mission's design is its "
                               "own (Mission.design)")


@dataclasses.dataclass(frozen=True)
class DesignVariable:
    """A design variable of the mission: a co-design key or a sizing key.

    Attributes
    ----------
    key : str
        A co-design key of a task's vehicle (``joint.front_to_joint``, ``front.mass``,
        ...) or a sizing key of :data:`SIZING_KEYS`.
    lower, upper : float
        Its bounds (SI units, as the key's).
    start : float
        Its starting value.
    """

    key: str
    lower: float
    upper: float
    start: float

    def __post_init__(self):
        vals = (self.lower, self.upper, self.start)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals):
            raise MissionError(f"design.{self.key}: bounds and start must be finite numbers")
        if not self.lower < self.upper:
            raise MissionError(f"design.{self.key}: min = {self.lower:g} must be below "
                               f"max = {self.upper:g}")
        if not self.lower <= self.start <= self.upper:
            raise MissionError(f"design.{self.key}: start = {self.start:g} lies outside "
                               f"[{self.lower:g}, {self.upper:g}]")
        if self.key in SIZING_KEYS and self.lower <= 0:
            raise MissionError(f"design.{self.key}: a rating must be > 0 (min = "
                               f"{self.lower:g})")

    @property
    def sizing(self) -> bool:
        """Whether it sizes the steering actuator (else it is a vehicle parameter)."""
        return self.key in SIZING_KEYS


@dataclasses.dataclass(frozen=True)
class Limit:
    """An upper limit on a metric of the mission.

    Attributes
    ----------
    metric : str
        One of :data:`LIMIT_METRICS`.
    upper : float
        The limit (the metric's unit).
    tasks : tuple of str
        The tasks it binds (empty: every task that reports the metric; ``mass`` binds
        the vehicle, not a task).
    """

    metric: str
    upper: float
    tasks: tuple[str, ...] = ()

    def __post_init__(self):
        if self.metric not in LIMIT_METRICS:
            raise MissionError(f"limits.{self.metric}: allowed are "
                               f"{', '.join(LIMIT_METRICS)}")
        if not (isinstance(self.upper, (int, float)) and math.isfinite(self.upper)
                and self.upper > 0):
            raise MissionError(f"limits.{self.metric} = {self.upper!r}: must be a finite "
                               "number > 0")


def task_keys(task: Task, design: Sequence[DesignVariable]) -> tuple[str, ...]:
    """The vehicle co-design keys of ``design`` that ``task``'s vehicle has."""
    out = []
    for dv in design:
        if dv.sizing:
            continue
        try:
            design_target(task.problem.vehicle, dv.key)
        except ValueError:
            continue
        out.append(dv.key)
    return tuple(out)


def _reports(task: Task, metric: str) -> bool:
    """Whether a task reports a limit's metric (sinkage on soil only)."""
    return metric != "peak_sinkage" or task.problem.vehicle.terrain.is_soil


@dataclasses.dataclass(frozen=True)
class Mission:
    """Tasks, the design they share and the limits they keep (module docstring).

    Raises
    ------
    MissionError
        No task, two tasks of one name, every weight zero, a design key no task's
        vehicle has (or a sizing key no task can use), a limit on a metric no task
        reports or on a task the mission has not, a mass limit without masses.
    """

    tasks: tuple[Task, ...]
    design: tuple[DesignVariable, ...] = ()
    limits: tuple[Limit, ...] = ()

    def __post_init__(self):
        names = [t.name for t in self.tasks]
        if not names:
            raise MissionError("tasks: a mission needs at least one task")
        dup = next((n for k, n in enumerate(names) if n in names[:k]), None)
        if dup is not None:
            raise MissionError(f"tasks: two tasks are named {dup!r}")
        if not any(t.weight > 0 for t in self.tasks):
            raise MissionError("tasks: every weight is 0; give a task a weight > 0")
        keys = [dv.key for dv in self.design]
        dup = next((k for i, k in enumerate(keys) if k in keys[:i]), None)
        if dup is not None:
            raise MissionError(f"design.{dup}: given twice")
        for dv in self.design:
            if dv.sizing:
                if dv.key == "steering.rate_max" and not any(
                        _rated(t.problem) for t in self.tasks):
                    raise MissionError(f"design.{dv.key}: sizes the articulation servo's "
                                       "rate; no task's layout steers by it")
                own = next(((t.name, j) for t in self.tasks
                            if isinstance(t.problem.options, ArticulationOptions)
                            for j, b in t.problem.options.joint_bounds.items()
                            if "rate_max" in b), None)
                if dv.key == "steering.rate_max" and own is not None:
                    raise MissionError(f"tasks.{own[0]}: ocp.joints.{own[1]}.rate_max: the "
                                       f"rate is sized by design.{dv.key}; remove one")
            elif not any(dv.key in task_keys(t, self.design) for t in self.tasks):
                why = self._why_not(dv.key)
                raise MissionError(f"design.{dv.key}: no task's vehicle has it ({why})")
        for lim in self.limits:
            bad = [n for n in lim.tasks if n not in names]
            if bad:
                raise MissionError(f"limits.{lim.metric}: task {bad[0]!r} is not in the "
                                   f"mission (tasks: {', '.join(names)})")
            if lim.metric != "mass" and not self.limited(lim):
                raise MissionError(f"limits.{lim.metric}: no task reports it (the sinkage "
                                   "is a soil metric)")

    def _why_not(self, key: str) -> str:
        try:
            design_target(self.tasks[0].problem.vehicle, key)
        except ValueError as err:
            return str(err).removeprefix(f"design.{key}: ")
        return "unknown key"

    def limited(self, lim: Limit) -> list[Task]:
        """The tasks a limit binds."""
        return [t for t in self.tasks if (not lim.tasks or t.name in lim.tasks)
                and _reports(t, lim.metric)]

    def variable(self, key: str) -> DesignVariable | None:
        """The design variable of ``key`` (None if the mission has none)."""
        return next((dv for dv in self.design if dv.key == key), None)

    def start_vehicle(self, task: Task) -> Vehicle:
        """A task's vehicle at the starting design."""
        keys = task_keys(task, self.design)
        return vehicle_with(task.problem.vehicle, {k: self.variable(k).start  # type: ignore
                                                   for k in keys})


def _rated(problem: Problem) -> bool:
    """Whether a task steers by servo rates that the rate rating bounds.

    Those its layout names (:meth:`~ocp.layouts.LayoutSpec.rated_controls`: the
    commanded rate of every servo joint).
    """
    return bool(problem.spec.rated_controls(problem))


@dataclasses.dataclass
class MissionResult:
    """A mission's optimum, checked task by task.

    Attributes
    ----------
    success : bool
        The joint solve converged and every task's re-simulation agrees with it.
    status : str
        "ok", or what failed (the solver's status; the task whose check failed).
    design : dict
        Design key -> its optimal value (SI).
    start : dict
        Design key -> its starting value.
    objective : float
        The mission's objective at the optimum (weighted, scaled as ``optimize``).
    objective_start : float
        The mission's objective of the starting design with each task's own optimal
        steering (None until :func:`solve_mission` is asked for it: ``compare_start``).
    shares : dict
        Task -> its weighted objective over the sum of the tasks' (the objective less
        the sizing variables' small cost, :data:`SIZING_COST`).
    tasks : dict
        Task -> its :class:`~ocp.solver.OcpResult` at the optimal design.
    limits : list of dict
        Per limit: metric, tasks, limit, value at the optimum, multiplier, active.
    sensitivities : list of dict
        Per bound or limit: what a unit of it is worth, d(objective)/d(bound) (0 for an
        inactive one), from the multipliers.
    solver : dict
        Status, iterations, constraint violation, wall times (s), size.
    nlp : dict
        The joint NLP's solution (x, lam_x, lam_g), for a warm start.
    """

    success: bool
    status: str
    design: dict
    start: dict
    objective: float
    objective_start: float | None
    shares: dict
    tasks: dict
    limits: list
    sensitivities: list
    solver: dict
    nlp: dict = dataclasses.field(default_factory=dict)
    #: the assembled NLP (for :func:`pareto` and :func:`objective_at`; not written)
    joint: Any = dataclasses.field(default=None, repr=False)


@dataclasses.dataclass
class _Part:
    """One task's piece of the joint NLP."""

    task: Task
    problem: Problem
    model: Model
    T: Transcribed
    keys: tuple[str, ...]
    P: np.ndarray
    w0: np.ndarray
    scales: np.ndarray
    base: Any
    guess: str
    fn: ca.Function


def _part(mission: Mission, task: Task, controller: PurePursuit) -> _Part:
    """Transcribe a task at the starting design, with its baseline start and scales."""
    keys = task_keys(task, mission.design)
    v0 = mission.start_vehicle(task)
    changes: dict[str, Any] = {"vehicle": v0, "design": {
        k: (mission.variable(k).lower, mission.variable(k).upper) for k in keys}}  # type: ignore
    rate = mission.variable("steering.rate_max")
    if rate is not None and _rated(task.problem):
        # the rating bounds the rate, not the option
        changes["options"] = dataclasses.replace(task.problem.options, rate_max=rate.upper)
    pr = dataclasses.replace(task.problem, **changes)
    model = build_model(pr.vehicle)
    T = task.transcription.build(pr, model)
    base = run_baseline(pr, model, controller)
    start, guess = (base, "baseline") if base.success else (kinematic_run(pr, model),
                                                            "kinematic")
    w0 = guess_from_simulation(T, start)
    raw = T.terms(w0, np.ones(len(TERMS)))
    scales = np.maximum(np.abs(raw), 1e-9)
    P = T.parameters(scales)
    W, Ps = T.nlp["x"], T.nlp["p"]
    # a CasADi name is letters, digits and single underscores; a task's name need not be
    fn = ca.Function("task" + "".join("_" + w for w in re.findall(r"[A-Za-z0-9]+", task.name)),
                     [W, Ps], [T.nlp["f"], T.nlp["g"]])
    return _Part(task, pr, model, T, keys, P, w0, scales, base, guess, fn)


def _steering(part: _Part) -> Callable:
    """The stage-point values of the steering torques (N m) of a task's layout."""
    spec = part.problem.spec
    return spec.steering_torques


def _forces(part: _Part) -> Callable:
    """The stage-point sprocket forces (N) of every track of a task's vehicle."""
    units = part.problem.vehicle.units
    return lambda get, par: [get(f"F_{u}_{s}") for u in units for s in ("left", "right")]


def _sinkage(get, par) -> list:
    return [get("sinkage_max")]


_VALUES = {"peak_steering_torque": _steering, "peak_sprocket_force": _forces,
           "peak_sinkage": lambda part: _sinkage}


@dataclasses.dataclass
class MissionNlp:
    """A mission's assembled NLP (:func:`prepare`), and where each part of it sits."""

    parts: list[_Part]
    nlp: dict
    x0: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    slices: list[slice]  # each task's own variables in x
    d_index: dict  # design key -> index in x
    d_scale: dict  # design key -> scale
    g_slices: list[slice]  # each task's constraints in g
    limit_rows: list[tuple[Limit, slice, float]]  # (limit, rows in g, row scale)
    eps_row: int | None  # the epsilon constraint's row (pareto), None without
    objective_fn: ca.Function  # x -> mission objective
    second: ca.Function | None  # x -> the Pareto front's second objective
    #: (what a block of rows of g states, its rows): for the reason a solve failed
    groups: list[tuple[str, slice]] = dataclasses.field(default_factory=list)
    #: IPOPT solvers of this NLP made so far, by (iteration cap, wall cap, warm start)
    solvers: dict = dataclasses.field(default_factory=dict, repr=False)
    #: the objective's part beyond the tasks' (the sizing cost), an expression of x
    f_extra: Any = 0.0
    #: the rows of g beyond the tasks' (ratings, limits, the Pareto bound): (rows, expr)
    extras: list = dataclasses.field(default_factory=list, repr=False)
    #: IPOPT's derivative options from the tasks' compiled stage code (:func:`compile`)
    options: dict = dataclasses.field(default_factory=dict, repr=False)
    #: how the derivatives are evaluated: "compiled", or "uncompiled (why)"
    stage_code: str = "uncompiled (not asked)"

    def worst(self, x, g) -> tuple[str, float]:
        """The block of constraints an iterate violates most, and by how much (scaled).

        ``("", 0.0)`` if it violates none (beyond 1e-6 of its scale).
        """
        g = np.asarray(g, float).ravel()
        viol = np.maximum(np.maximum(self.lbg - g, g - self.ubg), 0.0)
        best, where = 1e-6, ""
        for label, rows in self.groups:
            v = float(np.max(viol[rows], initial=0.0))
            if v > best:
                best, where = v, label
        return where, (best if where else 0.0)


def _assemble_joint(mission: Mission, parts: list[_Part], second: str | None = None
                    ) -> MissionNlp:
    """One NLP of every task's variables and the shared design (module docstring)."""
    keys = [dv.key for dv in mission.design]
    scale = {dv.key: max(abs(dv.lower), abs(dv.upper)) for dv in mission.design}
    own = [p.T.nlp["x"].numel() - p.T.nd for p in parts]
    n_own = sum(own)
    x = ca.MX.sym("x", n_own + len(keys))
    d = {k: x[n_own + j] for j, k in enumerate(keys)}  # scaled
    slices, k0 = [], 0
    for n in own:
        slices.append(slice(k0, k0 + n))
        k0 += n
    f = 0
    g, lbg, ubg, g_slices = [], [], [], []
    groups: list[tuple[str, slice]] = []
    extras: list[tuple[slice, Any]] = []
    n_g = 0
    for part, sl in zip(parts, slices, strict=True):
        W = ca.vertcat(x[sl.start:sl.stop], *[d[k] for k in part.T.design])
        fk, gk = part.fn(W, part.P)
        f = f + part.task.weight * fk
        g.append(gk)
        lbg.append(part.T.lbg)
        ubg.append(part.T.ubg)
        g_slices.append(slice(n_g, n_g + gk.numel()))
        groups.append((f"task {part.task.name}: its path, corridor and model constraints",
                       g_slices[-1]))
        n_g += gk.numel()
    phys = {k: d[k] * scale[k] for k in keys}
    # a rating the objective does not need is indeterminate between the peak it bounds
    # and its max: a cost of SIZING_COST of the weights per full range picks the
    # smallest rating that serves the optimum (the actuator this design needs)
    weight = sum(p.task.weight for p in parts)
    f_extra = 0
    for dv in mission.design:
        if dv.sizing:
            f_extra = f_extra + SIZING_COST * weight * (phys[dv.key] - dv.lower) / (
                dv.upper - dv.lower)
    f = f + f_extra
    # the steering actuator's rating: every task's commanded rate within it
    rate = mission.variable("steering.rate_max")
    if rate is not None:
        for part, sl in zip(parts, slices, strict=True):
            if not _rated(part.problem):
                continue
            W = ca.vertcat(x[sl.start:sl.stop], *[d[k] for k in part.T.design])
            _, Uk, _, _ = part.T.variable_parts(W)
            for name in part.problem.spec.rated_controls(part.problem):  # every servo's
                i = part.T.controls.index(name)
                u = Uk[i, :].T * part.T.u_scale[i]
                rows = ca.vertcat(u - phys[rate.key], -u - phys[rate.key]) / rate.upper
                g.append(rows)
                extras.append((slice(n_g, n_g + rows.numel()), rows))
                lbg.append(np.full(rows.numel(), -np.inf))
                ubg.append(np.zeros(rows.numel()))
                groups.append((f"task {part.task.name}: its steering rate within "
                               f"{rate.key}", slice(n_g, n_g + rows.numel())))
                n_g += rows.numel()
    limit_rows = []
    torque = mission.variable("steering.torque_max")
    bounds = list(mission.limits)
    if torque is not None:  # the rating bounds every task's steering torque
        bounds.append(Limit("peak_steering_torque", torque.upper))
    for lim in bounds:
        sized = torque is not None and lim is bounds[-1] and lim.metric == \
            "peak_steering_torque" and lim not in mission.limits
        if lim.metric == "mass":
            total = 0.0
            for u in parts[0].problem.vehicle.units:
                key = f"{u}.mass"
                total = total + (phys[key] if key in phys else
                                 parts[0].task.problem.vehicle.unit(u).mass)
            row = ca.vertcat(total / lim.upper)
            g.append(row)
            extras.append((slice(n_g, n_g + 1), row))
            lbg.append(np.array([-np.inf]))
            ubg.append(np.array([1.0]))
            limit_rows.append((lim, slice(n_g, n_g + 1), lim.upper))
            groups.append((f"the limit mass <= {lim.upper:g} kg", slice(n_g, n_g + 1)))
            n_g += 1
            continue
        start = n_g
        for part, sl in zip(parts, slices, strict=True):
            if part.task not in mission.limited(lim):
                continue
            W = ca.vertcat(x[sl.start:sl.stop], *[d[k] for k in part.T.design])
            vals = part.T.stage_values(_VALUES[lim.metric](part), W, part.P)
            vals = ca.reshape(vals, -1, 1)
            if sized:  # |M| <= the rating, a design variable
                assert torque is not None
                rows = ca.vertcat(vals - phys[torque.key], -vals - phys[torque.key]) / \
                    torque.upper
                lo, hi = np.full(rows.numel(), -np.inf), np.zeros(rows.numel())
            else:
                rows = vals / lim.upper
                lo, hi = np.full(rows.numel(), -1.0), np.full(rows.numel(), 1.0)
                if lim.metric == "peak_sinkage":
                    lo = np.full(rows.numel(), -np.inf)
            g.append(rows)
            extras.append((slice(n_g, n_g + rows.numel()), rows))
            lbg.append(lo)
            ubg.append(hi)
            what = (f"its steering torque within {torque.key}" if sized else  # type: ignore
                    f"the limit {lim.metric} <= {lim.upper:g} {LIMIT_METRICS[lim.metric]}")
            groups.append((f"task {part.task.name}: {what}", slice(n_g, n_g + rows.numel())))
            n_g += rows.numel()
        if not sized:
            limit_rows.append((lim, slice(start, n_g), lim.upper))
    objective_fn = ca.Function("mission_objective", [x], [f])
    second_fn, eps_row = None, None
    if second is not None:
        s2 = _second(mission, second, phys, parts)
        second_fn = ca.Function("second", [x], [s2])
        eps_row = n_g
        groups.append((f"the Pareto front's bound on {second}", slice(n_g, n_g + 1)))
        g.append(s2)
        extras.append((slice(n_g, n_g + 1), ca.vertcat(s2)))
        lbg.append(np.array([-np.inf]))
        ubg.append(np.array([np.inf]))
        n_g += 1
    x0 = np.concatenate([*(p.w0[:n] for p, n in zip(parts, own, strict=True)),
                         [mission.variable(k).start / scale[k] for k in keys]])  # type: ignore
    lbx = np.concatenate([*(p.T.lbx[:n] for p, n in zip(parts, own, strict=True)),
                          [mission.variable(k).lower / scale[k] for k in keys]])  # type: ignore
    ubx = np.concatenate([*(p.T.ubx[:n] for p, n in zip(parts, own, strict=True)),
                          [mission.variable(k).upper / scale[k] for k in keys]])  # type: ignore
    nlp = {"x": x, "p": ca.MX.sym("p", 0, 1), "f": f, "g": ca.vertcat(*g)}
    return MissionNlp(parts, nlp, x0, lbx, ubx, np.concatenate(lbg), np.concatenate(ubg),
                      slices, {k: n_own + j for j, k in enumerate(keys)}, scale, g_slices,
                      limit_rows, eps_row, objective_fn, second_fn, groups, f_extra=f_extra,
                      extras=extras)


def _selection(joint: MissionNlp, k: int) -> ca.DM:
    """The 0/1 matrix S of task ``k``'s decision vector in the mission's: W = S x."""
    part, sl = joint.parts[k], joint.slices[k]
    cols = [*range(sl.start, sl.stop), *(joint.d_index[key] for key in part.T.design)]
    assert all(a < b for a, b in zip(cols, cols[1:])), "task order = mission order"
    n = joint.nlp["x"].numel()
    return ca.DM(ca.Sparsity.triplet(len(cols), n, list(range(len(cols))), cols), 1.0)


def compile_derivatives(joint: MissionNlp) -> str:
    """Give ``joint`` IPOPT's derivatives from every task's compiled stage code.

    Each task's gradient, constraint Jacobian and Lagrangian Hessian are those of
    ``optimize`` (:func:`ocp.compiled.nlp_options`, its design variables included),
    mapped into the mission's decision vector by a selection (``W = S x``: the
    gradient ``S' g``, the Jacobian ``J S``, the Hessian ``S' H S``, upper triangles
    kept since S keeps the order); the mission's own rows (ratings, limits, the
    Pareto bound) and its sizing cost are differentiated by CasADi as before. Tasks of
    one structure share one library. Returns the state (:attr:`MissionNlp.stage_code`):
    "compiled", or "uncompiled (why)" when a task's code could not be had, the NLP
    then differentiated by CasADi as a whole.
    """
    from .compiled import nlp_options
    from .solver import stage_code

    task_opts = []
    for part in joint.parts:
        cs, info = stage_code(part.T)
        if cs is None:
            joint.stage_code = f"task {part.task.name}: {info['status']}"
            return joint.stage_code
        if "compiled_nlp" not in part.T.solvers:
            part.T.solvers["compiled_nlp"] = nlp_options(part.T, cs)
        task_opts.append(part.T.solvers["compiled_nlp"])
    x, p = joint.nlp["x"], joint.nlp["p"]
    nx, ng = x.numel(), joint.lbg.size
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", ng)
    f, grad, H = joint.f_extra, ca.gradient(joint.f_extra, x), ca.MX(nx, nx)
    rows: list[tuple[int, Any, Any]] = []  # (first row, g, Jacobian)
    for k, (part, opts) in enumerate(zip(joint.parts, task_opts, strict=True)):
        S = _selection(joint, k)
        W, P, w = ca.mtimes(S, x), ca.DM(part.P), part.task.weight
        fk, gk = opts["grad_f"](W, P)
        f, grad = f + w * fk, grad + w * ca.mtimes(S.T, gk)
        gg, Jk = opts["jac_g"](W, P)
        rows.append((joint.g_slices[k].start, gg, ca.mtimes(Jk, S)))
        Hk = opts["hess_lag"](W, P, w * lam_f, lam_g[joint.g_slices[k]])
        H = H + ca.mtimes(S.T, ca.mtimes(Hk, S))
    lag = lam_f * joint.f_extra
    for sl, expr in joint.extras:
        rows.append((sl.start, expr, ca.jacobian(expr, x)))
        lag = lag + ca.dot(lam_g[sl], expr)
    H = H + ca.triu(ca.hessian(lag, x)[0])
    rows.sort(key=lambda r: r[0])
    g = ca.vertcat(*(r[1] for r in rows))
    J = ca.vertcat(*(r[2] for r in rows))
    joint.options = {
        "grad_f": ca.Function("nlp_grad_f", [x, p], [f, grad], ["x", "p"], ["f", "grad"]),
        "jac_g": ca.Function("nlp_jac_g", [x, p], [g, J], ["x", "p"], ["g", "jac"]),
        "hess_lag": ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [H],
                                ["x", "p", "lam_f", "lam_g"], ["hess"])}
    joint.solvers.clear()
    joint.stage_code = "compiled"
    return joint.stage_code


#: The second objectives of a Pareto front.
SECOND_OBJECTIVES = {"steering.torque_max": "the steering actuator's torque rating, N m",
                     "mass": "the vehicle's total mass, kg"}


def _second(mission: Mission, name: str, phys: dict, parts: list[_Part]):
    """The Pareto front's second objective as an expression of the design."""
    if name == "mass":
        total = 0.0
        for u in parts[0].problem.vehicle.units:
            key = f"{u}.mass"
            total = total + (phys[key] if key in phys else
                             parts[0].task.problem.vehicle.unit(u).mass)
        return total
    if name in phys:
        return phys[name]
    raise MissionError(f"pareto.second = {name!r}: a design variable of the mission or "
                       "'mass'")


def nlp_solver(joint: MissionNlp, max_iter: int, max_wall_time: float, warm: bool
               ) -> ca.Function:
    """The mission NLP's IPOPT solver of these settings (made once per NLP, kept on it).

    Parameters
    ----------
    joint : MissionNlp
        The assembled NLP (:func:`prepare`).
    max_iter : int
        IPOPT's iteration cap.
    max_wall_time : float
        Its wall-time cap, s.
    warm : bool
        With IPOPT's warm-start options (a start from a neighbouring solution).
    """
    key = (int(max_iter), float(max_wall_time), bool(warm))
    if key not in joint.solvers:
        joint.solvers[key] = _make_ipopt(joint, max_iter, max_wall_time, warm)
    return joint.solvers[key]


def _make_ipopt(joint: MissionNlp, max_iter: int, max_wall_time: float, warm: bool
                ) -> ca.Function:
    opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
            "ipopt.tol": TOLERANCE, "ipopt.max_iter": int(max_iter),
            "ipopt.max_wall_time": float(max_wall_time)}
    if warm:
        opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-6,
                     "ipopt.warm_start_bound_push": 1e-3,
                     "ipopt.warm_start_mult_bound_push": 1e-3,
                     "ipopt.warm_start_slack_bound_push": 1e-3})
    opts.update(joint.options)
    return ca.nlpsol("mission", "ipopt", joint.nlp, opts)


def _violation(joint: MissionNlp, x, g) -> float:
    g = np.asarray(g).ravel()
    x = np.asarray(x).ravel()
    vg = np.maximum(np.maximum(joint.lbg - g, g - joint.ubg), 0.0)
    vx = np.maximum(np.maximum(joint.lbx - x, x - joint.ubx), 0.0)
    return float(max(np.max(vg, initial=0.0), np.max(vx, initial=0.0)))


def run_nlp(joint: MissionNlp, solver: ca.Function, x0, lam=None, eps: float | None = None,
            fixed: dict | None = None):
    """One IPOPT run of the joint NLP: (its solution, status, iterations, violation).

    Parameters
    ----------
    joint : MissionNlp
        The assembled NLP.
    solver : casadi.Function
        Its solver (:func:`nlp_solver`).
    x0 : array_like
        The start (scaled, as ``joint.x0``).
    lam : tuple of array_like, optional
        The start's multipliers (lam_x, lam_g), for a warm start.
    eps : float, optional
        The Pareto front's bound on the second objective (its row's upper bound).
    fixed : dict, optional
        Design key -> a value it is held at (SI).
    """
    lbg, ubg = joint.lbg.copy(), joint.ubg.copy()
    if eps is not None and joint.eps_row is not None:
        ubg[joint.eps_row] = eps
    lbx, ubx = joint.lbx.copy(), joint.ubx.copy()
    x0 = np.asarray(x0, float).copy()
    for key, value in (fixed or {}).items():
        i = joint.d_index[key]
        lbx[i] = ubx[i] = x0[i] = value / joint.d_scale[key]
    args: dict[str, Any] = {"x0": x0, "lbx": lbx, "ubx": ubx, "lbg": lbg, "ubg": ubg}
    if lam is not None:
        args["lam_x0"], args["lam_g0"] = lam
    t0 = time.perf_counter()
    sol = solver(**args)
    wall = time.perf_counter() - t0
    st = solver.stats()
    info = {"status": st.get("return_status", "unknown"),
            "converged": bool(st.get("success", False)),
            "iterations": int(st.get("iter_count", 0)), "solve_wall_s": wall,
            "constraint_violation": _violation(joint, sol["x"], sol["g"])}
    return sol, info


def prepare(mission: Mission, second: str | None = None,
            controller: PurePursuit = PurePursuit(),
            progress: Callable[[str], object] | None = None,
            compile: bool = True) -> MissionNlp:
    """The mission's NLP, assembled once.

    Every task transcribed at the starting design and started from its baseline, the
    shared design and the limits; ``second``: the row a Pareto front bounds
    (:data:`SECOND_OBJECTIVES` or a design key); ``compile``: its derivatives from the
    tasks' compiled stage code (:func:`compile_derivatives`; else CasADi's of the whole).
    """
    say = progress or (lambda stage: None)
    parts = []
    for task in mission.tasks:
        say(f"task {task.name}: transcription and baseline")
        parts.append(_part(mission, task, controller))
    joint = _assemble_joint(mission, parts, second)
    if compile:
        say("the tasks' stage derivatives (compiled C, cached)")
        compile_derivatives(joint)
    return joint


def solve_mission(mission: Mission, *, controller: PurePursuit = PurePursuit(),
                  max_iter: int = 500, max_wall_time: float = 3600.0,
                  resimulate: bool = True, second: str | None = None,
                  compare_start: bool = False,
                  progress: Callable[[str], object] | None = None) -> MissionResult:
    """Optimise the mission's design with every task's steering (module docstring).

    Parameters
    ----------
    mission : Mission
        Tasks, design variables and limits.
    controller : PurePursuit
        The baseline controller that starts each task (its initial guess).
    max_iter : int
        IPOPT's iteration cap of the joint solve.
    max_wall_time : float
        Its wall-time cap, s.
    resimulate : bool
        Re-simulate every task's steering on the optimal design (the check).
    second : str, optional
        A second objective to be bounded by :func:`pareto` later (its row is made).
    compare_start : bool
        Also solve the starting design with every task's own optimal steering
        (:attr:`MissionResult.objective_start`, :func:`objective_at`).
    progress : callable, optional
        ``progress(stage)`` as each stage starts.
    """
    say = progress or (lambda stage: None)
    t0 = time.perf_counter()
    joint = prepare(mission, second, controller, say)
    t_build = time.perf_counter() - t0
    say(f"solving the mission ({joint.x0.size} variables, {joint.lbg.size} constraints)")
    solver = nlp_solver(joint, max_iter, max_wall_time, warm=False)
    sol, info = run_nlp(joint, solver, joint.x0)
    res = mission_result(mission, joint, sol, info, t_build, resimulate, say)
    res.solver["build_wall_s"] = t_build
    res.solver["wall_s"] = time.perf_counter() - t0
    res.joint = joint
    if compare_start and mission.design:
        say("the starting design with each task's own optimal steering")
        res.objective_start = objective_at(joint, {dv.key: dv.start
                                                   for dv in mission.design})
    return res


def objective_at(joint: MissionNlp, design: dict, start: MissionResult | None = None
                 ) -> float:
    """The mission's objective at a fixed ``design`` (key -> value, SI).

    Every task steered optimally for that design: the NLP of :func:`prepare` (or a
    result's :attr:`MissionResult.joint`) with the design variables held (nan if it
    fails), from the tasks' baselines or from ``start``'s solution (IPOPT's warm start).
    """
    if start is not None and start.nlp:
        solver = nlp_solver(joint, 500, 3600.0, warm=True)
        sol, info = run_nlp(joint, solver, start.nlp["x"],
                         (start.nlp["lam_x"], start.nlp["lam_g"]), fixed=design)
        if info["converged"]:
            return float(sol["f"])
    solver = nlp_solver(joint, 500, 3600.0, warm=False)
    sol, info = run_nlp(joint, solver, joint.x0, fixed=design)
    return float(sol["f"]) if info["converged"] else math.nan


def mission_result(mission: Mission, joint: MissionNlp, sol, info, t_build: float,
                   resimulate: bool, say) -> MissionResult:
    """The mission's result from a joint solution: every task assembled and checked.

    Parameters
    ----------
    mission : Mission
        The mission solved.
    joint : MissionNlp
        Its NLP.
    sol, info : dict
        The solution and its status (:func:`run_nlp`).
    t_build : float
        Wall time of the build, s.
    resimulate : bool
        Re-simulate every task's steering on the design found.
    say : callable
        ``say(stage)`` as each stage starts.
    """
    x = np.asarray(sol["x"]).ravel()
    lam_x, lam_g = np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel()
    g = np.asarray(sol["g"]).ravel()
    design = {k: float(x[i] * joint.d_scale[k]) for k, i in joint.d_index.items()}
    objective = float(sol["f"])
    tasks, shares = {}, {}
    for part, sl, gs in zip(joint.parts, joint.slices, joint.g_slices, strict=True):
        T = part.T
        W = np.concatenate([x[sl], [x[joint.d_index[k]] for k in T.design]])
        lx = np.concatenate([lam_x[sl], [lam_x[joint.d_index[k]] for k in T.design]])
        fk, _ = part.fn(W, part.P)
        shares[part.task.name] = part.task.weight * float(fk)
        attempt = {"start": f"mission ({part.guess} guess)", "status": info["status"],
                   "converged": info["converged"], "iterations": info["iterations"],
                   "solve_wall_s": info["solve_wall_s"],
                   "constraint_violation": info["constraint_violation"]}
        if resimulate:
            say(f"task {part.task.name}: re-simulating its steering on the optimal design")
        task_sol = {"x": W, "f": float(fk), "g": g[gs], "lam_x": lx, "lam_g": lam_g[gs]}
        tasks[part.task.name] = assemble(Solved(
            T, part.problem, part.model, task_sol, info, [attempt], part.scales, part.base,
            t_build, 0.0, "ipopt", resimulate, part.guess, part.P))
    total = sum(shares.values())  # the tasks' part of the objective (without sizing)
    shares = {n: v / total if total else math.nan for n, v in shares.items()}
    limits = []
    for lim, rows, row_scale in joint.limit_rows:
        val = g[rows] * row_scale
        peak = float(np.max(np.abs(val))) if val.size else math.nan
        active = bool(val.size and peak >= lim.upper * (1 - ACTIVE))
        limits.append({"metric": lim.metric, "tasks": list(lim.tasks) or "every task",
                       "limit": lim.upper, "value": peak,
                       # d(objective)/d(limit): each row is |value| / limit <= 1, so
                       # a larger limit moves its bound by 1 / limit (-lambda each)
                       "sensitivity": float(-np.sum(np.abs(lam_g[rows])) / lim.upper)
                       if active else 0.0, "active": active})
    sens = []
    for dv in mission.design:
        i = joint.d_index[dv.key]
        v, tol = design[dv.key], ACTIVE * joint.d_scale[dv.key]
        side = "upper" if v >= dv.upper - tol else "lower" if v <= dv.lower + tol else ""
        # d(objective)/d(bound) = -lambda (per unit of the key): the active bound's worth
        sens.append({"key": dv.key, "value": v, "lower": dv.lower, "upper": dv.upper,
                     "bound": side, "d_objective_d_bound": float(
                         -lam_x[i] / joint.d_scale[dv.key]) if side else 0.0,
                     "active": bool(side)})
    for row in limits:
        sens.append({"key": f"limits.{row['metric']}", "value": row["value"],
                     "bound": "upper" if row["active"] else "",
                     "d_objective_d_bound": row["sensitivity"], "active": row["active"]})
    checks = {n: r.success for n, r in tasks.items()}
    success = info["converged"] and all(checks.values())
    if not info["converged"]:
        where, by = joint.worst(x, g)
        status = f"solver did not converge: {info['status']}" + (
            f"; most violated: {where} (by {by:.3g} of its scale)" if where else "")
    elif not all(checks.values()):
        bad = next(n for n, ok in checks.items() if not ok)
        status = f"task {bad}: {tasks[bad].summary['status']}"
    else:
        status = "ok"
    start = {dv.key: dv.start for dv in mission.design}
    solver = {"status": info["status"], "iterations": info["iterations"],
              "constraint_violation": info["constraint_violation"],
              "solve_wall_s": info["solve_wall_s"], "variables": int(joint.x0.size),
              "constraints": int(joint.lbg.size), "stage_code": joint.stage_code}
    return MissionResult(success, status, design, start, objective, None, shares, tasks,
                         limits, sens, solver, {"x": x, "lam_x": lam_x, "lam_g": lam_g})


def pareto(joint: MissionNlp, mission: Mission, start: MissionResult,
           values: Sequence[float], *, resimulate: bool = False,
           progress: Callable[[str], object] | None = None) -> list[MissionResult]:
    """The front of the mission's objective against its second one (epsilon constraint).

    ``joint`` is :func:`prepare`'s with ``second``; ``start`` an optimum of it (its
    solution starts the first point); ``values`` are the bounds of the second objective,
    one point each, in order: each point is solved from its neighbour's solution (primal
    and dual, IPOPT's warm start). A bound tighter than one IPOPT found infeasible is
    not solved (its feasible set lies inside that one's): the front ends there.
    """
    say = progress or (lambda stage: None)
    result = start
    if joint.eps_row is None:
        raise MissionError("pareto: the mission was solved without a second objective")
    solver = nlp_solver(joint, 500, 3600.0, warm=True)
    x, lam = result.nlp["x"], (result.nlp["lam_x"], result.nlp["lam_g"])
    out: list[MissionResult] = []
    infeasible = math.inf  # the loosest bound found infeasible so far
    for eps in values:
        if eps < infeasible <= max(values):  # inside a set the solver found empty
            continue
        say(f"pareto: second objective <= {eps:g}")
        sol, info = run_nlp(joint, solver, x, lam, eps=eps)
        r = mission_result(mission, joint, sol, info, 0.0, resimulate, say)
        r.solver["second"] = float(joint.second(sol["x"])) if joint.second else math.nan
        r.solver["second_bound"] = float(eps)
        out.append(r)
        if "Infeasible" in info["status"]:
            infeasible = min(infeasible, eps)
        if info["converged"]:
            x = np.asarray(sol["x"]).ravel()
            lam = (np.asarray(sol["lam_x"]).ravel(), np.asarray(sol["lam_g"]).ravel())
    return out
