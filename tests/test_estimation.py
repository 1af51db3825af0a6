"""Online estimation (closedloop/estimation.py): the discrete model, the EKF, the MHE."""

import contextlib
import math
import unittest.mock

import numpy as np
import pytest
from conftest import model_for
from test_hostile import assert_refused
from texts import ocp_lane_change

from atvsteer.closedloop.estimation import (
    DiscreteModel,
    EstimatorOptions,
    make_estimator,
    measured_outputs,
    measured_quantities,
    settling,
)
from atvsteer.dynamics.params import vehicle_from_preset, vehicle_with
from atvsteer.dynamics.simulate import ZohStepper

DT = 0.1


@pytest.fixture(scope="module")
def full_model():
    return model_for("full_size", "articulated")


def _start(model, vehicle, speed=2.0):
    p = model.p_value(vehicle)
    x = np.zeros(model.nx)
    x[model.state_names.index("vx")] = speed
    u = model.default_inputs(speed, vehicle)
    z = np.array(model.solve_z(model.z_guess(x, u, p), x, u, p)).ravel()
    return x, z, u, p


def _drive(model, plan, truth, options, samples, steer=0.15, seed=0, noise=True,
           prepare=False, around=contextlib.nullcontext):
    """A plant of ``truth`` driven by a sinusoidal articulation rate, estimated on ``plan``.

    ``prepare``: each update prepared (``Estimator.prepare``) once the period's inputs are
    known, as the MPC does; ``around``: a context manager each update runs in. Returns
    the estimator, the true states and the estimates (per sample)."""
    rng = np.random.default_rng(seed)
    x, z, u, pt = _start(model, truth)
    stepper = ZohStepper(model, "idas", 1, rtol=1e-9, atol=1e-10)
    est = make_estimator(model, plan, options, DT)
    outs = [model.index(n) for n in measured_outputs(plan)]
    _, sd = measured_quantities(plan, model.state_names, options)
    prev, xs, estimates = (None, None), [], []
    i_rate = model.input_names.index("steer_rate")
    for k in range(samples):
        y = np.concatenate([x, np.array(model.dae(x, z, u, pt)[2]).ravel()[outs]])
        if noise:
            y = y + rng.normal(0.0, 1.0, y.size) * sd * 0.5
        with around():
            xh, th, rec = est.update(y, *prev, u)
        xs.append(x.copy())
        estimates.append((xh.copy(), th.copy(), rec))
        u1 = u.copy()
        u1[i_rate] = steer * math.sin(0.6 * k * DT)
        X, Z = stepper.step(x, z, u, DT, pt, u1)
        prev = (u, u1)
        if prepare:
            est.prepare(u, u1, u1)
        x, z, u = X[-1], Z[-1], u1
    return est, xs, estimates


def test_the_discrete_model_is_the_model_over_a_sample(full_model, full):
    # one Radau element over 0.1 s against IDAS at 1e-10, in a steering manoeuvre
    m = full_model
    dm = DiscreteModel(m, full, ("terrain.mu0",))
    x, z, u, p = _start(m, full)
    u1 = u.copy()
    u1[m.input_names.index("steer_rate")] = 0.2
    stepper = ZohStepper(m, "idas", 1, rtol=1e-11, atol=1e-12)
    for _ in range(5):
        X, Z = stepper.step(x, z, u, DT, p, u1)
        xf, _, _ = dm.step(x, z, dm.theta0, u, u1, DT)
        assert np.max(np.abs(xf - X[-1])) < 3e-4
        x, z, u = X[-1], Z[-1], u1


def test_the_discrete_models_jacobian_is_its_derivative(full_model, full):
    m = full_model
    dm = DiscreteModel(m, full, ("terrain.mu0", "front.mass"), elements=2)
    x, z, u, _ = _start(m, full)
    x[m.state_names.index("r")] = 0.05
    x[m.state_names.index("vy")] = 0.02
    u1 = u.copy()
    u1[m.input_names.index("steer_rate")] = 0.1
    th = dm.theta0
    _, _, A = dm.step(x, z, th, u, u1, DT)
    xi = np.concatenate([x, th])
    for j in range(xi.size):
        h = 1e-6 * max(1.0, abs(xi[j]))
        a, b = xi.copy(), xi.copy()
        a[j] += h
        b[j] -= h
        fa = dm.step(a[:m.nx], z, a[m.nx:], u, u1, DT)[0]
        fb = dm.step(b[:m.nx], z, b[m.nx:], u, u1, DT)[0]
        fd = (fa - fb) / (2 * h)
        assert np.allclose(A[:, j], fd, rtol=1e-4, atol=1e-7 * max(1.0, np.abs(fd).max())), j


