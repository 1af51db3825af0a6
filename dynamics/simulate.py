"""Simulation of a model under an input program, and its result object.

The model is stiff: the friction law's slope gives velocity time constants of about
V_t / (mu0 K g), under 2 ms for the scale model at 0.2 m/s. The default integrator is
CasADi's IDAS (variable-order BDF for the semi-explicit index-1 DAE, the drivetrain
residuals as algebraic equations), which is stable there and error-controlled. A
fixed-step alternative is CasADi's Radau IIA collocation integrator (L-stable,
stiffly accurate), ``method="radau"``: the scheme the optimiser uses.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import time
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from .interrupt import c_stderr_held, check, interruptible
from .io import read_columns, read_parquet, write_columns, write_parquet
from .mobility import mark_immobile
from .model import DRIVETRAIN_TOLERANCE, Model
from .modelcode import RADAU, ModelCode, model_code
from .programs import Program
from .stability import mark_slope, stability_summary
from .structure import JointSpec

__all__ = ["SimResult", "simulate", "simulate_zoh", "ZohStepper", "initial_state",
           "result_from_states", "summary", "WheelLiftWarning", "JointStopWarning",
           "zoh_dae", "radau_options"]


class WheelLiftWarning(UserWarning):
    """A road-wheel load became negative during a run."""


class JointStopWarning(UserWarning):
    """The articulated vehicle's steering servo saturated at the joint stop."""


#: A joint of the default names (``joint``, ``zeta``, ``steer_rate``): a run of a vehicle
#: with one such joint records its limit under the key it always had.
_DEFAULT_JOINT = JointSpec("servo", "front", "rear")


def _default_names(j: JointSpec) -> bool:
    d = _DEFAULT_JOINT
    return (j.name, j.angle, j.steer) == (d.name, d.angle, d.steer)


def _joint_limits(model: Model, p) -> dict[str, float]:
    """Joint name -> its articulation limit (rad) in the parameters ``p``."""
    p = np.asarray(p, float)
    return {j.name: float(p[model.param_names.index(f"{j.name}.articulation_limit")])
            for j in model.vehicle.structure.joints}


def _joint_events(model: Model, res: SimResult, p, warn: bool) -> SimResult:
    """Apply the joint stop's consequences to a finished run.

    Articulated: the servo saturates at the stop (in the model); warn when it did. A
    coupled vehicle has no actuator at its tow pin: a hitch angle at the articulation
    limit means the units touch (jackknife), which the model does not describe, so
    the run is cut at the first sample there and marked as failed.
    """
    if not len(res.t):
        return res
    limits = _joint_limits(model, p)
    several = len(limits) > 1
    first: tuple[int, str, float] | None = None  # the first free joint at its limit
    for j in model.vehicle.structure.joints:
        lim, zeta = limits[j.name], res.columns[j.angle]
        which = f" of {j.name}" if several else ""
        if j.servo:
            sat = np.abs(res.columns[f"{j.steer}_servo"] - res.columns[f"u_{j.steer}"]) > 1e-9
            hit = np.flatnonzero(sat & (np.abs(zeta) > lim - math.radians(5.0)))
            if warn and hit.size:
                warnings.warn(f"the steering{which} reached the joint stop "
                              f"({math.degrees(lim):.4g} deg) at t = {res.t[hit[0]]:.3g} s "
                              "and was held there", JointStopWarning, stacklevel=4)
            continue
        over = np.flatnonzero(np.abs(zeta) >= lim)
        if over.size and (first is None or over[0] < first[0]):
            first = (int(over[0]), which, lim)
    if first is not None:
        k, which, lim = first
        res = res.head(k, success=False)
        res.stats["message"] = (f"jackknife: the hitch angle{which} reached the articulation "
                                f"limit ({math.degrees(lim):.4g} deg) at t = {res.t[k]:.4g} s; "
                                "the units touch there and the run stops")
        res.stats["simulated_s"] = float(res.t[-1] - res.t[0])
    return res


