"""Side-slope limits (studies/sideslope.py): the manoeuvres and their statuses."""

import math

import pytest

from atvsteer.dynamics.model import build_model
from atvsteer.studies import sideslope as slopes


@pytest.fixture(scope="module")
def articulated():
    m = build_model(slopes.vehicle_of("articulated", "hard"))
    value, radius = slopes.turn_input("articulated", "hard")
    return m, value, radius


def _at(m, slope):
    p = m.p_value()
    p[m.param_names.index("ground.cross_slope")] = slope
    return p


def test_turn_input_matches_the_articulated_radius():
    a, ra = slopes.turn_input("articulated", "hard")
    e, re_ = slopes.turn_input("single", "hard")
    assert a == slopes.TURN_ZETA and ra == re_ and 1.05 < e < 3.0


def test_uphill_turn_stops_at_a_quarter_turn(articulated):
    m, value, radius = articulated
    res = slopes.maneuver(m, _at(m, 10.0), "uphill", value, radius)
    assert res["status"] == "ok"
    theta = res["run"].columns["theta"]
    assert theta[-1] >= math.pi / 2 > theta[-2]
    assert 0 < res["min_liftoff_margin"] < 1


def test_a_slope_beyond_the_grip_slides(articulated):
    m, value, radius = articulated
    res = slopes.maneuver(m, _at(m, 40.0), "straight", value, radius)
    assert res["status"] == "slides" and res["reason"].startswith("slides:")
