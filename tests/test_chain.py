"""Chains of three and four units (issue 34): the model's identities, every job, the files.

The four-unit chain (servo, free and servo joints) is declared here alone: its structure
and its optimal-steering layout are registered by this file, with no change to the
library.
"""

import math
import tomllib

import numpy as np
import pytest
from conftest import assert_power_balance
from hypothesis import given, settings
from hypothesis import strategies as st

from atvsteer.dynamics import build_model, vehicle_from_preset
from atvsteer.dynamics.programs import ramp_hold
from atvsteer.dynamics.simulate import simulate, summary
from atvsteer.dynamics.steady import SteadySolver
from atvsteer.dynamics.structure import STRUCTURES, chain, register
from atvsteer.ocp.layouts import Articulated
from atvsteer.ocp.layouts import register as register_layout

#: A made-up chain of four units: steered at the first and last joint, a tow pin between.
TANDEM = chain("tandem4", ("servo", "free", "servo"), ("differential",) * 4)


class Tandem4(Articulated):
    """Optimal steering of the four-unit chain: the articulated declaration on it."""

    name = "tandem4"
    vehicle_layout = "tandem4"
    description = "articulation-rate steering at the servo joints of a four-unit chain"


@pytest.fixture(scope="module", autouse=True)
def tandem():
    """The four-unit chain and its layout, registered for this file's tests only."""
    from atvsteer.ocp.layouts import LAYOUTS

    register(TANDEM)
    spec = register_layout(Tandem4())
    yield TANDEM
    LAYOUTS.pop(spec.name)
    STRUCTURES.pop(TANDEM.name)


def _model(layout, preset="scale_model", **kw):
    return build_model(vehicle_from_preset(preset, layout, **kw))


def _random(model, rng, speed=0.2):
    """A random, plausible (x, z, u) by name."""
    st = model.vehicle.structure
    x = dict.fromkeys(model.state_names, 0.0)
    x.update(X=rng.normal(), Y=rng.normal(), theta=rng.normal(),
             vx=speed * (1 + 0.3 * rng.normal()), vy=0.05 * speed * rng.normal(),
             r=0.3 * rng.normal())
    for j in st.joints:
        x[j.angle], x[j.rate] = 0.5 * rng.normal(), 0.1 * rng.normal()
    xv = np.array([x[n] for n in model.state_names])
    u = model.default_inputs(speed)
    steer = {j.steer for j in st.servo_joints}
    for k, name in enumerate(model.input_names):
        if name in steer:
            u[k] = 0.1 * rng.normal()
        elif name.startswith("bias"):
            u[k] = 0.05 * rng.normal()
    z = np.array(model.z_guess(xv, u, model.p_value())).ravel()
    return xv, z + 0.02 * speed * rng.normal(size=z.shape), u


def test_the_train_is_registered_and_named_by_joint():
    st = STRUCTURES["train"]
    assert st.units == ("front", "middle", "rear")
    assert [(j.kind, j.name, j.angle, j.steer) for j in st.joints] == [
        ("servo", "joint", "zeta", "steer_rate"), ("servo", "joint2", "zeta2", "steer_rate2")]
    m = _model("train")
    assert m.state_names == ("X", "Y", "theta", "vx", "vy", "r", "zeta", "zeta_rate",
                             "zeta2", "zeta2_rate")
    assert m.input_names[:2] == ("steer_rate", "steer_rate2")
    assert "joint2.front_to_joint" in m.param_names and "middle.mass" in m.param_names
    assert TANDEM.states[6:] == ("zeta", "zeta_rate", "zeta2", "zeta2_rate", "zeta3",
                                 "zeta3_rate")


@pytest.mark.parametrize("layout", ["train", "tandem4"])
def test_power_balance_and_loads_on_a_chain(layout, rng):
    """docs/model.md section 7's power balance and the loads' sum, at random points."""
    m = _model(layout)
    p = m.p_value()
    for _ in range(5):
        x, z, u = _random(m, rng)
        _, _, y, loads = m.dae(x, z, u, p)
        y = dict(zip(m.output_names, np.array(y).ravel(), strict=True))
        assert_power_balance(y)
        assert float(np.sum(np.array(loads))) == pytest.approx(m.vehicle.total_weight, rel=1e-12)
        # the steering power is each joint's M d(zeta)/dt, summed
        joints = m.vehicle.structure.joints
        assert y["steer_power"] == pytest.approx(
            sum(y[f"{j.name}_torque"] * y[j.rate] for j in joints), rel=1e-12, abs=1e-9)


