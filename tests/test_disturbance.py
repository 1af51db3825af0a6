"""Disturbances of the plant (ocp.disturbance): patches, speed factor, measurement noise."""

import dataclasses

import numpy as np
import pytest

from atvsteer.dynamics import build_model, vehicle_from_preset
from atvsteer.ocp.disturbance import Disturbance, Patch
from atvsteer.ocp.drive import drive
from atvsteer.ocp.path import straight
from atvsteer.ocp.problem import Problem


@pytest.fixture(scope="module")
def straight_case():
    v = vehicle_from_preset("full_size", "articulated")
    model = build_model(v)
    return Problem(v, straight(20.0), 2.0), model


def _hold(model, problem):
    u = model.default_inputs(problem.speed, problem.vehicle)
    return lambda obs: (u, u)


def test_patch_sets_the_parameters_where_the_vehicle_is(straight_case):
    pr, model = straight_case
    d = Disturbance((Patch(5.0, 10.0, {"terrain.mu0": 0.3}),))
    plant = d.plant(pr.vehicle, model)
    i = model.param_names.index("terrain.mu0")
    assert plant.p_at(4.9)[i] == pytest.approx(pr.vehicle.terrain.mu0)
    assert plant.p_at(5.0)[i] == pytest.approx(0.3)
    assert plant.p_at(10.0)[i] == pytest.approx(pr.vehicle.terrain.mu0)


def test_speed_factor_slows_the_vehicle_inside_the_patch_only(straight_case):
    pr, model = straight_case
    d = Disturbance((Patch(5.0, 10.0, {"speed": 0.5}),))
    run = drive(pr, model, _hold(model, pr), 0.1, plant=d.plant(pr.vehicle, model))
    s, vx = run["s_path"], run["vx"]
    assert run.success
    inside = (s > 8.0) & (s < 9.5)
    assert np.all(np.abs(vx[inside] - 1.0) < 0.05)  # settled at half of V0 = 2 m/s
    assert np.all(np.abs(vx[s > 18.0] - 2.0) < 0.05)
    assert np.allclose(run["u_speed"][inside], 1.0)  # the inputs the plant received


def test_noise_is_what_the_policy_sees_not_what_the_plant_does(straight_case):
    pr, model = straight_case
    d = Disturbance(noise={"e_y": 0.01, "vx": 0.1}, seed=4)
    seen = []

    def policy(obs):
        seen.append((obs.e_y, obs.state["vx"]))
        return _hold(model, pr)(obs)

    run = drive(pr, model, policy, 0.1, plant=d.plant(pr.vehicle, model))
    ey = np.array([a for a, _ in seen])
    assert np.max(np.abs(run["e_y"])) < 1e-9  # straight running stays on the path
    assert 0.005 < np.std(ey) < 0.015
    again = []
    drive(pr, model, lambda o: (again.append(o.e_y), _hold(model, pr)(o))[1], 0.1,
          plant=d.plant(pr.vehicle, model))
    assert np.array_equal(ey, again)  # same seed, same noise


def test_empty_disturbance_changes_nothing(straight_case):
    pr, model = straight_case
    a = drive(pr, model, _hold(model, pr), 0.1)
    b = drive(pr, model, _hold(model, pr), 0.1, plant=Disturbance().plant(pr.vehicle, model))
    assert np.array_equal(a["x_front"], b["x_front"])
    assert np.allclose(a["slip_power"], b["slip_power"])


@pytest.mark.parametrize("kw,needle", [
    (dict(patches=(Patch(0, 5, {"speed": 0.9}), Patch(4, 6, {"speed": 0.9}))), "overlap"),
    (dict(noise={"X": 0.1}), "noise.X"),
    (dict(noise={"e_y": -1.0}), "noise.e_y"),
])
def test_bad_disturbances(kw, needle):
    with pytest.raises(ValueError, match=needle):
        Disturbance(**kw)


def test_bad_patches():
    with pytest.raises(ValueError, match="start < end"):
        Patch(3.0, 2.0, {"speed": 0.9})
    with pytest.raises(ValueError, match="at least one value"):
        Patch(1.0, 2.0, {})
    with pytest.raises(ValueError, match="speed"):
        Patch(1.0, 2.0, {"speed": 3.0})


def test_a_disturbance_pickles():
    import pickle

    d = Disturbance((Patch(1.0, 2.0, {"terrain.mu0": 0.4}),), {"e_y": 0.01}, 3)
    assert pickle.loads(pickle.dumps(d)) == d
    assert dataclasses.replace(d, seed=4) != d


def test_joint_noise_reaches_every_joint_of_a_train():
    from atvsteer.ocp.disturbance import noise_of

    v = vehicle_from_preset("full_size", "train")
    model = build_model(v)
    reached = noise_of(v.structure)
    assert [n for n, k in reached.items() if k == "zeta"] == ["zeta", "zeta2"]
    assert [n for n, k in reached.items() if k == "zeta_rate"] == ["zeta_rate", "zeta2_rate"]
    plant = Disturbance(noise={"zeta": 0.01}, seed=2).plant(v, model)
    x = np.zeros(len(model.state_names))
    seen = np.array([plant.measure(x, 0.0, 0.0, 0.0)[0] for _ in range(400)])
    ix = {n: k for k, n in enumerate(model.state_names)}
    for n in model.state_names:  # both joint angles are noisy, independently; nothing else
        sd = np.std(seen[:, ix[n]])
        assert (0.008 < sd < 0.012) if n in ("zeta", "zeta2") else sd == 0.0, n
    assert abs(np.corrcoef(seen[:, ix["zeta"]], seen[:, ix["zeta2"]])[0, 1]) < 0.15
    assert noise_of(vehicle_from_preset("full_size", "single").structure).keys() == {
        "e_y", "e_psi", "vx", "vy", "r"}


def test_measured_outputs_are_the_models_and_carry_their_own_noise(straight_case):
    # the sprockets' speeds and forces the drive loop hands an estimator: the model's
    # outputs at the sample, plus the track keys' noise; the state's draws come first,
    # so adding sprocket noise leaves the state's errors as they were
    pr, model = straight_case
    names = ("vt_front_left", "F_front_left", "vt_rear_right")
    seen = {}

    def policy(key):
        def pol(obs):
            seen.setdefault(key, []).append((obs.e_y, obs.outputs.copy()))
            return _hold(model, pr)(obs)
        return pol

    quiet = Disturbance()
    run = drive(pr, model, policy("quiet"), 0.1, plant=quiet.plant(pr.vehicle, model),
                outputs=names)
    y0 = [o for _, o in seen["quiet"]]
    for k, n in enumerate(names):  # at the samples, the run's own outputs
        assert np.allclose([o[k] for o in y0], run[n][:len(y0)], rtol=1e-9, atol=1e-9)
    a = Disturbance(noise={"e_y": 0.01}, seed=3)
    b = Disturbance(noise={"e_y": 0.01, "track_force": 50.0}, seed=3)
    drive(pr, model, policy("a"), 0.1, plant=a.plant(pr.vehicle, model), outputs=names)
    drive(pr, model, policy("b"), 0.1, plant=b.plant(pr.vehicle, model), outputs=names)
    assert [e for e, _ in seen["a"]] == [e for e, _ in seen["b"]]
    ya, yb = (np.array([o for _, o in seen[k]]) for k in ("a", "b"))
    assert np.array_equal(ya[:, [0, 2]], yb[:, [0, 2]])  # speeds: no noise asked for
    assert 30.0 < np.std(yb[:, 1] - ya[:, 1]) < 70.0