def test_the_ekf_on_its_own_model_without_noise_stays_on_the_truth(full_model, full):
    # the plant is the plan: no innovation to speak of, the parameter stays nominal
    est, xs, estimates = _drive(full_model, full, full, EstimatorOptions(), 40, noise=False)
    for x, (xh, th, rec) in zip(xs, estimates, strict=True):
        assert np.max(np.abs(xh - x)) < 5e-4
        assert th[0] == pytest.approx(full.terrain.mu0, rel=2e-3)
        assert not rec["estimator_fallback"]


@pytest.mark.parametrize("kind", ["ekf", pytest.param("mhe", marks=pytest.mark.slow)])
def test_the_estimate_finds_a_lower_friction_while_steering(full_model, full, kind):
    truth = vehicle_with(full, {"terrain.mu0": 0.45})
    options = EstimatorOptions(kind=kind, parameters=("terrain.mu0",))
    _, _, estimates = _drive(full_model, full, truth, options, 60)
    mu = np.array([th[0] for _, th, _ in estimates])
    assert mu[0] == pytest.approx(0.7)
    # within 10 % after 3 s (6 m at 2 m/s) of steering, and it stays there
    assert np.all(np.abs(mu[30:] - 0.45) < 0.045), mu[30:]
    sd = np.array([r["est_terrain.mu0_sd"] for _, _, r in estimates])
    assert sd[-1] < 0.5 * sd[0]  # the measurements inform it


@pytest.mark.parametrize("kind", ["ekf", "mhe"])
def test_a_prepared_update_is_the_same_update_with_less_left_for_the_measurement(
        full_model, full, kind):
    """Prepared once the inputs are known, the update gives the same numbers, bit for bit.

    And what is left for the measurement integrates nothing: no sample of the discrete
    model runs inside a prepared update once the MHE's window is full (the EKF's from
    its second sample).
    """
    truth = vehicle_with(full, {"terrain.mu0": 0.45})
    options = EstimatorOptions(kind=kind, parameters=("terrain.mu0",))
    samples = 14  # the MHE's window (8 samples) full and moving for five
    _, _, plain = _drive(full_model, full, truth, options, samples)
    _, _, prepared = _drive(full_model, full, truth, options, samples, prepare=True)
    assert len(plain) == len(prepared) == samples
    for (xa, ta, ra), (xb, tb, rb) in zip(plain, prepared, strict=True):
        assert np.array_equal(xa, xb) and np.array_equal(ta, tb)
        assert ra["estimator_status"] == rb["estimator_status"]
    # the discrete model's samples run inside each update, unprepared and prepared
    step = DiscreteModel.step

    def inside_updates(prepare):
        counts, active = [], [False]

        def counted(self, *args, **kwargs):
            if active[0]:
                counts[-1] += 1
            return step(self, *args, **kwargs)

        @contextlib.contextmanager
        def around():
            counts.append(0)
            active[0] = True
            yield
            active[0] = False

        with unittest.mock.patch.object(DiscreteModel, "step", counted):
            _drive(full_model, full, truth, options, samples, prepare=prepare, around=around)
        return counts

    # the first update starts the filter, the second is the first prepared (the MHE's
    # from the window's second move: the first window is simulated at its update)
    first = 1 if kind == "ekf" else options.horizon + 2
    plain_counts, prepared_counts = inside_updates(False), inside_updates(True)
    assert all(c > 0 for c in plain_counts[first:]), plain_counts
    assert all(c == 0 for c in prepared_counts[first:]), prepared_counts


def _half_lane_change(mode: str, estimator: str, disturbance: str = "") -> str:
    """The half lane change under MPC (``mode``) with ``[estimator]`` keys, on mu0 = 0.45
    from 4 m (and ``[disturbance]`` keys)."""
    return ocp_lane_change(30).replace("offset = 3.5\nlength = 30.0", "offset = 1.75\n"
                                       "length = 15.0") + f"""
[mpc]
mode = "{mode}"
intervals = 20
[estimator]
{estimator}
walk_share = 0.3
{"[disturbance]" if disturbance else ""}
{disturbance}
[[disturbance.patches]]
start = 4.0
end = 100.0
"terrain.mu0" = 0.45
"""


