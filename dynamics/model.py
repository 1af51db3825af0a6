"""The plane-motion model of docs/model.md sections 1-7, written symbolically in CasADi.

:func:`build_model` turns a :class:`~dynamics.params.Vehicle` into a :class:`Model`:
a semi-explicit DAE ``dae(x, z, u, p) -> (xdot, alg, y, loads)`` in which the
algebraic unknowns ``z`` are the differentials' track-speed splits (and the track
speeds of free-rolling units), and ``alg`` are the drivetrain residuals, scaled by the
unit weight. For a given ``(x, z, u, p)`` every force relation of the model is linear
in the accelerations, the joint force, the steering torque (or the hitch's angular
acceleration) and the road-wheel loads, so they are solved together as one symbolic
linear system: no lagged accelerations, no fixed-point iteration.

The structural choices (layout, number of road wheels, drive modes, inter-unit
coupling) are fixed when the model is built; every numeric parameter is an entry of the
parameter vector ``p`` (names in :attr:`Model.param_names`), so one model serves sweeps
and optimisers without rebuilding.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from . import terrain as soil_law
from .ground import ground_gradient, ground_height
from .params import Vehicle
from .structure import structure_of

__all__ = ["Model", "build_model", "param_value", "structure", "STATE_NAMES", "state_names_of",
           "bias_input", "bias_unit", "TRACK_SPEED_INPUTS", "DRIVETRAIN_TOLERANCE",
           "parameter_names"]

#: The drivetrain's residual bound, a share of the unit's weight m g: its algebraic
#: equations (a differential's F2 - F1 = b m g, docs/model.md section 6) hold to this at
#: every sample a run reports. A quantity these equations fix (|F2 - F1| / G of an open
#: differential) is zero by construction to this bound, and reported so.
DRIVETRAIN_TOLERANCE = 1e-9

#: State names of the two-unit layouts; the single vehicle has the first six.
STATE_NAMES: tuple[str, ...] = ("X", "Y", "theta", "vx", "vy", "r", "zeta", "zeta_rate")

#: The model inputs that are track speeds, m/s (the mean one of a differential drive,
#: the two of a skid-steered unit).
TRACK_SPEED_INPUTS: tuple[str, ...] = ("speed", "vt_left", "vt_right")



def bias_input(unit: str) -> str:
    """The name of the model input of ``unit``'s differential bias (``bias_front``)."""
    return f"bias_{unit}"


def bias_unit(name: str) -> str | None:
    """The unit whose differential bias the input ``name`` is, or None."""
    return name[len("bias_"):] if name.startswith("bias_") else None


def state_names_of(layout: str) -> tuple[str, ...]:
    """The model's state names of vehicle layout ``layout`` (:attr:`Structure.states`).

    The front unit's pose and velocities, then each joint's angle and rate.
    """
    return structure_of(layout).states


_UNIT_KEYS = ("contact_length", "tread", "mass", "cg_height", "yaw_inertia",
              "internal_friction")
_JOINT_KEYS = ("front_to_joint", "joint_to_rear", "height", "servo_time_constant",
               "articulation_limit")
_SMOOTH_KEYS = ("slip_eps", "v_min", "v_resist")


def _terrain_keys(v: Vehicle) -> tuple[str, ...]:
    """The terrain parameters of the model: its law's keys, then gravity.

    (For the friction law: mu0, slip_constant, rolling_resistance, gravity, the order of
    the parameter vector since the start.)
    """
    return v.terrain.used_keys + ("gravity",)


def _unit_keys(v: Vehicle) -> tuple[str, ...]:
    """The unit parameters of the model; on soil also the shoe width (section 3a)."""
    return _UNIT_KEYS + ("track_width",) if v.terrain.is_soil else _UNIT_KEYS