@dataclasses.dataclass
class SimResult:
    """Named time series of a run.

    Attributes
    ----------
    t : ndarray, shape (nt,)
        Sample times, s.
    columns : dict of str to ndarray
        States, algebraic unknowns, inputs and every model output (SI units, angles
        in rad), one value per sample.
    success : bool
        Whether the integrator reached the end.
    stats : dict
        Integrator name, tolerances, wall time (s), message.
    integrals : dict of str to float
        Integrals over the run of the integrands a caller asked for
        (:func:`simulate_zoh`'s ``quadrature``), integrated by the integrator itself to
        its tolerance (not kept in the CSV file).
    """

    t: np.ndarray
    columns: dict[str, np.ndarray]
    success: bool
    stats: dict
    integrals: dict[str, float] = dataclasses.field(default_factory=dict)

    def head(self, k: int, success: bool | None = None) -> SimResult:
        """The run's samples 0 to ``k``: a run cut where it stopped meaning anything.

        Its stats are a copy; its integrals are dropped (they are over the whole run);
        ``success`` as given, else the run's.

        Parameters
        ----------
        k : int
            The last sample kept.
        success : bool, optional
            The cut run's success flag.
        """
        return SimResult(t=self.t[:k + 1], columns={n: c[:k + 1] for n, c in
                                                    self.columns.items()},
                         success=self.success if success is None else success,
                         stats=dict(self.stats))

    def __getitem__(self, name: str) -> np.ndarray:
        """Column ``name`` (``"t"`` gives the times)."""
        if name == "t":
            return self.t
        return self.columns[name]

    @property
    def names(self) -> tuple[str, ...]:
        """All column names."""
        return tuple(self.columns)

    def save(self, path: str | Path, columns: list[str] | None = None) -> None:
        """Write ``t`` and ``columns`` (default all): CSV, or Parquet for a ``.parquet`` path.

        CSV has a header row and :data:`~dynamics.io.DIGITS` significant digits; Parquet
        (:func:`~dynamics.io.write_parquet`, needs pyarrow) keeps every bit and is written
        many times faster, for long runs.
        """
        names = list(self.columns) if columns is None else list(columns)
        data = {"t": self.t, **{n: self.columns[n] for n in names}}
        if Path(path).suffix == ".parquet":
            write_parquet(path, data)
        else:
            write_columns(path, data)

    @classmethod
    def load(cls, path: str | Path) -> SimResult:
        """Read a CSV written by :meth:`save` (stats and success are not kept there).

        Raises :class:`~dynamics.io.TableError` (one line) on a file that is no such
        table: no ``t`` column, times that do not increase, ragged rows, no numbers.
        """
        if Path(path).suffix == ".parquet":
            cols = read_parquet(path, required=("t",))
        else:
            cols = read_columns(path, required=("t",), finite=("t",), increasing=("t",))
        t = cols.pop("t")
        return cls(t=t, columns=cols, success=True, stats={"loaded_from": str(path)})


def initial_state(model: Model, speed: float, **values: float) -> np.ndarray:
    """Start state: at the origin heading +X, vx = ``speed``, the rest 0 unless given."""
    x0 = dict.fromkeys(model.state_names, 0.0)
    x0["vx"] = speed
    for k, val in values.items():
        if k not in x0:
            raise KeyError(f"initial state {k!r}: allowed are {', '.join(model.state_names)}")
        x0[k] = float(val)
    return np.array([x0[k] for k in model.state_names])


#: Longest integration segment, in samples: a longer stretch between input breakpoints
#: is integrated in pieces of this many samples (equal pieces share one integrator), so
#: that a long run reports progress and can be interrupted between pieces.
CHUNK = 1000


#: CasADi's evaluation warnings off for IDAS: a failure is raised and reported in one
#: line by the caller (on a Ctrl-C CasADi printed "res failed: KeyboardInterrupt").
#: Printing only; the numbers are the same. SUNDIALS' own line ("At t = ..., the
#: residual function failed unrecoverably.") is printed by the C library and stays.
IDAS_QUIET = {"show_eval_warnings": False}


def _segments(duration: float, sample_dt: float, breakpoints):
    n = int(round(duration / sample_dt))
    if abs(n * sample_dt - duration) > 1e-9 * max(1.0, duration):
        raise ValueError(f"duration = {duration} is not a multiple of sample_dt = {sample_dt}")
    times = np.linspace(0.0, duration, n + 1)
    cuts = sorted({0.0, duration, *(b for b in breakpoints if 0 < b < duration)})
    segs = []
    for a, b in zip(cuts[:-1], cuts[1:], strict=True):
        # the samples strictly inside, with the tolerance of _is_sample: a sample within
        # 1e-9 s of a cut is the cut's (written once, where the cut ends a segment)
        inside = times[(times > a + 1e-9) & (times < b - 1e-9)]
        while len(inside) > CHUNK:
            # cut at a sample time; the piece's end is written as a sample
            cut = float(inside[CHUNK - 1])
            segs.append((a, cut, inside[:CHUNK - 1]))
            a, inside = cut, inside[CHUNK:]
        segs.append((a, b, inside))
    return times, segs


def _is_sample(t: float, times: np.ndarray) -> bool:
    return bool(np.min(np.abs(times - t)) < 1e-9)


