"""The problem's known ground (Problem.patches): validation, parameters along the path.

The optimiser's use of it (an identity with the vehicle's own terrain, the
re-simulation's agreement) is in ``test_ocp.py``; the node grid in
``test_transcription.py``; the scenario keys in ``test_scenarios_ocp.py``.
"""

import dataclasses

import numpy as np
import pytest
from conftest import model_for

from atvsteer.dynamics import vehicle_from_preset
from atvsteer.ocp.disturbance import Patch
from atvsteer.ocp.path import lane_change
from atvsteer.ocp.problem import (
    Problem,
    ground_edges,
    open_loop_only,
    parameters_along,
    vehicle_with,
)

V = vehicle_from_preset("full_size", "articulated")
PR = Problem(V, lane_change(3.5, 30.0), 2.0)
ICE = Patch(8.0, 16.0, {"terrain.mu0": 0.45})


@pytest.mark.parametrize("patches,needle", [
    ((Patch(1.0, 2.0, {"speed": 0.9}),), "patches[0].speed: not a key of the ground (a factor"),
    ((Patch(1.0, 2.0, {"front.mass": 5000.0}),), "patches[0].front.mass: not a key"),
    ((Patch(1.0, 2.0, {"terrain.gravity": 1.6}),), "patches[0].terrain.gravity"),
    ((Patch(1.0, 2.0, {"terrain.cohesion": 1e3}),), "allowed are terrain.mu0, "),
    ((Patch(1.0, 2.0, {"terrain.mu0": -0.4}),), "patches[0]: "),
    ((ICE, Patch(15.0, 20.0, {"terrain.mu0": 0.3})), "overlap"),
    (({"start": 1.0},), "patches[0] = {'start': 1.0}: a Patch"),
])
def test_ground_that_a_planner_cannot_know_is_refused(patches, needle):
    with pytest.raises(ValueError) as exc:
        dataclasses.replace(PR, patches=patches)
    assert needle in str(exc.value)


def test_patches_are_sorted_and_give_the_parameters_inside_them():
    late = Patch(20.0, 25.0, {"terrain.mu0": 0.3, "terrain.slip_constant": 0.05})
    pr = dataclasses.replace(PR, patches=(late, ICE))
    assert pr.patches == (ICE, late)
    assert ground_edges(pr) == [8.0, 16.0, 20.0, 25.0]
    m = model_for("full_size")
    s = np.array([0.0, 7.999, 8.0, 12.0, 15.999, 16.0, 20.0, 24.0, 25.0, 29.0])
    P = parameters_along(pr, m, s)
    nominal = m.p_value(V)
    ice = m.p_value(vehicle_with(V, ICE.values))
    other = m.p_value(vehicle_with(V, late.values))
    expect = [nominal, nominal, ice, ice, ice, nominal, other, other, nominal, nominal]
    np.testing.assert_array_equal(P, np.array(expect))
    # a vehicle given (a co-designed one) keeps its own values outside and under a patch
    heavy = vehicle_with(V, {"front.mass": 6000.0})
    Ph = parameters_along(pr, m, [0.0, 10.0], heavy)
    np.testing.assert_array_equal(Ph, [m.p_value(heavy), m.p_value(vehicle_with(heavy,
                                                                               ICE.values))])


def test_a_patch_past_the_path_end_has_no_node_and_no_ground_is_no_change():
    pr = dataclasses.replace(PR, patches=(Patch(25.0, 99.0, {"terrain.mu0": 0.5}),))
    assert ground_edges(pr) == [25.0]
    assert ground_edges(PR) == []
    m = model_for("full_size")
    np.testing.assert_array_equal(parameters_along(PR, m, [3.0, 4.0]),
                                  np.tile(m.p_value(V), (2, 1)))


def test_closed_loop_refuses_known_ground():
    open_loop_only(PR, "mpc")  # no ground: nothing to refuse
    with pytest.raises(ValueError, match="mpc: the plan has ground patches"):
        open_loop_only(dataclasses.replace(PR, patches=(ICE,)), "mpc")
