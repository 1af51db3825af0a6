"""A layout declared in this file alone, registered, and steered optimally.

The articulated vehicle with its joint locked (the commanded articulation rate held at
zero, so the servo keeps zeta at 0), steered by skid steering only: the track speed
difference of both units' tracks, whose speeds are common inputs. Nothing outside
this file knows it: the transcription, the solver, the baseline, the re-simulation,
the tracking LQR and the plots work from its declaration.
"""

import numpy as np
import pytest

from atvsteer.dynamics import build_model, vehicle_from_preset
from atvsteer.ocp import lane_change
from atvsteer.ocp.layouts import LAYOUTS, Variable, register
from atvsteer.ocp.layouts.skid import SkidSteering
from atvsteer.ocp.problem import Problem
from atvsteer.ocp.solver import solve
from atvsteer.ocp.transcription import MultipleShooting


class LockedJoint(SkidSteering):
    """Articulated vehicle, joint locked, both units' tracks skid-steered together."""

    name = "locked_joint"
    vehicle_layout = "articulated"
    description = "articulated vehicle with a locked joint, skid-steered"
    model_states = ("vx", "vy", "r", "zeta", "zeta_rate")

    def variables(self, problem, model):
        var = self.skid_variables(problem, model)
        var["zeta"] = Variable("zeta", "rad", scale=0.01, description="articulation (locked)")
        var["zeta_rate"] = Variable("zeta_rate", "rad/s", scale=0.01,
                                    description="articulation rate (locked)")
        return self.assemble(problem, model, self.model_states, {"dv": "dv_rate"},
                             ("dv_rate",), "dv_rate", var)

    def lqr_states(self, layout):
        # the locked joint's mode is not steerable: the LQR leaves it out
        return tuple(n for n in layout.states if n not in ("t", "zeta", "zeta_rate"))


@pytest.fixture(scope="module")
def locked():
    spec = register(LockedJoint())
    yield spec
    LAYOUTS.pop(spec.name)


def _vehicle():
    return vehicle_from_preset("full_size", "articulated", front={"drive": "tracks"},
                               rear={"drive": "tracks"})


def test_the_made_up_layout_solves_a_lane_change(locked, tmp_path):
    from atvsteer.ocp.plots import plot_ocp_controls
    from atvsteer.ocp.solver import OcpResult

    pr = Problem(_vehicle(), lane_change(2.0, 40.0), 2.0, tolerance=0.2, layout=locked.name)
    res = solve(pr, MultipleShooting(30))
    assert res.success, res.summary["status"]
    assert res.summary["layout"] == "locked_joint"
    assert res.summary["controls"] == ["dv_rate"]
    # the joint stays locked: the optimiser never uses the articulation
    assert np.max(np.abs(res["zeta"])) < 1e-6
    assert np.max(np.abs(res.resim["zeta"])) < 1e-6
    # it steers by the track speed difference, and the objective beats the baseline
    assert np.max(np.abs(res["dv"])) > 0.01
    ob = res.summary["objective"]
    assert ob["value_resim"] < ob["value_baseline"]
    # the result round-trips and its figure is drawn from the declaration
    res.save(tmp_path)
    back = OcpResult.load(tmp_path)
    fig = plot_ocp_controls(back, "locked joint")
    assert fig.axes[1].get_ylabel() == "track speed ratio eps = V2/V1"


def test_the_made_up_layout_takes_only_its_own_options(locked):
    from atvsteer.ocp.layouts import ArticulationOptions, SkidOptions

    with pytest.raises(ValueError, match="options: the locked_joint layout takes SkidOptions, "
                                         "not ArticulationOptions"):
        Problem(_vehicle(), lane_change(2.0, 40.0), 2.0, layout=locked.name,
                options=ArticulationOptions(zeta_max=0.3))
    own = Problem(_vehicle(), lane_change(2.0, 40.0), 2.0, layout=locked.name,
                  options=SkidOptions(eps_max=2.0))
    assert own.dv_max == pytest.approx(2 * 2.0 * (2.0 - 1) / (2.0 + 1))
    with pytest.raises(ValueError, match="front.drive must be 'tracks'"):
        Problem(vehicle_from_preset("full_size", "articulated"), lane_change(2.0, 40.0), 2.0,
                layout=locked.name)


def test_an_unregistered_layout_is_refused():
    with pytest.raises(ValueError, match="layout 'no_such': registered are articulated"):
        Problem(_vehicle(), lane_change(2.0, 40.0), 2.0, layout="no_such")


def test_the_made_up_layout_is_tracked_by_the_lqr(locked):
    from atvsteer.closedloop.tracking import reference_from, run_lqr

    # planned in a corridor narrowed by a margin, judged on the full one (closedloop.tracking)
    plan = Problem(_vehicle(), lane_change(2.0, 40.0), 2.0, tolerance=0.15,
                   layout=locked.name)
    truth = Problem(_vehicle(), lane_change(2.0, 40.0), 2.0, tolerance=0.2,
                    layout=locked.name)
    model = build_model(plan.vehicle)
    res = solve(plan, MultipleShooting(30), model=model)
    ref = reference_from(res, plan, model)
    assert ref.steer == "dv_rate" and ref.layout == "locked_joint"
    assert "zeta" not in ref.states and ref.lqr_failed == 0
    run = run_lqr(truth, model, ref)
    assert run.success and np.max(np.abs(run["e_y"])) < truth.tolerance
