"""Simulator: straight running, mirror symmetry, open differential, convergence."""

import warnings

import numpy as np
import pytest
from conftest import model_for

from atvsteer.dynamics import build_model, vehicle_from_preset
from atvsteer.dynamics.programs import constant, ramp_hold, track_ramp
from atvsteer.dynamics.simulate import SimResult, WheelLiftWarning, simulate, summary


def test_straight_running_articulated():
    m = model_for("full_size", "articulated")
    r = simulate(m, constant(m, 2.0), 10.0, 0.5)
    assert r.success
    assert np.max(np.abs(r["y_front"])) < 1e-12
    assert np.max(np.abs(r["vy_front"])) < 1e-12
    np.testing.assert_allclose(r["F_front_left"], r["F_front_right"], rtol=1e-12)
    # steady: traction equals rolling resistance on each unit (f_r m g), no acceleration
    fr, g = m.vehicle.terrain.rolling_resistance, m.vehicle.terrain.gravity
    for unit in ("front", "rear"):
        traction = r[f"F_{unit}_left"][-1] + r[f"F_{unit}_right"][-1]
        assert traction == pytest.approx(fr * m.vehicle.unit(unit).mass * g, rel=1e-6)
    assert abs(r["ax_front"][-1]) < 1e-8
    assert r["vx_front"][-1] < 2.0  # the tracks slip to give the traction


@pytest.mark.parametrize("layout", ["coupled", "single"])
def test_straight_running_skid_steered(layout):
    m = model_for("scale_model", layout)
    r = simulate(m, constant(m, 0.2), 5.0, 0.5)
    assert np.max(np.abs(r["y_front"])) < 1e-12
    np.testing.assert_allclose(r["F_front_left"], r["F_front_right"], rtol=1e-10)


def _mirror_pair(m, prog_pos, prog_neg, T=6.0):
    kw = dict(rtol=1e-11, atol=1e-12)
    return simulate(m, prog_pos, T, 0.25, **kw), simulate(m, prog_neg, T, 0.25, **kw)


@pytest.mark.parametrize("layout", ["articulated", "coupled", "single"])
def test_mirror_symmetry(layout):
    m = model_for("scale_model", layout)
    if layout == "articulated":
        a, b = _mirror_pair(m, ramp_hold(m, 0.2, 0.06), ramp_hold(m, 0.2, -0.06))
    else:
        a, b = _mirror_pair(m, track_ramp(m, 0.2, 1.3, 1.0), track_ramp(m, 0.2, 1 / 1.3, 1.0))
    odd = ["y_front", "yaw_front", "vy_front", "yaw_rate_front"]
    if layout != "single":
        odd += ["y_rear", "yaw_rear", "zeta", "zeta_rate"]
    for name in odd:
        scale = max(np.max(np.abs(a[name])), 1.0)
        assert np.max(np.abs(a[name] + b[name])) <= 1e-9 * scale, name
    for unit in m.vehicle.units:  # forces per unit weight F/G
        for s1, s2 in (("left", "right"), ("right", "left")):
            fa, fb = a[f"FG_{unit}_{s1}"], b[f"FG_{unit}_{s2}"]
            assert np.max(np.abs(fa - fb)) <= 1e-9


def test_differential_bias_holds_at_every_row():
    m = model_for("scale_model", "articulated")
    prog = ramp_hold(m, 0.2, 0.05, biases={"front": 0.04, "rear": -0.02})
    r = simulate(m, prog, 8.0, 0.05)
    g = m.vehicle.terrain.gravity
    for unit, b in (("front", 0.04), ("rear", -0.02)):
        G = m.vehicle.unit(unit).mass * g
        diff = r[f"F_{unit}_right"] - r[f"F_{unit}_left"]
        assert np.max(np.abs(diff - b * G)) < 1e-9 * G


def test_open_differential_equal_forces():
    m = model_for("full_size", "articulated")
    r = simulate(m, ramp_hold(m, 2.0, np.deg2rad(4)), 10.0, 0.1)
    G = m.vehicle.unit("front").mass * m.vehicle.terrain.gravity
    assert np.max(np.abs(r["F_front_right"] - r["F_front_left"])) < 1e-9 * G
    assert summary(r)["max_drivetrain_residual"] < 1e-9