@settings(max_examples=12, deadline=None)
@given(kinds=st.lists(st.sampled_from(["servo", "free"]), min_size=1, max_size=4),
       seed=st.integers(0, 2**31 - 1))
def test_any_chain_keeps_the_power_balance_and_carries_its_weight(kinds, seed):
    """Property over chains drawn at random (2 to 5 units, servo or free joints).

    Each is declared as data (a unit behind a free joint towed, every other through a
    differential), built, and its model keeps the exact power balance of docs/model.md
    section 7 and the loads' sum at a random state; nothing in the library changes.
    """
    drives = ["differential"] + ["free" if k == "free" else "differential" for k in kinds]
    name = "h_" + "_".join(kinds)
    structure = chain(name, tuple(kinds), tuple(drives))
    fresh = name not in STRUCTURES
    register(structure)
    try:
        m = _model(name)
        assert m.state_names == structure.states
        rng = np.random.default_rng(seed)
        x, z, u = _random(m, rng)
        _, _, y, loads = m.dae(x, z, u, m.p_value())
        y = dict(zip(m.output_names, np.array(y).ravel(), strict=True))
        assert_power_balance(y)
        assert float(np.sum(np.array(loads))) == pytest.approx(m.vehicle.total_weight,
                                                               rel=1e-12)
    finally:
        if fresh:
            STRUCTURES.pop(name)


@pytest.mark.parametrize("layout", ["train", "tandem4"])
def test_a_mirrored_state_mirrors_the_motion(layout, rng):
    """Left and right swapped: the lateral quantities change sign, the tracks swap."""
    m = _model(layout)
    p = m.p_value()
    st = m.vehicle.structure
    odd = {"Y", "theta", "vy", "r"} | {n for j in st.joints for n in (j.angle, j.rate)}
    x, _, u = _random(m, rng)
    sx = np.array([-1.0 if n in odd else 1.0 for n in m.state_names])
    su = np.array([-1.0 if n.startswith(("steer_rate", "bias_")) else 1.0
                   for n in m.input_names])
    xd, y, _ = m.closed(x, u, p)
    xd_m, y_m, _ = m.closed(sx * x, su * u, p)
    np.testing.assert_allclose(np.array(xd_m).ravel(), sx * np.array(xd).ravel(),
                               rtol=1e-9, atol=1e-12)
    y, y_m = (dict(zip(m.output_names, np.array(a).ravel(), strict=True)) for a in (y, y_m))
    for unit in m.vehicle.units:
        assert y_m[f"F_{unit}_left"] == pytest.approx(y[f"F_{unit}_right"], rel=1e-9, abs=1e-9)
        assert y_m[f"vy_{unit}"] == pytest.approx(-y[f"vy_{unit}"], rel=1e-9, abs=1e-12)
    assert y_m["slip_power"] == pytest.approx(y["slip_power"], rel=1e-9)


def test_a_train_with_a_featherweight_rear_unit_is_the_two_unit_vehicle(rng):
    """The third unit's mass and inertia to 0.1 kg and 1e-4 kg m^2 (2e-5 of the others'):
    the front and middle units move as the two-unit articulated vehicle does."""
    light = {"mass": 0.1, "yaw_inertia": 1e-4}
    train = _model("train", "full_size", rear=light)
    two = _model("articulated", "full_size")
    for _ in range(3):
        x2, _, u2 = _random(two, rng, speed=2.0)
        x3 = np.concatenate([x2, [0.0, 0.0]])  # the third unit in line, not turning
        u3 = np.concatenate([u2[:1], [0.0], u2[1:], [0.0]])  # steer_rate2 0, bias_rear 0
        assert train.input_names == ("steer_rate", "steer_rate2", "speed", "bias_front",
                                     "bias_middle", "bias_rear")
        d2 = np.array(two.closed(x2, u2, two.p_value())[0]).ravel()
        d3 = np.array(train.closed(x3, u3, train.p_value())[0]).ravel()
        scale = np.abs(d2) + np.array([2.0, 2.0, 0.1, 1.0, 1.0, 0.1, 0.1, 1.0])
        assert np.max(np.abs(d3[:8] - d2) / scale) < 1e-3