@dataclasses.dataclass(frozen=True)
class Model:
    """A built vehicle model.

    Attributes
    ----------
    vehicle : Vehicle
        The vehicle it was built from (structure and default parameter values).
    dae : casadi.Function
        ``dae(x, z, u, p) -> (xdot, alg, y, loads)``; ``alg`` are the drivetrain
        residuals divided by the unit weight (dimensionless), ``loads`` the road-wheel
        loads P_ij in N, ordered unit, track (left, right), wheel (front to rear).
    closed : casadi.Function
        ``closed(x, u, p) -> (xdot, y, z)``: the algebraic unknowns solved by CasADi's
        Newton rootfinder from the kinematic guess; derivatives by the implicit
        function theorem, exact.
    solve_z : casadi.Function
        ``solve_z(z0, x, u, p) -> z``: the same Newton solve from the guess ``z0``.
    newton_step : casadi.Function
        ``newton_step(z0, x, u, p) -> (z, alg, y)``: one exact Newton step on ``alg``
        from ``z0`` (SX), and the residuals and outputs at the new ``z``; cheap to map
        over many samples.
    implicit : casadi.Function
        ``implicit(x, z, w, u, p) -> (res, alg, xdot, y, loads)``: the model with the
        linear system's unknowns ``w`` (named :attr:`w_names`, each also an output of
        ``y``) left free and its rows ``res`` (the Newton-Euler equations of each unit,
        divided by unit weight and weight times contact length); ``res = 0`` gives
        ``dae``. For
        optimisers that lift ``w`` as variables: far smaller derivatives than through
        the symbolic solve.
    w_names : tuple of str
        Names of the linear system's unknowns (front accelerations, joint force,
        steering torque or hitch angular acceleration; the rear accelerations follow
        from the joint constraint).
    z_guess : casadi.Function
        ``z_guess(x, u, p) -> z``, the no-slip kinematic guess of the algebraic unknowns.
    state_names, alg_names, input_names, param_names, output_names : tuple of str
    """

    vehicle: Vehicle
    dae: ca.Function
    closed: ca.Function
    solve_z: ca.Function
    newton_step: ca.Function
    implicit: ca.Function
    w_names: tuple[str, ...]
    z_guess: ca.Function
    state_names: tuple[str, ...]
    alg_names: tuple[str, ...]
    input_names: tuple[str, ...]
    param_names: tuple[str, ...]
    output_names: tuple[str, ...]
    cache: dict = dataclasses.field(default_factory=dict, compare=False, repr=False)

    def __getstate__(self):
        """Pickle without the cache (integrators, SX expressions): it is rebuilt on use.

        So a model pickles after it has been used, as a worker process receives it.
        """
        state = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        state["cache"] = {}
        return state

    def __setstate__(self, state):
        for key, value in state.items():
            object.__setattr__(self, key, value)

    @property
    def nx(self) -> int:
        """Number of states."""
        return len(self.state_names)

    @property
    def nz(self) -> int:
        """Number of algebraic unknowns."""
        return len(self.alg_names)

    @property
    def nu(self) -> int:
        """Number of inputs."""
        return len(self.input_names)

    def p_value(self, vehicle: Vehicle | None = None) -> np.ndarray:
        """Numeric parameter vector of ``vehicle`` (default: the one built from).

        ``vehicle`` must have the same structure (layout, road wheels, drives).
        """
        v = self.vehicle if vehicle is None else vehicle
        if structure(v) != structure(self.vehicle):
            raise ValueError("vehicle structure differs from the model's; build a new model")
        return np.array([_param_value(v, name) for name in self.param_names], dtype=float)

    def alg_scale(self, speed: float, vehicle: Vehicle | None = None) -> np.ndarray:
        """Typical magnitude of each algebraic unknown, for scaling an optimiser's variables.

        Track-speed splits and free track speeds: 0.1 ``speed`` (m/s); a track's load
        (soil): half its unit's weight (N).
        """
        v = self.vehicle if vehicle is None else vehicle
        return np.array([v.weight(n.split("_")[1]) / 2 if n.startswith("load_")
                         else 0.1 * speed for n in self.alg_names])

    def w_scale(self, vehicle: Vehicle | None = None) -> np.ndarray:
        """Typical magnitude of each unknown of :attr:`w_names`, for an optimiser's scaling.

        Accelerations 0.1 g (m/s^2), the front unit's yaw acceleration 0.1 g / L (1/s^2),
        a joint's force 0.1 m g and a servo joint's torque 0.1 m g L of the unit ahead of
        it (N, N m), a free joint's angular acceleration 1 (1/s^2).
        """
        v = self.vehicle if vehicle is None else vehicle
        g = v.terrain.gravity
        front = v.unit(v.units[0])
        out = [0.1 * g, 0.1 * g, 0.1 * g / front.contact_length]
        for j in v.structure.joints:
            a = v.unit(j.ahead)
            out += [0.1 * a.mass * g, 0.1 * a.mass * g,
                    0.1 * a.mass * g * a.contact_length if j.servo else 1.0]
        return np.array(out)

    def index(self, name: str) -> int:
        """Position of output ``name`` in ``y``."""
        return self.output_names.index(name)

    def default_inputs(self, speed: float, vehicle: Vehicle | None = None) -> np.ndarray:
        """Inputs for straight running at mean track speed ``speed`` (m/s).

        Steering rate 0, biases from the units of ``vehicle`` (default: the vehicle the
        model was built from; pass the vehicle of the run when a model is reused for
        another one, since a bias is an input, not a parameter), both track speeds =
        speed.
        """
        v = self.vehicle if vehicle is None else vehicle
        steer = {j.steer for j in v.structure.servo_joints}
        values = []
        for name in self.input_names:
            if name in steer:
                values.append(0.0)
            elif name in TRACK_SPEED_INPUTS:
                values.append(speed)
            elif (unit := bias_unit(name)) is not None:
                values.append(v.unit(unit).bias)
            else:  # pragma: no cover - all names handled above
                raise KeyError(name)
        return np.array(values)


def structure(v: Vehicle) -> tuple:
    """What a model is built for (layout, coupling, road wheels and drive of each unit).

    Vehicles with equal structure share a model; their numbers differ only in p.
    """
    out = (v.layout, v.inter_unit,
           tuple((v.unit(u).road_wheels, v.unit(u).drive) for u in v.units),
           v.terrain.model)
    # level ground adds nothing: its models are those of before section 4a
    return out if v.ground.is_level else out + (v.ground.key,)


def param_value(v: Vehicle, name: str) -> float:
    """Value of parameter ``name`` (one of :attr:`Model.param_names`) of vehicle ``v``."""
    return _param_value(v, name)


def _param_value(v: Vehicle, name: str) -> float:
    section, key = name.split(".")
    if section in v.units:
        unit = v.unit(section)
        return unit.iz if key == "yaw_inertia" else getattr(unit, key)
    if section in v.joint_names:
        return getattr(v.joint_params(section), key)
    if section == "vehicle":
        return getattr(v, key)
    return getattr(getattr(v, section), key)


def _stop_limited(command, zeta, limit, tau):
    """The rate servo's command limited by the joint stop at |zeta| = ``limit`` (rad).

    Within ``|command| / k`` of the stop the servo follows the position command
    k (limit - zeta) instead (k = 1 / (4 tau_s), so that the servo, a first-order lag on
    the rate, approaches the stop critically damped and never passes it); elsewhere the
    command is unchanged. An assumption where docs/model.md is silent: a real joint has a
    stop, and the servo saturates at it (issue 8).
    """
    k = 1.0 / (4.0 * tau)
    return ca.fmax(ca.fmin(command, k * (limit - zeta)), -k * (limit + zeta))


def _rot(a):
    c, s = ca.cos(a), ca.sin(a)
    return ca.vertcat(ca.horzcat(c, -s), ca.horzcat(s, c))


def _input_names(v: Vehicle) -> tuple[str, ...]:
    names = [j.steer for j in v.structure.servo_joints]
    drives = [v.unit(u).drive for u in v.units]
    if "differential" in drives:
        names.append("speed")
    for u in v.units:
        if v.unit(u).drive == "differential":
            names.append(bias_input(u))
    if "tracks" in drives:
        names += ["vt_left", "vt_right"]
    return tuple(names)


def _alg_names(v: Vehicle) -> tuple[str, ...]:
    names = []
    for u in v.units:
        drive = v.unit(u).drive
        if drive == "differential":
            names.append(f"split_{u}")
        elif drive == "free":
            names += [f"vt_{u}_left", f"vt_{u}_right"]
    if v.inter_unit == "split":
        names.append("mean_shift")
    if v.terrain.is_soil:
        # the load each track carries, N: the sinkage, hence the compaction resistance,
        # depends on it nonlinearly (docs/model.md section 3a)
        names += [f"load_{u}_{side}" for u in v.units for side in ("left", "right")]
    return tuple(names)


