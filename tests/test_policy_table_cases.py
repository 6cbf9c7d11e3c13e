"""marl.mdp.evaluate.policy_table pinned on a hand-made MDP: the (P_pi, R_pi) of a deterministic and of
a stochastic policy entry by entry (a terminal state earns its own largest reward, not the MDP's),
stochastic tables of any float dtype, the state a masked-action error names; evaluate_policy's
``method="iterative"`` and its ``tol`` (the midpoint of MacQueen's box after the sweeps the tol
needs, by hand); MDP.check_policy's int64 result (no copy of an int64 policy)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from marl.mdp import MDP, evaluate_policy
from marl.mdp.evaluate import policy_table


def two_and_an_end(action_mask=None) -> MDP:
    """States "a", "b" and the terminal "end" (rewards 2 and 5: worth 5); actions "go" and "mix".
    a: action 0 -> b, action 1 -> a or end (1/2 each); rewards 1, -1.
    b: action 0 -> end, action 1 -> a (1/4) or b (3/4); rewards 0.5, 7 (the MDP's largest reward).
    Every number is dyadic, so every product and sum below is exact."""
    P = np.array([[0, 1, 0], [0.5, 0, 0.5],
                  [0, 0, 1], [0.25, 0.75, 0],
                  [0, 0, 0], [0, 0, 0]])
    R = np.array([[1.0, -1.0], [0.5, 7.0], [2.0, 5.0]])
    return MDP(sp.csr_array(P), R, 0.9, np.array([False, False, True]), state_labels=["a", "b", "end"],
               action_labels=["go", "mix"], action_mask=action_mask)


# --- policy_table --------------------------------------------------------------------------------


@pytest.mark.parametrize("policy", [[1, 0, 0], [1, 0, 1]])
def test_policy_table_of_a_deterministic_policy_entry_by_entry(policy):
    """Row s of P_pi is P(. | s, pi(s)), R_pi(s) = R(s, pi(s)); the terminal state's row is empty and
    its reward its largest (5), whichever "action" the policy gives it."""
    P_pi, R_pi = policy_table(two_and_an_end(), np.array(policy))
    assert isinstance(P_pi, sp.csr_array) and P_pi.shape == (3, 3)
    np.testing.assert_array_equal(P_pi.toarray(), [[0.5, 0, 0.5], [0, 0, 1], [0, 0, 0]])
    assert R_pi.dtype == np.float64
    np.testing.assert_array_equal(R_pi, [-1.0, 0.5, 5.0])


def test_policy_table_of_a_stochastic_policy_entry_by_entry():
    """a: 1/4 of action 0, 3/4 of action 1; b: 1/2 each; the terminal's row is not used. R_pi(end) is
    the terminal's own largest reward 5, not the MDP's largest 7."""
    probs = np.array([[0.25, 0.75], [0.5, 0.5], [1.0, 0.0]])
    P_pi, R_pi = policy_table(two_and_an_end(), probs)
    assert isinstance(P_pi, sp.csr_array) and P_pi.shape == (3, 3)
    # a: 1/4 [0, 1, 0] + 3/4 [1/2, 0, 1/2];  b: 1/2 [0, 0, 1] + 1/2 [1/4, 3/4, 0]
    np.testing.assert_array_equal(P_pi.toarray(), [[0.375, 0.25, 0.375], [0.125, 0.375, 0.5], [0, 0, 0]])
    np.testing.assert_array_equal(R_pi, [0.25 * 1 + 0.75 * -1, 0.5 * 0.5 + 0.5 * 7, 5.0])


def test_a_stochastic_policy_puts_the_terminal_reward_into_its_value():
    mdp = two_and_an_end()
    probs = np.array([[0.0, 1.0], [1.0, 0.0], [0.5, 0.5]])  # the deterministic policy (1, 0, *) as a table
    # V(b) = 0.5 + 0.9 * 5; V(a) = -1 + 0.9 * (V(a) + 5) / 2
    Vb = 0.5 + 0.9 * 5
    Va = (-1 + 0.45 * 5) / (1 - 0.45)
    np.testing.assert_allclose(evaluate_policy(mdp, probs), [Va, Vb, 5.0], rtol=1e-13)
    np.testing.assert_allclose(evaluate_policy(mdp, np.array([1, 0, 0])), [Va, Vb, 5.0], rtol=1e-13)


@pytest.mark.parametrize("dtype", [np.float16, np.float32, np.float64, np.longdouble])
def test_policy_table_takes_a_stochastic_policy_of_any_float_dtype(dtype):
    """A table of probabilities from, say, a float32 network is read as float64 (halves and quarters
    are exact in every float dtype, so the table is the same)."""
    probs = np.array([[0.25, 0.75], [0.5, 0.5], [1.0, 0.0]])
    P_ref, R_ref = policy_table(two_and_an_end(), probs)
    P_pi, R_pi = policy_table(two_and_an_end(), probs.astype(dtype))
    np.testing.assert_array_equal(P_pi.toarray(), P_ref.toarray())
    np.testing.assert_array_equal(R_pi, R_ref)
    assert R_pi.dtype == np.float64


def test_a_masked_action_error_names_the_state_that_uses_it():
    """Only "b" forbids "mix"; "a" gives weight to both of its actions and is fine, so "b" is named."""
    mdp = two_and_an_end(action_mask=np.array([[True, True], [True, False], [True, True]]))
    with pytest.raises(ValueError) as error:
        policy_table(mdp, np.array([[0.5, 0.5], [0.75, 0.25], [1.0, 0.0]]))
    assert str(error.value) == "policy: state 'b' gives probability to an action its action_mask forbids"
    P_pi, R_pi = policy_table(mdp, np.array([[0.5, 0.5], [1.0, 0.0], [1.0, 0.0]]))  # without it: fine
    np.testing.assert_array_equal(R_pi, [0.0, 0.5, 5.0])


def test_a_row_sum_error_names_the_state_and_its_sum():
    with pytest.raises(ValueError) as error:
        policy_table(two_and_an_end(), np.array([[0.5, 0.5], [0.5, 0.25], [0.0, 0.0]]))
    assert str(error.value) == "policy: each state's probabilities must sum to 1; state 'b' sums to 0.75"


# --- evaluate_policy: the iterative method and its tol -------------------------------------------


def two_loops() -> MDP:
    """s0 stays earning 1, s1 stays earning 0, gamma 1/2: V = (2, 0); one action each."""
    return MDP(sp.csr_array(np.eye(2)), np.array([[1.0], [0.0]]), 0.5)


@pytest.mark.parametrize("tol, expected", [
    # one sweep from 0: T0 = (1, 0), d in [0, 1], k = 1: V in [T0 + 0, T0 + 1]; half-width 1/2 <= 0.3 * 2
    (0.3, [1.5, 0.5]),
    # 1/2 > 0.2 * 2, so a second sweep from (1.5, 0.5): T = (1.75, 0.25), d = (1/4, -1/4): midpoint T itself
    (0.2, [1.75, 0.25]),
])
def test_iterative_evaluation_stops_at_the_first_sweep_whose_proved_error_meets_tol(tol, expected):
    """tol is relative to the value scale max(1, max|R| / (1 - gamma)) = 2; the result is the midpoint
    of MacQueen's box (Puterman Thm 6.6.6), off the exact (2, 0) by its half-width."""
    V = evaluate_policy(two_loops(), np.array([0, 0]), method="iterative", tol=tol)
    np.testing.assert_allclose(V, expected, rtol=0, atol=1e-12)
    assert np.max(np.abs(V - [2.0, 0.0])) <= tol * 2.0
    np.testing.assert_allclose(evaluate_policy(two_loops(), np.array([0, 0]), method="direct"), [2.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(evaluate_policy(two_loops(), np.array([0, 0])), [2.0, 0.0], atol=1e-15)  # auto: direct


# --- MDP.check_policy -------------------------------------------------------------------------------


def test_check_policy_returns_an_int64_policy_itself_and_converts_other_integers():
    """An int64 policy is checked in place (a 10^6-state policy is not copied); other integer dtypes
    come back as a new int64 array with the same actions."""
    mdp = two_and_an_end()
    policy = np.array([1, 0, 1], dtype=np.int64)
    out = mdp.check_policy(policy)
    assert out.dtype == np.int64 and np.shares_memory(out, policy)
    small = np.array([1, 0, 1], dtype=np.int32)
    out = mdp.check_policy(small)
    assert out.dtype == np.int64 and out.tolist() == [1, 0, 1] and not np.shares_memory(out, small)