@pytest.mark.parametrize("layout", ["train", "tandem4"])
def test_a_chain_is_simulated_and_turns_steadily(layout):
    m = _model(layout)
    run = simulate(m, ramp_hold(m, 0.2, math.radians(3.6), math.radians(10)), 15.0, 0.1)
    assert run.success
    st = m.vehicle.structure
    s = summary(run)
    for j in st.joints:  # each joint's stop in the summary, under its name
        assert s[j.name]["articulation_limit_deg"] == pytest.approx(85.0)
    for j in st.servo_joints:
        assert run.columns[j.angle][-1] == pytest.approx(math.radians(10), abs=1e-6)
    sv = SteadySolver(m, 0.2)
    pt = sv.sweep([math.radians(5), math.radians(10)])[-1]
    assert pt.status in ("ok", "unstable")
    if st.free:
        # the four-unit chain's tow pin between two driven units: its steady turns are
        # unstable (found and said so), and the run drifts on slowly instead of settling
        assert pt.status == "unstable"
        return
    # the train settles on the steady turn of the same angles
    assert pt.status == "ok"
    assert run.columns["yaw_rate_front"][-1] == pytest.approx(pt.outputs["yaw_rate_front"],
                                                              rel=1e-3)
    assert run.columns["vy_middle"][-1] == pytest.approx(pt.outputs["vy_middle"], rel=1e-2)


def test_a_free_joint_at_its_stop_is_a_jackknife():
    """The tow pin of the four-unit chain at a 5 deg limit: the run stops there."""
    m = build_model(vehicle_from_preset("scale_model", "tandem4",
                                        joint2={"articulation_limit": math.radians(5)}))
    run = simulate(m, ramp_hold(m, 0.2, math.radians(3.6), math.radians(30)), 15.0, 0.1,
                   warn=False)
    assert not run.success
    assert run.stats["message"].startswith("jackknife: the hitch angle of joint2 reached")
    assert summary(run)["joint2"]["jackknife"] is True


def test_the_train_is_linearised_with_one_steering_input_for_all_joints():
    from atvsteer.dynamics.linear import (
        linearize,
        operating_point,
        steady_gain,
        steering_input,
    )

    m = _model("train")
    op = operating_point(m, 0.2, math.radians(10))
    sys = linearize(m, op)
    assert steering_input("train") == "steer_all"
    k = list(sys.input_labels)
    B = np.asarray(sys.B)
    np.testing.assert_allclose(B[:, k.index("steer_all")],
                               B[:, k.index("steer_rate")] + B[:, k.index("steer_rate2")])
    # the steady yaw-rate gain per radian of every joint: the neighbouring steady turns
    h = math.radians(0.05)
    sv = SteadySolver(m, 0.2)
    lo, hi = (sv.solve(math.radians(10) + d).outputs["yaw_rate_front"] for d in (-h, h))
    assert steady_gain(sys, "yaw_rate_front", "train") == pytest.approx((hi - lo) / (2 * h),
                                                                         rel=1e-4)


def _lane(layout, preset, intervals, offset=3.5, length=30.0, speed=2.0, extra=""):
    from atvsteer.scenarios.loader import parse_scenario
    from atvsteer.scenarios.ocp_run import problem_from_scenario

    text = f"""
layout = "{layout}"
preset = "{preset}"
speed = {speed}
[path]
kind = "lane_change"
offset = {offset}
length = {length}
[ocp]
objective = "slip"
intervals = {intervals}
{extra}"""
    return problem_from_scenario(parse_scenario(tomllib.loads(text), "lane"))


@pytest.mark.parametrize("layout, preset, offset, length, speed", [
    ("train", "full_size", 3.5, 30.0, 2.0), ("tandem4", "scale_model", 0.5, 6.0, 0.2)])
def test_a_chain_is_optimised_one_rate_per_servo_joint(layout, preset, offset, length, speed):
    from atvsteer.ocp.solver import solve

    pr, tr, _ = _lane(layout, preset, 20, offset, length, speed)
    res = solve(pr, tr)
    assert res.success, res.summary["status"]
    st = pr.vehicle.structure
    assert res.summary["controls"] == [j.steer for j in st.servo_joints]
    ob = res.summary["objective"]
    assert ob["value_resim"] < ob["value_baseline"]
    assert res.summary["resim_error_m"] < 0.01
    for j in st.joints:  # every joint within its bound at the nodes
        assert np.max(np.abs(res[j.angle])) <= pr.options.zeta_max + 1e-9


