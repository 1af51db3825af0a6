"""Steady turning: the equilibria of the model for a fixed steering input.

For a fixed articulation angle (articulated) or a fixed steering ratio eps = V_t2/V_t1
at mean track speed V0 (coupled, single), all body-frame rates vanish:
d(vx)/dt = d(vy)/dt = d(r)/dt = 0, d(zeta)/dt = 0, and the drivetrain residuals are
zero. The unknowns are (vx, vy, r), the algebraic unknowns z and, for the coupled
layout, the hitch angle zeta. They are found with CasADi's Newton rootfinder from a
kinematic first guess (no-slip turning centre), with continuation along a sweep.

Each solution is classified: ``ok``; ``unstable`` (a steady state exists but the
linearised motion about it has an eigenvalue with a positive real part, so a
simulation drifts away from it, e.g. jackknifing); ``spin`` (the solution is not a
forward turn: vx <= 0 or |side slip| > 60 deg); ``hitch_limit`` (a steady state of the
equations whose articulation or hitch angle lies beyond ``joint.articulation_limit``:
the units would overlap, so no real vehicle turns so); ``no_solution`` (the rootfinder
did not converge from the guess nor by continuation); ``immobile`` (soil only, docs/model.md
section 3a: a steady state whose ground speed is below a fifth of the track speed, or no
steady state where a simulation at the fixed input, from the last steady turn, bogs down:
:mod:`dynamics.mobility`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from .interrupt import check, interruptible
from .mobility import IMMOBILE_SLIP
from .model import Model, bias_unit
from .steering import steering_of

if TYPE_CHECKING:
    from control import StateSpace

    from .params import Vehicle

__all__ = ["SteadyPoint", "SteadySolver", "SteadyReach", "kinematic_radius", "track_speeds",
           "REFINE_XTOL"]

#: Tolerance of the scalar search of :meth:`SteadySolver.tightest`, a share of the
#: bracket it refines (the input found is within this share of the true minimiser).
REFINE_XTOL = 1e-4


def track_speeds(speed: float, eps: float) -> tuple[float, float]:
    """Track speeds (V_t1, V_t2) of mean ``speed`` (m/s) and ratio eps = V_t2/V_t1."""
    return 2 * speed / (1 + eps), 2 * speed * eps / (1 + eps)


def kinematic_angle(l_front: float, l_rear: float, radius: float) -> float:
    """No-slip joint angle (rad) behind a unit whose CG turns on ``radius`` (m, signed).

    The inverse of :func:`kinematic_radius`: zeta = atan(l / R) + asin(l' / sqrt(R^2 + l^2))
    for R > 0, odd in R.
    """
    R, lf, lr = radius, l_front, l_rear
    if R < 0:
        return -(math.atan2(lf, -R) + math.asin(lr / math.hypot(R, lf)))
    return math.atan2(lf, R) + math.asin(np.clip(lr / math.hypot(R, lf), -1, 1))


def chain_radius(l_front: float, l_rear: float, radius: float, zeta: float) -> float:
    """CG turning radius (m, signed) of the unit behind a joint at angle ``zeta`` (rad).

    In a steady turn the whole chain turns about one centre; the unit ahead's CG turns on
    ``radius`` about the point (0, R) of its lateral axis. ``l_front`` and ``l_rear`` are
    the joint's distances from the CG ahead and to the CG behind. The result is that
    centre's coordinate along the lateral axis of the unit behind, measured from its CG:
    its radius when that unit does not slip sideways at its CG (the joint at its no-slip
    angle, :func:`kinematic_angle`: then sqrt(R^2 + l^2 - l'^2)); a first guess otherwise.
    """
    c, s_ = math.cos(zeta), math.sin(zeta)
    # the CG behind, in the frame ahead: (-l - l' cos zeta, l' sin zeta); its lateral
    # axis (sin zeta, cos zeta)
    cx, cy = -l_front - l_rear * c, l_rear * s_
    return (0.0 - cx) * s_ + (radius - cy) * c


def kinematic_radius(l_front: float, l_rear: float, zeta: float) -> float:
    """No-slip turning radius of the front CG for articulation ``zeta`` (rad), m.

    The turning centre is where the lateral axes through the two CGs meet:
    R = (l' + l cos zeta) / sin zeta.
    """
    return (l_rear + l_front * math.cos(zeta)) / math.sin(zeta)


@dataclasses.dataclass
class SteadyPoint:
    """One steady turn.

    Attributes
    ----------
    input : float
        The fixed input: zeta (rad) or eps (-).
    status : str
        "ok", "unstable", "spin", "hitch_limit", "no_solution" or "immobile" (soil: the
        vehicle bogs down at this input, see :meth:`SteadySolver.sweep`).
    x : ndarray
        State (position and yaw 0); NaN if no solution.
    z : ndarray
        Algebraic unknowns.
    u : ndarray
        Inputs.
    outputs : dict
        Model outputs at the point (empty if no solution).
    max_real_eig : float
        Largest real part of the eigenvalues of the linearised motion, 1/s.
    residual : float
        Largest absolute residual of the steady equations at the solution.
    """

    input: float
    status: str
    x: np.ndarray
    z: np.ndarray
    u: np.ndarray
    outputs: dict
    max_real_eig: float = math.nan
    residual: float = math.nan
    reason: str = ""


@dataclasses.dataclass(frozen=True)
class SteadyReach:
    """The tightest steady turn of a vehicle over a range of inputs.

    Attributes
    ----------
    radius : float
        Front-CG turning radius, m (inf if no steady turn was found).
    steer : float
        The steady input that gives it (articulation angle in rad, or speed ratio).
    angle : float
        Its articulation or hitch angle, rad (0 for a single unit).
    status : str
        The steady solver's classification (``ok`` or ``unstable``).
    swept : str
        What was searched, in words.
    refined : bool
        Whether a scalar search between the sampled inputs improved on the best
        sampled one (:meth:`SteadySolver.tightest`).
    """

    radius: float
    steer: float
    angle: float
    status: str
    swept: str
    refined: bool = False

    def text(self) -> str:
        """The turn in words, for reasons and hints."""
        if not math.isfinite(self.radius):
            return f"no steady turn found ({self.swept})"
        return (f"the smallest steady turn found has R = {self.radius:.4g} m at input "
                f"{self.steer:.4g}, angle {math.degrees(self.angle):.3g} deg, "
                f"{self.status} ({self.swept})")


class SteadySolver:
    """Steady-turning solver of one model (built once, reused across a sweep).

    Parameters
    ----------
    model : Model
        Articulated, coupled or single.
    speed : float
        Mean track speed V0, m/s.
    p : ndarray, optional
        Parameter vector (default: that of ``vehicle``).
    vehicle : Vehicle, optional
        The vehicle of the run, when the model was built for another one of the same
        structure (default: the model's): its parameters and differential biases.
    """

    def __init__(self, model: Model, speed: float, p: np.ndarray | None = None,
                 vehicle: Vehicle | None = None):
        self.model = model
        self.speed = speed
        #: the vehicle whose differential biases are used (an input, not in p)
        self.vehicle = model.vehicle if vehicle is None else vehicle
        self.p = model.p_value(self.vehicle) if p is None else np.asarray(p, float)
        self.layout = model.vehicle.layout
        #: the vehicle's structure (its units and joints)
        self.structure = st = model.vehicle.structure
        #: the states a steady turn solves for (the front unit's velocities and a free
        #: joint's angle; the positions and heading do not enter), then the model's
        #: algebraic unknowns: the unknowns ``w`` of the steady equations, in order
        self.states = ("vx", "vy", "r") + tuple(j.angle for j in st.free_joints)
        nw = len(self.states) + model.nz
        w = ca.SX.sym("w", nw)
        s = ca.SX.sym("s")  # zeta (articulated) or eps (coupled, single)
        pp = ca.SX.sym("p", len(model.param_names))
        x, z, u = self._assemble(w, s, speed)
        xdot, alg, _, _ = model.dae(x, z, u, pp)
        # the rates that vanish in a steady turn: the velocities', a free joint's angle's
        rates = ("vx", "vy", "r") + tuple(j.rate for j in st.free_joints)
        eqs = ca.vertcat(*[xdot[model.state_names.index(n)] for n in rates], alg)
        self._nw = nw
        self._g = ca.Function("steady_eqs", [w, ca.vertcat(s, pp)], [eqs])
        self._rf = ca.rootfinder("steady", "newton", self._g,
                                 {"abstol": 1e-11, "max_iter": 60, "error_on_fail": False,
                                  "show_eval_warnings": False})
        self._parts = ca.Function("parts", [w, s], [x, z, u])

    def _assemble(self, w, s, speed):
        m = self.model
        names = m.input_names
        u = [0.0] * len(names)  # the servo joints' rate commands 0
        for k, name in enumerate(names):
            if name == "speed":
                u[k] = speed
            elif bias_unit(name):
                u[k] = self.vehicle.unit(bias_unit(name)).bias
        if "vt_left" in names:
            v1, v2 = 2 * speed / (1 + s), 2 * speed * s / (1 + s)
            u[names.index("vt_left")] = v1
            u[names.index("vt_right")] = v2
        u = ca.vertcat(*u)
        known = {n: w[k] for k, n in enumerate(self.states)}
        for j in self.structure.servo_joints:  # the steering holds each servo joint's angle
            known[j.angle] = s
        x = ca.vertcat(*[known.get(n, 0) for n in m.state_names])
        z = w[len(self.states):]
        return x, z, u

    def guess(self, value: float) -> np.ndarray:
        """Kinematic (no-slip) first guess of the unknowns for input ``value``."""
        m, V = self.model, self.speed
        v = self.vehicle
        st = self.structure
        known = {"vx": V, "vy": 0.0}
        if st.servo:
            zeta = value
            first = v.joint_params(st.servo_joints[0].name)
            if abs(zeta) < 1e-9:
                known["r"] = 0.0
            else:  # the first servo joint's no-slip turn (exact for two units)
                known["r"] = V / kinematic_radius(first.front_to_joint, first.joint_to_rear,
                                                  zeta)
            for j in st.servo_joints:
                known[j.angle] = zeta
        else:
            v1, v2 = track_speeds(V, value)
            known["r"] = (v2 - v1) / v.front.tread
        if st.free and abs(known["r"]) > 1e-12:
            # each free joint at its no-slip angle, front to rear along the chain
            R = V / known["r"]
            for j in st.joints:
                jp = v.joint_params(j.name)
                lf, lr = jp.front_to_joint, jp.joint_to_rear
                angle = kinematic_angle(lf, lr, R)
                if not j.servo:
                    known[j.angle] = angle
                R = chain_radius(lf, lr, R, known.get(j.angle, angle))
        x = np.array([known.get(n, 0.0) for n in m.state_names], float)
        u = np.array(self._parts(np.zeros(self._nw), value)[2]).ravel()
        z = np.array(m.z_guess(x, u, self.p)).ravel()
        w = [known.get(n, 0.0) for n in self.states] + list(z)
        return np.array(w, float)

    def _solve(self, value, w0):
        par = np.concatenate([[value], self.p])
        w = np.array(self._rf(w0, par)).ravel()
        check()  # the rootfinder reports a Ctrl-C as a failed solve
        res = float(np.max(np.abs(np.array(self._g(w, par)).ravel())))
        ok = np.all(np.isfinite(w)) and res < 1e-8
        return w, res, ok

    def solve(self, value: float, w0: np.ndarray | None = None,
              from_value: float | None = None) -> SteadyPoint:
        """Steady turn at input ``value`` (zeta in rad, or eps).

        Parameters
        ----------
        value : float
            The fixed input.
        w0 : ndarray, optional
            Start of the Newton iteration (default: the kinematic guess).
        from_value : float, optional
            Input at which ``w0`` is a solution: the solver then walks from there to
            ``value`` in small steps (continuation, see :meth:`_continue`).
        """
        w0 = self.guess(value) if w0 is None else np.asarray(w0, float)
        if from_value is not None:
            w, res, ok = self._continue(from_value, value, w0)
        else:
            w, res, ok = self._solve(value, w0)
        if not ok:
            w2, res2, ok2 = self._solve(value, self.guess(value))
            if ok2:
                w, res, ok = w2, res2, ok2
        return self._point(value, w, res, ok)

    def multistart(self, value: float, angles: Sequence[float] | np.ndarray = ()
                   ) -> list[SteadyPoint]:
        """Every distinct steady turn at input ``value`` found from several starts.

        Newton starts from the kinematic guess and, for the coupled vehicle (whose
        hitch angle is an unknown), from the kinematic guess with each hitch angle of
        ``angles`` (rad) in its place, so that branches a continuation from straight
        running does not reach are found too. Solutions closer than 1e-6 in the
        unknowns are one; each is classified as :meth:`solve` does (``ok``,
        ``unstable``, ...); failed starts are left out.
        """
        w0 = self.guess(value)
        starts = [w0]
        if self.structure.free:
            for a in angles:  # every free joint at the angle
                w = w0.copy()
                for j in self.structure.free_joints:
                    w[self.states.index(j.angle)] = a
                starts.append(w)
        found: list[np.ndarray] = []
        points: list[SteadyPoint] = []
        for w in starts:
            ws, res, ok = self._solve(value, w)
            if not ok or any(np.max(np.abs(ws - f)) < 1e-6 for f in found):
                continue
            found.append(ws)
            points.append(self._point(value, ws, res, ok))
        return points

    def tightest(self, values: Sequence[float] | np.ndarray, starts: Sequence[float] = (),
                 bounds: Sequence[tuple[int, float, float]] = (), swept: str = ""
                 ) -> SteadyReach:
        """The tightest steady turn over the inputs ``values``: a minimum, then refined.

        At each input every steady turn :meth:`multistart` finds from ``starts`` (hitch
        angles, rad) that exists (``ok`` or ``unstable``) and keeps each state of
        ``bounds`` ((state index, low, high)) within its bounds counts; the smallest
        front-CG radius wins. Then the radius is minimised over the input between the
        winner's neighbours (the straight-running input below the first value) by a
        bounded scalar search (SciPy's ``minimize_scalar``, to :data:`REFINE_XTOL` of
        the bracket), each trial input reached by continuation along the winner's branch
        (:meth:`solve` with ``from_value``); a trial whose turn does not count gets the
        sampled minimum, so the search stays where turns exist. A minimum at an edge of
        existence (a tighter input bogs down, or leaves a bound) is found there too.

        Parameters
        ----------
        values : sequence of float
            The inputs, increasing away from straight running (zeta in rad, or eps).
        starts : sequence of float
            Hitch angles (rad) that start Newton besides the kinematic guess.
        bounds : sequence of (int, float, float)
            State index and bounds a counted turn keeps.
        swept : str
            What is searched, in words (for :meth:`SteadyReach.text`).
        """
        from scipy.optimize import minimize_scalar

        # the reach reports the first joint's angle
        i_z = self.model.state_names.index(self.structure.joints[0].angle) \
            if self.structure.jointed else None

        def counts(pt: SteadyPoint) -> bool:
            return pt.status in ("ok", "unstable") and all(
                lo - 1e-9 <= pt.x[k] <= hi + 1e-9 for k, lo, hi in bounds)

        def reach(pt: SteadyPoint, value: float, refined: bool = False) -> SteadyReach:
            return SteadyReach(float(abs(pt.outputs["turn_radius_front"])), float(value),
                               float(pt.x[i_z]) if i_z is not None else 0.0, pt.status,
                               swept, refined)

        values = list(values)
        best, k_best, w_best = SteadyReach(math.inf, math.nan, math.nan, "", swept), -1, None
        for k, val in enumerate(values):
            for pt in self.multistart(val, starts):
                if counts(pt) and abs(pt.outputs["turn_radius_front"]) < best.radius:
                    best, k_best, w_best = reach(pt, val), k, self._w_of(pt)
        if k_best < 0:
            return best
        straight = steering_of(self.layout).straight
        a = values[k_best - 1] if k_best > 0 else straight
        k_hi = min(k_best + 1, len(values) - 1)
        while True:
            b = values[k_hi]
            v0, w0, plateau, found = best.steer, w_best, best.radius, {}

            def radius(v: float) -> float:
                pt = self.solve(v, w0, from_value=v0)
                if not counts(pt):
                    return plateau
                found[v] = pt
                return float(abs(pt.outputs["turn_radius_front"]))

            lo, hi = min(a, b), max(a, b)
            if hi > lo:
                minimize_scalar(radius, bounds=(lo, hi), method="bounded",
                                options={"xatol": REFINE_XTOL * (hi - lo)})
            for v, pt in found.items():  # every trial that counts: the smallest wins
                if abs(pt.outputs["turn_radius_front"]) < best.radius:
                    best, w_best = reach(pt, v, refined=True), self._w_of(pt)
            # a minimum at the bracket's far end (the samples missed the branch beyond
            # it): the next bracket goes on from there, up to the last input
            if k_hi + 1 < len(values) and abs(b - best.steer) <= 2 * REFINE_XTOL * (hi - lo):
                a, k_hi = best.steer, k_hi + 1
                continue
            return best

    def edge(self, a: float, b: float, pt_a: SteadyPoint, xtol: float = REFINE_XTOL
             ) -> SteadyPoint:
        """The last steady turn between an input ``a`` that has one and ``b`` that has not.

        ``pt_a`` is the steady turn at ``a`` (``ok`` or ``unstable``); at ``b`` there is
        none (it bogs down, spins or has no solution). Bisection on the input (SciPy's
        ``bisect`` on the sign of "a steady turn exists", to ``xtol`` of ``|b - a|``),
        each trial reached by continuation from the last input that has a turn, so the
        branch is kept. Returns the steady turn at the largest such input found: the
        edge where, steered any tighter, the vehicle has no steady turn.
        """
        from scipy.optimize import bisect

        last: list[tuple[float, SteadyPoint]] = [(a, pt_a)]  # the input farthest from a

        def exists(v: float) -> float:
            v_last, p_last = last[0]
            if v == v_last:
                return 1.0
            pt = self.solve(v, self._w_of(p_last), from_value=v_last)
            if pt.status in ("ok", "unstable"):
                if abs(v - a) > abs(v_last - a):
                    last[0] = (v, pt)
                return 1.0
            return -1.0

        if exists(b) > 0:  # a turn at b after all: the edge is beyond the bracket
            return last[0][1]
        bisect(exists, a, b, xtol=xtol * abs(b - a))
        return last[0][1]

    #: Largest continuation step: 0.5 deg of articulation or 0.002 of steering ratio.
    #: Small, because the coupled vehicle with a skid-steered rear has a nearly neutral
    #: hitch angle and several steady turns close together: with steps of 0.02 Newton
    #: lands on one or another of them depending on round-off.
    MAX_STEP = {"articulation": math.radians(0.5), "skid": 0.002}  # by SteeringKind.name

    @classmethod
    def continuation_steps(cls, layout: str, a: float, b: float) -> int:
        """Steps of a continuation walk from input ``a`` to ``b`` (before any retry)."""
        return max(1, math.ceil(abs(b - a) / cls.MAX_STEP[steering_of(layout).name]))

    def _continue(self, a, b, w):
        """Walk from input a (solution w) to b in steps no larger than MAX_STEP.

        Small steps keep Newton on the branch it starts from (a large jump can land
        on another steady state, e.g. a jackknifed one); a failing walk is retried
        with 4 and 16 times smaller steps.
        """
        base = self.continuation_steps(self.layout, a, b)
        res = math.nan
        for k in (base, 4 * base, 16 * base):
            ws, good = w, True
            for s in np.linspace(a, b, k + 1)[1:]:
                ws, res, ok = self._solve(s, ws)
                if not ok:
                    good = False
                    break
            if good:
                return ws, res, True
        return ws, res, False

    def _point(self, value, w, res, ok):
        m = self.model
        if not ok:
            nan = np.full(m.nx, np.nan)
            return SteadyPoint(value, "no_solution", nan, np.full(m.nz, np.nan),
                               np.full(m.nu, np.nan), {}, math.nan, res)
        x, z, u = (np.array(a).ravel() for a in self._parts(w, value))
        _, _, y, _ = m.dae(x, z, u, self.p)
        out = dict(zip(m.output_names, np.array(y).ravel(), strict=True))
        eig = self.max_real_eigenvalue(x, u)
        over = any(abs(out[j.angle]) > self.vehicle.joint_params(j.name).articulation_limit
                   for j in self.structure.joints)
        ground = math.hypot(out["vx_front"], out["vy_front"])
        reason = ""
        if self.model.vehicle.terrain.is_soil and ground < (1 - IMMOBILE_SLIP) * self.speed:
            status = "immobile"
            reason = (f"steady turn at ground speed {ground:.3g} m/s against a track speed "
                      f"of {self.speed:g} m/s: bogged down")
        elif out["vx_front"] <= 0 or abs(out["beta_front"]) > math.radians(60):
            status = "spin"
        elif over:
            status = "hitch_limit"
        elif eig > 1e-6:
            status = "unstable"
        else:
            status = "ok"
        return SteadyPoint(value, status, x, z, u, out, eig, res, reason)

    def linearize(self, x: np.ndarray, u: np.ndarray) -> StateSpace:
        """Linearised motion about ``(x, u)`` as a python-control state-space model.

        States: the body-frame velocities (vx, vy, r) and, for two units, (zeta,
        zeta_rate), without zeta for the articulated layout; positions and heading are
        left out (the motion does not depend on
        them). Inputs: the model's inputs. Outputs: the states. The algebraic unknowns
        are eliminated exactly (implicit function theorem through the rootfinder).
        """
        import control  # heavy (about 2 s): imported where it is used

        A, B = self._jacobians(x, u)
        return control.ss(A, B, np.eye(len(A)), np.zeros((len(A), self.model.nu)))

    def _jacobians(self, x, u):
        """State and input matrices of :meth:`linearize` (numpy arrays)."""
        m = self.model
        kept: tuple[str, ...] = ("vx", "vy", "r")
        for j in self.structure.joints:
            # a servo joint's angle is held by its servo: its mode is neutral by design (a
            # perturbed angle is just another steady turn), so only its rate is kept
            kept += (j.rate,) if j.servo else (j.angle, j.rate)
        keep = [m.state_names.index(n) for n in kept]
        if not hasattr(self, "_J"):  # built once per solver: a sweep calls it per point
            xs = ca.MX.sym("x", m.nx)
            us = ca.MX.sym("u", m.nu)
            ps = ca.MX.sym("p", len(m.param_names))
            xdot = m.closed(xs, us, ps)[0]
            self._J = ca.Function("J", [xs, us, ps], [ca.jacobian(xdot, xs),
                                                      ca.jacobian(xdot, us)])
        A, B = (np.array(a) for a in self._J(x, u, self.p))
        return A[np.ix_(keep, keep)], B[keep, :]

    def max_real_eigenvalue(self, x: np.ndarray, u: np.ndarray) -> float:
        """Largest real part of the poles of :meth:`linearize`, 1/s.

        The eigenvalues of its state matrix (numpy; python-control is not needed).
        """
        return float(np.max(np.real(np.linalg.eigvals(self._jacobians(x, u)[0]))))

    def zeta_for_radius(self, radius: float) -> SteadyPoint:
        """Articulated only: the steady turn whose front-CG radius is ``radius`` (m).

        Solves the steady equations together with |v| = R r for (vx, vy, r, z, zeta)
        with CasADi's Newton rootfinder, from the steady turn at the kinematic angle.
        """
        if not self.structure.servo:
            raise ValueError("zeta_for_radius needs an articulated model")
        v = self.vehicle
        lf, lr = v.hinge.front_to_joint, v.hinge.joint_to_rear
        zeta0 = math.atan2(lf, radius) + math.asin(lr / math.hypot(radius, lf))
        start = self.solve(zeta0)
        if start.status == "no_solution":
            return start
        if not hasattr(self, "_rf_radius"):
            wz = ca.SX.sym("wz", self._nw + 1)
            par = ca.SX.sym("par", 2 + len(self.p))
            w, zeta, R, pp = wz[:-1], wz[-1], par[0], par[2:]
            eqs = self._g(w, ca.vertcat(zeta, pp))
            vx, vy, r = (w[self.states.index(n)] for n in ("vx", "vy", "r"))
            eq_r = R * r - ca.sqrt(vx ** 2 + vy ** 2)
            g = ca.Function("radius_eqs", [wz, par], [ca.vertcat(eqs, eq_r)])
            self._g_radius = g
            self._rf_radius = ca.rootfinder("steady_radius", "newton", g,
                                            {"abstol": 1e-11, "max_iter": 60,
                                             "error_on_fail": False})
        par = np.concatenate([[radius, 0.0], self.p])
        w0 = np.concatenate([self._w_of(start), [zeta0]])
        wz = np.array(self._rf_radius(w0, par)).ravel()
        res = float(np.max(np.abs(np.array(self._g_radius(wz, par)).ravel())))
        return self._point(wz[-1], wz[:-1], res, bool(np.all(np.isfinite(wz)) and res < 1e-8))

    @interruptible()
    def sweep(self, values: Sequence[float] | np.ndarray,
              progress: Callable[[], object] | None = None) -> list[SteadyPoint]:
        """Steady turns at each input of ``values``, by continuation in the given order.

        The first point is reached by continuation from straight running (zeta = 0 or
        eps = 1), each later one from its predecessor's solution; where that fails,
        from the kinematic guess. ``progress``, if given, is called once per point.
        """
        out = []
        prev_w, prev_v = None, None
        straight = steering_of(self.layout).straight
        w_s, _, ok_s = self._solve(straight, self.guess(straight))
        for val in values:
            if prev_w is None:
                # from straight running, so that the sweep stays on the branch that a
                # vehicle steered out of a straight run reaches
                pt = self.solve(val, w_s, straight) if ok_s else self.solve(val)
            else:
                pt = self.solve(val, prev_w, prev_v)
            if pt.status == "no_solution" and self.model.vehicle.terrain.is_soil:
                pt = self._bog_check(pt, prev_w if prev_w is not None else w_s)
            out.append(pt)
            if progress is not None:
                progress()
            if np.all(np.isfinite(pt.x)):  # a steady state (not none, nor a failed check)
                prev_w = self._w_of(pt)
                prev_v = val
        return out

    #: Length of the simulation of :meth:`_bog_check`, in contact lengths travelled at
    #: the track speed.
    BOG_CHECK_LENGTHS = 20.0

    def _bog_check(self, pt: SteadyPoint, w_start) -> SteadyPoint:
        """Check whether the vehicle bogs down at a point without a steady state (soil).

        Simulates the fixed input from the last steady turn of the sweep (or straight
        running) over :attr:`BOG_CHECK_LENGTHS` contact lengths; a run that bogs down
        (:func:`dynamics.mobility.bogged_down`) makes the point ``immobile`` with that
        reason, any other keeps ``no_solution``.
        """
        from .programs import constant
        from .simulate import simulate

        m = self.model
        # the state of the last steady turn with this point's input (its angle, if the
        # input is an articulation angle)
        x, _, u = (np.array(a).ravel() for a in self._parts(w_start, pt.input))
        prog = constant(m, self.speed, **dict(zip(m.input_names, map(float, u), strict=True)))
        dur = self.BOG_CHECK_LENGTHS * self.vehicle.front.contact_length / max(self.speed, 1e-3)
        res = simulate(m, prog, dur, dur / 100, x, self.p, warn=False, compile=False)
        reason = res.stats.get("immobile")
        if reason is None:
            return pt
        return dataclasses.replace(pt, status="immobile", reason=f"no steady turn; a run at "
                                   f"this input from the last steady turn {reason}")

    def _w_of(self, pt: SteadyPoint) -> np.ndarray:
        names = self.model.state_names
        return np.array([pt.x[names.index(n)] for n in self.states] + list(pt.z))
