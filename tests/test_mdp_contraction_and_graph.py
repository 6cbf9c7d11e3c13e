"""Two edges of the MDP model: a discount that with rows summing to 1 + 1e-9 (the tolerance) stops
being a contraction is refused at construction, naming gamma; the state graph counts parallel edges
as one edge however many actions share them (an int8 sum wrapped to 0 at 256)."""

from __future__ import annotations

import numpy as np
import pytest

from marl.mdp import MDP, evaluate_policy


def loop_beside_a_terminal(row_sum: float, gamma: float) -> MDP:
    """State 0 earns +1 and stays (its row sums to ``row_sum``); state 1 is terminal."""
    P = np.zeros((1, 2, 2))
    P[0, 0, 0] = row_sum
    return MDP.from_arrays(P, np.array([[1.0], [0.0]]), gamma, terminal=np.array([False, True]))


@pytest.mark.parametrize("row_sum, gamma", [(1 + 9e-10, 1 - 1e-10), (1 + 5e-10, 0.9999999994999997), (1.0, 0.9999999999999999)])
def test_a_discount_times_a_row_sum_of_one_or_more_is_refused(row_sum, gamma):
    with pytest.raises(ValueError, match=r"^gamma: .* times the largest row sum of P .* is >= 1, so the discounted values are not defined"):
        loop_beside_a_terminal(row_sum, gamma)


def test_a_discount_just_below_the_limit_is_accepted_and_evaluates_to_the_geometric_sum():
    mdp = loop_beside_a_terminal(1 + 9e-10, 1 - 1e-6)
    expected = 1.0 / (1.0 - (1 - 1e-6) * (1 + 9e-10))
    for method in ("direct", "iterative"):
        values = evaluate_policy(mdp, np.zeros(2, dtype=np.int64), method=method)
        assert values[0] == pytest.approx(expected, rel=1e-6) and values[1] == 0.0
    assert loop_beside_a_terminal(1.0, 1.0).gamma == 1.0  # gamma 1 is the total-reward case: not refused here


def test_the_state_graph_has_one_edge_however_many_actions_share_it():
    A = 256  # one more than int8 can count: the sum of 256 ones wrapped to 0
    P = np.zeros((A, 2, 2))
    P[:, 0, 1] = 1.0
    P[:, 1, 1] = 1.0
    graph = MDP.from_arrays(P, np.zeros((2, A)), 0.9).state_graph()
    np.testing.assert_array_equal(graph.toarray().astype(bool), [[False, True], [False, True]])
    assert graph.nnz == 2 and graph.dtype == bool
