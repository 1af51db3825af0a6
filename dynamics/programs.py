"""Input programs: the inputs of a run as functions of time.

A program maps time to the model's input vector as a CasADi expression and lists the
times at which it has a kink or a jump, so that the simulator can end an integration
segment exactly there.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

import casadi as ca
import numpy as np

from .model import Model, bias_input

__all__ = ["Program", "constant", "ramp_hold", "track_ramp"]


@dataclasses.dataclass(frozen=True)
class Program:
    """Inputs u(t) of a run.

    Attributes
    ----------
    fn : callable
        ``fn(t, q)`` with ``t`` a CasADi scalar and ``q`` the program's numbers (a
        CasADi column) returns the input vector ordered as ``Model.input_names``.
    q : tuple of float
        The numbers of this program (rates, speeds, times); kept apart from ``fn`` so
        that one integrator serves every program of the same form.
    key : str
        Name of the functional form of ``fn`` (programs with equal keys and models
        share integrators).
    breakpoints : tuple of float
        Times (s) where u(t) has a kink or jump; the simulator stops and restarts there.
    description : dict
        What the program is, for summaries.
    """

    fn: Callable
    q: tuple[float, ...]
    key: str
    breakpoints: tuple[float, ...] = ()
    description: dict = dataclasses.field(default_factory=dict)

    def __call__(self, t):
        """Inputs at ``t`` (a CasADi expression)."""
        return self.fn(t, ca.DM(self.q))

    def values(self, times: Sequence[float] | np.ndarray) -> np.ndarray:
        """Numeric inputs at the times ``times`` (s), shape (len(times), nu)."""
        t = ca.SX.sym("t")
        q = ca.SX.sym("q", len(self.q))
        f = ca.Function("u", [t, q], [self.fn(t, q)])
        return np.array(f.map(len(times))(np.asarray(times, float).reshape(1, -1),
                                          ca.DM(self.q))).T


def _base(model: Model, speed: float, biases: dict | None):
    base = dict(zip(model.input_names, model.default_inputs(speed), strict=True))
    for unit, b in (biases or {}).items():
        base[bias_input(unit)] = b
    return base


def constant(model: Model, speed: float, **values: float) -> Program:
    """Constant inputs: straight-running defaults at ``speed`` (m/s), overridden by name."""
    base = _base(model, speed, None)
    for k, val in values.items():
        if k not in base:
            raise KeyError(f"input {k!r} not in {model.input_names}")
        base[k] = val
    vec = tuple(float(base[k]) for k in model.input_names)
    return Program(lambda t, q: q, vec, "constant", (), {"kind": "constant", **base})


def ramp_hold(model: Model, speed: float, rate: float, hold: float | None = None,
              biases: dict | None = None) -> Program:
    """Articulated steering zeta = delta t (the paper's eq. 24), optionally held.

    Parameters
    ----------
    model : Model
        An articulated model.
    speed : float
        Mean track speed V0, m/s.
    rate : float
        delta, commanded articulation rate, rad/s.
    hold : float, optional
        Articulation angle |zeta| in rad at which the command drops to zero.
    biases : dict, optional
        Differential bias b per unit name (default: the vehicle's).

    Notes
    -----
    The hold is applied to the command: the rate drops to zero at t_h = hold/|rate|.
    With the first-order rate servo the actual angle lags the command by tau_s but,
    once the rate is cut, catches up, so zeta settles at ``hold`` to within
    rate * tau_s * exp(-t_h / tau_s) (an assumption where the issue is silent: the
    switch by time is exact and keeps the run smooth between breakpoints).

    A chain of several servo joints (a train) gets the same command at every joint (an
    assumption: its units then follow each other on a train of equal joints, and a
    steady turn holds every servo joint at the same angle, as :mod:`.steady` does).
    """
    steer = [j.steer for j in model.vehicle.structure.servo_joints]
    if not steer:
        raise ValueError("ramp_hold needs a model steered by a servo joint")
    base = _base(model, speed, biases)
    for name in steer:
        base[name] = rate
    idx = [model.input_names.index(name) for name in steer]
    nu = len(model.input_names)
    bps: tuple[float, ...] = ()
    t_hold = 1e300  # never
    if hold is not None and rate != 0:
        t_hold = abs(hold / rate)
        bps = (t_hold,)
    q = tuple(float(base[k]) for k in model.input_names) + (t_hold,)

    def fn(t, q):
        vals = [q[k] for k in range(nu)]
        for i in idx:
            vals[i] = ca.if_else(t < q[nu], q[i], 0.0)
        return ca.vertcat(*vals)

    return Program(fn, q, "ramp_hold", bps,
                   {"kind": "ramp_hold", "rate": rate, "hold": hold, "speed": speed})


def track_ramp(model: Model, speed: float, ratio: float, rise_time: float,
               biases: dict | None = None) -> Program:
    """Skid steering by track speeds (the paper's eq. 25).

    V_t1,2 = V0 -/+ Vs sin(pi t / (2 Ts)) for t <= Ts, held after, with
    Vs = V0 (eps - 1) / (eps + 1) so that the final steering ratio V_t2/V_t1 is eps.

    Parameters
    ----------
    model : Model
        A model with a unit in drive mode "tracks".
    speed : float
        V0, m/s.
    ratio : float
        eps, final steering ratio (> 1 turns left).
    rise_time : float
        Ts, s (0 gives a step).
    biases : dict, optional
        Differential bias b per unit name, for a differential rear unit.
    """
    if "vt_left" not in model.input_names:
        raise ValueError("track_ramp needs a unit in drive mode 'tracks'")
    base = _base(model, speed, biases)
    vs = speed * (ratio - 1) / (ratio + 1)
    il, ir = model.input_names.index("vt_left"), model.input_names.index("vt_right")
    nu = len(model.input_names)
    q = tuple(float(base[k]) for k in model.input_names) + (speed, vs, rise_time)

    def fn(t, q):
        v0, vs, ts = q[nu], q[nu + 1], q[nu + 2]
        s = ca.if_else(t < ts, ca.sin(math.pi * t / (2 * ca.fmax(ts, 1e-12))), 1.0)
        vals = [q[k] for k in range(nu)]
        vals[il] = v0 - vs * s
        vals[ir] = v0 + vs * s
        return ca.vertcat(*vals)

    bps = (rise_time,) if rise_time > 0 else ()
    return Program(fn, q, "track_ramp", bps, {"kind": "track_ramp", "ratio": ratio,
                                              "rise_time": rise_time, "speed": speed})