@interruptible()
def simulate(model: Model, program: Program, duration: float, sample_dt: float,
             x0: np.ndarray | None = None, p: np.ndarray | None = None, *,
             method: str = "idas", rtol: float = 1e-10, atol: float = 1e-11,
             step: float = 0.01, warn: bool = True,
             progress: Callable[[float], object] | None = None,
             compile: bool = True, quiet: bool = False) -> SimResult:
    """Integrate ``model`` under ``program`` from ``x0`` for ``duration`` seconds.

    Parameters
    ----------
    model : Model
        The vehicle model.
    program : Program
        Inputs as functions of time.
    duration, sample_dt : float
        Length of the run and spacing of the returned samples, s.
    x0 : ndarray, optional
        Initial state (default: :func:`initial_state` at the program's speed).
    p : ndarray, optional
        Parameter vector (default: the model's vehicle).
    method : {"idas", "radau"}
        Error-controlled BDF (IDAS) or fixed-step Radau IIA collocation, 3 stages.
    rtol, atol : float
        IDAS tolerances (default 1e-10 and 1e-11: the drivetrain residual at the
        written rows is then already below the 1e-9 of docs/model.md for nearly all rows,
        and measured no slower than 1e-8 with a Newton correction of every row).
    step : float
        Radau step, s (rounded down so that it divides each sample interval).
    warn : bool
        Warn (:class:`WheelLiftWarning`) if a road-wheel load becomes negative, and
        (:class:`JointStopWarning`) if the steering reached the joint stop.
    progress : callable, optional
        Called as ``progress(t)`` with the simulated time reached after each segment.
    compile : bool
        Use the model code compiled to C (:mod:`dynamics.modelcode`) for IDAS and the
        outputs when it is in the cache; on a miss its build starts in the background
        and this run is uncompiled. ``stats["model_code"]`` says which it was.
    quiet : bool
        Drop what the integrator prints to stderr when it fails (the reason is in
        ``stats["message"]`` either way): for a caller that classifies its failed runs
        itself (a bisection across a slope's sliding limit).

    Returns
    -------
    SimResult
        A coupled vehicle whose hitch angle reaches ``joint.articulation_limit`` has
        jackknifed: the run ends there, ``success`` is False and
        ``stats["message"]`` says so.
    """
    if method not in ("idas", "radau"):
        raise ValueError(f"method = {method!r}: allowed are 'idas', 'radau'")
    p = model.p_value() if p is None else np.asarray(p, float)
    speed = program.description.get("speed", 0.0)
    x0 = initial_state(model, speed) if x0 is None else np.asarray(x0, float)
    times, segs = _segments(duration, sample_dt, program.breakpoints)
    start = time.perf_counter()
    code = _model_code(model, program, compile) if method == "idas" else ModelCode(RADAU)
    q = ca.DM(program.q)
    u0 = _inputs(model, program, np.zeros(1))[0]
    zk = np.array(model.z_guess(x0, u0, p)).ravel()
    xk = x0
    xs, zs = [xk], [zk]
    success, message = True, "ok"
    for a, b, inside in segs:
        grid = [0.0, *(inside - a), b - a]
        integ, dae, opts = _integrator(model, program, method, rtol, atol, step, grid, code)
        pq = np.concatenate([[a], program.q, p])
        try:
            if isinstance(integ, ca.Function):
                with c_stderr_held(drop=quiet):
                    res = _call(model, integ, {"x0": xk, "z0": zk, "p": pq}, ("xf", "zf"))
            else:
                with c_stderr_held(drop=quiet):
                    res = integ(x0=xk, z0=zk, p=pq)
                res = {k: np.array(res[k]).T for k in ("xf", "zf")}
        except RuntimeError as err:
            check()  # a Ctrl-C that CasADi reported as a failure
            # keep what can be had: redo the segment one sample interval at a time
            good_x, good_z = _salvage(dae, method, opts, grid, xk, zk, a, q, p, step)
            xs += good_x
            zs += good_z
            t_fail = a + grid[len(good_x)] if len(good_x) < len(grid) else b
            success = False
            found = re.search(r'returned "?(\w+)"?', str(err))
            message = (f"integrator failed after t = {t_fail:g} s "
                       f"({found.group(1) if found else str(err).splitlines()[-1][-80:]})")
            break
        check()  # a signal swallowed by a call that did not fail
        xf, zf = res["xf"], res["zf"]
        # a breakpoint may fall between samples: integrate to it, do not write it; one
        # within 1e-9 s of the segment's start sample (already written) is no new sample
        keep = len(inside) + (1 if _is_sample(b, times) and b - a > 1e-9 else 0)
        xs += list(xf[:keep])
        zs += list(zf[:keep])
        xk, zk = xf[-1], zf[-1]
        if progress is not None:
            progress(b)
    t_int = time.perf_counter() - start
    n_ok = len(xs)
    X = np.array(xs)
    Z = np.array(zs, dtype=float).reshape(n_ok, model.nz)
    t_ok = times[:n_ok]
    U = _inputs(model, program, t_ok)
    stats = {"method": method, "rtol": rtol, "atol": atol, "integrate_s": t_int,
             "message": message, "model_code": code.status}
    if method == "radau":
        stats["step_s"] = step
    run = result_from_states(model, t_ok, X, Z, U, p, stats, warn=warn, start=start,
                             outputs=code.outputs)
    run.success = success and n_ok == len(times)
    return mark_slope(model, mark_immobile(model, _joint_events(model, run, p, warn)))


