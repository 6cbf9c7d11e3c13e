"""marl.mdp.finite_horizon: backward induction by hand, every field of its result, final values, the
error bound accumulated stage by stage, and the horizon and final values it refuses."""

from __future__ import annotations

import numpy as np
import pytest

from marl.mdp import MDP, finite_horizon
from marl.mdp.backup import backup_error
from mdp_cases import two_state

def test_finite_horizon_matches_a_hand_computed_two_state_case():
    # Stay earns 1 in s0 and 3 in s1; moving earns 0. V3 = 0.
    # t=2: s0 max(1, 0) = 1 (stay), s1 max(3, 0) = 3.  t=1: s0 max(1+1, 0+3) = 3 (move), s1 max(3+3, 0+1) = 6.
    # t=0: s0 max(1+3, 0+6) = 6 (move), s1 max(3+6, 0+3) = 9.
    result = finite_horizon(two_state(), 3)
    np.testing.assert_allclose(result.V, [[6, 9], [3, 6], [1, 3], [0, 0]])
    np.testing.assert_array_equal(result.policy, [[1, 0], [1, 0], [0, 0]])  # not stationary: s0 stays at the end
    assert result.Q.shape == (3, 2, 2) and result.error_bound < 1e-13
    with pytest.raises(ValueError, match="horizon: must be a positive integer"):
        finite_horizon(two_state(), 0)


def test_finite_horizon_discounts_a_hand_computed_case():
    # two_state at gamma = 0.4, V3 = 0. t=2: s0 max(1, 0) = 1 (stay), s1 max(3, 0) = 3 (stay).
    # t=1: s0 max(1 + 0.4*1, 0 + 0.4*3) = max(1.4, 1.2) = 1.4 (stay), s1 max(3 + 1.2, 0 + 0.4) = 4.2.
    # t=0: s0 max(1 + 0.4*1.4, 0 + 0.4*4.2) = max(1.56, 1.68) = 1.68 (move), s1 max(3 + 1.68, 0.56) = 4.68.
    # (At gamma = 1, s0 moves at t = 1 as well: the discount changes the policy.)
    mdp = two_state()
    mdp = MDP(mdp.P, mdp.R, 0.4)
    result = finite_horizon(mdp, 3)
    np.testing.assert_allclose(result.V, [[1.68, 4.68], [1.4, 4.2], [1, 3], [0, 0]], rtol=0, atol=1e-14)
    np.testing.assert_array_equal(result.policy, [[1, 0], [0, 0], [0, 0]])
    np.testing.assert_allclose(result.Q[0], [[1.56, 1.68], [4.68, 0.56]], rtol=0, atol=1e-14)


def test_finite_horizon_result_fields_and_final_values():
    # V[3] = (10, 0): t=2: s0 max(1+10, 0+0) = 11 (stay), s1 max(3+0, 0+10) = 10 (move).
    result = finite_horizon(two_state(), 3, final_values=[10, 0])
    np.testing.assert_array_equal(result.V[3], [10, 0])
    np.testing.assert_allclose(result.V[2], [11, 10])
    np.testing.assert_array_equal(result.policy[2], [0, 1])
    assert result.V.dtype == np.float64 and result.policy.dtype == np.int64
    assert result.iterations == 3 and result.method == "finite_horizon" and result.converged is True
    assert result.residual == 0.0 and result.policy_gap == 0.0 and result.history == []
    assert "backward induction over 3 stages" in result.guarantee
    assert f"{result.error_bound:.3g}" in result.guarantee
    # an integer list of final values is read as floats, not truncated
    half = finite_horizon(two_state(), 1, final_values=np.array([0.5, 0.25]))
    np.testing.assert_allclose(half.V[0], [1.5, 3.25])


def test_finite_horizon_error_bound_accumulates_each_stage_backup_error():
    mdp = MDP.from_arrays(np.array([[[0.1, 0.9], [0.7, 0.3]], [[0.3, 0.7], [0.2, 0.8]]]),
                          np.array([[0.3, 1.1], [2.7, -0.4]]), 0.9)
    result = finite_horizon(mdp, 40)
    growth = max(1.0, mdp.gamma * mdp.row_sum_range[1])
    bound = 0.0
    for t in range(39, -1, -1):
        bound = bound * growth + backup_error(mdp, float(np.abs(result.V[t + 1]).max()))
    assert result.error_bound == pytest.approx(bound, rel=1e-12, abs=0.0)
    assert 0.0 < result.error_bound < 40 * backup_error(mdp, float(np.abs(result.V).max()))
    # the bound scales with the values: a millionth of the rewards, a millionth of the bound
    small = MDP.from_arrays(mdp.to_arrays(dense=True)[0], mdp.R * 1e-6, 0.9)
    assert finite_horizon(small, 40).error_bound == pytest.approx(result.error_bound * 1e-6, rel=1e-6, abs=0.0)


@pytest.mark.parametrize("horizon", [0, -1, 2.0, True, "3"])
def test_finite_horizon_rejects_a_horizon_that_is_not_a_positive_integer(horizon):
    with pytest.raises(ValueError, match=rf"horizon: must be a positive integer number of stages, got {horizon!r}"):
        finite_horizon(two_state(), horizon)


def test_finite_horizon_takes_one_stage_and_numpy_integers():
    np.testing.assert_allclose(finite_horizon(two_state(), 1).V, [[1, 3], [0, 0]])
    assert finite_horizon(two_state(), np.int64(2)).V.shape == (3, 2)


@pytest.mark.parametrize("final", [[1.0], [1.0, 2.0, 3.0], [0.0, np.inf], [np.nan, 0.0]])
def test_finite_horizon_rejects_bad_final_values(final):
    with pytest.raises(ValueError, match=r"final_values: must be a finite array of shape \(2,\), got \("):
        finite_horizon(two_state(), 2, final_values=final)
