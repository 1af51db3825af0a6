"""The linearised steering response (dynamics.linear): exact identities first.

The linear model against the nonlinear simulation of the same small step, the poles of
the single unit at vanishing speed against their hand-derived values, the Jacobian
against finite differences, the steady gains against neighbouring steady turns, and
python-control's interconnect by signal name.
"""

import math

import numpy as np
import pytest
from conftest import model_for

from atvsteer.dynamics import build_model, linear, vehicle_from_preset
from atvsteer.dynamics.steady import SteadySolver, track_speeds

#: (layout, steady steering) at full size and 5 m/s: straight and a turn of each layout
CASES = [("articulated", None), ("articulated", math.radians(20)), ("coupled", None),
         ("coupled", 1.15), ("single", None), ("single", 1.3)]


@pytest.mark.parametrize("layout,steer", CASES)
def test_step_response_matches_the_nonlinear_simulation(layout, steer):
    """Relative error below 2 % over 5 s for every output that responds to first order."""
    m = model_for("full_size", layout)
    op = linear.operating_point(m, 5.0, steer)
    assert op.status == "ok"
    cmp = linear.step_comparison(m, op, duration=5.0)
    checked = [n for n in cmp.linear if cmp.first_order(n)]
    assert {"yaw_rate_front", "ay_front", "e_y", "e_psi"} <= set(checked)
    for name in checked:
        assert cmp.relative_error(name) < 0.02, (name, cmp.relative_error(name))


def test_step_error_shrinks_with_the_step():
    """The linear model is the first-order term: halving the step halves the error."""
    m = model_for("full_size", "coupled")
    op = linear.operating_point(m, 5.0, 1.3)
    e = [linear.step_comparison(m, op, size).relative_error("yaw_rate_front")
         for size in (0.04, 0.02)]
    assert 1.7 < e[0] / e[1] < 2.3, e


def test_single_unit_poles_at_vanishing_speed_are_the_hand_derived_ones():
    """At V0 = 0 the smoothed slip law is linear with slope c = mu0 (1 - exp(-K eps/v_min))/eps.

    Then m dvy/dt = -c m g vy, m dvx/dt = -(c + f_r / v_resist) m g vx and
    Iz dr/dt = -m g (c (mean x_i^2 + B^2/4) + f_r B^2 / (4 v_resist)) r (the yaw moment
    of the wheels' lateral slip and of the tracks' longitudinal slip and resistance).
    """
    m = model_for("full_size", "single")
    v = m.vehicle
    op = linear.operating_point(m, 0.0)
    poles = sorted(md["real"] for md in linear.modes(linear.linearize(m, op))
                   if md["block"] == "vehicle")
    u, t, sm = v.front, v.terrain, v.smoothing
    c = t.mu0 * (1 - math.exp(-t.slip_constant * sm.slip_eps / sm.v_min)) / sm.slip_eps
    g, n, L, B = t.gravity, u.road_wheels, u.contact_length, u.tread
    xi = np.array([L / 2 - i * L / (n - 1) for i in range(n)])
    expected = sorted([
        -c * g,
        -g * (c + t.rolling_resistance / sm.v_resist),
        -u.mass * g * (c * (np.mean(xi**2) + B**2 / 4)
                       + t.rolling_resistance * B**2 / (4 * sm.v_resist)) / u.iz])
    np.testing.assert_allclose(poles, expected, rtol=1e-9)


@pytest.mark.parametrize("layout,steer", [("coupled", 1.2), ("articulated", 0.3)])
def test_jacobian_matches_central_differences(layout, steer):
    m = model_for("full_size", layout)
    op = linear.operating_point(m, 3.0, steer)
    sys = linear.linearize(m, op)
    fn = linear._jacobian_function(m, tuple(sys.output_labels))
    x0 = linear._x_linear(m, op)
    p = m.p_value()
    A_fd = np.zeros((len(x0), len(x0)))
    for k in range(len(x0)):
        h = 1e-6 * max(1.0, abs(x0[k]))
        xp, xm = x0.copy(), x0.copy()
        xp[k] += h
        xm[k] -= h
        fp = np.array(fn(xp, op.u, p, op.kappa, op.heading)[4]).ravel()
        fm = np.array(fn(xm, op.u, p, op.kappa, op.heading)[4]).ravel()
        A_fd[:, k] = (fp - fm) / (2 * h)
    A = np.asarray(sys.A)
    np.testing.assert_allclose(A, A_fd, rtol=1e-5, atol=1e-5 * np.max(np.abs(A)))