def test_a_joint_of_a_train_keeps_its_own_bounds():
    """[ocp.joints.joint2]: the rear joint's rate and angle bounds, the front one's shared."""
    from atvsteer.ocp.solver import solve

    pr, tr, _ = _lane("train", "full_size", 20, extra="[ocp.joints.joint2]\n"
                      "rate_max = 1.0\nzeta_max = 6.0\n")
    assert pr.options.rate_bound("joint2") == pytest.approx(np.radians(1.0))
    assert pr.options.rate_bound("joint") == pr.options.rate_max
    res = solve(pr, tr)
    assert res.success, res.summary["status"]
    rate1, rate2 = np.abs(res["u_steer_rate"]), np.abs(res["u_steer_rate2"])
    assert rate2.max() <= np.radians(1.0) + 1e-9 and np.abs(res["zeta2"]).max() <= np.radians(
        6.0) + 1e-9
    assert rate1.max() > np.radians(1.0) * 1.5  # the front joint's bound is the shared one
    free, _, _ = _lane("train", "full_size", 20)
    assert free.options.rate_bound("joint2") == free.options.rate_max


@pytest.mark.parametrize("extra, needle", [
    ("[ocp.joints.joint3]\nzeta_max = 10.0\n", "ocp.joints.joint3: the train vehicle has no "
                                                 "such joint (it has joint, joint2)"),
    ("[ocp.joints.joint2]\n", "ocp.joints.joint2: give zeta_max or rate_max"),
    ("[ocp.joints.joint2]\nzeta_max = 88.0\n", "beyond the joint stop"),
    ("[ocp.joints.joint2]\nrate_max = -1.0\n", "ocp.joints.joint2.rate_max"),
    ("[ocp.joints.joint2]\nrate = 1.0\n", "ocp.joints.joint2.rate"),
])
def test_bad_joint_bounds_are_refused_in_one_line(extra, needle):
    from atvsteer.scenarios.errors import ScenarioError

    with pytest.raises(ScenarioError) as err:
        _lane("train", "full_size", 20, extra=extra)
    assert needle in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_a_free_joint_has_no_rate_bound():
    from atvsteer.ocp.layouts import ArticulationOptions as Opt
    from atvsteer.ocp.problem import Problem

    pr, _, _ = _lane("tandem4", "scale_model", 20, 0.5, 6.0, 0.2)
    assert pr.vehicle.structure.joint("joint2").kind == "free"
    with pytest.raises(ValueError, match="joint_bounds.joint2.rate_max: allowed for the free"):
        Problem(pr.vehicle, pr.path, pr.speed,
                options=Opt(joint_bounds={"joint2": {"rate_max": 0.1}}))
    ok = Problem(pr.vehicle, pr.path, pr.speed,
                 options=Opt(joint_bounds={"joint2": {"zeta_max": 0.2}}))
    assert ok.options.angle_max("joint2") == 0.2
    assert ok.options.angle_max("joint3") == ok.options.zeta_max
    with pytest.raises(ValueError, match="has no joint 'joint9'"):
        Problem(pr.vehicle, pr.path, pr.speed,
                options=Opt(joint_bounds={"joint9": {"zeta_max": 0.2}}))
    with pytest.raises(ValueError, match="joint_bounds.joint2.angle: allowed are"):
        Opt(joint_bounds={"joint2": {"angle": 0.2}})


def test_a_chain_registered_after_the_loader_is_read_by_it():
    """tandem4, registered by this file after the loader's import, loads from a file."""
    from atvsteer.scenarios.loader import max_units, parse_scenario

    assert max_units() == 4
    s = parse_scenario({"preset": "scale_model", "speed": 0.2, "units": [{}] * 4,
                        "joints": [{"kind": "servo"}, {"kind": "free"}, {"kind": "servo"}]})
    assert s.vehicle.layout == "tandem4" and s.vehicle.units == TANDEM.units


