"""Linearised steering response about straight running or a steady turn.

An operating point is a steady solution of the model (:class:`dynamics.steady.SteadySolver`):
straight running (zeta = 0, or eps = 1) or a steady turn. About it the model is
linearised in path-error coordinates: the front CG's lateral offset ``e_y`` (m, left +)
and heading error ``e_psi`` (rad) from the circle (or line) that the steady motion
traces, and the model's body-frame states. The circle has the curvature
kappa0 = r / |v| of the front CG's steady course, and in the steady turn
e_psi = -beta (the velocity is tangent to the circle), so the operating point is an
equilibrium of

    d(e_y)/dt   = vx sin(e_psi) + vy cos(e_psi)
    d(e_psi)/dt = r - kappa0 (vx cos(e_psi) - vy sin(e_psi)) / (1 - kappa0 e_y)

together with the model's d(vx, vy, r, zeta, zeta_rate)/dt. The algebraic unknowns
(differential splits, free track speeds) are eliminated exactly by the implicit
function theorem through the model's Newton solve (:attr:`Model.closed`), so the
Jacobians are exact, not finite differences.

:func:`linearize` returns a python-control :class:`control.StateSpace` whose states,
inputs and outputs are named, so that ``control.interconnect`` connects it by name.
The path block (e_y, e_psi) does not feed back into the vehicle's motion: the state
matrix is block triangular and its poles are those of the vehicle block (vx, vy, r,
zeta, zeta_rate) and of the path block (:func:`modes` says which).

The steering input (:data:`STEERING_INPUT`):

- articulated: the model's input is the commanded articulation rate ``steer_rate``;
  the steering response is stated per articulation angle zeta (as a driver's steering
  wheel sets the angle through a flow-metering steering valve), through the servo,
  zeta(s) = u(s) / (s (tau_s s + 1)), so G_zeta(s) = G_u(s) s (tau_s s + 1). An
  assumption where docs/model.md is silent.
- single and coupled (skid steering): the track speed difference ``dv`` = V_t2 - V_t1
  at constant mean track speed (V_t1,2 = V0 -/+ dv / 2), m/s; an extra input of the
  state-space model beside ``vt_left`` and ``vt_right``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .model import Model
from .params import Vehicle
from .pathframe import body_states, frenet_rates, model_state, path_frame_rates
from .programs import constant
from .simulate import simulate
from .steady import SteadySolver
from .steering import steering_of
from .structure import STRUCTURES, structure_of

if TYPE_CHECKING:
    from control import StateSpace, TransferFunction

__all__ = ["frenet_rates", "OperatingPoint", "operating_point", "linearize", "modes",
           "steering_input", "steering_tf", "steady_gain", "path_errors", "step_inputs",
           "STEERING_INPUT", "STEER_ALL", "steering_variable", "DEFAULT_OUTPUTS",
           "StepComparison", "step_comparison", "default_step"]

#: The input of a chain with several servo joints that commands them all alike (the
#: steering of :mod:`.steady` and of :func:`~dynamics.programs.ramp_hold`), rad/s.
STEER_ALL = "steer_all"


def _steering_input(st) -> str:
    if not st.servo:
        return "dv"
    return st.servo_joints[0].steer if len(st.servo_joints) == 1 else STEER_ALL


#: The steering input of each layout (see the module docstring).
STEERING_INPUT = {name: _steering_input(s) for name, s in STRUCTURES.items()}

#: Outputs of :func:`linearize` by default (the per-unit ones for every unit).
DEFAULT_OUTPUTS = ("yaw_rate_front", "ay_front", "e_y", "e_psi", "zeta", "F_front_left",
                   "F_front_right", "F_rear_left", "F_rear_right")


@dataclasses.dataclass(frozen=True)
class OperatingPoint:
    """A steady motion to linearise about.

    Attributes
    ----------
    speed : float
        Mean track speed V0, m/s.
    steer : float
        The fixed steering: articulation angle zeta (rad, articulated) or track speed
        ratio eps = V_t2 / V_t1 (skid steering); 0 or 1 is straight running.
    status : str
        The steady solver's classification ("ok", "unstable", "spin", "hitch_limit",
        "no_solution").
    x, u : ndarray
        Model state (pose zero) and inputs.
    kappa : float
        Curvature of the front CG's steady course, 1/m (left +).
    beta : float
        Side slip angle of the front CG, rad.
    heading : float
        The heading of the steady course (the line the front CG moves along) in the
        ground frame, rad: on a plane that is not level (docs/model.md section 4a) the
        weight's pull depends on the vehicle's yaw, heading + e_psi, so the heading error
        turns the vehicle against the slope. The operating point's yaw is 0 (the plane's
        X axis), so the course heads at beta. 0 (and unused) on level ground.
    """

    speed: float
    steer: float
    status: str
    x: np.ndarray
    u: np.ndarray
    kappa: float
    beta: float
    heading: float = 0.0

    @property
    def radius(self) -> float:
        """Turning radius of the front CG, m (inf for straight running)."""
        return math.inf if self.kappa == 0 else 1.0 / abs(self.kappa)


def operating_point(model: Model, speed: float, steer: float | None = None,
                    vehicle: Vehicle | None = None,
                    solver: SteadySolver | None = None) -> OperatingPoint:
    """The steady motion of ``model`` at mean track speed ``speed`` (m/s).

    ``steer``: articulation angle (rad) or track speed ratio; default straight running.
    ``vehicle``: the vehicle of the run if the model was built for another one of the
    same structure. ``solver``: a steady solver of this model and speed to reuse.

    Raises
    ------
    ValueError
        If no steady solution was found.
    """
    straight = steering_of(model.vehicle.layout).straight
    steer = straight if steer is None else float(steer)
    ground = model.vehicle.ground
    if not ground.is_level:
        # a slope: no steady turn (dynamics.slopeturn); on a plane the straight traverse
        # at heading 0 (the ground's X axis) is an equilibrium if it holds its line
        if ground.kind != "plane":
            raise ValueError("no operating point on a height map: its slope changes along "
                             "the way (linearise on a plane: [ground] grade, cross_slope)")
        if steer != straight:
            raise ValueError(f"steer {steer:g}: no steady turn on a slope (a held input "
                             "drifts, see 'atvsteer steady'); only straight running "
                             "linearises there")
    sv = solver or SteadySolver(model, speed, vehicle=vehicle)
    if not math.isclose(sv.speed, speed, rel_tol=0, abs_tol=1e-12):
        raise ValueError(f"the steady solver is for {sv.speed} m/s, not {speed} m/s")
    if not ground.is_level:
        steer = _trim(sv, straight)
    pt = sv.solve(steer) if steer == straight else sv.sweep([steer])[0]
    if pt.status == "no_solution":
        raise ValueError(f"no steady motion at speed {speed:g} m/s, steer {steer:g} "
                         f"(residual {pt.residual:.2g})")
    out = pt.outputs
    vx, vy = out["vx_front"], out["vy_front"]
    v2 = vx * vx + vy * vy
    # straight running, and on a slope the trimmed straight traverse (its yaw rate zero
    # to the trim's tolerance, not exactly): a line
    turn = steer != straight and ground.is_level
    kappa = out["yaw_rate_front"] / math.sqrt(v2) if turn else 0.0
    beta = float(out["beta_front"])
    return OperatingPoint(speed, steer, pt.status, pt.x.copy(), pt.u.copy(), float(kappa),
                          beta, 0.0 if ground.is_level else beta)


#: How far from straight running :func:`_trim` looks for the steering trim of a straight
#: traverse on a slope: an articulation angle (rad) or a speed ratio's distance from 1.
TRIM_RANGE = {"articulation": math.radians(10.0), "skid": 0.2}


def _trim(sv: SteadySolver, straight: float) -> float:
    """The steering input that holds a straight line across a plane (yaw rate zero).

    On a slope the loads of the two tracks differ, and with them their forces: straight
    running at the straight input turns slowly, and the straight traverse needs a trim
    (a small articulation angle or speed ratio). Found by Brent's method (scipy) on the
    steady yaw rate within :data:`TRIM_RANGE` of straight running; ValueError if the yaw
    rate keeps its sign there (no straight traverse).
    """
    from scipy.optimize import brentq

    kind = steering_of(sv.model.vehicle.layout)

    def rate(value: float) -> float:
        pt = sv.solve(value)
        if pt.status == "no_solution":
            raise ValueError(f"no steady motion at {kind.describe(kind.from_si(value))}")
        return float(pt.outputs["yaw_rate_front"])

    r0 = rate(straight)
    if r0 == 0.0:
        return straight
    span = TRIM_RANGE[kind.name]
    lo, hi = straight - span, straight + span
    r_lo, r_hi = rate(lo), rate(hi)
    if r_lo * r_hi > 0:
        raise ValueError(f"no straight traverse on this slope: the steady yaw rate keeps its "
                         f"sign from {kind.describe(kind.from_si(lo))} to "
                         f"{kind.describe(kind.from_si(hi))} ({r_lo:.3g} to {r_hi:.3g} rad/s)")
    return float(brentq(rate, lo, hi, xtol=1e-12, rtol=1e-12))


def steering_input(layout: str) -> str:
    """Name of the steering input of the state-space model of ``layout``.

    ``dv`` (skid steering), the servo joint's rate command (one servo joint) or
    :data:`STEER_ALL`, every servo joint's command together (several).
    """
    return _steering_input(structure_of(layout))


def steering_variable(layout: str) -> str:
    """What :func:`steering_tf` is per: ``dv``, an angle or ``zeta_all``.

    ``dv`` (m/s) for skid steering, the servo joint's angle (rad) or, with several servo
    joints, ``zeta_all``: each of their angles alike (rad).
    """
    st = structure_of(layout)
    if not st.servo:
        return "dv"
    return st.servo_joints[0].angle if len(st.servo_joints) == 1 else "zeta_all"


def _names(model: Model, outputs):
    states = ("e_y", "e_psi", *body_states(model.state_names))
    if outputs is None:
        outputs = [n for n in DEFAULT_OUTPUTS if n in model.output_names or n in states]
    for n in outputs:
        if n not in model.output_names and n not in states:
            raise ValueError(f"output {n!r}: neither a state ({', '.join(states)}) nor a "
                             "model output")
    return states, tuple(outputs)


def _jacobian_function(model: Model, outputs: tuple[str, ...]) -> ca.Function:
    key = ("linear", outputs)
    if key in model.cache:
        return model.cache[key]
    states, _ = _names(model, outputs)
    xl = ca.MX.sym("xl", len(states))
    u = ca.MX.sym("u", model.nu)
    p = ca.MX.sym("p", len(model.param_names))
    kap = ca.MX.sym("kappa")
    heading = ca.MX.sym("heading")
    st = {n: xl[k] for k, n in enumerate(states)}
    # on a plane the position does not matter, the course's heading does
    xm = model_state(model.state_names, st,
                     None if model.vehicle.ground.is_level else (0, 0, heading))
    xdot, y, _ = model.closed(xm, u, p)
    f, _ = path_frame_rates(states, st, {n: xdot[model.state_names.index(n)]
                                         for n in states[2:]}, {}, kap)
    yo = ca.vertcat(*[st[n] if n in st else y[model.index(n)] for n in outputs])
    fn = ca.Function("linear", [xl, u, p, kap, heading],
                     [ca.jacobian(f, xl), ca.jacobian(f, u), ca.jacobian(yo, xl),
                      ca.jacobian(yo, u), f, yo],
                     ["x", "u", "p", "kappa", "heading"], ["A", "B", "C", "D", "f", "y"])
    model.cache[key] = fn
    return fn


def linearize(model: Model, op: OperatingPoint, vehicle: Vehicle | None = None,
              outputs: tuple[str, ...] | list[str] | None = None,
              name: str | None = None) -> StateSpace:
    """The linearised motion about ``op`` as a named python-control state-space model.

    Parameters
    ----------
    model : Model
        Any layout.
    op : OperatingPoint
        From :func:`operating_point`.
    vehicle : Vehicle, optional
        The vehicle of the run (default: the model's); its parameters are used.
    outputs : sequence of str, optional
        States and model outputs to output (default :data:`DEFAULT_OUTPUTS` that the
        layout has).
    name : str, optional
        System name (default: the layout).

    Returns
    -------
    control.StateSpace
        States ``e_y, e_psi, vx, vy, r`` (+ ``zeta, zeta_rate``), inputs the model's
        inputs (skid steering: ``dv`` first, see the module docstring), all deviations
        from the operating point, SI units.
    """
    import control  # heavy: imported where it is used

    A, B, C, D = _matrices(model, op, vehicle, outputs)
    states, outs = _names(model, outputs)
    inputs = list(model.input_names)
    servo = model.vehicle.structure.servo_joints
    if len(servo) > 1:  # the command of every servo joint at once
        idx = [inputs.index(j.steer) for j in servo]
        B = np.column_stack([B[:, idx].sum(axis=1), B])
        D = np.column_stack([D[:, idx].sum(axis=1), D])
        inputs = [STEER_ALL, *inputs]
    if not servo:
        i_l, i_r = inputs.index("vt_left"), inputs.index("vt_right")
        bdv = (B[:, i_r] - B[:, i_l]) / 2
        ddv = (D[:, i_r] - D[:, i_l]) / 2
        B, D = np.column_stack([bdv, B]), np.column_stack([ddv, D])
        inputs = ["dv", *inputs]
    return control.ss(A, B, C, D, states=list(states), inputs=inputs, outputs=list(outs),
                      name=name or model.vehicle.layout)


def _matrices(model, op, vehicle, outputs):
    _, outs = _names(model, outputs)
    fn = _jacobian_function(model, outs)
    p = model.p_value(vehicle)
    A, B, C, D, f, _ = (np.array(a, float) for a in fn(_x_linear(model, op), op.u, p,
                                                         op.kappa, op.heading))
    if np.max(np.abs(f)) > 1e-6 * max(1.0, op.speed):
        raise ValueError(f"not an equilibrium: largest rate {np.max(np.abs(f)):.3g}")
    return A, B, C, D


def _x_linear(model: Model, op: OperatingPoint) -> np.ndarray:
    x = dict(zip(model.state_names, op.x, strict=True))
    return np.array([0.0, -op.beta, *(x[n] for n in body_states(model.state_names))])


def modes(sys: StateSpace) -> list[dict]:
    """Poles of a state-space model from :func:`linearize`, with what they belong to.

    Returns one dict per pole: ``real``, ``imag`` (1/s), ``wn`` (natural frequency,
    rad/s), ``damping`` (dimensionless; 1 for a real stable pole, -1 unstable, NaN at
    zero) and ``block`` ("vehicle" for the motion of the units and the joint, "path"
    for the two path-error states, which the vehicle's motion does not depend on).
    """
    A = np.asarray(sys.A)
    names = list(sys.state_labels)
    ip = [names.index("e_y"), names.index("e_psi")]
    iv = [k for k in range(len(names)) if k not in ip]
    out = []
    for block, idx in (("vehicle", iv), ("path", ip)):
        for lam in np.linalg.eigvals(A[np.ix_(idx, idx)]):
            wn = abs(lam)
            out.append({"block": block, "real": float(lam.real), "imag": float(lam.imag),
                        "wn": float(wn),
                        "damping": float(-lam.real / wn) if wn > 1e-12 else math.nan})
    return out


def steering_tf(sys: StateSpace, output: str, layout: str,
                tau: float | None = None) -> TransferFunction:
    """Transfer function from the steering to ``output`` (a python-control TF).

    Skid steering: from the track speed difference dv (m/s). Articulated: from the
    articulation angle zeta (rad): G_u(s) s (tau s + 1) with ``tau`` the servo time
    constant (see the module docstring), the pole at s = 0 cancelled.
    """
    import control

    sub = sys[output, steering_input(layout)]
    names = list(sys.state_labels)
    path_idx = [names.index("e_y"), names.index("e_psi")]
    C = np.asarray(sub.C)
    if not np.any(C[:, path_idx]):  # the output does not see the path errors: drop them
        keep = [k for k in range(len(names)) if k not in path_idx]
        sub = control.ss(np.asarray(sub.A)[np.ix_(keep, keep)], np.asarray(sub.B)[keep],
                         C[:, keep], sub.D)
    G = control.ss2tf(sub)
    scale = max(1.0, float(np.max(np.abs(sys.A))))
    st = structure_of(layout)
    if st.servo:
        if tau is None:
            raise ValueError("articulated: give the servo time constant tau (s)")
        G, inp, tol = G * control.tf([tau, 1.0, 0.0], [1.0]), steering_variable(layout), \
            1e-7 * scale
    else:
        inp, tol = "dv", 1e-9 * scale
    G = control.minreal(G, tol=tol, verbose=False)
    # named, so that its printed form does not carry python-control's running counter
    return control.tf(G.num, G.den, inputs=[inp], outputs=[output],
                      name=f"{output}_per_{inp}")


def steady_gain(sys: StateSpace, output: str, layout: str) -> float:
    """Steady-state change of ``output`` per unit of steady steering.

    Articulated: per radian of articulation angle (zeta held, zeta_rate = 0: the
    neighbouring steady turn); skid steering: per m/s of track speed difference. Only
    the vehicle block enters (the path errors drift in a turn); NaN if the vehicle block
    is singular there.
    """
    A, B, C, D = (np.asarray(a) for a in (sys.A, sys.B, sys.C, sys.D))
    names = list(sys.state_labels)
    k_out = list(sys.output_labels).index(output)
    st = structure_of(layout)
    q = [names.index(n) for n in ("vx", "vy", "r")]
    if st.servo:
        # d(q)/dt = A_qq dq + A_qz dzeta = 0 with every servo joint's rate 0 and no input:
        # q the velocities and each free joint's angle and rate, dzeta the same change of
        # every servo joint's angle
        q += [names.index(n) for j in st.free_joints for n in (j.angle, j.rate)]
        iz = [names.index(j.angle) for j in st.servo_joints]
        a_qz = A[np.ix_(q, iz)].sum(axis=1)  # one joint: its column, to the bit
        c_z = C[k_out, iz].sum()
        try:
            dq = -np.linalg.solve(A[np.ix_(q, q)], a_qz)
        except np.linalg.LinAlgError:
            return math.nan
        return float(C[k_out, q] @ dq + c_z)
    idx = [k for k, n in enumerate(names) if n not in ("e_y", "e_psi")]
    j = list(sys.input_labels).index("dv")
    try:
        dx = -np.linalg.solve(A[np.ix_(idx, idx)], B[idx, j])
    except np.linalg.LinAlgError:
        return math.nan
    return float(C[k_out, idx] @ dx + D[k_out, j])


def step_inputs(model: Model, op: OperatingPoint, size: float) -> np.ndarray:
    """Model inputs of a step of the steering input by ``size`` from ``op``.

    Articulated: ``steer_rate`` = size (rad/s); skid steering: dv = size (m/s), the
    track speeds moving by -/+ size / 2.
    """
    u = op.u.copy()
    names = model.input_names
    if model.vehicle.structure.servo:
        for j in model.vehicle.structure.servo_joints:  # every servo joint alike
            u[names.index(j.steer)] += size
    else:
        u[names.index("vt_left")] -= size / 2
        u[names.index("vt_right")] += size / 2
    return u


def path_errors(op: OperatingPoint, X, Y, theta) -> tuple[np.ndarray, np.ndarray]:
    """Lateral offset and heading error of front-CG poses from ``op``'s steady course.

    The course starts at the origin with heading 0 (the operating point's pose) and
    is the line along the velocity direction beta, or the circle of curvature kappa.
    Returns (e_y in m, left +; e_psi in rad).
    """
    X, Y, theta = (np.asarray(a, float) for a in (X, Y, theta))
    b = op.beta
    if op.kappa == 0:
        d = np.array([math.cos(b), math.sin(b)])
        e_y = -X * d[1] + Y * d[0]
        return e_y, _wrap(theta - b)
    R = 1.0 / op.kappa  # signed: centre to the left for kappa > 0
    cx, cy = -R * math.sin(b), R * math.cos(b)
    dist = np.hypot(X - cx, Y - cy)
    e_y = np.sign(op.kappa) * (abs(R) - dist)
    # course heading at the nearest point of the circle: normal to the radius
    ang = np.arctan2(Y - cy, X - cx)
    course = ang + math.copysign(math.pi / 2, op.kappa)
    return e_y, _wrap(theta - course)


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


@dataclasses.dataclass
class StepComparison:
    """Linear and nonlinear responses to the same step of the steering input.

    Attributes
    ----------
    t : ndarray
        Times, s.
    size : float
        Step of the steering input (rad/s of ``steer_rate``, or m/s of ``dv``).
    linear, nonlinear : dict of str to ndarray
        Deviation of each output from the operating point: the linear model's
        (python-control ``forced_response``) and the model's (IDAS simulation from the
        operating point, path errors from the steady course, :func:`path_errors`).
    """

    t: np.ndarray
    size: float
    linear: dict
    nonlinear: dict
    y0: dict

    def first_order(self, name: str) -> bool:
        """Whether output ``name`` responds to first order (its linear response is not 0).

        At straight running, for example, the sprocket forces of a symmetric vehicle
        change only with the square of the steering.
        """
        scale = max(1.0, abs(self.y0.get(name, 0.0)))
        return bool(np.max(np.abs(self.linear[name])) > 1e-9 * scale)

    def relative_error(self, name: str) -> float:
        """Relative error: max |nonlinear - linear| / max |nonlinear| of output ``name``.

        NaN for an output that does not respond to first order (:meth:`first_order`).
        """
        if not self.first_order(name):
            return math.nan
        a, b = self.nonlinear[name], self.linear[name]
        scale = float(np.max(np.abs(a)))
        return float(np.max(np.abs(a - b)) / scale) if scale > 0 else math.nan


def step_comparison(model: Model, op: OperatingPoint, size: float | None = None,
                    duration: float = 5.0,
                    dt: float = 0.01, vehicle: Vehicle | None = None,
                    outputs: tuple[str, ...] | list[str] | None = None) -> StepComparison:
    """Responses of the linear model and of the nonlinear simulation to one small step.

    The steering input (:data:`STEERING_INPUT`) steps by ``size`` at t = 0 from the
    operating point ``op`` and is held for ``duration`` s (samples every ``dt`` s);
    default size :func:`default_step`.
    """
    import control

    size = default_step(model, op.speed) if size is None else float(size)
    sys = linearize(model, op, vehicle, outputs)
    t = np.arange(0.0, duration + dt / 2, dt)
    U = np.zeros((sys.ninputs, len(t)))
    U[list(sys.input_labels).index(steering_input(model.vehicle.layout))] = size
    lin = control.forced_response(sys, t, U)
    y_lin = {n: np.asarray(lin.outputs[k]) for k, n in enumerate(sys.output_labels)}
    p = model.p_value(vehicle)
    u1 = step_inputs(model, op, size)
    hold = constant(model, op.speed)
    prog = dataclasses.replace(hold, q=tuple(float(a) for a in u1))
    res = simulate(model, prog, duration, dt, x0=op.x, p=p, warn=False)
    if not res.success:
        raise RuntimeError(f"nonlinear step simulation failed: {res.stats['message']}")
    y0 = np.array(model.closed(op.x, op.u, p)[1]).ravel()
    e_y, e_psi = path_errors(op, res["x_front"], res["y_front"], res["yaw_front"])
    path = {"e_y": e_y, "e_psi": e_psi + op.beta}
    x0 = dict(zip(model.state_names, op.x, strict=True))
    y_nl, base = {}, {}
    for n in sys.output_labels:
        if n in path:
            y_nl[n], base[n] = path[n], (-op.beta if n == "e_psi" else 0.0)
        elif n in model.output_names:
            base[n] = float(y0[model.index(n)])
            y_nl[n] = res[n] - base[n]
        else:
            base[n] = float(x0[n])
            y_nl[n] = res[n] - base[n]
    return StepComparison(res.t, size, y_lin, y_nl, base)


def default_step(model: Model, speed: float) -> float:
    """A step of the steering input small enough for the linear model (about 1 %).

    Articulated: 0.001 rad/s of commanded articulation rate (0.29 deg of articulation
    after 5 s); skid steering: dv = 0.002 V0 (track speed ratio 1.002).
    """
    return 0.001 if model.vehicle.structure.servo else 0.002 * speed
