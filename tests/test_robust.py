"""Robust optimal profiles (closedloop.robust): the conformal back-off, checked on fresh samples."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from atvsteer.closedloop.robust import RobustOptions, conformal_quantile


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0, 1, allow_nan=False), min_size=1, max_size=200),
       st.floats(0.51, 0.99))
def test_conformal_quantile_bounds_a_share_of_the_values(vals, p):
    q = conformal_quantile(vals, p)
    assert q in vals
    # at least ceil((n + 1) p) - 1 of the n values lie at or below it (or all of them)
    need = min(math.ceil((len(vals) + 1) * p), len(vals))
    assert np.sum(np.asarray(vals) <= q) >= need
    assert q >= np.quantile(vals, p, method="lower")  # never below the empirical one


def test_conformal_quantile_of_nothing_usable_is_infinite():
    assert conformal_quantile([], 0.9) == math.inf
    assert conformal_quantile([0.1, math.inf], 0.9) == math.inf


@pytest.mark.parametrize("kw,needle", [({"probability": 1.0}, "probability"),
                                       ({"iterations": 0}, "iterations"),
                                       ({"max_backoff": 1.5}, "max_backoff")])
def test_bad_robust_options(kw, needle):
    with pytest.raises(ValueError, match=needle):
        RobustOptions(**kw)


@pytest.mark.slow
def test_robust_profile_reaches_its_probability_on_fresh_samples():
    import atvsteer as atv
    from atvsteer.closedloop.robust import robust_profile
    from atvsteer.dynamics.params import vehicle_with

    v = atv.vehicle_from_preset("full_size", "articulated")
    pr = atv.Problem(v, atv.lane_change(3.5, 30.0), 2.0, tolerance=0.1)
    rng = np.random.default_rng(0)

    def draw(n):
        return [dataclasses.replace(pr, vehicle=vehicle_with(v, {
            "terrain.mu0": v.terrain.mu0 * rng.uniform(0.6, 1.1),
            "front.mass": v.front.mass * (1 + 0.1 * rng.standard_normal()),
            "rear.mass": v.rear.mass * (1 + 0.1 * rng.standard_normal())})) for _ in range(n)]

    tuning, check = draw(30), draw(60)
    r = robust_profile(pr, tuning, check, atv.MultipleShooting(60))
    assert r.reference is not None and r.backoff_m > 0
    assert r.history[0]["tuning_in_corridor"] < 0.5  # the plain optimum rides the edge
    assert r.history[-1]["quantile_m"] <= r.backoff_m  # the back-off covers its quantile
    assert r.check_in_corridor >= 0.95 and r.success
    assert r.history[-1]["slip_J"] > r.history[0]["slip_J"]  # robustness has a price
