"""Statuses of runs on slopes (dynamics/stability.py): lift_off, slides, off_map."""

import dataclasses
import math

import numpy as np
import pytest

from atvsteer.dynamics import build_model, vehicle_from_preset
from atvsteer.dynamics.ground import GroundParams, HeightGrid
from atvsteer.dynamics.programs import constant, track_ramp
from atvsteer.dynamics.simulate import simulate, summary


def _single(cross, mu0=None, grid=None):
    over = {"terrain": {"mu0": mu0}} if mu0 is not None else {}
    v = vehicle_from_preset("full_size", "single", **over)
    ground = GroundParams(grid=grid) if grid is not None else GroundParams(cross_slope=cross)
    return build_model(dataclasses.replace(v, ground=ground))


def test_lift_off_beyond_the_static_tipping_slope():
    """Past tan(beta) = B / 2H (with grip to hold it) a track lifts: the run stops there."""
    m = _single(44.0, mu0=1.5)
    v = m.vehicle
    assert math.tan(math.radians(44.0)) > v.front.tread / (2 * v.front.cg_height)
    run = simulate(m, constant(m, 0.0), 3.0, 0.05, np.zeros(m.nx), compile=False, warn=False)
    assert not run.success and "lift_off" in run.stats
    assert "left track of the front unit" in run.stats["lift_off"]
    c = run.columns
    assert c["min_track_load"][-1] <= 0 < np.min(c["min_track_load"][:-1])
    assert summary(run)["stability"]["lift_off"] == run.stats["lift_off"]


def test_no_lift_off_below_it():
    m = _single(40.0, mu0=1.5)
    run = simulate(m, constant(m, 0.0), 3.0, 0.05, np.zeros(m.nx), compile=False, warn=False)
    assert run.success and "lift_off" not in run.stats and "slides" not in run.stats
    s = summary(run)["stability"]
    v = m.vehicle
    expect = 2 * v.front.cg_height * math.tan(math.radians(40.0)) / v.front.tread
    assert s["peak_load_transfer"]["front"] == pytest.approx(expect, rel=1e-3)


def test_slides_beyond_the_grip_and_holds_below():
    steep = _single(40.0)
    run = simulate(steep, constant(steep, 0.0), 3.0, 0.1, np.zeros(steep.nx), compile=False)
    assert run.success and "slides" in run.stats
    assert summary(run)["stability"]["slides"].startswith("slides: at t = 3 s")
    held = _single(25.0)
    run = simulate(held, constant(held, 0.0), 3.0, 0.1, np.zeros(held.nx), compile=False)
    assert "slides" not in run.stats and summary(run)["stability"]["slides"] is None


def test_driving_off_a_height_map_stops_the_run():
    xs = tuple(float(x) for x in np.linspace(-5, 10, 6))
    ys = tuple(float(y) for y in np.linspace(-5, 5, 6))
    grid = HeightGrid(x=xs, y=ys, heights=tuple(tuple(0.02 * x for x in xs) for _ in ys))
    m = _single(0.0, grid=grid)
    x0 = np.zeros(m.nx)
    x0[m.state_names.index("vx")] = 2.0
    run = simulate(m, track_ramp(m, 2.0, 1.0, 0.5), 8.0, 0.1, x0, compile=False)
    assert not run.success and "off_map" in run.stats
    assert np.all(run.columns["X"] <= 10.0)
    assert run.t[-1] < 8.0


def test_level_ground_has_no_stability_figures():
    m = build_model(vehicle_from_preset("full_size", "single"))
    run = simulate(m, constant(m, 2.0), 1.0, 0.5, compile=False)
    assert "stability" not in summary(run)
    assert not any(k.startswith("track_load_") for k in run.columns)
