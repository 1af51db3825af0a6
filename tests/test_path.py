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