def test_a_train_in_chain_form_is_the_train():
    """[[units]] and [[joints]] of three units and two servo joints make the train."""
    from atvsteer.scenarios.loader import parse_scenario

    data = {"preset": "full_size", "speed": 2.0,
            "units": [{"mass": 5000.0}, {}, {"mass": 4000.0}],
            "joints": [{"kind": "servo"}, {"kind": "servo", "front_to_joint": 2.5}]}
    s = parse_scenario(data)
    v = s.vehicle
    assert v.layout == "train"
    assert (v.unit("front").mass, v.unit("middle").mass, v.unit("rear").mass) == (
        5000.0, 5450.0, 4000.0)
    assert v.joint_params("joint2").front_to_joint == 2.5
    assert v.joint_params("joint").front_to_joint == 3.12
    table = parse_scenario({"layout": "train", "preset": "full_size", "speed": 2.0,
                            "middle": {"mass": 5000.0}, "joint2": {"height": 0.5}})
    assert table.vehicle.unit("middle").mass == 5000.0
    assert table.vehicle.joint_params("joint2").height == 0.5
    assert s.resolved()["joint2"]["front_to_joint"] == 2.5


@pytest.mark.parametrize("data, needle", [
    ({"layout": "articulated", "joint2": {"height": 0.5}}, "joint2: unknown key"),
    ({"layout": "train", "middle": {"mas": 1.0}}, "middle.mas: unknown key (did you mean "
                                                  "'mass'?)"),
    ({"layout": "train", "middle": {"mass": -1.0}}, "middle: mass = -1.0 must be"),
    ({"layout": "train", "joint2": {"front_to_joint": 0.0}},
     "joint2: front_to_joint = 0.0 must be"),
    ({"layout": "train", "initial": {"zeta2": 2.0}},
     "initial.zeta2 = 2.0 must lie in [-1.48353, 1.48353] rad (joint2.articulation_limit)"),
    ({"layout": "tandem", "middle": {}}, "layout: Input should be"),
    ({"units": [{}] * 7, "joints": [{"kind": "servo"}] * 6}, "at most"),
    ({"units": [{}, {}, {}], "joints": [{"kind": "servo"}, {"kind": "free"}]},
     "no registered structure has 3 units joined by servo, free joints"),
    ({"units": [{}, {}, {}], "joints": [{"kind": "servo"}]}, "needs 2 joint"),
])
def test_a_bad_chain_scenario_is_refused_in_one_line(data, needle):
    from atvsteer.scenarios.errors import ScenarioError
    from atvsteer.scenarios.loader import parse_scenario

    full = {"preset": "full_size", "speed": 2.0, **data}
    with pytest.raises(ScenarioError) as err:
        parse_scenario(full)
    assert needle in str(err.value) and "\n" not in str(err.value), str(err.value)


def test_a_train_is_tracked_by_the_lqr_on_slipperier_ground():
    """The LQR acts on the first joint's command; the second follows its profile."""
    import dataclasses

    from atvsteer.closedloop.tracking import reference_from, track
    from atvsteer.ocp.solver import solve

    pr, tr, _ = _lane("train", "full_size", 30)
    plan = dataclasses.replace(pr, tolerance=pr.tolerance * 0.95)
    model = build_model(pr.vehicle)
    res = solve(plan, tr, model=model)
    assert res.success, res.summary["status"]
    ref = reference_from(res, plan, model)
    assert ref.lqr_failed == 0 and np.all(np.isfinite(ref.gains))
    assert "zeta" in ref.states and "zeta2" not in ref.states  # fed back: the first joint
    v = pr.vehicle
    truth = dataclasses.replace(pr, vehicle=dataclasses.replace(
        v, terrain=dataclasses.replace(v.terrain, mu0=0.7 * v.terrain.mu0)))
    out = track(truth, model, ref, strategies=("open_loop", "lqr"))
    ol, lqr = out["open_loop"][1], out["lqr"][1]
    assert lqr["reached_end"] and lqr["in_corridor"], lqr["max_abs_e_y_m"]
    assert lqr["max_abs_e_y_m"] < ol["max_abs_e_y_m"]  # the feedback does something


@pytest.mark.slow
def test_a_train_is_steered_by_mpc():
    from atvsteer.closedloop.mpc import MpcOptions, plan_and_mpc

    pr, tr, _ = _lane("train", "full_size", 40)
    out = plan_and_mpc(pr, transcription=tr, mpc=MpcOptions(mode="rti"))
    assert out.optimal.success
    m = out.metrics
    assert m["reached_end"] and m["in_corridor"], m["max_abs_e_y_m"]
    assert m["slip_over_nominal"] < 1.2