def result_from_states(model: Model, t, X, Z, U, p, stats: dict, *, warn: bool = True,
                       start: float | None = None,
                       outputs: ca.Function | None = None) -> SimResult:
    """Build a :class:`SimResult` from states, algebraic unknowns and inputs at samples.

    ``p``: the parameter vector, or one row per sample (n, len(p)).
    The algebraic unknowns are Newton-corrected (:func:`_polish`) and every model output
    is evaluated at each sample (by ``outputs``, a function of the signature of
    ``model.dae`` such as its compiled code, default ``model.dae``). ``stats`` gets
    ``wall_time_s`` (from ``start``, a ``time.perf_counter()`` value, if given) and
    ``simulated_s``.
    """
    t = np.asarray(t, float)
    n = len(t)
    X = np.asarray(X, float).reshape(n, model.nx)
    Z = np.asarray(Z, float).reshape(n, model.nz)
    U = np.asarray(U, float).reshape(n, model.nu)
    p = np.asarray(p, float)
    # one parameter vector, or one per sample (a plant whose terrain changes on the way)
    P = p.T if p.ndim == 2 else np.tile(p.reshape(-1, 1), (1, n))
    p = p[0] if p.ndim == 2 else p
    Z, ALG, Y = _polish(model, X, Z, U, P, outputs=outputs) if n else (Z, Z, np.zeros((0, len(
        model.output_names))))
    cols: dict[str, np.ndarray] = {}
    for k, name in enumerate(model.state_names):
        cols[name] = X[:, k]
    for k, name in enumerate(model.alg_names):
        cols[f"z_{name}"] = Z[:, k]
    for k, name in enumerate(model.input_names):
        cols[f"u_{name}"] = U[:, k]
    for k, name in enumerate(model.output_names):
        cols[name] = Y[:, k]
    for k, name in enumerate(model.alg_names):
        cols[f"residual_{name}"] = ALG[:, k]
    stats = dict(stats)
    if start is not None:
        stats["wall_time_s"] = time.perf_counter() - start
    stats["simulated_s"] = float(t[-1] - t[0]) if n else 0.0
    limits = _joint_limits(model, p)
    joints = model.vehicle.structure.joints
    if len(joints) == 1 and _default_names(joints[0]):
        stats["articulation_limit_rad"] = limits[joints[0].name]
    elif joints:  # each joint with the columns of its angle and servo input
        stats["articulation_limits_rad"] = {
            j.name: {"limit": limits[j.name], "angle": j.angle,
                     "steer": j.steer if j.servo else None} for j in joints}
    if warn and n and np.min(cols["min_load"]) < 0:
        k = int(np.argmin(cols["min_load"]))
        warnings.warn(f"a road wheel lifts: min load {cols['min_load'][k]:.4g} N at "
                      f"t = {t[k]:.3g} s", WheelLiftWarning, stacklevel=4)
    return SimResult(t=t, columns=cols, success=True, stats=stats)


def zoh_dae(model: Model, quadrature: ca.Function | None = None) -> dict:
    """The model over one interval in normalised time, as an integrator's DAE dict (cached).

    Time tau in [0, 1]; parameters (T, u0, u1, p): the interval's duration (s), its start
    and end inputs (ramped, u0 + tau (u1 - u0)) and the model's parameter vector; the
    states and algebraic unknowns are the model's. What :class:`ZohStepper` and the
    online estimator's sample (:mod:`closedloop.estimation`) integrate.

    Parameters
    ----------
    model : Model
        Any layout.
    quadrature : casadi.Function, optional
        ``quadrature(y, p)``: integrands (per second) integrated with the states.
    """
    key = ("zoh_dae", _function_id(quadrature))
    if key not in model.cache:
        x = ca.SX.sym("x", model.nx)
        z = ca.SX.sym("z", model.nz)
        u = ca.SX.sym("u", model.nu)
        u1 = ca.SX.sym("u1", model.nu)
        p = ca.SX.sym("p", len(model.param_names))
        T = ca.SX.sym("T")
        tau = ca.SX.sym("tau")
        xdot, alg, y, _ = model.dae(x, z, u + tau * (u1 - u), p)
        d = {"x": x, "z": z, "t": tau, "p": ca.vertcat(T, u, u1, p), "ode": T * xdot,
             "alg": alg}
        if quadrature is not None:  # integrated in time: d/dtau = T d/dt
            d["quad"] = T * quadrature(y, p)
        model.cache[key] = d
    return model.cache[key]


class ZohStepper:
    """Integrates the model over one interval with constant or linearly ramped inputs.

    One CasADi integrator in normalised time tau in [0, 1] with the interval's
    duration, its start inputs u0 and end inputs u1 as parameters serves intervals of
    any length: the inputs are u0 + tau (u1 - u0) (a zero-order hold when u1 = u0, a
    first-order hold otherwise). ``method="radau"`` is CasADi's Radau IIA collocation
    integrator (3 stages) with ``substeps`` finite elements per interval,
    ``method="idas"`` is IDAS at ``rtol``/``atol``. States are returned at the
    ``substeps`` equally spaced points of the interval.
    """

    def __init__(self, model: Model, method: str = "radau", substeps: int = 10,
                 rtol: float = 1e-10, atol: float = 1e-11, compile: bool = True,
                 quadrature: ca.Function | None = None):
        if method not in ("idas", "radau"):
            raise ValueError(f"method = {method!r}: allowed are 'idas', 'radau'")
        self.model, self.method, self.substeps = model, method, substeps
        self.quadrature = quadrature
        qkey = _function_id(quadrature)
        dae = zoh_dae(model, quadrature)
        #: the compiled code of this DAE (IDAS only; :mod:`dynamics.modelcode`): built in
        #: the background on first use, used by every later stepper of this structure
        self.code = ModelCode(RADAU)
        if method == "idas":
            ckey = ("zoh_code", compile, qkey)  # the code of this DAE, its quadratures too
            code = model.cache.get(ckey)
            if code is None or code.ready:
                code = model.cache[ckey] = model_code(model, dae, enabled=compile)
            self.code = code
        key = ("zoh", method, substeps, rtol, atol, self.code.loaded, qkey)
        if key not in model.cache:
            grid = list(np.linspace(0.0, 1.0, substeps + 1)[1:])
            if method == "radau":
                model.cache[key] = ca.integrator("zoh", "collocation", dae, 0.0, grid,
                                                 radau_options(1))
            else:
                # the quadratures ride on the states' steps (not under IDAS's error
                # control, which doubles the steps): on a soil optimum's replay they
                # agree with error-controlled ones to 1e-10 relative, the tolerance
                model.cache[key] = ca.integrator(
                    "zoh", "idas", self.code.dae if self.code.loaded else dae, 0.0, grid,
                    {"reltol": rtol, "abstol": atol, "max_num_steps": 100000,
                     **IDAS_QUIET})
        self.integ = model.cache[key]
        #: the quadratures of the last :meth:`step` over its interval (None without them)
        self.last_quadrature: np.ndarray | None = None

    def step(self, x, z, u, duration, p, u_end=None):
        """States and algebraic unknowns at the interval's points, shapes (substeps, n).

        The inputs ramp from ``u`` to ``u_end`` (default: held at ``u``). With a
        ``quadrature``, its integrals over the interval are in :attr:`last_quadrature`.
        """
        u = np.ravel(u)
        u1 = u if u_end is None else np.ravel(u_end)
        with c_stderr_held(keep_on_error=False):  # the caller retries or reports it
            r = self.integ(x0=x, z0=z, p=np.concatenate([[duration], u, u1, np.ravel(p)]))
        check()  # a signal swallowed by a call that did not fail
        if self.quadrature is not None:
            self.last_quadrature = np.array(r["qf"])[:, -1]
        return np.array(r["xf"]).T, np.array(r["zf"]).T


