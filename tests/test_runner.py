"""The process pools of :mod:`atvsteer.studies.runner`: results, order of needs, cycles."""

import pytest

from atvsteer.studies.runner import pool_graph, pool_map


def _square(x):
    return x * x


def _sum_of_needs(item, inputs):
    """An item's value plus its needs' results: wrong if a need had not finished."""
    return item + sum(inputs)


# a diamond and a chain: 0 -> (1, 2) -> 3; 4 alone; 5 after 3 and 4
_ITEMS = [1, 10, 100, 1000, 7, 3]
_AFTER = [[], [0], [0], [1, 2], [], [3, 4]]
_EXPECTED = {0: 1, 1: 11, 2: 101, 3: 1112, 4: 7, 5: 1122}


def test_pool_map_gives_every_result_once():
    assert dict(pool_map(_square, [1, 2, 3], 1)) == {0: 1, 1: 4, 2: 9}
    assert dict(pool_map(_square, [1, 2, 3], 2)) == {0: 1, 1: 4, 2: 9}


@pytest.mark.parametrize("workers", [1, 2])
def test_pool_graph_gives_each_item_its_needs_results(workers):
    order = []
    got = {}
    for k, v in pool_graph(_sum_of_needs, _ITEMS, _AFTER, workers):
        order.append(k)
        got[k] = v
    assert got == _EXPECTED
    assert sorted(order) == list(range(len(_ITEMS)))
    for k, needs in enumerate(_AFTER):  # nothing is reported before what it needs
        assert all(order.index(j) < order.index(k) for j in needs)


@pytest.mark.parametrize("workers", [1, 2])
def test_pool_graph_refuses_a_cycle(workers):
    with pytest.raises(ValueError, match="cycle"):
        list(pool_graph(_sum_of_needs, [1, 2], [[1], [0]], workers))


def test_pool_graph_passes_a_workers_error_on():
    with pytest.raises(TypeError):
        list(pool_graph(_sum_of_needs, [1, "x"], [[], [0]], 2))


def _policy(_item):
    from atvsteer.dynamics import codegen

    return codegen.build_policy()


def _policy_of_needs(_item, _inputs):
    return _policy(_item)


@pytest.mark.parametrize("policy", ["background", "now"])
def test_pool_workers_build_libraries_as_their_parent_does(policy):
    from atvsteer.dynamics import codegen

    with codegen.policy_set(policy):
        assert set(dict(pool_map(_policy, [0, 1, 2], 2)).values()) == {policy}
        assert set(dict(pool_graph(_policy_of_needs, [0, 1], [[], [0]], 2)).values()) == {
            policy}