def parameter_names(vehicle: Vehicle) -> tuple[str, ...]:
    """The names of the model's parameter vector for ``vehicle``, without building it.

    Parameters
    ----------
    vehicle : Vehicle
        Any layout; its terrain (friction or soil) and ground decide which are there.
    """
    return _param_names(vehicle)


def _param_names(v: Vehicle) -> tuple[str, ...]:
    names = [f"{u}.{k}" for u in v.units for k in _unit_keys(v)]
    for j in v.structure.joints:
        names += [f"{j.name}.{k}" for k in _JOINT_KEYS]
    names += [f"terrain.{k}" for k in _terrain_keys(v)]
    names += [f"smoothing.{k}" for k in _SMOOTH_KEYS]
    if v.inter_unit == "split":
        names.append("vehicle.torque_split")
    if v.ground.kind == "plane":  # a plane's slopes, deg (a map's numbers are structure)
        names += ["ground.grade", "ground.cross_slope"]
    return tuple(names)


def _unit_forces(n, P, vel, vt, acc, force, sm, ter, track_load=None, hitches=None,
                 slope=None):
    """Contact forces of one unit as affine functions of the unknowns.

    Parameters
    ----------
    n : int
        Road wheels per side.
    P : dict
        Unit parameters (SX): contact_length, tread, mass, cg_height, ...
    vel : tuple of SX
        (vx, vy, r) of the unit, body frame, m/s and rad/s.
    vt : tuple of SX
        Track running speeds (left, right), m/s.
    acc : tuple of SX
        CG acceleration (a_x, a_y), body frame, m/s^2 (unknowns).
    force : tuple of SX
        The sum of the joint forces on the unit (F_x, F_y), body frame, N (unknowns; zeros
        if none).
    sm, ter : dict
        Smoothing and terrain parameters (SX).
    track_load : tuple of SX, optional
        Soil model (docs/model.md section 3a): the algebraic unknowns of the loads the
        left and right track carry, N, from which the sinkage and the compaction
        resistance follow. ``None``: the friction law (section 3).
    hitches : list of tuple, optional
        Each joint's (height Hh, F_x, F_y) on the unit: its pitch and roll moments about
        the ground (section 4). ``None``: no joint.
    slope : tuple of SX, optional
        Ground that is not level (section 4a): the weight's components along the unit's
        body axes (W_x, W_y, N) and the normal one, N, which the road wheels carry.
        ``None``: level ground, the weight m g straight down (the expressions of
        before, bit for bit).
    """
    soil = track_load is not None
    L, B, m, H = P["contact_length"], P["tread"], P["mass"], P["cg_height"]
    g = ter["gravity"]
    if soil:
        b = P["track_width"]
        tanphi = ca.tan(ter["friction_angle"] * (np.pi / 180))
        Kj = ter["shear_modulus"]
        cohesion_force = ter["cohesion"] * soil_law.shoe_area(L, b, n)
        dist = soil_law.contact_distances(L, n)
        k = soil_law.sinkage_modulus(b, ter["k_c"], ter["k_phi"])
        ns = ter["sinkage_exponent"]
    else:
        mu0, K, fr = ter["mu0"], ter["slip_constant"], ter["rolling_resistance"]
    eps, vmin, vres = sm["slip_eps"], sm["v_min"], sm["v_resist"]
    vx, vy, r = vel
    ax, ay = acc
    Fx, Fy = force
    pitch = -H * m * ax
    roll = -H * m * ay
    if slope is not None:  # the weight's components along the ground act at the CG
        pitch = pitch + H * slope[0]
        roll = roll + H * slope[1]
    for Hh, hx, hy in hitches or [(0.0, 0, 0)]:
        pitch = pitch + Hh * hx
        roll = roll + Hh * hy
    out = {"loads": [], "Qx": [0, 0], "Qy": [0, 0], "slip": [0, 0], "res": [0, 0],
           "mz": 0, "slip_power": 0, "sinkage": [0, 0], "compaction": [0, 0],
           "track_load": [0, 0], "track_sum": [0, 0]}
    P0 = m * g / (2 * n) if slope is None else slope[2] / (2 * n)
    for j, (yj, sj) in enumerate(((B / 2, 1.0), (-B / 2, -1.0))):
        # Q_ij = c_ij P_ij (+ e_ij, the cohesion's share on soil) with c_ij, e_ij from
        # the state only and P_ij = P0 + a_i pitch + b_j roll affine in the unknowns: sum
        # c_ij and c_ij a_i over the wheels first, so that the unknowns enter through a
        # few products (a small system matrix, cheap derivatives) instead of one per wheel.
        bj = sj / (n * B)
        sums = dict.fromkeys(("x0", "x1", "y0", "y1", "m0", "m1", "d0", "d1"), 0)
        const = dict.fromkeys(("x", "y", "m", "d"), 0)
        load_sum = 0
        slip_ratio = 0
        for i in range(1, n + 1):
            xi = L / 2 - (i - 1) * L / (n - 1)
            ai = 3 * (n + 1 - 2 * i) / (n * (n + 1) * L)
            vsx = vx - r * yj - vt[j]
            vsy = vy + r * xi
            w = ca.sqrt(vsx**2 + vsy**2 + eps**2)
            S = w / ca.sqrt(vt[j] ** 2 + vmin**2)
            if soil:
                psi = soil_law.shear_coefficient(S, dist[i - 1], Kj)
                mu = tanphi * psi
                e = cohesion_force * psi  # cohesion's shear force, N
                ex, ey = -e * vsx / w, -e * vsy / w
                for key, val in (("x", ex), ("y", ey), ("m", xi * ey),
                                 ("d", e * (vsx**2 + vsy**2) / w)):
                    const[key] += val
                slip_ratio += S / n
            else:
                mu = soil_law.friction_coefficient(S, mu0, K)
            cx, cy = -mu * vsx / w, -mu * vsy / w
            d = mu * (vsx**2 + vsy**2) / w  # slip power per unit load, -(c . v_s)
            for key, val in (("x", cx), ("y", cy), ("m", xi * cy), ("d", d)):
                sums[key + "0"] += val
                sums[key + "1"] += val * ai
            Pij = P0 + ai * pitch + bj * roll
            out["loads"].append(Pij)
            out["slip"][j] += (w - eps) / n
            load_sum += Pij
        base = P0 + bj * roll
        out["track_sum"][j] = load_sum
        out["Qx"][j] = sums["x0"] * base + sums["x1"] * pitch
        out["Qy"][j] = sums["y0"] * base + sums["y1"] * pitch
        if soil:
            out["Qx"][j] += const["x"]
            out["Qy"][j] += const["y"]
        out["mz"] += sums["m0"] * base + sums["m1"] * pitch - yj * out["Qx"][j]
        out["slip_power"] += sums["d0"] * base + sums["d1"] * pitch
        uj = vx - r * yj
        if soil:
            out["mz"] += const["m"]
            out["slip_power"] += const["d"]
            z = soil_law.track_sinkage(track_load[j], L, b, k, ns, slip_ratio,
                                       ter["slip_sinkage"], P0 * n / (b * L))
            Rc = soil_law.compaction_resistance(z, b, k, ns)
            out["sinkage"][j], out["compaction"][j] = z, Rc
            out["track_load"][j] = load_sum
            Rj = -Rc * ca.tanh(uj / vres)
        else:
            Rj = -fr * load_sum * ca.tanh(uj / vres)
        out["res"][j] = Rj
        out["mz"] += -yj * Rj
    out["resist_power"] = sum(out["res"][j] * (vx - r * y) for j, y in
                              enumerate((B / 2, -B / 2)))
    out["fx"] = out["Qx"][0] + out["Qx"][1] + out["res"][0] + out["res"][1] + Fx
    out["fy"] = out["Qy"][0] + out["Qy"][1] + Fy
    if slope is not None:
        out["fx"] = out["fx"] + slope[0]
        out["fy"] = out["fy"] + slope[1]
    return out