@interruptible()
def simulate_zoh(model: Model, durations: Sequence[float] | np.ndarray, inputs: np.ndarray,
                 x0: np.ndarray, p: np.ndarray | None = None, *, method: str = "radau",
                 substeps: int = 10, rtol: float = 1e-10, atol: float = 1e-11,
                 warn: bool = True, inputs_end: np.ndarray | None = None,
                 compile: bool = True,
                 quadrature: tuple[tuple[str, ...], ca.Function] | None = None) -> SimResult:
    """Simulate piecewise-constant inputs: ``inputs[k]`` held for ``durations[k]`` s.

    ``quadrature``: (names, ``q(y, p)``), integrands (per second) of the model outputs
    ``y`` and parameters ``p``, integrated over the run by the integrator itself, along
    its own steps, into :attr:`SimResult.integrals` (accurate to the integrator's
    tolerance, where a quadrature of the samples is accurate to the sampling's).

    With ``inputs_end`` the inputs of interval k ramp linearly from ``inputs[k]`` to
    ``inputs_end[k]`` instead (first-order hold: an actuator state integrated from a
    piecewise-constant rate, as the skid-steering layouts' track speed difference).

    ``p``: the parameter vector, or one row per interval (a ground that changes on the
    way). Samples at ``substeps`` points in every interval (plus t = 0). This is how an
    optimal control is re-simulated independently of the optimiser. With
    ``method="radau"`` an interval whose Newton iteration fails is redone with 2 and 4
    times finer Radau steps, then with IDAS (listed in ``stats["fallback_intervals"]``).
    With ``method="idas"`` (and ``compile``) every interval is one call of IDAS on the
    compiled model code (:mod:`dynamics.modelcode`, built in the background on first
    use, ``stats["model_code"]``); an interval where IDAS fails is redone with Radau.
    """
    p = model.p_value() if p is None else np.asarray(p, float)
    inputs = np.atleast_2d(np.asarray(inputs, float))
    ends = inputs if inputs_end is None else np.atleast_2d(np.asarray(inputs_end, float))
    # one parameter vector, or one per interval (the ground of each)
    p_int = p if p.ndim == 2 else np.broadcast_to(p, (len(inputs), p.size))
    if len(p_int) != len(inputs):
        raise ValueError(f"p has {len(p_int)} rows for {len(inputs)} intervals")
    qnames, qfun = quadrature if quadrature is not None else ((), None)
    stepper = ZohStepper(model, method, substeps, rtol, atol, compile, qfun)
    total = np.zeros(len(qnames))
    start = time.perf_counter()
    x = np.asarray(x0, float)
    p = p_int[0]
    z = np.array(model.solve_z(model.z_guess(x, inputs[0], p), x, inputs[0], p)).ravel()
    ts, xs, zs, us, ps = [0.0], [x], [z], [inputs[0]], [p]
    t0, success, message = 0.0, True, "ok"
    fallback = []
    for k, (T, u) in enumerate(zip(durations, inputs, strict=True)):
        p = p_int[k]
        # the input jumps at the interval's start, and z with it: start consistent
        z = np.array(model.solve_z(z, x, u, p)).ravel()
        u1 = ends[k]
        try:
            X, Z = stepper.step(x, z, u, T, p, u1)
            q = stepper.last_quadrature
        except RuntimeError as err:
            check()
            # Radau's Newton iteration has no globalisation: redo the interval with 2
            # and 4 times finer steps, then with IDAS, at the same output points
            X = None
            ladder = ((2, "radau"), (4, "radau"), (1, "idas")) if method == "radau" else \
                ((1, "radau"), (4, "radau"))
            for factor, meth in ladder:
                alt = ZohStepper(model, meth, factor * substeps, rtol, atol,
                                 quadrature=qfun)  # cached
                try:
                    XX, ZZ = alt.step(x, z, u, T, p, u1)
                except RuntimeError:
                    check()
                    continue
                X, Z = XX[factor - 1::factor], ZZ[factor - 1::factor]
                q = alt.last_quadrature
                fallback.append((k, f"{meth} x{factor}"))
                break
            if X is None:
                success = False
                message = f"integrator failed after t = {t0:g} s ({err!s:.80})"
                break
        frac = np.arange(1, substeps + 1) / substeps
        ts += list(t0 + T * frac)
        xs += list(X)
        zs += list(Z)
        us += list(u + frac[:, None] * (u1 - u))
        ps += [p] * substeps
        if q is not None:
            total += q
        x, z, t0 = X[-1], Z[-1], t0 + T
    stats = {"method": method, "substeps_per_interval": substeps, "message": message,
             "fallback_intervals": fallback, "model_code": stepper.code.status}
    one = bool(np.all(p_int == p_int[0]))  # one parameter vector: the rows share it
    res = result_from_states(model, ts, xs, zs, us, p_int[0] if one else np.array(ps), stats,
                             warn=warn, start=start, outputs=stepper.code.outputs)
    res.success = success
    res.integrals = {n: float(v) for n, v in zip(qnames, total, strict=True)} if success \
        else {}
    return mark_slope(model, mark_immobile(model, _joint_events(model, res, p_int[0], warn)))