def _errors(m, prog, steps, T=4.0):
    ref = simulate(m, prog, T, 0.5, rtol=1e-12, atol=1e-13)
    errs = []
    for h in steps:
        r = simulate(m, prog, T, 0.5, method="radau", step=h)
        errs.append(max(np.max(np.abs(r[k] - ref[k])) for k in ("vx", "vy", "r")))
    return np.array(errs)


def test_radau_converges_at_high_order_on_stiff_model():
    # steps 50-200 times the velocity time constant (~1.4 ms): L-stability keeps the
    # fixed-step Radau IIA accurate, and its error falls at about order 5.
    m = model_for("scale_model", "articulated")
    errs = _errors(m, ramp_hold(m, 0.2, np.deg2rad(3.6)), [0.1, 0.05, 0.025])
    orders = np.log2(errs[:-1] / errs[1:])
    assert np.all(orders > 4.0), (errs, orders)
    assert errs[0] < 1e-6


def test_idas_error_falls_with_tolerance():
    m = model_for("scale_model", "articulated")
    prog = ramp_hold(m, 0.2, np.deg2rad(3.6))
    ref = simulate(m, prog, 4.0, 0.5, rtol=1e-12, atol=1e-13)
    errs = []
    for tol in (1e-5, 1e-7, 1e-9):
        r = simulate(m, prog, 4.0, 0.5, rtol=tol, atol=tol / 10)
        errs.append(np.max(np.abs(r["x_front"] - ref["x_front"])))
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-7


def test_hold_stops_articulation_at_angle():
    m = model_for("scale_model", "articulated")
    r = simulate(m, ramp_hold(m, 0.2, np.deg2rad(4), hold=np.deg2rad(20)), 10.0, 0.1)
    assert np.rad2deg(r["zeta"][-1]) == pytest.approx(20.0, abs=1e-6)


def test_wheel_lift_warns_and_finishes():
    tall = (("cg_height", 1.5), ("tread", 1.2))
    m = model_for("full_size", "articulated", front=tall, rear=tall)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = simulate(m, ramp_hold(m, 6.5, np.deg2rad(10), hold=np.deg2rad(30)), 6.0, 0.1)
    assert r.success and r.t[-1] == 6.0
    assert any(issubclass(w.category, WheelLiftWarning) for w in caught)
    assert np.min(r["min_load"]) < 0


def test_failed_run_keeps_good_samples_and_says_so():
    # a tall, narrow vehicle steered hard at speed rolls over: the loads go far below
    # zero, the friction law then pushes the wrong way and IDAS cannot go on
    tall = (("cg_height", 3.0), ("tread", 1.0))
    m = model_for("full_size", "articulated", front=tall, rear=tall)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = simulate(m, ramp_hold(m, 8.0, np.deg2rad(15), hold=np.deg2rad(40)), 6.0, 0.1)
    assert not r.success
    assert 1.0 < r.t[-1] < 6.0
    assert "failed after" in r.stats["message"]
    assert len(r["x_front"]) == len(r.t)


def test_save_load_roundtrip(tmp_path):
    m = model_for("scale_model", "single")
    r = simulate(m, track_ramp(m, 0.2, 1.2, 1.0), 2.0, 0.5)
    r.save(tmp_path / "ts.csv", ["x_front", "y_front"])
    back = SimResult.load(tmp_path / "ts.csv")
    np.testing.assert_allclose(back["y_front"], r["y_front"], rtol=1e-9)
    np.testing.assert_allclose(back.t, r.t)


