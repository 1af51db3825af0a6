"""Steady turning: equilibria, their classification and agreement with simulation."""

import math

import numpy as np
import pytest
from conftest import model_for

from atvsteer.dynamics.programs import ramp_hold, track_ramp
from atvsteer.dynamics.simulate import simulate
from atvsteer.dynamics.steady import SteadySolver, kinematic_radius


def test_articulated_steady_matches_long_simulation():
    m = model_for("scale_model", "articulated")
    zeta = math.radians(20)
    pt = SteadySolver(m, 0.2).solve(zeta)
    assert pt.status == "ok"
    r = simulate(m, ramp_hold(m, 0.2, math.radians(5), hold=zeta), 60.0, 0.5)
    for key in ("vx_front", "vy_front", "yaw_rate_front", "FG_front_left", "FG_rear_right",
                "slip_power", "zeta"):
        assert r[key][-1] == pytest.approx(pt.outputs[key], rel=1e-6, abs=1e-9), key


def test_coupled_steady_matches_long_simulation():
    m = model_for("scale_model", "coupled")
    pt = SteadySolver(m, 0.2).sweep([1.2])[0]
    assert pt.status == "ok"
    r = simulate(m, track_ramp(m, 0.2, 1.2, 1.0), 120.0, 0.5)
    for key in ("zeta", "yaw_rate_front", "FG_front_left", "FG_front_right", "vy_front"):
        assert r[key][-1] == pytest.approx(pt.outputs[key], rel=1e-5, abs=1e-8), key


def test_single_steady_is_stable_and_skid_steered():
    m = model_for("scale_model", "single")
    pts = SteadySolver(m, 0.2).sweep([1.1, 1.3])
    assert [p.status for p in pts] == ["ok", "ok"]
    for p in pts:
        assert p.outputs["FG_front_left"] < 0 < p.outputs["FG_front_right"]
    assert pts[1].outputs["turn_radius_front"] < pts[0].outputs["turn_radius_front"]


def test_radius_falls_with_articulation_angle():
    m = model_for("scale_model", "articulated")
    zetas = np.radians([5, 10, 20, 40, 60])
    pts = SteadySolver(m, 0.2).sweep(zetas)
    radii = np.array([p.outputs["turn_radius_front"] for p in pts])
    assert np.all(np.diff(radii) < 0)
    # slip makes every unit turn wider than the no-slip geometry says
    kin = np.array([kinematic_radius(0.54, 0.54, z) for z in zetas])
    assert np.all(radii > kin)


def test_open_differential_in_steady_turn():
    m = model_for("scale_model", "articulated")
    for p in SteadySolver(m, 0.2).sweep(np.radians([10, 30, 50])):
        assert abs(p.outputs["FG_front_right"] - p.outputs["FG_front_left"]) < 1e-10


def test_jackknife_reported_not_dropped():
    m = model_for("scale_model", "coupled", rear=(("drive", "differential"),))
    pts = SteadySolver(m, 0.2).sweep([1.1, 1.2, 1.5, 2.0])
    assert len(pts) == 4
    assert pts[0].status in ("ok", "unstable")
    assert pts[-1].status == "no_solution"
    assert math.isnan(pts[-1].x[3])


def test_zeta_for_radius_inverts_the_sweep():
    m = model_for("full_size", "articulated")
    S = SteadySolver(m, 2.0)
    p1 = S.solve(math.radians(25))
    p2 = S.zeta_for_radius(p1.outputs["turn_radius_front"])
    assert p2.input == pytest.approx(math.radians(25), rel=1e-6)


def test_linearization_is_a_statespace():
    m = model_for("scale_model", "coupled")
    S = SteadySolver(m, 0.2)
    p = S.solve(1.2)
    sys = S.linearize(p.x, p.u)
    assert sys.nstates == 5 and sys.ninputs == m.nu
    assert np.max(np.real(sys.poles())) < 0


def test_sweep_result_does_not_depend_on_the_grid():
    # the skid-steered rear has several steady turns close together; continuation in
    # small steps from straight running must land on the same one however it is asked
    m = model_for("scale_model", "coupled", rear=(("drive", "tracks"),))
    a = SteadySolver(m, 0.2).sweep([1.1])[0]
    b = SteadySolver(m, 0.2).sweep([1.02, 1.06, 1.1])[-1]
    assert a.outputs["turn_radius_front"] == pytest.approx(b.outputs["turn_radius_front"],
                                                           rel=1e-6)
    assert a.x[6] == pytest.approx(b.x[6], abs=1e-8)


def test_steady_turn_beyond_the_hitch_limit_is_marked():
    # the towed coupled scale model turns at eps = 4 with a hitch angle near 94 deg: a
    # solution of the equations, but the units would overlap
    m = model_for("scale_model", layout="coupled")
    pt = SteadySolver(m, 0.2).sweep([4.0])[0]
    lim = m.vehicle.joint.articulation_limit
    assert abs(pt.x[6]) > lim
    assert pt.status == "hitch_limit"
    ok = SteadySolver(m, 0.2).sweep([1.5])[0]
    assert abs(ok.x[6]) < lim and ok.status == "ok"


def _snow_coupled():
    from atvsteer.dynamics import build_model, vehicle_from_preset

    return build_model(vehicle_from_preset("scale_model", "coupled",
                                           terrain={"preset": "snow"}))


def test_the_tightest_turn_is_the_minimum_between_the_samples():
    """The coupled scale model on snow: sampled at eps 1.1, 1.2, 1.3 (the last bogs down),
    the search refines to the minimum a dense continuation (0.001 steps) finds: R = 13.69 m
    at eps 1.169, where the samples alone give 14.49 m at 1.2."""
    sv = SteadySolver(_snow_coupled(), 0.2)
    reach = sv.tightest([1.1, 1.2, 1.3])
    dense = np.arange(1.14, 1.20, 0.001)
    pts = sv.sweep(dense)
    R = np.array([abs(p.outputs["turn_radius_front"]) for p in pts])
    assert all(p.status == "ok" for p in pts)
    assert reach.refined and reach.status == "ok"
    assert reach.radius <= R.min() + 1e-6  # no worse than the dense scan
    assert reach.radius == pytest.approx(R.min(), rel=1e-4)
    assert reach.steer == pytest.approx(dense[R.argmin()], abs=1.5e-3)
    assert reach.radius < 14.0  # below the best sample, 14.49 m at 1.2


def test_the_edge_is_the_last_steady_turn_before_bogging_down():
    """Steered tighter than its tightest turn the coupled vehicle turns wider until, between
    eps 1.25 and 1.26, it has no steady turn (it bogs down); the edge found by bisection
    lies there, its turn wider than at 1.25."""
    sv = SteadySolver(_snow_coupled(), 0.2)
    p125, p13 = sv.sweep([1.25, 1.3])
    assert p125.status == "ok" and p13.status == "immobile"
    last = sv.edge(1.25, 1.3, p125)
    assert last.status in ("ok", "unstable") and 1.25 < last.input < 1.26
    dense = sv.sweep(np.arange(1.25, 1.2605, 0.001))
    ok = [p.input for p in dense if p.status in ("ok", "unstable")]
    assert last.input == pytest.approx(max(ok), abs=1.5e-3)
    assert abs(last.outputs["turn_radius_front"]) > abs(p125.outputs["turn_radius_front"])