def _function_id(fn: ca.Function | None) -> str:
    """A key of a CasADi function's expression graph (its serialised form), "" for None."""
    if fn is None:
        return ""
    import hashlib

    return hashlib.sha256(fn.serialize().encode()).hexdigest()[:16]


def _polish(model, X, Z, U, P, tol=DRIVETRAIN_TOLERANCE / 2, outputs=None):
    """Newton-correct the algebraic unknowns at the samples; return (Z, alg, Y).

    The integrator's z between its steps is interpolated, so its drivetrain residual is
    only near the integration tolerance (about 3e-10 per unit weight at the default
    rtol = 1e-10, 1e-7 at rtol = 1e-8). Rows above ``tol``, half the 1e-9 that docs/model.md
    asks, get one exact Newton step (quadratic convergence from there); a row still
    above ``tol`` is handed to CasADi's rootfinder. ``outputs`` evaluates the model at
    the samples (default ``model.dae``).
    """
    n = len(X)
    ev = _call_rows(model, model.dae if outputs is None else outputs,
                    {"x": X, "z": Z, "u": U, "p": P.T}, ("alg", "y"))
    Zn = Z.copy()
    ALG = ev["alg"].reshape(n, model.nz)
    Y = ev["y"]
    bad = np.flatnonzero(np.max(np.abs(ALG), axis=1, initial=0.0) > tol)
    if bad.size:
        zb, ab, yb = (np.array(a).T for a in model.newton_step.map(bad.size)(
            Z[bad].T, X[bad].T, U[bad].T, P[:, bad]))
        Zn[bad], ALG[bad], Y[bad] = zb.reshape(-1, model.nz), ab.reshape(-1, model.nz), yb
        bad = bad[np.max(np.abs(ALG[bad]), axis=1) > tol]
    for k in bad:
        Zn[k] = np.array(model.solve_z(Zn[k], X[k], U[k], P[:, k])).ravel()
        check()
        _, alg, y, _ = model.dae(X[k], Zn[k], U[k], P[:, k])
        ALG[k], Y[k] = np.array(alg).ravel(), np.array(y).ravel()
    return Zn, ALG, Y


def _dae(model: Model, program: Program):
    """DAE dict of ``model`` under the form of ``program``; p = (t0, q, model p)."""
    x = ca.SX.sym("x", model.nx)
    z = ca.SX.sym("z", model.nz)
    tau = ca.SX.sym("tau")  # time within the segment
    t0 = ca.SX.sym("t0")  # start of the segment
    q = ca.SX.sym("q", len(program.q))
    p = ca.SX.sym("p", len(model.param_names))
    xdot, alg, _, _ = model.dae(x, z, program.fn(t0 + tau, q), p)
    return {"x": x, "z": z, "p": ca.vertcat(t0, q, p), "t": tau, "ode": xdot, "alg": alg}


def _call(model: Model, fn: ca.Function, inputs: dict, outputs: tuple[str, ...]) -> dict:
    """Evaluate ``fn`` on numpy arrays through its buffer: no DM conversions.

    The buffer (and with it the function's work memory, an IDAS instance for an
    integrator) is kept on the model, so one model must not simulate in two threads at
    once (processes, as the study runners use, each have their own model).

    ``inputs`` and the returned ``outputs`` are numpy arrays laid out as CasADi's
    column-major matrices, that is transposed: an (n1, n2) input or output is an
    (n2, n1) array (rows = columns of the CasADi matrix, e.g. samples). Inputs not named
    are zero; every input and output used must be dense.
    """
    key = ("buffer", id(fn))
    if key not in model.cache:
        model.cache[key] = (fn, *fn.buffer())  # holding fn keeps its id unique
    _, buf, evaluate = model.cache[key]
    keep = []
    for name, val in inputs.items():
        i = fn.index_in(name)
        arr = np.ascontiguousarray(val, dtype=float)
        if arr.size != fn.nnz_in(i) or not fn.sparsity_in(i).is_dense():
            raise ValueError(f"{fn.name()}: input {name!r} must be dense with "
                             f"{fn.nnz_in(i)} values, got {arr.size}")
        keep.append(arr)
        buf.set_arg(i, arr.data)
    res = {}
    for name in outputs:
        i = fn.index_out(name)
        sp = fn.sparsity_out(i)
        if not sp.is_dense():
            raise ValueError(f"{fn.name()}: output {name!r} must be dense")
        res[name] = np.zeros((sp.size2(), sp.size1()))
        buf.set_res(i, res[name].data)
    evaluate()
    if buf.ret():
        raise RuntimeError(f"{fn.name()} returned {buf.ret()}")
    return res


