"""What an MDP stores of its inputs: R as float64 whatever it was given as (integers, float32), and
P without the explicit zeros a sparse input may carry (they would count as successors: the
longest backup sum, the state graph's edges)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from marl.mdp import MDP


def two_state_chain(P: sp.csr_array, R) -> MDP:
    return MDP(P, R, 0.9, terminal=np.array([False, True]))


def test_integer_and_float32_rewards_are_stored_as_float64():
    P = sp.csr_array(np.array([[0.0, 1.0], [0.0, 0.0]]))
    for R in (np.array([[3], [1]]), np.array([[0.1], [1.0]], dtype=np.float32), [[2], [5]]):
        mdp = two_state_chain(P, R)
        assert mdp.R.dtype == np.float64
        np.testing.assert_array_equal(mdp.R, np.asarray(R, dtype=np.float64))


def test_explicit_zeros_in_a_sparse_p_are_not_stored():
    # Row 0 goes to state 0 or 2 evenly and carries a stored zero in column 1
    data, indices, indptr = np.array([0.5, 0.0, 0.5]), np.array([0, 1, 2]), np.array([0, 3, 3, 3])
    P = sp.csr_array((data, indices, indptr), shape=(3, 3))
    assert P.nnz == 3 and not (P.data == 1).any()  # a stored zero, and no entry equal to 1
    mdp = MDP(P, np.zeros((3, 1)), 0.9, terminal=np.array([False, True, True]))
    assert mdp.P.nnz == 2 and (mdp.P.data != 0).all()
    assert mdp.max_row_nnz == 2
    np.testing.assert_array_equal(mdp.P.indices, [0, 2])