def test_estimator_options_refuse_bad_values():
    with pytest.raises(ValueError, match="kind = 'ukf'"):
        EstimatorOptions(kind="ukf")
    with pytest.raises(ValueError, match="noise.vx = 0"):
        EstimatorOptions(noise={"vx": 0.0})
    with pytest.raises(ValueError, match="process.r = -1"):
        EstimatorOptions(process={"r": -1.0})
    with pytest.raises(ValueError, match="noise.speed: allowed are"):
        EstimatorOptions(noise={"speed": 0.1})
    with pytest.raises(ValueError, match="horizon = 0"):
        EstimatorOptions(kind="mhe", horizon=0)
    with pytest.raises(ValueError, match="given twice"):
        EstimatorOptions(parameters=("terrain.mu0", "terrain.mu0"))


def test_a_parameter_the_model_does_not_have_is_refused(full_model, full):
    with pytest.raises(ValueError, match="'terrain.cohesion' is not a parameter"):
        DiscreteModel(full_model, full, ("terrain.cohesion",))


def test_settling_measures_the_distance_on_each_ground():
    s = np.arange(0.0, 10.0, 0.5)
    true = np.where(s < 5.0, 0.7, 0.45)
    est = np.where(s < 5.0, 0.7, np.where(s < 6.5, 0.6, 0.46))
    steps = [{"s": a, "est_m": b, "true_m": c} for a, b, c in zip(s, est, true, strict=True)]
    out = settling(steps, "m")
    assert [o["from_m"] for o in out] == [0.0, 5.0]
    assert out[0]["settled_m"] == 0.0
    assert out[1]["settled_m"] == pytest.approx(1.5)  # 0.6 is 33 % off 0.45; 0.46 is not
    never = [{**r, "est_m": 0.9} for r in steps]
    assert settling(never, "m")[1]["settled_m"] is None


def test_the_measurement_lists_states_then_sprockets(full):
    names, sd = measured_quantities(full, ("X", "Y", "theta", "vx"), EstimatorOptions(
        noise={"track_force": 50.0}))
    assert names[:4] == ["X", "Y", "theta", "vx"]
    assert names[4:6] == ["vt_front_left", "F_front_left"]
    assert sd[5] == 50.0 and sd[0] == sd[1]  # the path errors' sensor on X and Y
    single = vehicle_from_preset("full_size", "single")
    assert measured_outputs(single) == ("vt_front_left", "F_front_left", "vt_front_right",
                                        "F_front_right")


ESTIMATOR = "[estimator]\nkind = 'ekf'\n"


@pytest.mark.parametrize("extra,needle", [
    ("[mpc]\n[estimator]\nkind = 'ukf'\n", "estimator.kind"),
    ("[mpc]\n" + ESTIMATOR + "horizon = 5\n", "estimator.horizon: the MHE's"),
    ("[mpc]\n[estimator]\nkind = 'mhe'\nhorizon = 0\n", "estimator.horizon = 0"),
    ("[mpc]\n" + ESTIMATOR + "parameters = ['terrain.cohesion']\n",
     "estimator.parameters[0]: 'terrain.cohesion' is not a parameter"),
    ("[mpc]\n" + ESTIMATOR + "noise = { vx = 0.0 }\n", "estimator.noise.vx = 0.0"),
    ("[mpc]\n" + ESTIMATOR + "noise = { vx = -0.1 }\n", "estimator.noise.vx = -0.1"),
    ("[mpc]\n" + ESTIMATOR + "process = { heading = 0.0 }\n", "estimator.process.heading"),
    ("[mpc]\n" + ESTIMATOR + "noise = { wheel = 0.1 }\n", "estimator.noise.wheel"),
    ("[mpc]\n" + ESTIMATOR + "gain = 0.1\n", "estimator.gain"),
    ("[mpc]\nmeasurement_gain = 0.5\n" + ESTIMATOR, "mpc.measurement_gain: the fixed-gain"),
    ("[mpc]\n[disturbance]\nnoise = { track_force = 100.0 }\n",
     "disturbance.noise.track_force: the noise of a sensor only an estimator reads"),
    ("[mpc]\n" + ESTIMATOR + "[disturbance]\nnoise = { track_force = 1e9 }\n",
     "disturbance.noise.track_force"),
])
def test_bad_estimator_scenarios_are_refused_in_one_line(tmp_path, capsys, extra, needle):
    assert_refused(tmp_path, capsys, "mpc", ocp_lane_change(60) + extra, needle)


def test_an_estimator_on_a_command_without_a_closed_loop_is_refused(tmp_path, capsys):
    assert_refused(tmp_path, capsys, "optimize", ocp_lane_change(60) + ESTIMATOR,
                   "estimator: not read by 'atvsteer optimize'")
    assert_refused(tmp_path, capsys, "track", ocp_lane_change(60) + "[track]\n" + ESTIMATOR,
                   "estimator: the MPC's estimator, and there is no [mpc]")