#: Most rows of one mapped evaluation (:func:`_call_rows`). Building ``fn.map(n)``
#: costs about 6.5 us per row (0.47 s for the 72,000 rows of an hour at 0.05 s), so
#: long runs are evaluated in blocks of one map built once.
ROW_BLOCK = 4096


def _mapped(model: Model, fn: ca.Function, n: int) -> ca.Function:
    """``fn.map(n)``, kept on the model."""
    key = ("map", fn.name(), id(fn), n)
    if key not in model.cache:
        model.cache[key] = fn.map(n)
    return model.cache[key]


def _call_rows(model: Model, fn: ca.Function, inputs: dict,
               outputs: tuple[str, ...]) -> dict:
    """``fn`` (of one row) at every row of ``inputs``, arrays of n rows; (n, k) outputs.

    Evaluated by a map of a power-of-two block of rows (at most :data:`ROW_BLOCK`),
    the last block padded with copies of its last row, so that a run of any length
    builds a few maps once instead of one per length. Each row is evaluated alone, so
    the values are those of ``fn.map(n)`` to the last bit.
    """
    n = len(next(iter(inputs.values())))
    block = min(ROW_BLOCK, 1 << max(n - 1, 0).bit_length())
    mapped = _mapped(model, fn, block)
    out: dict[str, np.ndarray] = {}
    for start in range(0, n, block):
        m = min(block, n - start)
        args = {}
        for name, val in inputs.items():
            part = np.asarray(val, float)[start:start + m]
            if m < block:
                part = np.concatenate([part, np.repeat(part[-1:], block - m, axis=0)])
            args[name] = part
        res = _call(model, mapped, args, outputs)
        for name in outputs:
            if name not in out:
                out[name] = np.empty((n, *res[name].shape[1:]))
            out[name][start:start + m] = res[name][:m]
    return out


def _inputs(model: Model, program: Program, times) -> np.ndarray:
    """The program's inputs at ``times`` (s), shape (len(times), nu)."""
    key = ("inputs", program.key, len(program.q))
    if key not in model.cache:
        t = ca.SX.sym("t")
        q = ca.SX.sym("q", len(program.q))
        model.cache[key] = ca.Function("u", [t, q], [program.fn(t, q)])
    times = np.atleast_1d(np.asarray(times, float))
    if not times.size:
        return np.zeros((0, model.nu))
    args = {"i0": times, "i1": np.tile(program.q, (len(times), 1))}
    return _call_rows(model, model.cache[key], args, ("o0",))["o0"].reshape(
        len(times), model.nu)


def _program_dae(model: Model, program: Program) -> dict:
    """The DAE of this model and program form, built once and kept on the model."""
    key = ("dae", program.key, len(program.q))
    if key not in model.cache:
        model.cache[key] = _dae(model, program)
    return model.cache[key]


def _model_code(model: Model, program: Program, enabled: bool) -> ModelCode:
    """The compiled code of this model and program form, kept on the model.

    A library being built in the background is looked for again at every call (a file
    test) until it is there.
    """
    ckey = ("code", program.key, len(program.q), enabled)
    code = model.cache.get(ckey)
    if code is None or code.ready:
        code = model.cache[ckey] = model_code(model, _program_dae(model, program),
                                              enabled=enabled)
    return code


def _integrator(model, program, method, rtol, atol, step, grid, code: ModelCode | None = None):
    """An integrator over ``grid`` for this model and program form, cached on the model.

    With ``code`` (IDAS only) the integrator evaluates the compiled DAE and Jacobian.
    """
    key = ("integrator", program.key, len(program.q), method, rtol, atol, step,
           tuple(np.round(grid, 12)), code is not None and code.loaded)
    if key not in model.cache:
        dae = _program_dae(model, program)
        if code is not None and code.loaded and code.dae is not None and method == "idas":
            dae = code.dae
        if method == "idas":
            opts = {"reltol": rtol, "abstol": atol, "max_num_steps": 200000, **IDAS_QUIET}
            integ = ca.integrator("sim", "idas", dae, 0.0, grid[1:], opts)
        else:
            opts = None
            sub = [max(1, int(np.ceil((tb - ta) / step - 1e-9)))
                   for ta, tb in zip(grid[:-1], grid[1:], strict=True)]
            integ = _RadauChain(dae, grid, sub)
        if len(model.cache) > 64:  # keep the cache bounded
            model.cache.clear()
        model.cache[key] = (integ, dae, opts)
    return model.cache[key]


