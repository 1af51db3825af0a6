"""The optimal steering problem: path, objective, bounds, start; no transcription.

The problem is stated in the path's arc length s (a spatial reformulation): the
independent variable runs from 0 to the path length, so the run ends at the end of
the path by construction and the final time t(s_end) is free (a state of the
problem). The front CG's pose is written in the path's Frenet frame: lateral offset
e_y (m, left +) and heading error e_psi (rad); the corridor is then the simple bound
|e_y| <= tolerance. This needs d s/dt > 0 (the vehicle drives forward along the path)
and |e_y| < 1/|kappa|, both true in a narrow corridor.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from atvsteer.dynamics.model import bias_input
from atvsteer.dynamics.params import Vehicle, vehicle_with

from .layouts import LayoutSpec, get_layout
from .path import Path

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import ArrayLike

    from atvsteer.dynamics.model import Model

    from .disturbance import Patch

__all__ = ["Problem", "integrand_function", "OBJECTIVES", "SOIL_OBJECTIVES", "TERMINALS",
           "PathReachError", "check_reach",
           "min_turn_radius", "reach_text", "windowed_curvature", "ground_patches",
           "parameters_along", "ground_edges", "open_loop_only"]

#: End conditions of the front CG at the end of the path.
TERMINALS = ("free", "on_path")


class PathReachError(ValueError):
    """The path asks for a turn the vehicle cannot make, or breaks the Frenet frame."""

#: Objective terms (each an integral over the run) and their units.
OBJECTIVES = {
    "slip": "slip energy, integral of the slip power, J",
    "torque": "integral of sum_j (F_j / G)^2 over the tracks, s",
    "steering": "integral of the steering torque squared, N^2 m^2 s (articulated: the "
                "joint torque M; skid steering: the yaw moment (F_2 - F_1) B / 2 of the "
                "front unit's tracks)",
    "time": "final time, s",
    "energy": "sprocket work, integral of the sprocket power sum_j F_j V_tj, J",
    "sinkage": "integral of the peak track sinkage (a smooth maximum over the tracks, "
               "docs/model.md section 3a), m s; soil only",
}

#: Objective terms that need the soil model (docs/model.md section 3a).
SOIL_OBJECTIVES = ("sinkage",)


def integrands(spec: LayoutSpec, units: Sequence[str], get: Callable[[str], Any],
               par: Callable[[str], Any], soil: bool = False) -> dict:
    """Integrand of each objective term (:data:`OBJECTIVES`) in time, per second.

    ``spec`` is the problem's layout (:attr:`Problem.spec`: it says what the steering
    torque is); ``get(name)`` returns a model output, ``par(name)`` a parameter; ``soil``
    whether the model is the soil model (else the sinkage term is zero).
    Defined once and used both in the NLP (symbolic) and in the metrics of the
    re-simulated and baseline runs (numeric), so that both measure the same thing.
    """
    fg = sum(get(f"FG_{u}_{sd}") ** 2 for u in units for sd in ("left", "right"))
    torques = spec.steering_torques(get, par)
    steering = torques[0] ** 2
    for m in torques[1:]:  # a chain steered at several joints: the sum of the squares
        steering = steering + m ** 2
    return {"slip": get("slip_power"), "torque": fg,
            "steering": steering, "time": 1.0 + 0.0 * fg,
            "energy": get("sprocket_power"),
            "sinkage": get("sinkage_peak") if soil else 0.0 * fg}


def integrand_function(problem: Problem, model: Model) -> tuple[tuple[str, ...], ca.Function]:
    """The objective terms' integrands as a function of the model's outputs and parameters.

    Returns (term names, ``q(y, p)``): :func:`integrands` of ``problem`` on the model
    outputs ``y`` and parameter vector ``p``, per second, for an integrator to integrate
    (:func:`~dynamics.simulate.simulate_zoh`'s ``quadrature``): the metrics of a run are
    then as accurate as its states.
    """
    y = ca.SX.sym("y", len(model.output_names))
    p = ca.SX.sym("p", len(model.param_names))
    iy = {n: k for k, n in enumerate(model.output_names)}
    ip = {n: k for k, n in enumerate(model.param_names)}
    terms = integrands(problem.spec, problem.vehicle.units, lambda n: y[iy[n]],
                       lambda n: p[ip[n]], problem.vehicle.terrain.is_soil)
    names = tuple(terms)
    return names, ca.Function("integrands", [y, p], [ca.vertcat(*(terms[n] for n in names))],
                              ["y", "p"], ["q"])


@dataclasses.dataclass(frozen=True)
class Problem:
    """A path-following optimal control problem of one vehicle.

    Attributes
    ----------
    vehicle : Vehicle
        Layout and parameters (articulated: controls are the commanded articulation
        rate and, if freed, the differential biases and the mean track speed).
    path : Path
        Reference path of the front CG.
    speed : float
        V0, mean track speed and initial forward speed, m/s.
    objective : dict
        Term name (see :data:`OBJECTIVES`) -> weight; e.g. ``{"slip": 1.0}``. Each term
        is divided by its value on the initial guess, so weights compare like terms.
    regularization : float
        Weight of the control-rate penalty, dimensionless (integral over s of
        (du/ds / u_range)^2 times the path length).
    tolerance : float
        Corridor half-width for the front CG, m.
    options : options record, optional
        The layout's options (its record type is :attr:`LayoutSpec.options
        <atvsteer.ocp.layouts.LayoutSpec.options>`: :class:`~ocp.layouts.ArticulationOptions`
        of the articulated layouts, the angle and rate bounds of every joint, the free
        biases and speed; :class:`~ocp.layouts.SkidOptions` of the single vehicle,
        :class:`~ocp.layouts.CoupledOptions` of the coupled one); default: the record's
        defaults. A record of another layout is refused.
    terminal : {"free", "on_path"}
        End condition of the front CG: "free" (anywhere in the corridor at the path's
        end) or "on_path" (lateral offset and heading error zero there, as a lane change
        that must end in its lane).
    design : dict
        Co-design: scenario keys (``front.bias``, ``rear.bias``,
        ``drivetrain.torque_split``, ``joint.front_to_joint``, ...) -> (min, max): static
        NLP variables optimised with the steering (see :func:`design_target`).
    layout : str
        The registered optimal-steering layout (:mod:`ocp.layouts`); empty: the one
        named as the vehicle's layout.
    patches : tuple of Patch
        Ground the planner knows (:class:`~ocp.disturbance.Patch`): pieces of the path,
        in the front CG's arc length, where terrain keys of the vehicle's terrain model
        (``terrain.mu0``, ``terrain.cohesion``, ... ; not ``gravity``) take other values.
        The optimiser, the baseline run and the re-simulation all drive on it (see
        :func:`parameters_along`); not overlapping.
    max_load_transfer : float or None
        A path constraint on every unit's load-transfer ratio ``|left - right| /
        (left + right)`` of its track loads at every stage point (the rollover indicator of
        docs/model.md section 4a), dimensionless in (0, 1); None (the default): off.

    Notes
    -----
    The controls of each layout are declared in :mod:`ocp.layouts`: the commanded
    articulation rate (articulated; with ``free_bias`` the differential biases, with
    ``free_speed`` the mean track speed), the rate of change of the track speed
    difference (single and coupled; the difference itself is a state, bounded by
    ``eps_max``). Each layout's options are its own record (``options``), so an option
    is never set where it does nothing.
    """

    vehicle: Vehicle
    path: Path
    speed: float
    objective: dict = dataclasses.field(default_factory=lambda: {"slip": 1.0})
    regularization: float = 1e-3
    tolerance: float = 0.1
    options: Any = None
    terminal: str = "free"
    design: dict = dataclasses.field(default_factory=dict)
    layout: str = ""
    patches: tuple = ()
    max_load_transfer: float | None = None

    def __post_init__(self):
        v = self.vehicle
        lt = self.max_load_transfer
        if lt is not None and not (math.isfinite(lt) and 0.0 < lt < 1.0):
            raise ValueError(f"max_load_transfer = {lt!r} must lie in (0, 1) (1: a track "
                             "unloaded)")
        for i, q in enumerate(self.patches):  # a patch off the path would act nowhere
            if getattr(q, "start", 0.0) >= self.path.length:
                raise ValueError(f"patches[{i}] [{q.start:g}, {q.end:g}] m: starts at or "
                                 f"beyond the path's end ({self.path.length:.4g} m), so it "
                                 "acts nowhere")
        object.__setattr__(self, "patches", ground_patches(v, self.patches))
        on_the_map(v, self.path, self.tolerance)
        spec = self.spec  # raises for a layout that is not registered
        if self.options is None:
            object.__setattr__(self, "options", spec.options())
        elif type(self.options) is not spec.options:
            raise ValueError(f"options: the {spec.name} layout takes "
                             f"{spec.options.__name__}, not {type(self.options).__name__}")
        spec.check(self)
        for key, bounds in self.design.items():
            design_target(v, key)  # raises for a key that is no design variable
            lo, hi = bounds
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"design.{key} = {bounds!r}: needs finite min < max")
            vehicle_with(v, {key: (lo + hi) / 2})  # the range must be valid values
            vehicle_with(v, {key: lo if lo != 0 else hi})
        unknown = set(self.objective) - set(OBJECTIVES)
        if unknown:
            raise ValueError(f"objective {sorted(unknown)}: allowed are {', '.join(OBJECTIVES)}")
        if not self.objective or any(w < 0 for w in self.objective.values()):
            raise ValueError("objective weights must be >= 0, at least one term")
        soil_only = [t for t in SOIL_OBJECTIVES if self.objective.get(t, 0.0) > 0]
        if soil_only and not self.vehicle.terrain.is_soil:
            raise ValueError(f"objective {soil_only[0]!r} needs terrain.model = 'soil'")
        if not (self.tolerance > 0 and self.speed > 0):
            raise ValueError("tolerance and speed must be > 0")
        if self.terminal not in TERMINALS:
            raise ValueError(f"terminal = {self.terminal!r}: allowed are {', '.join(TERMINALS)}")

    @property
    def spec(self) -> LayoutSpec:
        """The layout's declaration (:mod:`ocp.layouts`)."""
        return get_layout(self.layout or self.vehicle.layout)

    @property
    def layout_name(self) -> str:
        """The name of the problem's layout."""
        return self.spec.name

    @property
    def zeta_reach(self) -> float:
        """Largest articulation angle the problem may use, rad: its bound and the joint stop.

        Of the first joint (the one whose angle sets the turning radius).
        """
        joint = self.vehicle.joint
        if joint is None:
            raise ValueError(f"{self.layout_name}: the layout has no articulation joint")
        first = self.vehicle.structure.joints[0].name
        return min(self.options.angle_max(first), joint.articulation_limit)

    @property
    def dv_max(self) -> float:
        """Skid steering: bound of the track speed difference V_t2 - V_t1, m/s."""
        return self.options.dv_max(self.speed)

    @property
    def dv_rate_max(self) -> float:
        """Skid steering: bound of d(V_t2 - V_t1)/dt, m/s^2 (eps_rate_max V0)."""
        return self.options.dv_rate_max(self.speed)

    @property
    def objective_name(self) -> str:
        """Name of the objective: the term, or a weighted sum such as slip+0.5*torque."""
        terms = [k if w == 1 else f"{w:g}*{k}" for k, w in self.objective.items() if w > 0]
        return "+".join(terms)


#: The defaults of the layout options (to tell an option that was set).
def design_target(vehicle: Vehicle, key: str) -> tuple[str, str]:
    """Where a co-design key acts: ("param", model parameter) or ("input", model input).

    ``front.bias``/``rear.bias`` are model inputs (the units must have differentials);
    ``drivetrain.torque_split`` is ``vehicle.torque_split`` (inter-unit "split"); other
    numeric keys of ``[front]``, ``[rear]``, ``[joint]`` and ``[terrain]`` are model
    parameters. Raises ValueError for anything else.
    """
    section, _, leaf = key.partition(".")
    if leaf == "bias" and section in vehicle.units:
        if vehicle.unit(section).drive != "differential":
            raise ValueError(f"design.{key}: the {section} unit has no differential")
        return "input", bias_input(section)
    if key == "drivetrain.torque_split":
        if vehicle.inter_unit != "split":
            raise ValueError("design.drivetrain.torque_split needs drivetrain.inter_unit = "
                             "'split'")
        return "param", "vehicle.torque_split"
    unit_keys = ("contact_length", "tread", "mass", "cg_height", "yaw_inertia",
                 "internal_friction")
    joint_keys = ("front_to_joint", "joint_to_rear", "height", "servo_time_constant")
    numeric = {"terrain": vehicle.terrain.used_keys,
               **dict.fromkeys(vehicle.units, unit_keys),
               **dict.fromkeys(vehicle.joint_names, joint_keys)}
    if section in numeric and leaf in numeric[section]:
        return "param", key
    tables = ", ".join(f"[{t}]" for t in (*vehicle.units, *vehicle.joint_names, "terrain"))
    raise ValueError(f"design.{key}: not a design variable (biases, drivetrain.torque_split, "
                     f"numeric keys of {tables})")


def on_the_map(vehicle: Vehicle, path: Path, tolerance: float) -> None:
    """Refuse a path that leaves the vehicle's gridded height map (nothing else to check).

    The corridor (the path +- ``tolerance``) and, at the start, the units behind the
    front one (the chain's length straight back along the start heading) must lie on
    the map: beyond its edge the ground is not known. Raises ValueError naming where.
    """
    grid = vehicle.ground.grid
    if grid is None:
        return
    s = np.linspace(0.0, path.length, max(2, int(math.ceil(path.length / 0.5)) + 1))
    for side in (-tolerance, tolerance):
        x, y = path.to_cartesian(s, side)
        off = np.flatnonzero(~grid.contains(x, y))
        if off.size:
            k = int(off[0])
            raise ValueError(f"path: leaves the height map at s = {s[k]:.4g} m (X = "
                             f"{x[k]:.4g} m, Y = {y[k]:.4g} m; {grid.source} covers X in "
                             f"[{grid.x[0]:g}, {grid.x[-1]:g}] m, Y in [{grid.y[0]:g}, "
                             f"{grid.y[-1]:g}] m)")
    back = sum(vehicle.joint_params(j).front_to_joint + vehicle.joint_params(j).joint_to_rear
               for j in vehicle.joint_names)
    px, py, hd = (float(a) for a in path.pose(0.0))
    bx, by = px - back * math.cos(hd), py - back * math.sin(hd)
    if back and not grid.contains(bx, by):
        raise ValueError(f"path: the units behind the front one start off the height map "
                         f"(the rear CG at X = {bx:.4g} m, Y = {by:.4g} m; {grid.source} "
                         f"covers X in [{grid.x[0]:g}, {grid.x[-1]:g}] m, Y in "
                         f"[{grid.y[0]:g}, {grid.y[-1]:g}] m)")


def ground_patches(vehicle: Vehicle, patches: Sequence[Patch]) -> tuple[Patch, ...]:
    """``patches`` checked as ground a planner can know, sorted by their start.

    Each must be a :class:`~ocp.disturbance.Patch` whose keys are terrain keys the
    vehicle's terrain model reads (:attr:`~dynamics.params.TerrainParams.used_keys`) at
    values the terrain accepts; the patches must not overlap. Raises ValueError naming
    the patch and key.
    """
    from .disturbance import Disturbance, Patch

    allowed = tuple(f"terrain.{k}" for k in vehicle.terrain.used_keys)
    for i, q in enumerate(patches):
        if not isinstance(q, Patch):
            raise ValueError(f"patches[{i}] = {q!r}: a Patch (start, end, values)")
        for k in q.values:
            if k not in allowed:
                why = (" (a factor on the plant's track speeds: a disturbance of the "
                       "closed loop, not ground)" if k == "speed" else "")
                raise ValueError(f"patches[{i}].{k}: not a key of the ground{why}; "
                                 f"allowed are {', '.join(allowed)}")
        try:
            vehicle_with(vehicle, q.values)
        except ValueError as err:
            raise ValueError(f"patches[{i}]: {err}") from None
    return Disturbance(tuple(patches)).patches  # sorted; raises where two overlap


def parameters_along(problem: Problem, model: Model, s: ArrayLike,
                     vehicle: Vehicle | None = None) -> np.ndarray:
    """The model's parameter vector with the front CG at each arc length ``s`` (m).

    Shape (len(s), parameters): ``vehicle``'s parameters (default the problem's), with
    the values of the problem's patch (:attr:`Problem.patches`) that contains s (a patch
    holds from its start, included, to its end, excluded). Assumption, as for the
    plant's patches (:mod:`ocp.disturbance`): a patch acts on the whole vehicle while
    the front CG is inside it.
    """
    import numpy as np

    v = problem.vehicle if vehicle is None else vehicle
    s = np.atleast_1d(np.asarray(s, float))
    P = np.tile(model.p_value(v), (len(s), 1))
    for q in problem.patches:
        inside = (s >= q.start) & (s < q.end)
        if np.any(inside):
            P[inside] = model.p_value(vehicle_with(v, q.values))
    return P


def open_loop_only(problem: Problem, what: str) -> None:
    """Refuse a problem with ground patches for a closed-loop run (``what``).

    Assumption: the ground a closed loop meets is its plant's
    (:class:`~ocp.disturbance.Disturbance` patches, ``[[disturbance.patches]]``), which
    its controllers do not know; a plan on known ground (:attr:`Problem.patches`) is an
    open-loop optimum (``optimize``, ``compare``, ``replay``, studies) for now.
    """
    if problem.patches:
        raise ValueError(f"{what}: the plan has ground patches (ocp.patches), which the "
                         "closed loop does not support; give the ground as "
                         "disturbance.patches")


def ground_edges(problem: Problem) -> list[float]:
    """The ends of the problem's patches strictly inside the path, m (node positions)."""
    L = problem.path.length
    return sorted({e for q in problem.patches for e in (q.start, q.end) if 0 < e < L})


def min_turn_radius(problem: Problem) -> float:
    """Smallest no-slip turning radius of the front CG within the problem's bounds, m.

    Declared by the layout (articulated: at the largest usable articulation angle;
    skid steering: the front unit turning at r = dv_max / B). Slip makes the real
    radius at speed larger (much larger for skid steering: the steady sweep of
    :func:`~ocp.compare.steady_reach` gives that one), so this is an optimistic reach.
    """
    return problem.spec.min_turn_radius(problem)


def check_reach(problem: Problem) -> None:
    """Refuse a path that no solve can follow, before any work; say why.

    Two checks, both on the path's curvature table:

    - the Frenet frame needs the corridor narrower than the path's smallest radius
      (|e_y| kappa < 1), else the lateral offset is not defined: a cusp, a reversal or
      a hairpin tighter than the corridor fails here;
    - the path's curvature, averaged over a window of one contact length L (a shorter
      kink can be cut inside the corridor), must not ask for a radius below the
      vehicle's smallest turning radius (:func:`min_turn_radius`) less 4 corridor
      half-widths (what cutting a corner inside the corridor can gain).

    Raises
    ------
    PathReachError
        Naming the arc length where the path is too tight and the limit.
    """
    import numpy as np

    path, tol = problem.path, problem.tolerance
    s, kap = path.s, np.abs(path.kappa)
    if not np.all(np.isfinite(kap)):
        raise PathReachError("the path's curvature is not finite (a repeated or reversed "
                             "waypoint?)")
    k = int(np.argmax(kap))
    if kap[k] * tol >= 1.0:
        raise PathReachError(
            f"radius {1 / kap[k]:.3g} m at s = {s[k]:.3g} m is not larger than the corridor "
            f"half-width {tol:g} m (a cusp, reversal or hairpin); the lateral offset is "
            "not defined there")
    mean_k = windowed_curvature(problem)
    k = int(np.argmax(mean_k))
    r_min = min_turn_radius(problem)
    if mean_k[k] > 0 and 1 / mean_k[k] + 4 * tol < r_min:
        raise PathReachError(
            f"radius {1 / mean_k[k]:.3g} m at s = {s[k]:.3g} m is below the vehicle's "
            f"smallest turning radius {r_min:.3g} m ({reach_text(problem)}), even cutting "
            f"inside the +-{tol:g} m corridor")


def windowed_curvature(problem: Problem):
    """|curvature| of the path averaged over one front contact length, at each grid point.

    The heading change across a window of length L centred on each point, over the
    window's length (shorter at the ends): a kink shorter than L can be cut.
    """
    import numpy as np

    s, h, L = problem.path.s, problem.path.heading, problem.vehicle.front.contact_length
    lo = np.searchsorted(s, s - L / 2)
    hi = np.minimum(np.searchsorted(s, s + L / 2), len(s) - 1)
    return np.abs(h[hi] - h[lo]) / np.maximum(s[hi] - s[lo], 1e-12)


def reach_text(problem: Problem) -> str:
    """What bounds the vehicle's reach, in words (for messages)."""
    return problem.spec.reach_text(problem)
