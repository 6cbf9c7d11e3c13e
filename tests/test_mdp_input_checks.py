"""The MDP's own reading of P (marl.mdp.model._canonical_transitions and MDP._check_rows) on hand-made
matrices: stored as float64 whatever the input dtype, duplicates summed and indices sorted (without
touching the caller's matrix), explicit zeros dropped, a canonical float64 P kept without a copy, the
[0, 1] range of a probability and the row-sum tolerance with their inclusive edges at ROW_SUM_TOL, and
the error messages word for word."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from marl.mdp import MDP, ROW_SUM_TOL


def three_rows(first_row) -> sp.csr_array:
    """Three states, one action: state 0's row is ``first_row``, state 1 moves to 2, state 2 stays."""
    return sp.csr_array(np.array([first_row, [0.0, 0.0, 1.0], [0.0, 0.0, 1.0]]))


R3 = np.array([[1.0], [2.0], [3.0]])


# --- dtype, duplicates, zeros, copies ---------------------------------------------------------------


@pytest.mark.parametrize("dtype", [np.float32, np.longdouble, np.int64, np.int8, np.bool_])
def test_P_of_any_real_dtype_is_stored_as_float64(dtype):
    """Quarters are exact in every float dtype and the integer and bool matrices are 0/1 ones, so only the
    dtype changes."""
    dense = np.array([[0.25, 0.75], [0.0, 1.0]]) if np.issubdtype(dtype, np.floating) else np.array([[0, 1], [1, 0]])
    mdp = MDP(sp.csr_array(dense.astype(dtype)), np.array([[1.0], [0.0]]), 0.5)
    assert mdp.P.dtype == np.float64
    np.testing.assert_array_equal(mdp.P.toarray(), dense)


def non_canonical() -> sp.csr_array:
    """State 0's row written as (1, 0.25), (0, 0.5), (1, 0.25): unsorted, column 1 twice."""
    P = sp.csr_array((np.array([0.25, 0.5, 0.25, 1.0]), np.array([1, 0, 1, 1]), np.array([0, 3, 4])), shape=(2, 2))
    assert not P.has_canonical_format
    return P


def test_duplicate_entries_are_summed_and_the_indices_sorted():
    P = non_canonical()
    mdp = MDP(P, np.array([[1.0], [0.0]]), 0.5)
    assert mdp.P.has_canonical_format
    assert mdp.P.indptr.tolist() == [0, 2, 3]
    assert mdp.P.indices.tolist() == [0, 1, 1]
    assert mdp.P.data.tolist() == [0.5, 0.5, 1.0]
    # the caller's matrix is left as it was
    assert P.indices.tolist() == [1, 0, 1, 1] and P.data.tolist() == [0.25, 0.5, 0.25, 1.0]


def test_a_canonical_float64_P_is_kept_without_a_copy():
    """A large P in canonical float64 CSR is not copied a second time (its arrays are the MDP's own)."""
    P = three_rows([0.0, 0.5, 0.5])
    assert P.has_canonical_format and P.dtype == np.float64
    mdp = MDP(P, R3, 0.5)
    assert np.shares_memory(mdp.P.data, P.data) and np.shares_memory(mdp.P.indices, P.indices)


def test_explicit_zeros_are_dropped_without_touching_the_callers_matrix():
    P = sp.csr_array((np.array([0.0, 1.0, 1.0, 0.0]), np.array([0, 1, 1, 0]), np.array([0, 2, 4])), shape=(2, 2))
    mdp = MDP(P, np.array([[1.0], [0.0]]), 0.5)
    assert mdp.P.nnz == 2 and mdp.max_row_nnz == 1
    np.testing.assert_array_equal(mdp.P.toarray(), [[0.0, 1.0], [0.0, 1.0]])
    assert P.nnz == 4


