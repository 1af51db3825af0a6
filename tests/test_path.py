"""Reference paths: geometry, curvature, projections."""

import math

import numpy as np
import pytest

from atvsteer.ocp.path import arc, from_segments, from_waypoints, lane_change, path_from_spec, turn


def test_lane_change_geometry():
    p = lane_change(3.5, 30.0, lead_in=5.0, lead_out=5.0)
    assert p.x[-1] == pytest.approx(40.0, abs=1e-6)
    assert p.y[-1] == pytest.approx(3.5, abs=1e-6)
    assert p.heading[-1] == pytest.approx(0.0, abs=1e-9)
    assert p.curvature(2.0) == 0.0 and abs(p.curvature(p.length - 1)) < 1e-12


@pytest.mark.parametrize("angle", [90.0, 180.0, -90.0])
def test_turn_ends_at_heading_and_radius(angle):
    p = turn(15.0, angle, 10.0, 10.0)
    assert math.degrees(p.heading[-1]) == pytest.approx(angle, abs=1e-4)
    mid = p.length / 2
    assert abs(p.curvature(mid)) == pytest.approx(1 / 15.0, rel=1e-9)


def test_arc_without_transition_is_a_circle():
    p = arc(10.0, 90.0)
    assert p.x[-1] == pytest.approx(10.0, abs=1e-6)
    assert p.y[-1] == pytest.approx(10.0, abs=1e-6)


def test_frenet_round_trip():
    p = turn(15.0, 90.0, 10.0, 10.0)
    s = np.array([3.0, 20.0, 40.0])
    e = np.array([0.3, -0.5, 0.05])
    x, y = p.to_cartesian(s, e)
    s2, e2 = p.to_frenet(x, y)
    np.testing.assert_allclose(s2, s, atol=1e-6)
    np.testing.assert_allclose(e2, e, atol=1e-6)


def test_waypoints_interpolate():
    pts = [[0, 0], [5, 0.5], [10, 2], [15, 2], [20, 1]]
    p = from_waypoints(pts)
    s, e = p.to_frenet(np.array(pts)[:, 0], np.array(pts)[:, 1])
    assert np.max(np.abs(e)) < 1e-4
    assert np.all(np.diff(s) > 0)


def test_segments_and_spec():
    p = from_segments([{"kind": "straight", "length": 5},
                       {"kind": "clothoid", "length": 5, "k0": 0, "k1": 0.1},
                       {"kind": "arc", "radius": 10, "angle": 30}])
    assert p.length == pytest.approx(10 + 10 * math.radians(30))
    q = path_from_spec({"kind": "uturn", "radius": 2.0, "lead_in": 0.5, "lead_out": 0.5})
    assert math.degrees(q.heading[-1]) == pytest.approx(180.0, abs=1e-3)
    with pytest.raises(ValueError):
        path_from_spec({"kind": "spiral"})


_PATHS = {"turn": turn(15.0, 90.0, 5.0, 5.0),
          "lane": lane_change(3.5, 30.0, lead_in=5.0, lead_out=5.0)}


@pytest.mark.parametrize("name", sorted(_PATHS))
def test_one_point_projects_as_the_array_form_to_the_last_bit(name):
    """The scalar form of to_frenet (a closed loop's every step) is the array form's."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    p = _PATHS[name]
    finite = st.floats(-5.0, 45.0, allow_nan=False)

    @settings(max_examples=300, deadline=None)
    @given(x=finite, y=st.floats(-3.0, 7.0), hint=st.one_of(st.none(), finite,
                                                           st.just(math.nan)))
    def check(x, y, hint):
        a = p.to_frenet(np.array([x]), np.array([y]),
                        s_hint=None if hint is None else np.array([hint]))
        b = p.to_frenet(x, y, s_hint=hint)
        assert np.array_equal(a[0], b[0], equal_nan=True)
        assert np.array_equal(a[1], b[1], equal_nan=True)

    check()


def test_random_path_is_a_drawn_smooth_path():
    """The success suites' random path: the seed's draw, straight at both ends, within k_max."""
    from atvsteer.ocp.path import random_path

    a = random_path(np.random.default_rng(7), 0.05)
    b = random_path(np.random.default_rng(7), 0.05)
    np.testing.assert_array_equal(a.kappa, b.kappa)
    assert np.max(np.abs(a.kappa)) <= 0.05 + 1e-12
    assert a.kappa[0] == 0.0 and a.kappa[-1] == 0.0
    small = random_path(np.random.default_rng(7), 0.5, scale=0.1)
    assert small.length == pytest.approx(a.length * 0.1, rel=1e-6)