@dataclasses.dataclass
class _Symbols:
    """The model's symbols and the named views of them that every step reads."""

    v: Vehicle
    two: bool  # more than one unit: joints
    soil: bool
    x: ca.SX
    z: ca.SX
    u: ca.SX
    p: ca.SX
    Pn: dict  # parameter name -> its symbol
    U: dict  # input name -> its symbol
    Z: dict  # algebraic unknown name -> its symbol
    ter: dict  # terrain key -> its symbol
    sm: dict  # smoothing key -> its symbol
    g: ca.SX  # gravity
    unitp: dict  # unit -> its parameter symbols
    xs: dict  # state name -> its symbol
    #: (symbol, expression) pairs substituted at the end (a gridded map's slope)
    placeholders: list = dataclasses.field(default_factory=list)


def _symbols(v: Vehicle) -> _Symbols:
    """The symbols x, z, u, p of ``v``'s model (their names: the name tuples)."""
    st = v.structure
    x = ca.SX.sym("x", len(st.states))
    z = ca.SX.sym("z", len(_alg_names(v)))
    u = ca.SX.sym("u", len(_input_names(v)))
    p = ca.SX.sym("p", len(_param_names(v)))
    Pn = {name: p[k] for k, name in enumerate(_param_names(v))}
    U = {name: u[k] for k, name in enumerate(_input_names(v))}
    Z = {name: z[k] for k, name in enumerate(_alg_names(v))}
    ter = {k: Pn[f"terrain.{k}"] for k in _terrain_keys(v)}
    sm = {k: Pn[f"smoothing.{k}"] for k in _SMOOTH_KEYS}
    unitp = {name: {k: Pn[f"{name}.{k}"] for k in _unit_keys(v)} for name in v.units}
    xs = {name: x[k] for k, name in enumerate(st.states)}
    return _Symbols(v, st.jointed, v.terrain.is_soil, x, z, u, p, Pn, U, Z, ter, sm,
                    ter["gravity"], unitp, xs)


def _w_names(s: _Symbols) -> list[str]:
    """The unknowns of the linear system, by name (:attr:`Model.w_names`).

    The front unit's accelerations, then per joint its force on the unit ahead and its
    torque (a servo) or angular acceleration (a free joint).
    """
    front = s.v.units[0]
    names = [f"ax_{front}", f"ay_{front}", f"yaw_acc_{front}"]
    for j in s.v.structure.joints:
        names += [f"{j.name}_fx", f"{j.name}_fy", f"{j.name}_torque" if j.servo else j.acc]
    return names


def _poses(s: _Symbols, kin: dict) -> tuple[dict, dict]:
    """Each unit's yaw and CG position (unit -> SX), front to rear along the chain."""
    front = s.v.units[0]
    yaw = {front: s.xs["theta"]}
    pos = {front: (s.xs["X"], s.xs["Y"])}
    for jt in s.v.structure.joints:
        jk = kin["joints"][jt.name]
        zeta, lf, lr = jk["zeta"], jk["lf"], jk["lr"]
        ya, (xa, ya_) = yaw[jt.ahead], pos[jt.ahead]
        yaw[jt.behind] = ya - zeta
        pos[jt.behind] = (xa - lf * ca.cos(ya) - lr * ca.cos(ya - zeta),
                          ya_ - lf * ca.sin(ya) - lr * ca.sin(ya - zeta))
    return yaw, pos


def _slopes(s: _Symbols, kin: dict) -> dict | None:
    """The ground's slope under each unit (docs/model.md section 4a); None on level ground.

    Unit -> ``grad`` (dh/dX, dh/dY at its CG: the sines of the slope along the ground
    axes), ``body`` (the same in its body frame), ``weight`` (W_x, W_y, N: the weight's
    components along its body axes and into the ground, N), ``height`` (h at its CG, m)
    and ``slope`` (the local slope angle, rad).
    """
    ground = s.v.ground
    if ground.is_level:
        return None
    grade = cross = None
    if ground.kind == "plane":
        grade, cross = s.Pn["ground.grade"], s.Pn["ground.cross_slope"]
    yaw, pos = _poses(s, kin)
    out = {}
    for name in s.v.units:
        X, Y = pos[name]
        gx, gy = ground_gradient(ground, X, Y, grade, cross)
        if ground.grid is not None:
            # a gridded map's B-spline is a call node, and differentiating one (the linear
            # system's matrix, with respect to its unknowns) instantiates a derivative
            # call per direction though none depends on them: symbols here, the calls put
            # in once the model's expressions are made (build_model)
            gs = ca.SX.sym(f"grad_{name}", 2)
            s.placeholders.append((gs, ca.vertcat(gx, gy)))
            gx, gy = gs[0], gs[1]
        c, sn = ca.cos(yaw[name]), ca.sin(yaw[name])
        bx, by = c * gx + sn * gy, -sn * gx + c * gy
        G = s.unitp[name]["mass"] * s.g
        s2 = gx**2 + gy**2
        out[name] = {"grad": (gx, gy), "body": (bx, by),
                     "weight": (-G * bx, -G * by, G * ca.sqrt(1 - s2)),
                     "height": ground_height(ground, X, Y, grade, cross),
                     "slope": ca.asin(ca.sqrt(s2 + 1e-300))}
    return out