def test_mpc_with_an_estimator_writes_its_estimates_and_the_same_files_twice(tmp_path,
                                                                             capsys):
    import filecmp
    import json

    from test_hostile import run_cli

    # the half lane change of test_mpc's same-files test, the EKF estimating mu0
    text = _half_lane_change("rti", 'kind = "ekf"\nparameters = ["terrain.mu0"]',
                             'seed = 0\nnoise = { e_y = 0.005, track_force = 100.0 }')
    for out in ("a", "b"):
        code, lines = run_cli(tmp_path, capsys, "mpc", text, out=out)
        assert code == 0, lines
    a, b = tmp_path / "a", tmp_path / "b"
    assert (a / "estimate.png").exists()
    same = ["mpc.csv", "steps.csv", "summary.json"]
    _, mismatch, errors = filecmp.cmpfiles(a, b, same, shallow=False)
    assert not mismatch and not errors, mismatch
    sm = json.loads((a / "summary.json").read_text())
    assert sm["estimator"]["kind"] == "ekf" and sm["estimator_fallbacks"] == 0
    grounds = sm["settling_m"]["terrain.mu0"]
    assert [g["true"] for g in grounds] == [0.7, 0.45]
    header = (a / "steps.csv").read_text().splitlines()[0].split(",")
    assert {"est_terrain.mu0", "est_terrain.mu0_sd", "true_terrain.mu0",
            "estimator_fallback"} <= set(header)
    assert "estimator_s" in (a / "timing.csv").read_text().splitlines()[0]


def test_a_three_unit_train_is_estimated_with_every_joint_measured():
    # every joint's angle and rate is a measured state; the EKF runs on the train's model
    train = vehicle_from_preset("full_size", "train")
    m = model_for("full_size", "train")
    names, sd = measured_quantities(train, m.state_names, EstimatorOptions())
    assert {"zeta", "zeta_rate", "zeta2", "zeta2_rate"} <= set(names)
    assert len(measured_outputs(train)) == 12  # three units, two sides, speed and force
    truth = vehicle_with(train, {"terrain.mu0": 0.5})
    _, xs, estimates = _drive(m, train, truth, EstimatorOptions(), 25, steer=0.1)
    mu = np.array([th[0] for _, th, _ in estimates])
    assert mu[-1] < 0.65 and not any(r["estimator_fallback"] for _, _, r in estimates)
    assert np.max(np.abs(estimates[-1][0] - xs[-1])) < 0.05


@pytest.mark.parametrize("kind", ["ekf", "mhe"])
def test_a_failed_estimator_step_keeps_the_prediction_and_says_so(full_model, full, kind,
                                                                  monkeypatch):
    options = EstimatorOptions(kind=kind, horizon=3)
    est, _, estimates = _drive(full_model, full, full, options, 8, noise=False)
    calls = {"n": 0}
    real = est.dm.step

    def failing(*args, **kw):
        calls["n"] += 1
        raise RuntimeError("collocation equations not solved")

    monkeypatch.setattr(est.dm, "step", failing)
    x_before, th_before = est.x.copy(), est.theta.copy()
    u = full_model.default_inputs(2.0, full)
    y = np.concatenate([x_before, np.zeros(len(measured_outputs(full)))])
    xh, th, rec = est.update(y, u, u, u)
    assert calls["n"] >= 1
    assert rec["estimator_fallback"] and "kept the" in rec["estimator_status"]
    assert np.array_equal(th, th_before) and np.all(np.isfinite(xh))
    monkeypatch.setattr(est.dm, "step", real)
    xh, th, rec = est.update(y, u, u, u)  # and it goes on
    assert not rec["estimator_fallback"]


@pytest.mark.slow
def test_the_converged_mode_plans_on_the_estimate_too(tmp_path, capsys):
    import json

    from test_hostile import run_cli

    text = _half_lane_change("converged", 'kind = "mhe"\nhorizon = 4')
    code, lines = run_cli(tmp_path, capsys, "mpc", text, out="a")
    assert code == 0, lines
    sm = json.loads((tmp_path / "a" / "summary.json").read_text())
    # (this short, abrupt case makes the converged mode fall back at its iteration cap
    # with or without an estimator: 5 times without, measured; not the estimator's matter)
    assert sm["estimator"]["kind"] == "mhe" and sm["reached_end"]
    steps = (tmp_path / "a" / "steps.csv").read_text().splitlines()
    header = steps[0].split(",")
    last = dict(zip(header, steps[-1].split(","), strict=True))
    assert abs(float(last["est_terrain.mu0"]) - 0.45) < 0.1 * 0.45
