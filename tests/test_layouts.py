"""Optimal steering of every layout: exact identities first (straight, mirror, steady arc)."""

import math

import numpy as np
import pytest

from atvsteer.dynamics import build_model, vehicle_from_preset
from atvsteer.dynamics.steady import SteadySolver
from atvsteer.ocp.layouts import layout_for
from atvsteer.ocp.path import arc, lane_change, straight
from atvsteer.ocp.problem import Problem
from atvsteer.ocp.solver import solve
from atvsteer.ocp.transcription import MultipleShooting

LAYOUTS = {
    "articulated": ("articulated", {}),
    "single": ("single", {}),
    "coupled_free": ("coupled", {}),
    "coupled_differential": ("coupled", {"rear": {"drive": "differential"}}),
    "coupled_tracks": ("coupled", {"rear": {"drive": "tracks"}}),
}


def vehicle(name, preset="full_size"):
    layout, kw = LAYOUTS[name]
    return vehicle_from_preset(preset, layout, **kw)


def steering(res):
    """The steering input of a result: articulation angle or track speed difference."""
    return res["zeta"] if "u_steer_rate" in res.columns else res["dv"]


def test_layout_names_states_and_controls():
    for name in LAYOUTS:
        v = vehicle(name)
        pr = Problem(v, straight(10.0), 2.0)
        lay = layout_for(pr, build_model(v))
        assert lay.states[:2] == ("e_y", "e_psi") and lay.states[-1] == "t"
        if v.layout == "articulated":
            assert lay.controls == ("steer_rate",) and "zeta" in lay.states
        else:
            assert lay.controls == ("dv_rate",) and lay.actuators == {"dv": "dv_rate"}
            # eps_max = 3 at V0 = 2 m/s: V_t1 = 1, V_t2 = 3, dv = 2 m/s
            assert lay.upper["dv"] == pytest.approx(2.0)
            assert lay.upper["dv_rate"] == pytest.approx(0.5 * 2.0)
        if v.layout == "coupled":
            assert lay.upper["zeta"] == pytest.approx(math.radians(60.0))


@pytest.mark.parametrize("name", sorted(LAYOUTS))
def test_straight_path_gives_zero_steering(name):
    r = solve(Problem(vehicle(name), straight(12.0), 2.0), MultipleShooting(12))
    assert r.success, r.summary["status"]
    assert np.max(np.abs(steering(r))) < 1e-6
    assert np.max(np.abs(r["e_y"])) < 1e-6
    assert r.summary["resim_error_m"] < 1e-4


@pytest.mark.parametrize("name", sorted(LAYOUTS))
def test_mirrored_path_gives_mirrored_controls(name):
    v = vehicle(name)
    left = solve(Problem(v, lane_change(3.5, 30.0), 2.0), MultipleShooting(24))
    right = solve(Problem(v, lane_change(-3.5, 30.0), 2.0), MultipleShooting(24))
    assert left.success and right.success
    scale = np.max(np.abs(steering(left)))
    assert scale > 0.05
    np.testing.assert_allclose(steering(right), -steering(left), atol=1e-4 * scale)
    np.testing.assert_allclose(right["e_y"], -left["e_y"], atol=1e-6)
    ob_l, ob_r = left.summary["objective"], right.summary["objective"]
    assert ob_r["value_nlp"] == pytest.approx(ob_l["value_nlp"], rel=1e-5)


def test_arc_gives_the_steady_speed_ratio_of_the_single_unit():
    # on a long arc in a tight corridor the skid-steered unit runs on the circle,
    # weaving slowly inside the corridor (the yaw motion settles in a fraction of a
    # second, the weave takes seconds): its track speed difference is, node by node, the
    # steady-turning one of the radius it runs on there (the model's turn_radius_front)
    R, V0 = 15.0, 2.0
    v = vehicle("single")
    pr = Problem(v, arc(R, 180.0, lead_in=4.0), V0, objective={"torque": 1.0},
                 tolerance=0.01)
    r = solve(pr, MultipleShooting(60))
    assert r.success, r.summary["status"]
    steady = SteadySolver(build_model(v), V0)
    eps = np.linspace(1.05, 1.6, 56)
    pts = steady.sweep(eps)
    radius = np.array([p.outputs["turn_radius_front"] for p in pts])
    dv_steady = 2 * V0 * (eps - 1) / (eps + 1)
    arc_len = R * math.pi
    mid = (r["s"] > 4.0 + arc_len / 3) & (r["s"] < 4.0 + 2 * arc_len / 3)
    assert mid.sum() >= 10
    for k in np.flatnonzero(mid):
        want = np.interp(r["turn_radius_front"][k], radius[::-1], dv_steady[::-1])
        assert r["dv"][k] == pytest.approx(want, rel=0.01)
    # and on average over the middle third, the steady one of the arc's radius
    assert np.mean(r["dv"][mid]) == pytest.approx(np.interp(R, radius[::-1], dv_steady[::-1]),
                                                  rel=0.02)


def test_every_layout_beats_its_baseline_on_the_lane_change():
    for name in LAYOUTS:
        r = solve(Problem(vehicle(name), lane_change(3.5, 30.0), 2.0), MultipleShooting(30))
        sm = r.summary
        assert r.success, (name, sm["status"])
        assert sm["objective"]["value_resim"] <= sm["objective"]["value_baseline"], name
        assert sm["resim_error_m"] < 0.05 * pr_tol(sm), name
        assert sm["optimal_in_corridor"], name


def pr_tol(summary):
    return summary["tolerance_m"]


def test_arc_gives_the_steady_ratio_and_hitch_angle_of_the_towed_coupled_vehicle():
    R, V0 = 15.0, 2.0
    v = vehicle("coupled_free")
    pr = Problem(v, arc(R, 180.0, lead_in=4.0), V0, objective={"torque": 1.0},
                 tolerance=0.01)
    r = solve(pr, MultipleShooting(60))
    assert r.success, r.summary["status"]
    eps = np.linspace(1.05, 1.6, 56)
    pts = SteadySolver(build_model(v), V0).sweep(eps)
    assert all(p.status == "ok" for p in pts)
    radius = np.array([p.outputs["turn_radius_front"] for p in pts])
    hitch = np.array([p.outputs["zeta"] for p in pts])
    dv_steady = 2 * V0 * (eps - 1) / (eps + 1)
    arc_len = R * math.pi
    mid = (r["s"] > 4.0 + arc_len / 3) & (r["s"] < 4.0 + 2 * arc_len / 3)
    for k in np.flatnonzero(mid):
        rk = r["turn_radius_front"][k]
        assert r["dv"][k] == pytest.approx(np.interp(rk, radius[::-1], dv_steady[::-1]),
                                           rel=0.01)
        assert r["zeta"][k] == pytest.approx(np.interp(rk, radius[::-1], hitch[::-1]), rel=0.02)