def _kinematics(s: _Symbols) -> dict:
    """Each unit's velocity (vx, vy, r in its frame) and each joint's angle and geometry.

    Keys: ``vel`` (unit -> velocity) and ``joints`` (joint name -> ``zeta``, ``zd`` (its
    rate), ``lf``, ``lr`` (its distances from the CGs ahead and behind), ``Rz`` (the
    rotation by zeta)). Front to rear, unit k + 1 follows from unit k (docs/model.md
    section 5a): v' = R(zeta) (vx, vy - l r) - (0, l' r'), r' = r - d(zeta)/dt.
    """
    vx, vy, r = (s.xs[n] for n in ("vx", "vy", "r"))
    kin: dict = {"vel": {s.v.units[0]: (vx, vy, r)}, "joints": {}}
    for j in s.v.structure.joints:
        uvx, uvy, ur = kin["vel"][j.ahead]
        zeta, zd = s.xs[j.angle], s.xs[j.rate]
        lf, lr = s.Pn[f"{j.name}.front_to_joint"], s.Pn[f"{j.name}.joint_to_rear"]
        Rz = _rot(zeta)
        vh = ca.vertcat(uvx, uvy - lf * ur)
        rr = ur - zd
        vb = Rz @ vh - ca.vertcat(0, lr * rr)
        kin["vel"][j.behind] = (vb[0], vb[1], rr)
        kin["joints"][j.name] = {"zeta": zeta, "zd": zd, "lf": lf, "lr": lr, "Rz": Rz}
    return kin


def _track_speeds(s: _Symbols) -> dict:
    """Unit -> its (left, right) track speeds: from the drive of each (section 6)."""
    v, U, Z = s.v, s.U, s.Z
    vt = {}
    for k, name in enumerate(v.units):
        drive = v.unit(name).drive
        if drive == "differential":
            vmean = U["speed"]
            if v.inter_unit == "split":  # two units (Vehicle checks it)
                vmean = vmean + (Z["mean_shift"] if k == 0 else -Z["mean_shift"])
            sp = Z[f"split_{name}"]
            vt[name] = (vmean - sp / 2, vmean + sp / 2)
        elif drive == "tracks":
            vt[name] = (U["vt_left"], U["vt_right"])
        else:
            vt[name] = (Z[f"vt_{name}_left"], Z[f"vt_{name}_right"])
    return vt


def _motion(s: _Symbols, kin: dict, vt: dict) -> dict:
    """The equations of motion: the unknowns ``w`` of the linear system and its solution.

    The unknowns are the front unit's accelerations and, per joint, its force on the
    unit ahead and the steering torque M (a servo joint) or the joint's angular
    acceleration (a free one). Each unit behind a joint has its accelerations from the
    joint constraint at acceleration level,
    R(zeta) (a_x + l r^2, a_y - l alpha) = (a'_x - l' r'^2, a'_y + l' alpha'),
    alpha' = alpha - d2(zeta)/dt2, substituted front to rear (3 N unknowns for N units,
    not 6 N - 3). Keys: ``w``, ``acc``, ``alpha``, ``force`` (joint name -> its force on
    the unit ahead, that frame), ``M``, ``zdd``, ``servo_cmd`` (joint name -> each),
    ``forces`` (:func:`_unit_forces` per unit), ``res``, ``res_scale``, ``wsol`` (the
    unknowns solved, as expressions of x, z, u, p).
    """
    v, Pn, U, Z, unitp, g = s.v, s.Pn, s.U, s.Z, s.unitp, s.g
    st = v.structure
    names = _w_names(s)
    w = ca.SX.sym("w", len(names))
    W = {name: w[k] for k, name in enumerate(names)}
    front = v.units[0]
    acc = {front: (W[f"ax_{front}"], W[f"ay_{front}"])}
    alpha = {front: W[f"yaw_acc_{front}"]}
    force, M, zdd, servo_cmd = {}, {}, {}, {}
    # per unit: the joint terms of its load transfer (height, F_x, F_y) and of its yaw
    # moment, the joint ahead of it first
    hitch: dict = {u: [] for u in v.units}
    joint_mz: dict = {u: [] for u in v.units}
    for j in st.joints:
        a, b = j.ahead, j.behind
        jk = kin["joints"][j.name]
        zeta, zd, lf, lr, Rz = (jk[k] for k in ("zeta", "zd", "lf", "lr", "Rz"))
        rr = kin["vel"][b][2]
        Ff = ca.vertcat(W[f"{j.name}_fx"], W[f"{j.name}_fy"])  # on the unit ahead, its frame
        Fr = -(Rz @ Ff)  # on the unit behind, its frame
        force[j.name] = (Ff[0], Ff[1])
        if j.servo:
            Mj = W[f"{j.name}_torque"]
            tau = Pn[f"{j.name}.servo_time_constant"]
            servo_cmd[j.name] = _stop_limited(U[j.steer], zeta,
                                              Pn[f"{j.name}.articulation_limit"], tau)
            zdd[j.name] = (servo_cmd[j.name] - zd) / tau
        else:
            Mj = 0
            zdd[j.name] = W[j.acc]
        M[j.name] = Mj
        alpha[b] = alpha[a] - zdd[j.name]
        ah = Rz @ ca.vertcat(acc[a][0] + lf * kin["vel"][a][2]**2, acc[a][1] - lf * alpha[a])
        acc[b] = (ah[0] + lr * rr**2, ah[1] - lr * alpha[b])
        Hh = Pn[f"{j.name}.height"]
        hitch[a].append((Hh, Ff[0], Ff[1]))
        hitch[b].append((Hh, Fr[0], Fr[1]))
        joint_mz[a].append(-lf * Ff[1] + Mj)
        joint_mz[b].append(lr * Fr[1] - Mj)

    slopes = _slopes(s, kin)
    forces = {}
    res = []
    for name in v.units:
        up = unitp[name]
        terms = hitch[name]
        fsum = (0, 0)
        if terms:
            fsum = (terms[0][1], terms[0][2])
            for _, hx, hy in terms[1:]:
                fsum = (fsum[0] + hx, fsum[1] + hy)
        f = _unit_forces(v.unit(name).road_wheels, up, kin["vel"][name], vt[name], acc[name],
                         fsum, s.sm, s.ter,
                         (Z[f"load_{name}_left"], Z[f"load_{name}_right"]) if s.soil else None,
                         terms or None, None if slopes is None else slopes[name]["weight"])
        forces[name] = f
        m, iz = up["mass"], up["yaw_inertia"]
        mz = 0
        if joint_mz[name]:
            mz = joint_mz[name][0]
            for extra in joint_mz[name][1:]:
                mz = mz + extra
        res += [m * acc[name][0] - f["fx"], m * acc[name][1] - f["fy"],
                iz * alpha[name] - f["mz"] - mz]
    res = ca.vertcat(*res)
    # scales of the linear system's rows (N, N, N m per unit)
    res_scale = []
    for name in v.units:
        G = unitp[name]["mass"] * g
        res_scale += [G, G, G * unitp[name]["contact_length"]]
    res_scale = ca.vertcat(*res_scale)
    # column scales of the unknowns (m/s^2, 1/s^2, N, N m), so that the symbolic solve
    # works on an equilibrated matrix (less round-off in the accelerations)
    w_scale = [g, g, g / unitp[front]["contact_length"]]
    for j in st.joints:
        Ga, La = unitp[j.ahead]["mass"] * g, unitp[j.ahead]["contact_length"]
        w_scale += [Ga, Ga, Ga * La if j.servo else g / kin["joints"][j.name]["lf"]]
    w_scale = ca.vertcat(*w_scale)
    A = ca.jacobian(res / res_scale, w) * ca.repmat(w_scale.T, len(names), 1)
    b = -ca.substitute(res / res_scale, w, ca.DM.zeros(len(names)))
    wsol = ca.solve(A, b) * w_scale
    return {"w": w, "acc": acc, "alpha": alpha, "force": force, "M": M, "zdd": zdd,
            "servo_cmd": servo_cmd, "forces": forces, "res": res, "res_scale": res_scale,
            "wsol": wsol, "slopes": slopes}


