"""Interval iteration (gamma = 1) pinned on small hand-made MDPs whose answers are known exactly:
the fields of its result, its stopping rules (tol, max_iter, the 50-sweep policy shortcut), its
warning, its start (U0 = max(0, best terminal reward), L0 from a proper policy), and
``total_reward_bound`` / ``_verified_upper`` / ``_policy_bounds``, the certificates built on it."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
import scipy.sparse as sp

from marl.mdp import MDP, bellman_error_bound, end_components, gambler, value_iteration
from marl.mdp.backup import backup_error
from marl.mdp.model import UNIT
from marl.mdp.structure import _defect, _policy_bounds, _verified_upper, interval_iteration, total_reward_bound
from marl.warnings import MarlWarning


def rows_mdp(rows: dict, R, terminal) -> MDP:
    """A gamma = 1 MDP from ``{(s, a): {s': p}}`` (rows not listed are empty)."""
    R = np.asarray(R, dtype=float)
    S, A = R.shape
    r, c, v = [], [], []
    for (s, a), succ in rows.items():
        for t, p in succ.items():
            r.append(s * A + a)
            c.append(t)
            v.append(p)
    return MDP(sp.csr_array((v, (r, c)), shape=(S * A, S)), R, 1.0, np.array(terminal, dtype=bool))


def chain(n: int, cost: float = 1.0) -> MDP:
    """s0 -> s1 -> ... -> s_n (terminal, worth 0), one action costing ``cost`` a step: V*(s) = -(n - s) cost."""
    return rows_mdp({(s, 0): {s + 1: 1.0} for s in range(n)}, [[-cost]] * n + [[0.0]], [False] * n + [True])


def slow_exit(p: float, with_chain: bool = False) -> MDP:
    """State 0: a0 steps to terminal 1 (worth -2); a1 stays with probability p and otherwise reaches
    terminal 2 (worth -1); both rewards 0. V*(0) = -1 (a1), and interval iteration's bounds close on it
    geometrically: U from 0 and L from -2 (the proper policy's a0), the width 2 p^k after k sweeps.
    ``with_chain``: also 3 -> 4 -> 5 (terminal, worth 0) costing 5 a step, whose width is 5 after one
    sweep and 0 after two."""
    rows = {(0, 0): {1: 1.0}, (0, 1): {0: p, 2: 1.0 - p}}
    R = [[0, 0], [-2, -2], [-1, -1]]
    terminal = [False, True, True]
    if with_chain:
        rows.update({(3, 0): {4: 1.0}, (3, 1): {4: 1.0}, (4, 0): {5: 1.0}, (4, 1): {5: 1.0}})
        R += [[-5, -5], [-5, -5], [0, 0]]
        terminal += [False, False, True]
    return rows_mdp(rows, R, terminal)


SLOW_V_STAR = np.array([-1.0, -2.0, -1.0])


def quiet_value_iteration(mdp, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("error", MarlWarning)
        return value_iteration(mdp, **kwargs)


# --- the result on a chain whose values are exact in float64 --------------------------------------


def test_a_chain_is_bracketed_sweep_by_sweep_from_an_upper_start_of_zero():
    """Costs of 1 a step to a terminal worth 0: U starts at max(0, 0) = 0 and falls by one state a
    sweep, L starts at the (exact) proper policy's value, so the half-width is (n - k) / 2 after k sweeps."""
    mdp = chain(3)
    result = quiet_value_iteration(mdp, tol=1e-12)
    exact = np.array([-3.0, -2.0, -1.0, 0.0])
    np.testing.assert_array_equal(result.V, exact)
    assert result.iterations == 3 and result.converged is True
    assert len(result.history) == 3 and all(isinstance(h, float) for h in result.history)
    np.testing.assert_allclose(result.history[:2], [1.0, 0.5], rtol=0, atol=1e-12)
    assert 0.0 < result.history[2] <= 1e-12
    assert np.max(np.abs(result.V - exact)) <= result.error_bound <= 1e-12
    assert result.method == "value_iteration"
    np.testing.assert_array_equal(result.policy, [0, 0, 0, 0])
    np.testing.assert_allclose(result.Q[:3, 0], exact[:3], rtol=0, atol=1e-12)


def test_a_result_carries_its_residual_and_its_guarantee_in_words():
    mdp = chain(3)
    result = quiet_value_iteration(mdp, tol=1e-12)
    assert isinstance(result.residual, float) and 0.0 <= result.residual <= 1e-12  # max|T'V - V| at V = V*
    assert isinstance(result.policy_gap, float) and 0.0 <= result.policy_gap <= 1e-12
    assert result.guarantee == (
        f"interval iteration (gamma = 1): max|V - V*| <= {result.error_bound:.3g} (proved, float64 round-off "
        f"included); the returned policy is within {result.policy_gap:.3g} of optimal in every state; "
        f"0 zero-reward end components collapsed"
    )


def test_the_policy_gap_covers_the_policys_own_proof():
    """policy_gap = max(U - (V_pi - b_pi)): on the chain the returned policy is optimal (V_pi = V* exactly),
    so the gap is the distance from the upper bound to the policy's proved lower bound, at least the
    error bound's upper half."""
    mdp = chain(3)
    result = quiet_value_iteration(mdp, tol=1e-12)
    assert result.error_bound <= result.policy_gap <= 1e-12


def test_a_goal_problem_proves_its_policy_optimal():
    """The gambler with goal 10 (values in [0, 1]): the policy gap is a few rounding units, and the
    policy's values, solved independently, are within it of V."""
    mdp = gambler(0.4, 10)
    result = quiet_value_iteration(mdp, tol=1e-12)
    assert result.converged and 0.0 <= result.policy_gap <= 1e-9
    S = mdp.n_states
    M, b = np.eye(S), np.zeros(S)
    b[10] = 1.0
    for s in range(1, 10):
        stake = result.policy[s] + 1
        M[s, s + stake] -= 0.4
        M[s, s - stake] -= 0.6
    V_pi = np.linalg.solve(M, b)
    assert np.max(result.V - V_pi) <= result.policy_gap + result.error_bound + 1e-15


def test_the_upper_start_is_zero_when_every_terminal_loses():
    """U0 = max(0, best terminal reward): with terminals worth -1 and 0 and costs elsewhere the first
    sweep's upper bound of the far state is -cost + 0, so the first half-width is (n - 1) cost / 2, not more."""
    mdp = chain(4, cost=0.5)
    result = quiet_value_iteration(mdp, tol=1e-12)
    np.testing.assert_allclose(result.history[0], 0.75, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(result.V, [-2.0, -1.5, -1.0, -0.5, 0.0])


# --- problems whose every value is exact --------------------------------------------------------


def test_a_zero_reward_loop_without_terminal_states_is_solved_exactly():
    """One state that stays forever at reward 0 (no terminal state at all): V* = 0, and every bound is
    exactly 0: nothing is rounded, so the error bound, the policy gap and the history are 0.0."""
    mdp = rows_mdp({(0, 0): {0: 1.0}}, [[0.0]], [False])
    assert end_components(mdp).n_mecs == 1
    result = quiet_value_iteration(mdp, tol=1e-12)
    np.testing.assert_array_equal(result.V, [0.0])
    assert result.iterations == 1 and result.converged
    assert result.error_bound == 0.0 and result.policy_gap == 0.0 and result.history == [0.0]
    assert result.residual == 0.0
    np.testing.assert_array_equal(result.policy, [0])


def test_terminal_states_alone_are_worth_their_rewards():
    mdp = MDP(sp.csr_array((2, 2)), np.array([[2.0], [-3.0]]), 1.0, np.array([True, True]))
    result = quiet_value_iteration(mdp, tol=1e-12)
    np.testing.assert_array_equal(result.V, [2.0, -3.0])
    assert result.converged and result.iterations == 1
    assert 0.0 <= result.error_bound <= 4 * UNIT * 3.0


# --- stopping: max_iter, the warning, tol ------------------------------------------------------------


def test_running_out_of_sweeps_warns_with_the_error_bound_reached():
    """Chain of 5, two sweeps: the half-width is (5 - 2) / 2 = 1.5, the result says not converged,
    and the MarlWarning (pointing at the caller of value_iteration) says where it stopped."""
    mdp = chain(5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = value_iteration(mdp, tol=1e-12, max_iter=2)
    assert result.converged is False and result.iterations == 2 and len(result.history) == 2
    mine = [w for w in caught if issubclass(w.category, MarlWarning)]
    assert len(mine) == 1 and len(caught) == 1
    assert str(mine[0].message) == "value_iteration: interval iteration stopped after 2 sweeps at error bound 1.5 (tol 1e-12)"
    assert mine[0].filename == __file__
    np.testing.assert_allclose(result.history, [2.0, 1.5], rtol=0, atol=1e-12)


def test_interval_iteration_warns_by_default_and_not_when_told_not_to():
    mdp = chain(5)
    with pytest.warns(MarlWarning, match="stopped after 3 sweeps"):
        interval_iteration(mdp, 1e-12, 3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = interval_iteration(mdp, 1e-12, 3, warn=False)
    assert result.converged is False and result.iterations == 3


def test_a_tol_equal_to_the_half_width_reached_counts_as_reached():
    """``max(U - L) <= 2 tol`` stops: rerun with tol set to the half-width a run ended at and it stops
    at the same sweep, converged (in the plain sweep and in the policy shortcut's branch)."""
    for mdp, tol in ((chain(3), 1e-12), (slow_exit(0.99), 1e-10)):
        first = quiet_value_iteration(mdp, tol=tol)
        again = quiet_value_iteration(mdp, tol=first.history[-1])
        assert again.converged and again.iterations == first.iterations
        np.testing.assert_array_equal(again.V, first.V)


# --- the 50-sweep policy shortcut -------------------------------------------------------------------


def test_a_width_that_does_not_halve_in_50_sweeps_is_closed_by_the_lower_bounds_greedy_policy():
    """slow_exit(0.99): the width 2 * 0.99^k has not halved by sweep 50 (0.99^49 > 1/2), so the greedy
    policy of L (a1, the optimal one) is evaluated and its bounds close the gap at sweep 50."""
    mdp = slow_exit(0.99)
    result = quiet_value_iteration(mdp, tol=1e-10)
    assert result.iterations == 50 and result.converged
    np.testing.assert_allclose(result.V, SLOW_V_STAR, rtol=0, atol=1e-10)
    assert np.max(np.abs(result.V - SLOW_V_STAR)) <= result.error_bound
    assert result.policy[0] == 1
    h = result.history
    assert len(h) == 50 and all(isinstance(x, float) for x in h)
    np.testing.assert_allclose(h[:2], [0.99, 0.99**2], rtol=1e-12)
    assert all(a >= b for a, b in zip(h, h[1:]))  # L only rises, U only falls
    # the last entry is the width after the shortcut, and the error bound is it plus one rounding of V
    assert 1e-12 < h[-1] <= 1e-10
    assert h[-1] <= result.error_bound <= h[-1] * (1 + 1e-9) + 2 * UNIT


def test_a_converged_result_never_claims_more_than_tol():
    """Tols between what the shortcut reaches at sweep 50 and a quarter of it: the run goes on past
    50 and, when it says converged, its last half-width is within tol."""
    mdp = slow_exit(0.99)
    reached = quiet_value_iteration(mdp, tol=1e-10).history[-1]
    for factor in (0.8, 0.5, 0.25):
        tol = reached * factor
        result = quiet_value_iteration(mdp, tol=tol)
        assert result.converged and result.iterations > 50
        assert result.history[-1] <= tol
        assert result.error_bound <= tol + 2 * UNIT
        assert np.max(np.abs(result.V - SLOW_V_STAR)) <= result.error_bound


def test_a_width_that_halves_every_50_sweeps_is_left_to_value_iteration():
    """slow_exit(0.98): 0.98^49 < 1/2, the width halves in time at every check, so no policy is
    evaluated and the run takes the ceil(log(tol) / log(0.98)) sweeps that 2 * 0.98^k <= 2 tol needs."""
    mdp = slow_exit(0.98)
    result = quiet_value_iteration(mdp, tol=1e-8)
    expected = math.ceil(math.log(1e-8) / math.log(0.98))
    assert abs(result.iterations - expected) <= 1
    assert result.converged and np.max(np.abs(result.V - SLOW_V_STAR)) <= result.error_bound <= 1e-8 + 2 * UNIT


def test_the_pace_of_the_first_50_sweeps_is_measured_from_the_first_sweep():
    """slow_exit(0.99) beside a chain: the width is 5 after sweep 1, 1.96 after sweep 2, 1.21 after
    sweep 50. Measured from sweep 1 it has halved (1.21 <= 2.5), so no shortcut at 50; from 50 to 100
    it has not (0.73 > 0.61), so the shortcut closes it at sweep 100."""
    mdp = slow_exit(0.99, with_chain=True)
    result = quiet_value_iteration(mdp, tol=1e-10)
    assert result.iterations == 100 and result.converged
    np.testing.assert_allclose(result.history[0], 2.5, rtol=1e-12)
    np.testing.assert_allclose(result.V, [-1.0, -2.0, -1.0, -10.0, -5.0, 0.0], rtol=0, atol=1e-10)


def test_small_values_are_certified_to_a_tol_at_their_own_scale():
    """Costs of 1e-3: the rounding allowance of a sweep scales with max(|L|, |U|) = 3e-3, not with 1,
    so a tol of 1e-17 (far below 1e-16, but 3e-15 of the values) is reached in the three sweeps the
    chain needs."""
    mdp = chain(3, cost=1e-3)
    result = quiet_value_iteration(mdp, tol=1e-17)
    assert result.converged and result.iterations == 3
    np.testing.assert_allclose(result.V, [-3e-3, -2e-3, -1e-3, 0.0], rtol=1e-14, atol=0)
    assert result.error_bound <= 1e-17 + 2 * UNIT * 3e-3


def test_a_lower_start_of_another_float_dtype_is_read_as_float64():
    """L0 given in long double (or as a list of ints): the bounds are float64 all the same."""
    mdp = chain(3)
    for L0 in (np.array([-3, -2, -1, 0], dtype=np.longdouble) - np.longdouble(1e-3), [-4, -3, -2, 0]):
        result = interval_iteration(mdp, 1e-12, 100, L0=L0)
        assert result.V.dtype == np.float64 and result.Q.dtype == np.float64
        assert result.converged
        np.testing.assert_array_equal(result.V, [-3.0, -2.0, -1.0, 0.0])


# --- rows that sum to 1 within ROW_SUM_TOL, not exactly ----------------------------------------------


def leaky() -> MDP:
    """s0 costs 1 and stays with probability 1/2 or ends in terminal s1 (worth -1) with 1/2 - 5e-10: the
    row sums to 1 - 5e-10 (within ROW_SUM_TOL). Taken as summing to 1, V*(s0) = -3; read as it is
    stored, -3 + 1e-9. Either way the defect (5e-10 a backup) must widen every proof."""
    return rows_mdp({(0, 0): {0: 0.5, 1: 0.5 - 5e-10}}, [[-1.0], [-1.0]], [False, True])


def test_a_row_sum_defect_widens_the_bracket_to_hold_both_readings():
    mdp = leaky()
    result = quiet_value_iteration(mdp, tol=1e-6)
    assert result.converged
    for v_star in (-3.0, -3.0 + 1e-9):
        assert abs(result.V[0] - v_star) <= result.error_bound
    assert result.error_bound >= 5e-10
    assert result.V[1] == -1.0


def test_a_candidate_upper_bound_below_v_star_is_refused_despite_the_row_sum_defect():
    """U(s0) = -3 - 1e-10 is below V* (-3): the float backup reads 4.5e-10 above it only because the
    row leaks 5e-10, which the check must add, not subtract."""
    mdp = leaky()
    ec = end_components(mdp)
    assert _defect(mdp) >= 5e-10
    assert _verified_upper(ec, np.array([-3.0 - 1e-10, -1.0]), np.array([-1.0])) is None
    assert _verified_upper(ec, np.array([-3.0 + 1e-7, -1.0]), np.array([-1.0])) is not None


def test_a_candidate_upper_bound_is_proved_at_the_scale_of_its_values():
    """V*(s0) = -1e-3 (one step costing 1e-3 to a terminal worth 0): a candidate 1e-17 above it is a
    super-solution by far more than the rounding of a backup of values of size 1e-3 (about 1e-18)."""
    mdp = chain(1, cost=1e-3)
    ec = end_components(mdp)
    U = np.array([-1e-3 + 1e-17, 0.0])
    verified = _verified_upper(ec, U, np.array([0.0]))
    assert verified is not None
    np.testing.assert_array_equal(verified, U)
    assert _verified_upper(ec, np.array([-1e-3, 0.0]), np.array([0.0])) is None  # equality is not enough


def test_the_exact_zero_value_of_a_zero_reward_loop_is_a_proved_upper_bound():
    """Nothing is rounded when every reward and value is 0: U = 0 passes the check T'U + E <= U exactly."""
    mdp = rows_mdp({(0, 0): {0: 1.0}}, [[0.0]], [False])
    verified = _verified_upper(end_components(mdp), np.zeros(1), np.zeros(0))
    assert verified is not None
    np.testing.assert_array_equal(verified, [0.0])


def test_a_policys_upper_candidate_margin_is_scaled_by_one_for_values_below_one():
    """``_policy_bounds`` on the chain s0 -> s1 -> s2 costing 0.5 a step (V_pi = (-1, -0.5, 0), exact):
    c = 8 * rounding(scale) + b with scale = max(1, max|V_pi|) = 1."""
    mdp = chain(2, cost=0.5)
    ec = end_components(mdp)
    choice = np.array([0, 1, 2])
    V, b = ec.evaluate(choice)
    np.testing.assert_array_equal(V, [-1.0, -0.5, 0.0])
    lower, upper = _policy_bounds(ec, choice)
    c = 8.0 * (backup_error(mdp, 1.0) + _defect(mdp) * 1.0) + b
    np.testing.assert_array_equal(lower, V - b)
    np.testing.assert_array_equal(upper, V + b + c * np.array([2.0, 1.0, 1.0]))


# --- total_reward_bound: started from V's greedy policy --------------------------------------------


def test_the_bound_of_v_star_is_proved_in_one_sweep_from_its_greedy_policy():
    """slow_exit(0.99): from U = 0 and the proper policy's L (a0, worth -2) one sweep leaves a width
    near 2; started from the certified value of V*'s greedy policy (a1) and its verified upper
    candidate, one sweep proves V* to 1e-10."""
    mdp = slow_exit(0.99)
    assert total_reward_bound(mdp, SLOW_V_STAR, max_iter=1) <= 1e-10
    assert total_reward_bound(mdp, SLOW_V_STAR) <= 1e-12


@pytest.mark.parametrize("case", ["slow", "chain"])
def test_the_bound_is_never_below_the_true_distance(case):
    """bellman_error_bound(V) >= max|V - V*| exactly, for V above and below V* (V* known exactly)."""
    mdp, v_star = (slow_exit(0.99), SLOW_V_STAR) if case == "slow" else (chain(3), np.array([-3.0, -2.0, -1.0, 0.0]))
    for delta in (1e-6, -1e-6, 1e-12, -1e-12, 0.25, -0.25):
        V = v_star.copy()
        V[0] += delta
        distance = float(np.max(np.abs(V - v_star)))
        bound = bellman_error_bound(mdp, V)
        assert distance <= bound <= distance + 1e-9, (delta, distance, bound)


def test_the_bound_of_exact_goal_probabilities_is_at_the_floor_of_1e_14():
    """The gambler with goal 20, V* solved independently (bold play, a dense linear system): values
    in [0, 1], so interval iteration runs down to a tol of 1e-14 and the bound is that tight (twice
    the floor is not reached)."""
    goal, p = 20, 0.4
    M, b = np.eye(goal + 1), np.zeros(goal + 1)
    b[goal] = 1.0
    for s in range(1, goal):
        stake = min(s, goal - s)
        M[s, s + stake] -= p
        M[s, s - stake] -= 1 - p
    v_star = np.linalg.solve(M, b)
    bound = bellman_error_bound(gambler(p, goal), v_star)
    assert 0.0 < bound <= 2e-14
