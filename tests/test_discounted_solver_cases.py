"""marl.mdp's discounted iterative solvers on small hand-made cases: value iteration's V0 (checked, used,
converted to float64) and the midpoint of MacQueen's box it returns; the sub-solution check of modified
policy iteration's start, the start's invariance to the scale of the rewards, MPI's inclusive tol and its
warning's stack level; relative value iteration's bound, widened by rows that sum to 1 only within
ROW_SUM_TOL, and its warning's stack level."""

from __future__ import annotations

from decimal import Decimal

import numpy as np
import pytest
import scipy.sparse as sp

from marl.mdp import MDP, grid_maze, modified_policy_iteration, policy_iteration, relative_value_iteration, value_iteration
from marl.mdp.backup import midpoint
from marl.mdp.model import UNIT
from marl.mdp.discounted import is_sub_solution
from marl.warnings import MarlWarning
from mdp_cases import three_states

# --- value iteration: V0 and the midpoint -------------------------------------------------------


def test_value_iteration_refuses_a_v0_of_the_wrong_shape_naming_it():
    with pytest.raises(ValueError) as error:
        value_iteration(three_states(), V0=np.zeros(2))
    assert str(error.value) == "V0: must have shape (3,), got (2,)"


def test_value_iteration_started_at_v_star_stops_after_one_sweep():
    mdp = three_states()
    exact = policy_iteration(mdp).V
    warm = value_iteration(mdp, tol=1e-9, V0=exact)
    assert warm.iterations == 1 and warm.converged is True
    assert value_iteration(mdp, tol=1e-9).iterations > 5  # from V0 = 0 it takes more sweeps
    assert np.max(np.abs(warm.V - exact)) <= warm.error_bound <= 1e-9


def test_value_iteration_takes_v0_as_any_sequence_of_numbers():
    """V0 is converted to float64: exact Decimals (say, from a database) start it exactly like floats."""
    mdp = three_states()
    start = [0.25, -1.5, 3.0]
    with pytest.warns(MarlWarning):
        floats = value_iteration(mdp, tol=1e-9, max_iter=3, V0=start)
    with pytest.warns(MarlWarning):
        decimals = value_iteration(mdp, tol=1e-9, max_iter=3, V0=[Decimal(str(v)) for v in start])
    np.testing.assert_array_equal(decimals.V, floats.V)
    assert decimals.history == floats.history


def test_value_iteration_out_of_sweeps_returns_the_midpoint_of_macqueens_box():
    """One Jacobi sweep from 0: d = T0 - 0 = max R; V* lies in [T0 + k min d, T0 + k max d] with
    k = gamma / (1 - gamma) (rows sum to 1), and the result is that box's midpoint, its half-width the bound."""
    mdp = three_states()  # gamma = 0.9, no terminal states
    with pytest.warns(MarlWarning):
        result = value_iteration(mdp, tol=1e-9, max_iter=1)
    d = mdp.R.max(axis=1)  # T 0 = max_a R(s, a) = (0.3, 0.2, 0.45)
    k = 0.9 / (1 - 0.9)
    lower, upper = d + k * d.min(), d + k * d.max()
    np.testing.assert_allclose(result.V, (lower + upper) / 2, rtol=0, atol=1e-12)
    assert result.history == [pytest.approx((upper - lower).max() / 2, rel=1e-9)]
    assert np.max(np.abs(result.V - policy_iteration(mdp).V)) <= result.error_bound


def test_the_midpoint_of_a_box_and_its_proved_half_width():
    mid, half = midpoint(np.array([0.0, 1.0]), np.array([2.0, 5.0]))
    np.testing.assert_array_equal(mid, [1.0, 3.0])
    assert half == 2.0 + UNIT * 3.0  # the widest half-width, plus the rounding of the midpoint
    mid, half = midpoint(np.zeros(0), np.zeros(0))  # an empty box (no states): nothing to be far from
    assert mid.shape == (0,) and half == 0.0


# --- modified policy iteration --------------------------------------------------------------------


def zero_rewards() -> MDP:
    """Two states, one action each, swapping places; every reward 0 (so T V = gamma P V, computed exactly)."""
    P = sp.csr_array(np.array([[0.0, 1.0], [1.0, 0.0]]))
    return MDP(P, np.zeros((2, 1)), 0.5)


