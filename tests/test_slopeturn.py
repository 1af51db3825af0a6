"""Turns on a slope (dynamics/slopeturn.py): the drift of a held input."""

import dataclasses
import math

import pytest

from atvsteer.dynamics import build_model, vehicle_from_preset
from atvsteer.dynamics.ground import GroundParams
from atvsteer.dynamics.slopeturn import slope_turn


def _model(layout, cross):
    v = vehicle_from_preset("full_size", layout)
    return build_model(dataclasses.replace(v, ground=GroundParams(cross_slope=cross)))


def test_left_and_right_turns_mirror():
    """A left turn drifts as a right turn mirrored: same drift, opposite direction."""
    m = _model("articulated", 12.0)
    left, right = (slope_turn(m, 2.0, z) for z in (math.radians(20), math.radians(-20)))
    assert left.status == right.status == "ok"
    assert left.drift == pytest.approx(right.drift, rel=1e-5)
    assert left.radius == pytest.approx(right.radius, rel=1e-6)
    assert left.drift_from_downhill == pytest.approx(-right.drift_from_downhill, abs=1e-4)
    assert left.peak_load_transfer == pytest.approx(right.peak_load_transfer, rel=1e-6)


def test_drift_grows_with_the_slope_and_vanishes_with_it():
    """For gentle slopes the drift per revolution is proportional to the slope's sine."""
    d = [slope_turn(_model("single", a), 2.0, 1.5).drift for a in (1.0, 2.0)]
    assert d[0] > 0
    assert d[1] / d[0] == pytest.approx(math.sin(math.radians(2)) / math.sin(math.radians(1)),
                                        rel=0.02)


def test_downhill_drift_on_a_side_slope():
    """The loop drifts down the slope (within 45 degrees of the downhill direction)."""
    r = slope_turn(_model("articulated", 15.0), 2.0, math.radians(25))
    assert r.status == "ok" and abs(r.drift_from_downhill) < math.radians(45)


def test_straight_traverse_crabs_uphill():
    """Straight across a side slope the front unit points uphill of its course (crab)."""
    r = slope_turn(_model("single", 15.0), 2.0, 1.0)
    assert r.status == "ok" and math.isinf(r.radius)
    # the ground rises to the left (+Y): the slip angle atan2(vy, vx) is negative (the
    # velocity points downhill of the heading)
    assert r.crab < 0
    assert abs(r.heading_drift) < 1e-3


def test_steep_slope_slides_and_level_ground_is_refused():
    r = slope_turn(_model("single", 40.0), 2.0, 1.5)
    assert r.status == "slides" and r.reason.startswith("slides:")
    level = build_model(vehicle_from_preset("full_size", "single"))
    with pytest.raises(ValueError, match="not level"):
        slope_turn(level, 2.0, 1.5)