def _drivetrain(s: _Symbols, forces: dict) -> tuple[list, dict]:
    """The drivetrain residuals (``alg``, scaled by the unit weight) and sprocket forces."""
    v, Pn, U, Z, unitp, g = s.v, s.Pn, s.U, s.Z, s.unitp, s.g
    alg = []
    sprocket = {}
    for name in v.units:
        f = forces[name]
        Ffr = unitp[name]["internal_friction"]
        sprocket[name] = (f["Qx"][0] + Ffr, f["Qx"][1] + Ffr)
        G = unitp[name]["mass"] * g
        drive = v.unit(name).drive
        if drive == "differential":
            alg.append((sprocket[name][1] - sprocket[name][0] - U[bias_input(name)] * G) / G)
        elif drive == "free":
            alg += [sprocket[name][0] / G, sprocket[name][1] / G]
    if v.inter_unit == "split":  # two units (Vehicle checks it)
        uf, ur = v.units
        lam = Pn["vehicle.torque_split"]
        tot_f = sprocket[uf][0] + sprocket[uf][1]
        tot_r = sprocket[ur][0] + sprocket[ur][1]
        Gt = (unitp[uf]["mass"] + unitp[ur]["mass"]) * g
        alg.append((tot_f - lam * (tot_f + tot_r)) / Gt)
    if s.soil:  # the track loads the sinkage was computed with are the loads of the wheels
        for name in v.units:
            G = unitp[name]["mass"] * g
            for j, side in enumerate(("left", "right")):
                alg.append((Z[f"load_{name}_{side}"] - forces[name]["track_load"][j]) / G)
    return alg, sprocket


