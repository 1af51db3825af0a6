"""``[linearize]`` of a scenario: the operating points of a steering-response sweep.

```toml
[linearize]
speeds = [1.0, 2.0, 4.0, 6.0, 8.0, 10.0]  # mean track speeds V0, m/s (default: speed)
steer = [0.0, 15.0]     # steady steering: articulation angle in deg (articulated) or
                        # track speed ratio eps (single, coupled); default straight
step = 0.001            # steering step: rad/s of steer_rate, or m/s of dv
                        # (default 0.001 rad/s, or 0.002 V0)
step_duration = 5.0     # s
omega = [0.01, 100.0]   # frequency range of the Bode plots, rad/s
```
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, Strict

from atvsteer.dynamics.model import build_model
from atvsteer.dynamics.response import ResponseSweep, response_sweep
from atvsteer.dynamics.steering import steering_of

from .errors import ScenarioError, validate_table
from .loader import LIMITS, Scenario, refuse_unread

__all__ = ["LinearizeSpec", "linearize_spec", "run_linearize", "write_linearize"]

Num = Annotated[float, Strict(), Field(allow_inf_nan=False)]
Speed = Annotated[float, Strict(), Field(ge=LIMITS["speed_min"], le=LIMITS["speed_max"],
                                         allow_inf_nan=False)]
#: Operating points of one sweep (each costs a steady solve and a short simulation).
MAX_POINTS = 400


class LinearizeSpec(BaseModel):
    """``[linearize]`` (see the module docstring)."""

    model_config = ConfigDict(extra="forbid")
    speeds: Annotated[list[Speed], Field(min_length=1, max_length=100)] | None = None
    steer: Annotated[list[Num], Field(min_length=1, max_length=100)] | None = None
    step: Annotated[float, Strict(), Field(gt=0, le=1.0, allow_inf_nan=False)] | None = None
    step_duration: Annotated[float, Strict(), Field(gt=0, le=60.0, allow_inf_nan=False)] = 5.0
    omega: Annotated[list[Annotated[float, Strict(), Field(ge=1e-4, le=1e4,
                                                           allow_inf_nan=False)]],
                     Field(min_length=2, max_length=2)] = [0.01, 100.0]


def linearize_spec(s: Scenario) -> tuple[LinearizeSpec, list[float], list[float]]:
    """Validate ``[linearize]``; return the spec, the speeds (m/s) and the steers (SI).

    Raises
    ------
    ScenarioError
        One line naming the offending key or value.
    """
    src = s.source
    refuse_unread(s, "linearize")
    spec = validate_table(LinearizeSpec, s.doc.linearize or {}, src, "linearize")
    lo, hi = spec.omega
    if not lo < hi:
        raise ScenarioError(f"{src}: linearize.omega: [{lo:g}, {hi:g}] must be increasing")
    speeds = spec.speeds or [s.doc.speed]
    kind = steering_of(s.doc.layout)
    steers = spec.steer if spec.steer is not None else [kind.from_si(kind.straight)]
    if kind.jointed:
        lim = math.degrees(s.vehicle.hinge.articulation_limit)
        for k, z in enumerate(steers):
            if not abs(z) < lim:
                raise ScenarioError(f"{src}: linearize.steer.{k}: {z:g} deg is beyond the "
                                    f"joint stop (joint.articulation_limit = {lim:.4g} deg)")
        steers_si = [kind.to_si(z) for z in steers]
    else:
        for k, e in enumerate(steers):
            if not LIMITS["eps_min"] <= e <= LIMITS["eps_max"]:
                raise ScenarioError(f"{src}: linearize.steer.{k}: {e:g} is no track speed "
                                    f"ratio in [{LIMITS['eps_min']:g}, {LIMITS['eps_max']:g}] "
                                    "(1 is straight running)")
        steers_si = list(steers)
    ground = s.vehicle.ground
    if ground.kind == "map":
        raise ScenarioError(f"{src}: ground: linearize needs a constant slope (grade, "
                            "cross_slope): on a height map the slope changes along the way, so "
                            "there is no operating point")
    if not ground.is_level:
        for k, value in enumerate(steers_si):
            if value != kind.straight:
                raise ScenarioError(
                    f"{src}: linearize.steer.{k}: {steers[k]:g}: no steady turn on a slope "
                    f"(a held input drifts, see 'atvsteer steady'); only straight running "
                    f"({kind.from_si(kind.straight):g}, trimmed to hold its line) "
                    "linearises on ground that is not level")
    if len(speeds) * len(steers) > MAX_POINTS:
        raise ScenarioError(f"{src}: linearize: {len(speeds)} speeds x {len(steers)} steers "
                            f"= {len(speeds) * len(steers)} operating points, more than the "
                            f"limit of {MAX_POINTS}")
    why = kind.step_error(spec.step, speeds) if spec.step is not None else None
    if why:
        raise ScenarioError(f"{src}: linearize.step: {why}")
    return spec, [float(v) for v in speeds], steers_si


def run_linearize(s: Scenario, progress=None) -> ResponseSweep:
    """The steering-response sweep of scenario ``s`` (validated first)."""
    spec, speeds, steers = linearize_spec(s)
    model = build_model(s.vehicle)
    lo, hi = spec.omega
    return response_sweep(model, speeds, steers, vehicle=s.vehicle,
                          omega=np.logspace(math.log10(lo), math.log10(hi), 200),
                          step_size=spec.step, step_duration=spec.step_duration,
                          progress=progress)


def write_linearize(out, sweep: ResponseSweep, name: str) -> None:
    """Tables and figures of a sweep into the folder ``out``."""
    from atvsteer.dynamics.response_plots import plot_bode, plot_gains, plot_pole_map, plot_step

    from .output import save_figure

    sweep.save(out)
    save_figure(plot_pole_map(sweep, f"{name}: poles of the vehicle"), out / "pole_map.png")
    save_figure(plot_bode(sweep, "yaw_rate_front"), out / "bode_yaw_rate.png")
    save_figure(plot_bode(sweep, "ay_front"), out / "bode_lateral_acceleration.png")
    save_figure(plot_step(sweep), out / "step.png")
    save_figure(plot_gains(sweep, f"{name}: steering response"), out / "gains.png")
    if len({r["steer"] for r in sweep.rows()}) > 2:
        save_figure(plot_gains(sweep, f"{name}: steering response", against="steer"),
                    out / "gains_steer.png")