def test_operating_point_is_an_equilibrium_of_the_path_errors():
    m = model_for("full_size", "articulated")
    op = linear.operating_point(m, 4.0, math.radians(15))
    fn = linear._jacobian_function(m, ("yaw_rate_front",))
    f = np.array(fn(linear._x_linear(m, op), op.u, m.p_value(), op.kappa, op.heading)[4]).ravel()
    assert np.max(np.abs(f)) < 1e-9
    assert op.radius == pytest.approx(1 / abs(op.kappa))


def test_skid_gain_equals_neighbouring_steady_turns():
    """d r / d dv of the linear model = the slope of the steady solutions."""
    m = model_for("full_size", "single")
    V, eps, d = 4.0, 1.2, 1e-4
    sys = linear.linearize(m, linear.operating_point(m, V, eps))
    gain = linear.steady_gain(sys, "yaw_rate_front", "single")
    sv = SteadySolver(m, V)
    r = [sv.sweep([e])[0].outputs["yaw_rate_front"] for e in (eps - d, eps + d)]
    dv = [np.subtract(*track_speeds(V, e)[::-1]) for e in (eps - d, eps + d)]
    assert gain == pytest.approx((r[1] - r[0]) / (dv[1] - dv[0]), rel=1e-5)
    G = linear.steering_tf(sys, "yaw_rate_front", "single")
    assert complex(G(0)).real == pytest.approx(gain, rel=1e-6)


def test_articulated_gain_equals_neighbouring_steady_turns():
    """d r / d zeta of the linear model (zeta held) = the slope of the steady solutions."""
    m = model_for("full_size", "articulated")
    V, z, d = 6.0, math.radians(10), 1e-4
    op = linear.operating_point(m, V, z)
    sys = linear.linearize(m, op)
    gain = linear.steady_gain(sys, "yaw_rate_front", "articulated")
    sv = SteadySolver(m, V)
    r = [sv.sweep([zz])[0].outputs["yaw_rate_front"] for zz in (z - d, z + d)]
    assert gain == pytest.approx((r[1] - r[0]) / (2 * d), rel=1e-5)
    tau = m.vehicle.joint.servo_time_constant
    G = linear.steering_tf(sys, "yaw_rate_front", "articulated", tau)
    assert complex(G(1e-9)).real == pytest.approx(gain, rel=1e-5)


def test_named_signals_connect_with_interconnect():
    """A yaw-rate feedback dv = -k r closed by name gives the poles of A - k B C."""
    import control

    m = model_for("full_size", "single")
    sys = linear.linearize(m, linear.operating_point(m, 5.0), outputs=["yaw_rate_front",
                                                                       "e_y"])
    assert list(sys.state_labels) == ["e_y", "e_psi", "vx", "vy", "r"]
    assert list(sys.input_labels)[0] == "dv"
    k = 2.0
    ctl = control.ss([], [], [], [[-k]], inputs=["yaw_rate_front"], outputs=["dv"],
                     name="k")
    cl = control.interconnect([sys, ctl], inputs=["vt_left", "vt_right"], outputs=["e_y"])
    A, B, C = (np.asarray(a) for a in (sys.A, sys.B, sys.C))
    expected = np.linalg.eigvals(A - k * np.outer(B[:, 0], C[0]))
    np.testing.assert_allclose(np.sort_complex(cl.poles()), np.sort_complex(expected),
                               atol=1e-8)


