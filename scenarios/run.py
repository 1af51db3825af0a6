"""From a validated scenario to a model, an input program and a simulation."""

from __future__ import annotations

from collections.abc import Callable

from atvsteer.dynamics.model import Model, build_model
from atvsteer.dynamics.programs import Program
from atvsteer.dynamics.simulate import SimResult, initial_state, simulate
from atvsteer.dynamics.steering import steering_of

from .loader import Scenario, require_steering

__all__ = ["program_for", "run_simulation"]


def program_for(s: Scenario, model: Model) -> Program:
    """The input program of the scenario's ``[steering]`` table."""
    st = require_steering(s)
    speed = s.doc.speed
    biases = {u: s.vehicle.unit(u).bias for u in s.vehicle.units
              if s.vehicle.unit(u).drive == "differential"}
    return steering_of(s.doc.layout).program(model, speed, st, biases)


def run_simulation(s: Scenario, model: Model | None = None,
                   progress: Callable[[float], object] | None = None
                   ) -> tuple[SimResult, Model]:
    """Simulate scenario ``s``; returns the result and the model used.

    ``progress(t)`` is called with the simulated time reached (see
    :func:`dynamics.simulate.simulate`). A ``model`` given is reused for the scenario's
    parameters (it must have the same structure).
    """
    model = build_model(s.vehicle) if model is None else model
    program = program_for(s, model)
    assert s.doc.duration is not None  # require_steering (program_for) checked it
    x0 = initial_state(model, s.doc.speed, **s.doc.initial)
    it = s.doc.integrator
    # the scenario's parameters, also when a model built for another vehicle of the same
    # structure is reused (p_value refuses another structure)
    p = model.p_value(s.vehicle)
    res = simulate(model, program, s.doc.duration, s.doc.sample_dt, x0, p, method=it.method,
                   rtol=it.rtol, atol=it.atol, step=it.step, progress=progress)
    return res, model