def test_a_fixed_point_is_a_sub_solution():
    mdp = zero_rewards()
    assert is_sub_solution(mdp, np.zeros(2), np.zeros(2)) is True  # T V = V exactly: T V >= V holds


def test_a_backup_that_rises_in_one_state_and_stays_in_the_other_is_a_sub_solution():
    assert is_sub_solution(zero_rewards(), np.zeros(2), np.array([0.0, 1.0])) is True


def test_a_backup_that_falls_by_more_than_its_round_off_is_not_a_sub_solution():
    """With zero rewards and V = 0 the backup is exact: a fall of 1e-20 is not round-off (the slack scales
    with |V| and |T V - V|, not with 1)."""
    assert is_sub_solution(zero_rewards(), np.zeros(2), np.array([-1e-20, 0.0])) is False


def test_the_best_first_start_does_not_depend_on_the_scale_of_the_rewards():
    """Rewards times 2**-70 (an exact scaling in float64): the same states are raised and every value
    scales exactly, since the rises the pass leaves out scale with the values, not with 1."""
    base = grid_maze(60, gamma=0.95, seed=2)
    scale = 2.0**-70
    small = MDP(base.P, base.R * scale, base.gamma, base.terminal)
    ref = modified_policy_iteration(base, tol=1e-8, start="best-first")
    tiny = modified_policy_iteration(small, tol=1e-8 * scale, start="best-first")
    note = ref.guarantee.split("; ")[-1]
    assert note.startswith("started best-first (") and int(note.split("(")[1].split()[0]) > 0  # e.g. "(38 states raised, ..."
    assert tiny.guarantee.split("; ")[-1] == note
    np.testing.assert_array_equal(tiny.V, ref.V * scale)
    assert tiny.iterations == ref.iterations


def test_modified_policy_iteration_stops_when_its_bound_equals_tol():
    """tol is inclusive: a first bound exactly equal to tol stops MPI after its first backup."""
    mdp = three_states()
    with pytest.warns(MarlWarning):
        first = modified_policy_iteration(mdp, tol=1e-9, max_iter=1, start="lower")
    bound = first.history[0]
    result = modified_policy_iteration(mdp, tol=bound, start="lower")
    assert result.converged is True and result.iterations == 1 and result.history == [bound]


def test_modified_policy_iterations_warning_points_at_the_callers_line():
    with pytest.warns(MarlWarning) as record:
        modified_policy_iteration(three_states(), tol=1e-9, max_iter=1)
    assert record[0].filename == __file__


# --- relative value iteration -------------------------------------------------------------------


def rounded_rows(delta: float) -> MDP:
    """Two states, one action; state 0 earns 0, state 1 earns 100, each moves on w.p. 0.5; the row of
    state 0 sums to 1 + delta (probabilities rounded to about 9 digits, within ROW_SUM_TOL = 1e-9)."""
    P = sp.csr_array(np.array([[0.5, 0.5 + delta], [0.5, 0.5]]))
    return MDP(P, np.array([[0.0], [100.0]]), 1.0)


@pytest.mark.parametrize("delta", [-5e-10, 5e-10])
def test_relative_value_iterations_bound_includes_the_row_sum_defect(delta):
    """The gain bracket is widened by |row sum - 1| * max|h| (~5e-8 here): a tol of 1e-9 is never reached."""
    mdp = rounded_rows(delta)
    with pytest.warns(MarlWarning):
        result = relative_value_iteration(mdp, tol=1e-9, max_iter=200)
    assert result.converged is False
    assert np.max(np.abs(result.V)) > 40.0  # the bias: h(1) - h(0) = 100 (mixing in one step at rate 1/2)
    assert result.error_bound >= abs(delta) * np.max(np.abs(result.V))
    assert result.gain == pytest.approx(50.0, abs=1e-6)


def test_relative_value_iterations_warning_points_at_the_callers_line():
    with pytest.warns(MarlWarning) as record:
        relative_value_iteration(three_states(), tol=1e-12, max_iter=2)
    assert record[0].filename == __file__