def test_explicit_zeros_in_the_empty_rows_of_terminal_states_are_dropped():
    """Every state terminal, P holding only stored zeros: nothing is left of them (the longest row, which
    sizes the round-off bounds, has 0 entries)."""
    P = sp.csr_array((np.zeros(3), np.array([0, 1, 1]), np.array([0, 2, 3])), shape=(2, 2))
    mdp = MDP(P, np.array([[1.0], [4.0]]), 0.5, terminal=np.array([True, True]))
    assert mdp.P.nnz == 0 and mdp.max_row_nnz == 0


# --- the range of a probability ---------------------------------------------------------------------


@pytest.mark.parametrize("first_row, message", [
    # a negative entry in a row that still sums to 1
    ([-0.5, 0.5, 1.0], "P: probabilities must lie in [0, 1], got values in [-0.5, 1]"),
    # an entry above 1 (and none below 0): refused as a probability, before any row sum is looked at
    ([0.0, 1.5, 0.0], "P: probabilities must lie in [0, 1], got values in [1, 1.5]"),
    ([0.0, 0.0, 2.5], "P: probabilities must lie in [0, 1], got values in [1, 2.5]"),
    ([-2 * ROW_SUM_TOL, 1.0, 0.0], "P: probabilities must lie in [0, 1], got values in [-2e-09, 1]"),
], ids=["negative", "above_one", "far_above_one", "just_below_zero"])
def test_a_probability_outside_zero_one_is_refused_with_its_range(first_row, message):
    with pytest.raises(ValueError) as error:
        MDP(three_rows(first_row), R3, 0.5)
    assert str(error.value) == message


def test_probabilities_within_row_sum_tol_of_zero_and_one_are_accepted():
    """The range [0, 1] is widened by ROW_SUM_TOL on both sides, edges included: -1e-9 and 1 + 1e-9
    (whose row sums to 1 within the tolerance) make a valid MDP."""
    mdp = MDP(three_rows([-ROW_SUM_TOL, 1.0 + ROW_SUM_TOL, 0.0]), R3, 0.5)
    assert mdp.P.data.min() == -ROW_SUM_TOL and mdp.P.data.max() == 1.0 + ROW_SUM_TOL


# --- row sums ---------------------------------------------------------------------------------------


def ends_with(terminal_row) -> sp.csr_array:
    """"start" moves to "end" (terminal) whose own row is ``terminal_row``."""
    return sp.csr_array(np.array([[0.0, 1.0], terminal_row]))


def test_a_terminal_row_summing_to_exactly_row_sum_tol_is_accepted():
    """|sum - 0| = ROW_SUM_TOL is within the tolerance (the test is ``> ROW_SUM_TOL``)."""
    mdp = MDP(ends_with([ROW_SUM_TOL, 0.0]), np.array([[1.0], [2.0]]), 0.5, np.array([False, True]),
              state_labels=["start", "end"], action_labels=["go"])
    assert mdp.P.nnz == 2


def test_a_terminal_row_beyond_row_sum_tol_is_refused_naming_state_action_and_sum():
    with pytest.raises(ValueError) as error:
        MDP(ends_with([2 * ROW_SUM_TOL, 0.0]), np.array([[1.0], [2.0]]), 0.5, np.array([False, True]),
            state_labels=["start", "end"], action_labels=["go"])
    assert str(error.value) == ("P: a terminal state's row must be empty (sum 0) within 1e-09; the row of state 'end', "
                                "action 'go' sums to 2e-09 (1 bad rows in all)")


def test_a_live_row_off_one_is_refused_with_the_count_of_bad_rows():
    P = sp.csr_array(np.array([[0.5, 0.25], [1.0, 0.0], [0.0, 0.0], [0.75, 0.0]]))
    with pytest.raises(ValueError) as error:
        MDP(P, np.zeros((2, 2)), 0.5, state_labels=["s", "t"], action_labels=["l", "r"])
    assert str(error.value) == ("P: rows must sum to 1 within 1e-09; the row of state 's', action 'l' sums to 0.75 "
                                "(3 bad rows in all)")
