"""The multiple-shooting transcription (ocp.transcription): grid, packing, reuse."""

import numpy as np
import pytest

from atvsteer.dynamics import build_model, vehicle_from_preset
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
        T.rebind(Problem(full, lane_change(3.5, 30.0), 2.0, free_bias=True))
    single = vehicle_from_preset("full_size", "single")
    with pytest.raises(ValueError):
        T.rebind(Problem(single, lane_change(3.5, 30.0), 2.0))
    assert T.rebind(pr) is T
