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
