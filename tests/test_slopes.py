"""The model on ground that is not level (docs/model.md section 4a): exact identities.

Power balance with the potential energy, the static split of the loads on a side slope
and a grade (the closed form of the linear load distribution), holding still below the
grip and sliding above it, the climbing speed of the force balance written by hand, and
mirror symmetry.
"""

import dataclasses
import math

import numpy as np
import pytest
from conftest import VARIANTS, assert_power_balance, random_point
from scipy.optimize import brentq

from atvsteer.dynamics import build_model, vehicle_from_preset
from atvsteer.dynamics.ground import Feature, GroundParams, HeightGrid
from atvsteer.dynamics.programs import constant, ramp_hold
from atvsteer.dynamics.simulate import simulate

PLANE = GroundParams(grade=8.0, cross_slope=-12.0)
MAP = GroundParams(features=(
    Feature(kind="plane", angle=6.0, direction=30.0),
    Feature(kind="hummock", height=0.4, radius=3.0, x=0.5, y=-0.3),
    Feature(kind="ditch", depth=0.2, width=1.5, position=1.0, direction=100.0),
    Feature(kind="ramp", angle=10.0, direction=-40.0, start=0.5, transition=1.0),
))


_XS = tuple(float(v) for v in np.linspace(-8.0, 8.0, 9))
GRID = GroundParams(grid=HeightGrid(
    x=_XS, y=_XS, heights=tuple(tuple(0.3 * math.sin(0.4 * x) * math.cos(0.3 * y) + 0.05 * y
                                      for x in _XS) for y in _XS)))


def _on(vehicle, ground):
    return dataclasses.replace(vehicle, ground=ground)


def _outputs(model, x, z, u, p=None):
    p = model.p_value() if p is None else p
    xdot, alg, y, loads = model.dae(x, z, u, p)
    return (np.array(xdot).ravel(), dict(zip(model.output_names, np.array(y).ravel(),
                                             strict=True)), np.array(loads).ravel())


@pytest.mark.parametrize("ground", [PLANE, MAP, GRID], ids=["plane", "map", "grid"])
@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_power_balance_with_potential_energy(variant, ground, rng):
    kw = dict(VARIANTS[variant])
    layout = kw.pop("layout")
    over = {sec: dict(vals) for sec, vals in kw.items()}
    m = build_model(_on(vehicle_from_preset("scale_model", layout, **over), ground))
    p = m.p_value()
    for unit in m.vehicle.units:
        p[m.param_names.index(f"{unit}.internal_friction")] = 3.0
    seen = 0.0
    for _ in range(20):
        x, z, u = random_point(m, rng)
        _, y, _ = _outputs(m, x, z, u, p)
        assert_power_balance(y)
        seen = max(seen, abs(y["potential_energy_rate"]))
    assert seen > 1.0  # the slope's term is in the balance, not zero


def test_power_balance_on_soil_slope(rng):
    v = vehicle_from_preset("full_size", "articulated", terrain={"preset": "sandy_loam"})
    m = build_model(_on(v, PLANE))
    for _ in range(10):
        x, z, u = random_point(m, rng, speed=2.0)
        z = np.array(m.solve_z(z, x, u, m.p_value())).ravel()
        _, y, _ = _outputs(m, x, z, u)
        assert_power_balance(y)


def test_potential_energy_rate_is_the_height_rate(rng):
    """d(m g h)/dt of the outputs equals the finite difference of m g h along the motion."""
    m = build_model(_on(vehicle_from_preset("scale_model", "articulated"), MAP))
    x, z, u = random_point(m, rng)
    xdot, y, _ = _outputs(m, x, z, u)
    dt = 1e-6
    _, y1, _ = _outputs(m, x + dt * xdot, z, u)
    _, y0, _ = _outputs(m, x - dt * xdot, z, u)
    fd = (y1["potential_energy"] - y0["potential_energy"]) / (2 * dt)
    assert fd == pytest.approx(y["potential_energy_rate"], rel=1e-6)


