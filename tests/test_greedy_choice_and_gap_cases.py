"""marl.mdp.backup's greedy choice and Singh & Yee's bound on small hand-made cases: greedy_policy's
round-off slack (1e-12 times max(1, max|best|), inclusive, plus atol), its float64 comparison for
float32 or Decimal Q tables, Q tables without states or without a finite row; greedy_gap_bound's
value ``(2 g bound + delta) / (1 - g)``, rounded up, and that it bounds V* - V_pi."""

from __future__ import annotations

from decimal import Decimal

import numpy as np
import pytest
import scipy.sparse as sp

from marl.mdp import MDP, evaluate_policy, greedy_policy, policy_iteration
from marl.mdp.backup import backup_error, greedy_gap_bound, q_values

# --- greedy_policy -------------------------------------------------------------------------------


@pytest.mark.parametrize("Q, expected", [
    ([[1000.0 - 5e-10, 1000.0]], [0]),     # max|best| = 1000: ties within 1e-12 * 1000 = 1e-9 go to the lowest index
    ([[1000.0 - 2e-9, 1000.0]], [1]),
    ([[-0.5e-12, 0.0]], [0]),              # max|best| <= 1: within 1e-12
    ([[-1.5e-12, 0.0]], [1]),
    ([[0.7 - 0.5e-12, 0.7], [-2.0, -3.0]], [0, 0]),
    ([[5.0, 5.0, 5.0], [1.0, 2.0, 2.0]], [0, 1]),
])
def test_greedy_policy_breaks_round_off_ties_towards_the_lowest_index(Q, expected):
    policy = greedy_policy(np.array(Q))
    assert policy.dtype == np.int64 and policy.tolist() == expected


def test_greedy_policys_atol_is_inclusive():
    """An action exactly atol + round-off below the best still counts as tied."""
    slack = 0.5 + 1e-12  # atol + 1e-12 * max(1, |best| = 0)
    assert greedy_policy(np.array([[-slack, 0.0]]), atol=0.5).tolist() == [0]
    assert greedy_policy(np.array([[-0.6, 0.0]]), atol=0.5).tolist() == [1]


def test_greedy_policy_compares_a_float32_q_table_in_float64():
    """A float32 table (a learner's, say): 1 - 2**-24 is 6e-8 below the best, more than atol = 3e-8, so it is
    not tied, although 1 - 3e-8 rounds to it in float32."""
    Q = np.array([[1.0 - 2.0 ** -24, 1.0]], dtype=np.float32)
    assert greedy_policy(Q, atol=3e-8).tolist() == [1]
    assert greedy_policy(Q, atol=7e-8).tolist() == [0]


def test_greedy_policy_takes_q_as_any_table_of_numbers():
    """Q is converted to float64: exact Decimals (from a database, say) give the policy floats give."""
    Q = [[Decimal("0.1"), Decimal("0.3")], [Decimal("2"), Decimal("1")]]
    assert greedy_policy(Q).tolist() == [1, 0]
    assert greedy_policy([[1, 3], [2, 2]]).tolist() == [1, 0]  # Python ints


def test_greedy_policy_of_no_states_or_no_finite_value():
    empty = greedy_policy(np.zeros((0, 2)))
    assert empty.dtype == np.int64 and empty.shape == (0,)
    assert greedy_policy(np.full((2, 3), -np.inf)).tolist() == [0, 0]  # every action masked: the first


# --- greedy_gap_bound ------------------------------------------------------------------------------


def two_states() -> MDP:
    """gamma 1/2, deterministic moves. s0: action 0 stays earning 1, action 1 -> s1 earning 0.
    s1: action 0 stays earning 0, action 1 -> s0 earning 1/4. V* = (2, 5/4)."""
    P = sp.csr_array(np.array([[1.0, 0], [0, 1.0], [0, 1.0], [1.0, 0]]))
    return MDP(P, np.array([[1.0, 0.0], [0.0, 0.25]]), 0.5)


def test_greedy_gap_bound_is_singh_and_yees_bound_rounded_up():
    """V = (2, 1) is within 1/4 of V*; Q(V) = ((2, 1/2), (1/2, 5/4)). The policy (1, 1) falls short of the
    greedy one by delta = 3/2 in s0, so V* - V_pi <= (2 gamma 1/4 + 3/2) / (1 - gamma) = 3.5. In float64:
    g = gamma times the proved upper bound on the row sums stands for gamma, delta is widened by twice the
    backup's round-off, and the result is rounded up (by 4 units of round-off), never down."""
    mdp = two_states()
    V = np.array([2.0, 1.0])
    Q = q_values(mdp, V)
    np.testing.assert_array_equal(Q, [[2.0, 0.5], [0.5, 1.25]])
    policy = np.array([1, 1])
    gap = greedy_gap_bound(mdp, V, Q, policy, 0.25)
    assert gap == pytest.approx(3.5, rel=1e-14)
    g = mdp.gamma * mdp.row_sum_range[1]
    delta = 1.5 + 2.0 * backup_error(mdp, 2.0)
    formula = (2.0 * g * 0.25 + delta) / (1.0 - g)
    assert formula < gap <= formula * (1.0 + 1e-15)  # rounded up, never down
    V_star = policy_iteration(mdp).V
    np.testing.assert_allclose(V_star, [2.0, 1.25], rtol=1e-14)
    assert np.max(np.abs(V - V_star)) <= 0.25
    assert np.max(V_star - evaluate_policy(mdp, policy)) <= gap  # V_pi = (1/6, 1/3)


def test_greedy_gap_bound_of_the_greedy_policy_is_the_bound_term_alone():
    mdp = two_states()
    V = np.array([2.0, 1.0])
    Q = q_values(mdp, V)
    gap = greedy_gap_bound(mdp, V, Q, np.array([0, 1]), 0.25)  # greedy: delta is round-off only
    assert gap == pytest.approx(2 * 0.5 * 0.25 / (1 - 0.5), rel=1e-13)
    assert gap > 0.5