def _salvage(dae, method, opts, grid, x, z, t0, q, p, step):
    """Integrate sample interval by sample interval until the first failure."""
    xs, zs = [], []
    for ta, tb in zip(grid[:-1], grid[1:], strict=True):
        if method == "idas":
            integ = ca.integrator("sim1", "idas", dae, 0.0, [tb - ta], opts)
        else:
            integ = _RadauChain(dae, [0.0, tb - ta],
                                [max(1, int(np.ceil((tb - ta) / step - 1e-9)))])
        try:
            r = integ(x0=x, z0=z, p=ca.vertcat(t0 + ta, q, p))
        except RuntimeError:
            check()
            break
        x, z = np.array(r["xf"]).ravel(), np.array(r["zf"]).ravel()
        xs.append(x)
        zs.append(z)
    n = min(len(xs), len(grid) - 2)  # the segment end is written only as a sample
    return xs[:n], zs[:n]


def radau_options(elements: int) -> dict:
    """Options of CasADi's Radau IIA (3-stage) collocation integrator, both uses.

    Newton on each step's collocation equations to 1e-9 (m, m/s, and residual per unit
    weight); a tighter tolerance stalls in round-off at full size.
    """
    return {"collocation_scheme": "radau", "interpolation_order": 3,
            "number_of_finite_elements": elements, "rootfinder": "newton",
            "rootfinder_options": {"abstol": 1e-9, "max_iter": 50}}


class _RadauChain:
    """Fixed-step Radau IIA (CasADi 'collocation', radau, degree 3) over a sample grid."""

    def __init__(self, dae, grid, substeps):
        self.steps = []
        cache = {}
        for (ta, tb), k in zip(zip(grid[:-1], grid[1:], strict=True), substeps, strict=True):
            key = (round(tb - ta, 12), k)
            if key not in cache:
                cache[key] = ca.integrator("rad", "collocation", dae, 0.0, tb - ta,
                                           radau_options(k))
            self.steps.append((ta, cache[key]))

    def __call__(self, x0, z0, p):
        xs, zs = [], []
        x, z = x0, z0
        for ta, integ in self.steps:
            pk = ca.DM(p)
            pk[0] += ta
            r = integ(x0=x, z0=z, p=pk)
            # a signal that the call swallowed without failing (read from one test run:
            # a Ctrl-C went unnoticed while the run went on for a minute and more)
            check()
            x, z = np.array(r["xf"]).ravel(), np.array(r["zf"]).ravel()
            xs.append(x)
            zs.append(z)
        return {"xf": np.array(xs).T, "zf": np.array(zs).T}


def _stop_summary(result: SimResult) -> dict:
    """The joint stop in a run's summary: limit, largest angle, when it was reached."""
    c = result.columns
    st = result.stats
    joints = dict(st.get("articulation_limits_rad", {}))
    if "articulation_limit_rad" in st:  # one joint of the default names
        d = _DEFAULT_JOINT
        joints[d.name] = {"limit": st["articulation_limit_rad"], "angle": d.angle,
                          "steer": d.steer if f"{d.steer}_servo" in c else None}
    out: dict[str, Any] = {}
    for name, rec_in in joints.items():
        lim, angle, steer = rec_in["limit"], rec_in["angle"], rec_in["steer"]
        if angle not in c:
            continue
        rec: dict[str, Any] = {"articulation_limit_deg": math.degrees(lim),
                               f"max_abs_{angle}_deg": float(np.degrees(np.max(np.abs(c[angle]))))}
        if steer is not None:
            sat = np.flatnonzero(np.abs(c[f"{steer}_servo"] - c[f"u_{steer}"]) > 1e-9)
            rec["joint_stop_reached"] = bool(sat.size)
            rec["joint_stop_first_t_s"] = float(result.t[sat[0]]) if sat.size else None
        else:
            rec["jackknife"] = bool(np.max(np.abs(c[angle])) >= lim)
        out[name] = rec
    return out


def summary(result: SimResult) -> dict:
    """Final state, peaks and energies of a run (plain floats, JSON-ready)."""
    c = result.columns
    force_cols = [k for k in c if k.startswith("F_")]
    t = result.t
    slip_energy = float(np.trapezoid(c["slip_power"], t)) if len(t) > 1 else 0.0
    out = {
        "success": result.success,
        "final": {k: float(c[k][-1]) for k in ("x_front", "y_front", "yaw_front", "vx_front",
                                               "vy_front", "yaw_rate_front", "zeta",
                                               "x_rear", "y_rear", "yaw_rear") if k in c},
        "peak_sprocket_force_N": {k: float(np.max(np.abs(c[k]))) for k in force_cols},
        "slip_energy_J": slip_energy,
        "sprocket_energy_J": float(np.trapezoid(c["sprocket_power"], t)) if len(t) > 1 else 0.0,
        "min_load_N": float(np.min(c["min_load"])),
        "wheel_lift": bool(np.min(c["min_load"]) < 0),
        **_stop_summary(result),
        **({"immobile": result.stats["immobile"]} if "immobile" in result.stats else {}),
        # ground that is not level: its statuses and figures (none on level ground)
        **({"stability": stab} if (stab := stability_summary(result)) else {}),
        "max_drivetrain_residual": float(max((np.max(np.abs(c[k])) for k in c
                                              if k.startswith("residual_")), default=0.0)),
        "integrator": result.stats,
    }
    return json.loads(json.dumps(out))