def test_map_plane_equals_plane():
    """A map's plane feature and the plane of the same slope give the same model values."""
    v = vehicle_from_preset("scale_model", "articulated")
    # the plane's grade along X and cross slope along Y as one plane feature
    sg, sc = math.sin(math.radians(9.0)), math.sin(math.radians(-5.0))
    angle = math.degrees(math.asin(math.hypot(sg, sc)))
    feat = Feature(kind="plane", angle=angle, direction=math.degrees(math.atan2(sc, sg)))
    a = build_model(_on(v, GroundParams(grade=9.0, cross_slope=-5.0)))
    b = build_model(_on(v, GroundParams(features=(feat,))))
    rng = np.random.default_rng(3)
    for _ in range(5):
        x, z, u = random_point(a, rng)
        xa, ya, la = _outputs(a, x, z, u)
        xb, yb, lb = _outputs(b, x, z, u)
        np.testing.assert_allclose(xa, xb, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(la, lb, rtol=1e-12)


def _settle(vehicle, duration=4.0):
    m = build_model(vehicle)
    x0 = np.zeros(m.nx)
    run = simulate(m, constant(m, 0.0), duration, 0.5, x0, compile=False, warn=False)
    assert run.success, run.stats
    return m, run


@pytest.mark.parametrize("cross", [10.0, -15.0])
def test_standing_on_a_side_slope(cross):
    """Loads sum to m g cos(beta); the uphill track carries m g (cos b / 2 - H sin b / B)."""
    v = _on(vehicle_from_preset("full_size", "single"), GroundParams(cross_slope=cross))
    m, run = _settle(v)
    c = run.columns
    b = math.radians(cross)
    G, H, B = v.weight("front"), v.front.cg_height, v.front.tread
    left, right = c["track_load_front_left"][-1], c["track_load_front_right"][-1]
    assert left + right == pytest.approx(G * math.cos(b), rel=1e-12)
    # the ground rises to the left when cross > 0: the left track is the uphill one
    expect_left = G * math.cos(b) / 2 - H * G * math.sin(b) / B
    assert left == pytest.approx(expect_left, rel=1e-6)
    assert c["load_transfer_front"][-1] == pytest.approx(2 * H * math.tan(abs(b)) / B,
                                                         rel=1e-6)
    # it holds (tan(beta) below mu0): it creeps at the smoothed law's creep speed only,
    # where mu(S) |v_y| / w = tan(beta) with w = sqrt(v_y^2 + eps^2), S = w / v_min
    t, sm = v.terrain, v.smoothing

    def grip(vy):
        w = math.hypot(vy, sm.slip_eps)
        return t.mu0 * (1 - math.exp(-t.slip_constant * w / sm.v_min)) * vy / w \
            - math.tan(abs(b))

    assert abs(c["vy"][-1]) == pytest.approx(brentq(grip, 1e-9, 1.0), rel=1e-6)
    assert abs(c["vy"][-1]) < 0.01


def test_standing_on_a_grade_shifts_load_back():
    """On a climb the weight's component along the ground loads the rear road wheels."""
    grade = 12.0
    v = _on(vehicle_from_preset("full_size", "single"), GroundParams(grade=grade))
    m, run = _settle(v)
    xs = np.zeros(m.nx)
    xs[m.state_names.index("vx")] = run.columns["vx"][-1]
    xs[m.state_names.index("vy")] = run.columns["vy"][-1]
    u = m.default_inputs(0.0)
    z = np.array(m.solve_z(m.z_guess(xs, u, m.p_value()), xs, u, m.p_value())).ravel()
    xdot, y, loads = _outputs(m, xs, z, u)
    assert abs(xdot[m.state_names.index("vx")]) < 1e-6  # settled
    n, L, H, G = v.front.road_wheels, v.front.contact_length, v.front.cg_height, \
        v.weight("front")
    a = math.radians(grade)
    for i in range(1, n + 1):  # P_i = N / 2n + 3 (n + 1 - 2i) / (n (n + 1) L) H W_x
        expect = G * math.cos(a) / (2 * n) + 3 * (n + 1 - 2 * i) / (n * (n + 1) * L) * (
            H * -G * math.sin(a))
        assert loads[i - 1] == pytest.approx(expect, rel=1e-6)
    assert loads[0] < loads[n - 1]


def test_slides_above_the_grip():
    """tan(beta) > mu0: it slides down, at g (sin b - mu0 cos b) once the slip is large."""
    v = _on(vehicle_from_preset("full_size", "single"), GroundParams(cross_slope=40.0))
    assert math.tan(math.radians(40.0)) > v.terrain.mu0
    m, run = _settle(v, duration=3.0)
    c = run.columns
    b = math.radians(40.0)
    ay = -v.terrain.gravity * (math.sin(b) - v.terrain.mu0 * math.cos(b))
    assert c["vy"][-1] < -1.0
    assert (c["vy"][-1] - c["vy"][-3]) / (run.t[-1] - run.t[-3]) == pytest.approx(ay, rel=1e-6)
    assert c["slide_margin_front"][-1] < 0


def test_climbing_speed_is_the_hand_force_balance():
    """Straight up a grade at track speed V: mu(S) N = G sin a + f_r N tanh(vx / v_r).

    (mu(S) times the slip's direction cosine (V - vx) / w of the smoothed law, section 3.)
    """
    grade, V = 10.0, 2.0
    v = _on(vehicle_from_preset("full_size", "single"), GroundParams(grade=grade))
    m = build_model(v)
    x0 = np.zeros(m.nx)
    x0[m.state_names.index("vx")] = V
    run = simulate(m, constant(m, V), 20.0, 1.0, x0, compile=False)
    c = run.columns
    t, sm = v.terrain, v.smoothing
    a = math.radians(grade)
    G = v.weight("front")
    N = G * math.cos(a)

    def balance(vx):
        w = math.sqrt((vx - V) ** 2 + sm.slip_eps ** 2)
        S = w / math.sqrt(V ** 2 + sm.v_min ** 2)
        mu = t.mu0 * (1 - math.exp(-t.slip_constant * S)) * (V - vx) / w
        return mu * N - G * math.sin(a) - t.rolling_resistance * N * math.tanh(vx / sm.v_resist)

    vx = brentq(balance, 0.5 * V, V)
    assert c["vx"][-1] == pytest.approx(vx, rel=1e-8)
    force = c["F_front_left"][-1] + c["F_front_right"][-1]
    ff = v.front.internal_friction
    expect = G * math.sin(a) + t.rolling_resistance * N * math.tanh(vx / sm.v_resist) + 2 * ff
    assert force == pytest.approx(expect, rel=1e-8)


def test_mirror_symmetry_on_a_side_slope():
    """A left turn on a slope falling to the right mirrors a right turn on one falling left."""
    base = vehicle_from_preset("full_size", "articulated")
    runs = []
    for sign in (1.0, -1.0):
        m = build_model(_on(base, GroundParams(grade=3.0, cross_slope=sign * 10.0)))
        prog = ramp_hold(m, 2.0, sign * math.radians(5.0), math.radians(20.0))
        runs.append(simulate(m, prog, 6.0, 0.5, compile=False))
    a, b = (r.columns for r in runs)
    for name, parity in (("X", 1), ("Y", -1), ("theta", -1), ("vx", 1), ("vy", -1),
                         ("r", -1), ("zeta", -1), ("track_load_front_left", None)):
        if parity is None:  # the loads swap sides
            np.testing.assert_allclose(a[name], b["track_load_front_right"], rtol=1e-7)
            continue
        np.testing.assert_allclose(a[name], parity * b[name], rtol=1e-7, atol=1e-9)


def test_a_plane_of_zero_slope_is_level_ground_with_its_outputs(rng):
    """GroundParams(plane=True) at zero slopes: the level model's numbers, and the outputs
    of section 4a (so a sweep of the slope through zero keeps one model)."""
    v = vehicle_from_preset("scale_model", "articulated")
    level = build_model(v)
    flat = build_model(_on(v, GroundParams(plane=True)))
    assert flat.vehicle.ground.kind == "plane" and "load_transfer_front" in flat.output_names
    for _ in range(5):
        x, z, u = random_point(level, rng)
        xl, yl, ll = _outputs(level, x, z, u)
        xf, yf, lf = _outputs(flat, x, z, u)
        np.testing.assert_allclose(xf, xl, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(lf, ll, rtol=1e-14)
        assert yf["potential_energy_rate"] == 0.0
