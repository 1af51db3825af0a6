"""The multiple-shooting transcription (ocp.transcription): grid, packing, reuse."""

import numpy as np
import pytest

from atvsteer.dynamics import build_model, vehicle_from_preset
from atvsteer.ocp.layouts import ArticulationOptions
from atvsteer.ocp.path import lane_change, straight, turn
from atvsteer.ocp.problem import Problem
from atvsteer.ocp.transcription import MultipleShooting, _node_grid


def test_a_node_sits_on_every_breakpoint():
    path = turn(10.0, 90.0, lead_in=5.0, lead_out=5.0, transition=3.0)
    assert len(path.breakpoints) >= 4
    nodes = _node_grid(path, 40)
    assert len(nodes) == 41 and nodes[0] == 0.0 and nodes[-1] == path.length
    for b in path.breakpoints:
        assert np.min(np.abs(nodes - b)) < 1e-12
    assert np.all(np.diff(nodes) > 0)


def test_fewer_intervals_than_pieces_is_refused():
    path = turn(10.0, 90.0, lead_in=5.0, lead_out=5.0, transition=3.0)
    with pytest.raises(ValueError, match="fewer than the path's"):
        _node_grid(path, 2)


def test_pack_and_unpack_are_inverse(full, rng):
    pr = Problem(full, lane_change(3.5, 30.0), 2.0)
    T = MultipleShooting(6, substeps=2).build(pr)
    X = rng.normal(size=(T.N + 1, T.nxo))
    U = rng.normal(size=(T.N, T.nuc))
    V = rng.normal(size=(T.N, T.npts, T.npt))
    X2, U2, V2 = T.unpack(T.pack(X, U, V))
    np.testing.assert_allclose(X2, X, rtol=1e-14)
    np.testing.assert_allclose(U2, U, rtol=1e-14)
    np.testing.assert_allclose(V2, V, rtol=1e-14)
    assert T.nlp["x"].numel() == T.N * T.nb + T.nxo
    assert T.stage_s().shape == (6, 2 * 3)
    assert np.all((T.stage_s() > T.node_s()[:-1, None]) & (T.stage_s() <= T.node_s()[1:, None]))


def test_the_start_state_is_on_the_path_at_v0(full):
    pr = Problem(full, straight(10.0), 2.0)
    T = MultipleShooting(4).build(pr)
    x0 = dict(zip(T.states, T.x0_value(), strict=True))
    assert x0.pop("vx") == 2.0 and not any(x0.values())


def test_equality_flags_match_the_bounds(full):
    """FATROP's structure: an equality exactly where lbg == ubg."""
    T = MultipleShooting(5).build(Problem(full, straight(10.0), 2.0))
    assert len(T.equality) == T.nlp["g"].numel() == len(T.lbg)
    assert list(T.equality) == list(np.asarray(T.lbg) == np.asarray(T.ubg))


def test_rebind_refuses_another_structure(full):
    pr = Problem(full, lane_change(3.5, 30.0), 2.0)
    T = MultipleShooting(10).build(pr, build_model(full))
    with pytest.raises(ValueError, match="node grid"):
        T.rebind(Problem(full, lane_change(3.5, 40.0), 2.0))
    with pytest.raises(ValueError, match="states"):
        T.rebind(Problem(full, lane_change(3.5, 30.0), 2.0,
                         options=ArticulationOptions(free_bias=True)))
    single = vehicle_from_preset("full_size", "single")
    with pytest.raises(ValueError):
        T.rebind(Problem(single, lane_change(3.5, 30.0), 2.0))
    assert T.rebind(pr) is T


def test_each_interval_drives_on_one_ground(full):
    """Patch ends are nodes; the NLP's parameters of an interval are its ground's."""
    import dataclasses

    from atvsteer.dynamics.params import vehicle_with
    from atvsteer.ocp.disturbance import Patch

    ice = Patch(8.3, 16.1, {"terrain.mu0": 0.45})
    pr = Problem(full, lane_change(3.5, 30.0), 2.0, patches=(ice,))
    m = build_model(full)
    T = MultipleShooting(20).build(pr, m)
    s = T.node_s()
    assert np.min(np.abs(s - 8.3)) < 1e-12 and np.min(np.abs(s - 16.1)) < 1e-12
    assert len(s) == 21 and np.all(np.diff(s) > 0)
    npar = len(m.param_names)
    k = T.p_layout_index("p")
    P = T.parameters(np.ones(6))[k:k + npar * T.N].reshape(T.N, npar)
    inside = (s[:-1] >= 8.3 - 1e-12) & (s[1:] <= 16.1 + 1e-12)
    assert 0 < inside.sum() < T.N
    np.testing.assert_array_equal(P[inside], np.tile(m.p_value(vehicle_with(full, ice.values)),
                                                     (inside.sum(), 1)))
    np.testing.assert_array_equal(P[~inside], np.tile(m.p_value(full), ((~inside).sum(), 1)))
    # another ground with the same node grid reuses the NLP; another grid does not
    same_grid = dataclasses.replace(pr, patches=(Patch(8.3, 16.1, {"terrain.mu0": 0.3}),))
    assert T.rebind(same_grid).problem is same_grid
    with pytest.raises(ValueError, match="patch ends"):
        T.rebind(Problem(full, lane_change(3.5, 30.0), 2.0))