def _outputs(s: _Symbols, kin: dict, vt: dict, mo: dict, sprocket: dict
             ) -> tuple[ca.SX, dict, list]:
    """The state derivative, the named outputs (docs/model.md section 7) and the loads."""
    v, unitp, g = s.v, s.unitp, s.g
    st = v.structure
    X, Y, th, vx, vy, r = (s.xs[n] for n in ("X", "Y", "theta", "vx", "vy", "r"))
    vel, acc, alpha, forces = kin["vel"], mo["acc"], mo["alpha"], mo["forces"]
    front = v.units[0]
    ax, ay = acc[front]
    xdot = [vx * ca.cos(th) - vy * ca.sin(th), vx * ca.sin(th) + vy * ca.cos(th), r,
            ax + vy * r, ay - vx * r, alpha[front]]
    for jt in st.joints:
        xdot += [kin["joints"][jt.name]["zd"], mo["zdd"][jt.name]]
    xdot = ca.vertcat(*xdot)

    outs: dict[str, ca.SX] = {}
    yaw, pos = _poses(s, kin)
    ke = 0
    ke_rate = 0
    sprocket_power = 0
    slip_power = 0
    resist_power = 0
    all_loads = []
    for name in v.units:
        uvx, uvy, ur = vel[name]
        uax, uay = acc[name]
        m, iz = unitp[name]["mass"], unitp[name]["yaw_inertia"]
        G = m * g
        outs[f"x_{name}"], outs[f"y_{name}"] = pos[name]
        outs[f"yaw_{name}"] = yaw[name]
        outs[f"vx_{name}"], outs[f"vy_{name}"], outs[f"yaw_rate_{name}"] = uvx, uvy, ur
        outs[f"ax_{name}"], outs[f"ay_{name}"] = uax, uay
        outs[f"yaw_acc_{name}"] = alpha[name]
        outs[f"beta_{name}"] = ca.atan2(uvy, uvx)
        speed2 = uvx**2 + uvy**2
        # d(theta + beta)/dt = r + (vx dvy - vy dvx)/|v|^2 = (vx a_y - vy a_x)/|v|^2
        course_rate = (uvx * uay - uvy * uax) / speed2
        outs[f"course_rate_{name}"] = course_rate
        outs[f"turn_radius_{name}"] = ca.sqrt(speed2) / ca.fabs(course_rate)
        f = forces[name]
        for j, side in enumerate(("left", "right")):
            outs[f"vt_{name}_{side}"] = vt[name][j]
            outs[f"F_{name}_{side}"] = sprocket[name][j]
            outs[f"FG_{name}_{side}"] = sprocket[name][j] / G
            outs[f"slip_speed_{name}_{side}"] = f["slip"][j]
            outs[f"resist_{name}_{side}"] = f["res"][j]
        outs[f"min_load_{name}"] = ca.mmin(ca.vertcat(*f["loads"]))
        if s.soil:
            for j, side in enumerate(("left", "right")):
                outs[f"sinkage_{name}_{side}"] = f["sinkage"][j]
                outs[f"compaction_{name}_{side}"] = f["compaction"][j]
            # gross thrust: the soil's shear force along the unit's x on its tracks;
            # drawbar pull: what is left of it after the compaction resistance
            outs[f"thrust_{name}"] = f["Qx"][0] + f["Qx"][1]
            outs[f"drawbar_{name}"] = f["Qx"][0] + f["Qx"][1] + f["res"][0] + f["res"][1]
        all_loads += f["loads"]
        ke += m * speed2 / 2 + iz * ur**2 / 2
        ke_rate += m * (uvx * uax + uvy * uay) + iz * ur * alpha[name]
        upow = sum((sprocket[name][j] - unitp[name]["internal_friction"]) * vt[name][j]
                   for j in range(2))
        outs[f"sprocket_power_{name}"] = sum(sprocket[name][j] * vt[name][j] for j in range(2))
        outs[f"slip_power_{name}"] = f["slip_power"]
        sprocket_power += upow
        slip_power += f["slip_power"]
        resist_power += f["resist_power"]
    if mo["slopes"] is not None:
        _slope_outputs(s, outs, vel, mo)
    several = len(st.joints) > 1
    for jt in st.joints:
        zd = kin["joints"][jt.name]["zd"]
        outs[jt.angle], outs[jt.rate], outs[jt.acc] = kin["joints"][jt.name]["zeta"], zd, \
            mo["zdd"][jt.name]
        if jt.servo:
            # the rate command the servo follows (differs from u near the joint stop)
            outs[f"{jt.steer}_servo"] = mo["servo_cmd"][jt.name]
        outs[f"{jt.name}_fx"], outs[f"{jt.name}_fy"] = mo["force"][jt.name]
        outs[f"{jt.name}_torque"] = mo["M"][jt.name]
        # a chain of several joints: each joint's steering power, and their sum below
        outs[f"steer_power_{jt.name}" if several else "steer_power"] = mo["M"][jt.name] * zd
    if several:
        outs["steer_power"] = sum(outs[f"steer_power_{jt.name}"] for jt in st.joints)
    outs["min_load"] = ca.mmin(ca.vertcat(*all_loads))
    if s.soil:
        sinks = [outs[f"sinkage_{u}_{sd}"] for u in v.units for sd in ("left", "right")]
        outs["sinkage_max"] = ca.mmax(ca.vertcat(*sinks))
        # a smooth peak (the 16-norm: between the max and 4^(1/16) = 1.09 times it), for
        # the OCP's sinkage objective (docs/model.md section 3a)
        outs["sinkage_peak"] = sum(zk**16 for zk in sinks) ** (1.0 / 16)
    outs["sprocket_power"] = sum(outs[f"sprocket_power_{n}"] for n in v.units)
    outs["net_sprocket_power"] = sprocket_power
    outs["slip_power"] = slip_power
    outs["resist_power"] = resist_power
    outs["kinetic_energy"] = ke
    outs["kinetic_energy_rate"] = ke_rate
    return xdot, outs, all_loads


def _slope_outputs(s: _Symbols, outs: dict, vel: dict, mo: dict) -> None:
    """The outputs of ground that is not level (docs/model.md section 4a), into ``outs``.

    Per unit: each track's load (``track_load_<unit>_<side>``, N), the load-transfer
    ratio ``|left - right| / (left + right)`` (``load_transfer_<unit>``), the load into the
    ground (``normal_load_<unit>``, N), the local slope (``slope_<unit>``, rad), the
    ground's height at the CG (``height_<unit>``, m) and the margin to sliding down the
    slope, 1 - (the weight along the ground) / (the largest force along the ground the
    tracks can give): mu0 N on hard ground, N tan(phi) + c 2 b L on soil
    (``slide_margin_<unit>``, < 0 beyond the grip). Overall the smallest track load
    (``min_track_load``), the potential energy m g h (``potential_energy``, J) and its
    rate (``potential_energy_rate``, W), the term the power balance of section 7 gains.
    """
    slopes, forces, unitp, g = mo["slopes"], mo["forces"], s.unitp, s.g
    tracks = []
    pe = 0
    pe_rate = 0
    for name in s.v.units:
        sl, f, up = slopes[name], forces[name], unitp[name]
        G = up["mass"] * g
        left, right = f["track_sum"]
        outs[f"track_load_{name}_left"], outs[f"track_load_{name}_right"] = left, right
        tracks += [left, right]
        wx, wy, normal = sl["weight"]
        outs[f"normal_load_{name}"] = normal
        outs[f"load_transfer_{name}"] = ca.fabs(left - right) / (left + right)
        outs[f"slope_{name}"] = sl["slope"]
        outs[f"height_{name}"] = sl["height"]
        outs[f"grad_x_{name}"], outs[f"grad_y_{name}"] = sl["grad"]
        bx, by = sl["body"]
        # + 1e-300: a finite derivative on a flat spot of a map (the value is unchanged)
        pull = G * ca.sqrt(bx**2 + by**2 + 1e-300)
        if s.soil:
            grip = (normal * ca.tan(s.ter["friction_angle"] * (np.pi / 180))
                    + s.ter["cohesion"] * 2 * up["track_width"] * up["contact_length"])
        else:
            grip = s.ter["mu0"] * normal
        outs[f"slide_margin_{name}"] = 1 - pull / grip
        pe = pe + G * sl["height"]
        uvx, uvy, _ = vel[name]
        pe_rate = pe_rate - (wx * uvx + wy * uvy)
    outs["min_track_load"] = ca.mmin(ca.vertcat(*tracks))
    outs["potential_energy"] = pe
    outs["potential_energy_rate"] = pe_rate