def test_zoh_on_idas_agrees_with_radau():
    """simulate_zoh's two schemes (IDAS on compiled code, Radau IIA) give the same run.

    The Radau run takes 4 times finer steps (its error is then below 1e-8 rad in zeta,
    the servo's 0.05 s lag resolved); it is compared at the IDAS run's samples.
    """
    from atvsteer.dynamics import build_model, vehicle_from_preset
    from atvsteer.dynamics.simulate import initial_state, simulate_zoh

    m = build_model(vehicle_from_preset("full_size", "articulated"))
    n = 20
    u = np.tile(m.default_inputs(2.0), (n, 1))
    u[:, m.input_names.index("steer_rate")] = 0.05 * np.sin(np.arange(n))
    x0 = initial_state(m, 2.0)
    a = simulate_zoh(m, np.full(n, 0.5), u, x0, method="radau", substeps=40)
    b = simulate_zoh(m, np.full(n, 0.5), u, x0, method="idas", substeps=10)
    assert a.success and b.success and len(b.t) == 10 * n + 1
    assert b.stats["model_code"].startswith(("compiled", "uncompiled"))
    np.testing.assert_allclose(b.t, a.t[::4], atol=1e-12)
    np.testing.assert_allclose(b["x_front"], a["x_front"][::4], atol=1e-7)
    np.testing.assert_allclose(b["zeta"], a["zeta"][::4], atol=1e-8)


def test_zoh_with_a_parameter_vector_per_interval_is_the_chained_runs():
    """p with one row per interval (a ground that changes) = one run per ground, chained."""
    from atvsteer.dynamics.params import vehicle_with
    from atvsteer.dynamics.simulate import initial_state, simulate_zoh

    v = vehicle_from_preset("full_size", "articulated")
    m = build_model(v)
    n = 6
    u = np.tile(m.default_inputs(2.0), (n, 1))
    u[:, m.input_names.index("steer_rate")] = 0.05
    x0 = initial_state(m, 2.0)
    pa, pb = m.p_value(v), m.p_value(vehicle_with(v, {"terrain.mu0": 0.45}))
    P = np.array([pa] * 3 + [pb] * 3)
    both = simulate_zoh(m, np.full(n, 0.5), u, x0, P, method="idas", substeps=5)
    first = simulate_zoh(m, np.full(3, 0.5), u[:3], x0, pa, method="idas", substeps=5)
    x_mid = np.array([first[name][-1] for name in m.state_names])
    second = simulate_zoh(m, np.full(3, 0.5), u[3:], x_mid, pb, method="idas", substeps=5)
    assert both.success and first.success and second.success
    G = v.total_weight
    for name, atol in (("x_front", 1e-9), ("zeta", 1e-10), ("F_front_left", 1e-9 * G),
                       ("slip_power", 1e-9 * G)):
        np.testing.assert_array_equal(both[name][:16], first[name])
        # the second run solves its start's algebraic unknowns from another guess, and the
        # samples' forces are Newton-polished to a residual of 5e-10 per unit weight
        # (dynamics.simulate._polish): forces agree to about 1e-9 G, states to IDAS' rtol
        np.testing.assert_allclose(both[name][16:], second[name][1:], rtol=1e-9, atol=atol)
    # one row repeated is the run with that one vector
    one = simulate_zoh(m, np.full(n, 0.5), u, x0, np.array([pa] * n), method="idas",
                       substeps=5)
    ref = simulate_zoh(m, np.full(n, 0.5), u, x0, pa, method="idas", substeps=5)
    np.testing.assert_array_equal(one["slip_power"], ref["slip_power"])
    with pytest.raises(ValueError, match="p has 2 rows for 6 intervals"):
        simulate_zoh(m, np.full(n, 0.5), u, x0, P[:2], method="idas")


def test_rows_in_blocks_equal_one_map_to_the_bit():
    """Long runs evaluate the model in blocks of one cached map (the last one padded)."""
    from atvsteer.dynamics.simulate import ROW_BLOCK, _call, _call_rows

    m = build_model(vehicle_from_preset("scale_model", "articulated"))
    rng = np.random.default_rng(3)
    for n in (1, 7, ROW_BLOCK, ROW_BLOCK + 5):
        args = {"x": rng.normal(size=(n, m.nx)), "z": rng.normal(size=(n, m.nz)),
                "u": rng.normal(size=(n, m.nu)), "p": np.tile(m.p_value(), (n, 1))}
        blocks = _call_rows(m, m.dae, args, ("alg", "y"))
        whole = _call(m, m.dae.map(n), args, ("alg", "y"))
        for k in ("alg", "y"):
            assert blocks[k].shape == whole[k].shape
            assert np.array_equal(blocks[k], whole[k], equal_nan=True), (n, k)