def test_path_errors_on_the_steady_circle_are_the_operating_point():
    m = model_for("full_size", "single")
    op = linear.operating_point(m, 3.0, 1.3)
    R = op.radius
    cx, cy = -R * math.sin(op.beta), R * math.cos(op.beta)
    ang = np.linspace(-math.pi / 2, 0.5, 5)
    X, Y = cx + R * np.cos(ang), cy + R * np.sin(ang)
    theta = ang + math.pi / 2 - op.beta  # heading: tangent minus the side slip
    e_y, e_psi = linear.path_errors(op, X, Y, theta)
    np.testing.assert_allclose(e_y, 0, atol=1e-9)
    np.testing.assert_allclose(e_psi, -op.beta, atol=1e-12)
    e_out, _ = linear.path_errors(op, cx + (R + 0.5) * np.cos(ang), cy + (R + 0.5) *
                                  np.sin(ang), theta)
    np.testing.assert_allclose(e_out, -0.5, atol=1e-9)  # outside a left turn: right


def test_unknown_output_is_refused():
    m = model_for("full_size", "single")
    with pytest.raises(ValueError, match="zeta"):
        linear.linearize(m, linear.operating_point(m, 2.0), outputs=["zeta"])


@pytest.mark.parametrize("layout", ["articulated", "coupled", "single"])
def test_straight_traverse_of_a_side_slope_linearises(layout):
    """On a plane the trimmed straight traverse is an equilibrium; A is its Jacobian, with
    the heading error turning the weight's pull (docs/model.md section 4a)."""
    import dataclasses

    from atvsteer.dynamics.ground import GroundParams

    v = dataclasses.replace(vehicle_from_preset("full_size", layout),
                            ground=GroundParams(grade=3.0, cross_slope=10.0))
    m = build_model(v)
    op = linear.operating_point(m, 3.0)
    assert op.kappa == 0.0 and op.heading == op.beta
    sys = linear.linearize(m, op)
    fn = linear._jacobian_function(m, tuple(sys.output_labels))
    x0 = linear._x_linear(m, op)
    p = m.p_value()
    f0 = np.array(fn(x0, op.u, p, op.kappa, op.heading)[4]).ravel()
    assert np.max(np.abs(f0)) < 1e-9
    A = np.asarray(sys.A)
    k = 1  # e_psi: the vehicle's yaw, so the slope's pull in its body frame
    h = 1e-6
    xp, xm = x0.copy(), x0.copy()
    xp[k] += h
    xm[k] -= h
    col = (np.array(fn(xp, op.u, p, op.kappa, op.heading)[4]).ravel()
           - np.array(fn(xm, op.u, p, op.kappa, op.heading)[4]).ravel()) / (2 * h)
    np.testing.assert_allclose(A[:, k], col, rtol=1e-5, atol=1e-6)
    g = v.terrain.gravity
    iv = list(sys.state_labels).index("vy")
    # d(vy)/dt gains -g sin(cross) cos(e_psi + ...) changes: its e_psi derivative is the
    # weight's pull along x of the body, -g sin(grade) at yaw 0 (up to the crab angle)
    assert abs(A[iv, k]) > 0.5 * g * math.sin(math.radians(3.0))
    step = linear.step_comparison(m, op, duration=3.0, dt=0.02)
    assert step.relative_error("yaw_rate_front") < 0.02


def test_no_operating_point_of_a_turn_on_a_slope():
    import dataclasses

    from atvsteer.dynamics.ground import Feature, GroundParams

    v = vehicle_from_preset("full_size", "articulated")
    m = build_model(dataclasses.replace(v, ground=GroundParams(cross_slope=10.0)))
    with pytest.raises(ValueError, match="no steady turn on a slope"):
        linear.operating_point(m, 3.0, math.radians(15))
    bump = GroundParams(features=(Feature(kind="hummock", height=0.3, radius=3.0, x=0.0,
                                          y=0.0),))
    with pytest.raises(ValueError, match="height map"):
        linear.operating_point(build_model(dataclasses.replace(v, ground=bump)), 3.0)
