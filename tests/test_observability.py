"""Observability of the estimated parameters, from the linearisation (observability.py)."""

import dataclasses
import math

import pytest
from conftest import model_for

from atvsteer.closedloop.estimation import EstimatorOptions
from atvsteer.closedloop.observability import observability
from atvsteer.dynamics.ground import GroundParams
from atvsteer.dynamics.linear import operating_point
from atvsteer.dynamics.model import build_model
from atvsteer.dynamics.params import vehicle_from_preset


@pytest.fixture(scope="module")
def single():
    m = model_for("full_size", "single")
    return m, operating_point(m, 2.0), operating_point(m, 2.0, 1.3)


def test_friction_and_slip_constant_are_one_combination_when_driving_straight(single):
    # straight running: the longitudinal slip tells mu0 K-ish apart, not each; a turn's
    # lateral sliding separates them
    m, straight, turn = single
    o = EstimatorOptions(parameters=("terrain.mu0", "terrain.slip_constant"))
    a, b = observability(m, straight, o), observability(m, turn, o)
    assert not any(a.observable.values()) and a.rank == a.size - 1
    assert all(b.observable.values()) and b.rank == b.size
    assert all(v > 0.9 * o.prior_share for v in a.sd_share.values())  # nothing learnt
    assert b.sd_share["terrain.mu0"] < 0.1 < a.sd_share["terrain.mu0"]


def test_the_cg_height_is_not_observable_straight(single):
    m, straight, _ = single
    r = observability(m, straight, EstimatorOptions(parameters=("front.cg_height",)))
    assert r.observable == {"front.cg_height": False}
    assert r.sd_share["front.cg_height"] == pytest.approx(0.3, rel=1e-6)  # the prior's


def test_more_measurement_noise_leaves_more_uncertainty(single):
    m, _, turn = single
    quiet = observability(m, turn, EstimatorOptions())
    noisy = observability(m, turn, EstimatorOptions(noise={"track_force": 2000.0,
                                                           "vy": 0.2, "r": 0.05}))
    assert noisy.sd_share["terrain.mu0"] > quiet.sd_share["terrain.mu0"]


def test_articulated_turn_informs_the_friction():
    m = model_for("full_size", "articulated")
    op = operating_point(m, 2.0, math.radians(10.0))
    r = observability(m, op, EstimatorOptions())
    assert r.observable["terrain.mu0"] and r.sd_share["terrain.mu0"] < 0.2


def test_observability_refuses_a_slope_and_an_unknown_parameter(single):
    m, straight, _ = single
    with pytest.raises(ValueError, match="'terrain.mu9' is not a parameter"):
        observability(m, straight, EstimatorOptions(parameters=("terrain.mu9",)))
    v = dataclasses.replace(vehicle_from_preset("full_size", "single"),
                            ground=GroundParams(cross_slope=5.0))
    sloped = build_model(v)
    with pytest.raises(ValueError, match="on level ground only"):
        observability(sloped, straight, EstimatorOptions())