def _z_guess(s: _Symbols, vel: dict) -> ca.Function:
    """The kinematic (no-slip) guess of the algebraic unknowns, ``z_guess(x, u, p)``."""
    v, unitp, g = s.v, s.unitp, s.g
    guess = []
    for name in v.units:
        uvx, _, ur = vel[name]
        B = unitp[name]["tread"]
        drive = v.unit(name).drive
        if drive == "differential":
            guess.append(B * ur)
        elif drive == "free":
            guess += [uvx - ur * B / 2, uvx + ur * B / 2]
    if v.inter_unit == "split":
        guess.append(0)
    if s.soil:  # the static loads
        guess += [unitp[u]["mass"] * g / 2 for u in v.units for _ in range(2)]
    return ca.Function("z_guess", [s.x, s.u, s.p],
                       [ca.vertcat(*guess) if guess else ca.SX(0, 1)], ["x", "u", "p"], ["z"])


def build_model(vehicle: Vehicle) -> Model:
    """Build the symbolic model of ``vehicle`` (docs/model.md sections 1-7).

    Parameters
    ----------
    vehicle : Vehicle
        Layout, drives and default parameter values. Numeric values enter only
        through ``p`` (see :meth:`Model.p_value`).

    Returns
    -------
    Model
        The DAE, the closed model and the name tuples.

    Notes
    -----
    Inputs (:attr:`Model.input_names`, all SI): ``steer_rate`` (articulated; the
    commanded articulation rate u_zeta, rad/s), ``speed`` (mean track speed V0 of the
    differential units, m/s), ``bias_front`` / ``bias_rear`` (differential bias b of
    that unit), ``vt_left`` / ``vt_right`` (track speeds of units in "tracks" mode; a
    rear unit in that mode runs the front unit's, docs/model.md section 6).

    With inter-unit "split" the algebraic unknown ``mean_shift`` d gives the mean
    track speeds V0 + d (front) and V0 - d (rear), so their sum is 2 V0.
    """
    v = vehicle
    s = _symbols(v)
    x, z, u, p = s.x, s.z, s.u, s.p
    kin = _kinematics(s)
    vt = _track_speeds(s)
    mo = _motion(s, kin, vt)
    alg, sprocket = _drivetrain(s, mo["forces"])
    xdot, outs, all_loads = _outputs(s, kin, vt, mo, sprocket)
    output_names = tuple(outs)
    y = ca.vertcat(*[ca.SX(outs[k]) for k in output_names])

    w, wsol = mo["w"], mo["wsol"]
    xdot_s, alg_s, y_s, loads_s = (ca.substitute(e, w, wsol) for e in
                                   (xdot, ca.vertcat(*alg), y, ca.vertcat(*all_loads)))
    imp = [mo["res"] / mo["res_scale"], ca.vertcat(*alg), xdot, y, ca.vertcat(*all_loads)]
    if s.placeholders:  # a gridded map's slope: its B-spline calls, once each
        syms = [a for a, _ in s.placeholders]
        vals = [b for _, b in s.placeholders]
        xdot_s, alg_s, y_s, loads_s = ca.substitute([xdot_s, alg_s, y_s, loads_s], syms,
                                                    vals)
        imp = ca.substitute(imp, syms, vals)
    dae = ca.Function("atv_dae", [x, z, u, p], [xdot_s, alg_s, y_s, loads_s],
                      ["x", "z", "u", "p"], ["xdot", "alg", "y", "loads"])
    implicit = ca.Function(
        "atv_implicit", [x, z, w, u, p], imp,
        ["x", "z", "w", "u", "p"], ["res", "alg", "xdot", "y", "loads"])
    w_names = _w_names(s)
    z_guess = _z_guess(s, kin["vel"])

    state_names, alg_names = v.structure.states, _alg_names(v)
    input_names, param_names = _input_names(v), _param_names(v)
    closed, solve_z = _closed_model(dae, z_guess, len(state_names), len(alg_names),
                                    len(input_names), len(param_names))
    z_new = z - ca.solve(ca.jacobian(alg_s, z), alg_s) if alg_names else z
    _, alg_new, y_new, _ = dae(x, z_new, u, p)
    newton_step = ca.Function("newton_step", [z, x, u, p], [z_new, alg_new, y_new],
                              ["z0", "x", "u", "p"], ["z", "alg", "y"])
    return Model(vehicle=v, dae=dae, closed=closed, solve_z=solve_z, newton_step=newton_step,
                 implicit=implicit, w_names=tuple(w_names), z_guess=z_guess,
                 state_names=state_names, alg_names=alg_names, input_names=input_names,
                 param_names=param_names, output_names=output_names)


def _closed_model(dae, z_guess, nx, nz, nu, npar):
    x = ca.MX.sym("x", nx)
    u = ca.MX.sym("u", nu)
    p = ca.MX.sym("p", npar)
    zs = ca.MX.sym("z", nz)
    if nz == 0:
        xdot, _, y, _ = dae(x, zs, u, p)
        return (ca.Function("atv", [x, u, p], [xdot, y, zs], ["x", "u", "p"],
                            ["xdot", "y", "z"]),
                ca.Function("solve_z", [zs, x, u, p], [zs], ["z0", "x", "u", "p"], ["z"]))
    xs = ca.MX.sym("xup", nx + nu + npar)
    xa, ua, pa = ca.vertsplit(xs, [0, nx, nx + nu, nx + nu + npar])
    g = ca.Function("g", [zs, xs], [dae(xa, zs, ua, pa)[1]])
    rf = ca.rootfinder("split_solver", "newton", g, {"abstol": 1e-12, "max_iter": 50,
                                                       "error_on_fail": False})
    solve_z = ca.Function("solve_z", [zs, x, u, p], [rf(zs, ca.vertcat(x, u, p))],
                          ["z0", "x", "u", "p"], ["z"])
    zsol = solve_z(z_guess(x, u, p), x, u, p)
    xdot, _, y, _ = dae(x, zsol, u, p)
    return (ca.Function("atv", [x, u, p], [xdot, y, zsol], ["x", "u", "p"],
                        ["xdot", "y", "z"]), solve_z)
