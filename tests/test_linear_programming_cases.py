"""marl.mdp.linear_programming on small hand-made cases: what its result says about itself (method,
converged, simplex iterations, residual), masked actions left out of the LP, zero-reward end components
at gamma = 1, the time limit, and the error it raises when HiGHS fails (issue 31): its wording, at
gamma < 1 and at gamma = 1, with and without a time limit."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
import scipy.sparse as sp

from marl.mdp import MDP, linear_programming, policy_iteration, random_mdp
from mdp_cases import three_states

HEAD = "linear_programming: HiGHS did not solve the LP ("
ADVICE = ("), too large or too badly conditioned for the LP's 1e-10 tolerances; use policy_iteration "
          "(exact sparse solves, a certified bound) or value_iteration instead, or shift the rewards by a "
          "constant (R - c leaves the optimal policy unchanged and V* lower by c / (1 - gamma))")


def beyond_highs(time_limit=None) -> RuntimeError:
    """The LP of issue 31: values of 1e12 at gamma = 0.999999 (the case tests/test_mdp.py pins too)."""
    base = random_mdp(100, 3, 3, gamma=0.999999, seed=11)
    with pytest.raises(RuntimeError) as error:
        linear_programming(MDP(base.P, base.R * 1e3 + 1e6, base.gamma), time_limit=time_limit)
    return error.value


def leaky(leak: float = 1e-9, S: int = 10) -> MDP:
    """gamma = 1, rewards in [0.5, 0.6], and every move ends in the terminal state S only with
    probability ``leak``: values of about 0.55 / leak, as ill-conditioned as gamma = 1 - leak."""
    base = random_mdp(S, 3, 3, gamma=0.5, seed=11)
    P = base.P.toarray()
    P = np.vstack([np.hstack([P * (1.0 - leak), np.full((3 * S, 1), leak)]), np.zeros((3, S + 1))])
    R = np.vstack([base.R * 0.1 + 0.5, np.zeros((1, 3))])
    terminal = np.arange(S + 1) == S
    return MDP(sp.csr_array(P), R, 1.0, terminal)


# --- the result ----------------------------------------------------------------------------------


def test_a_discounted_lp_result_names_its_method_counts_simplex_iterations_and_is_converged():
    mdp = random_mdp(30, 3, 3, gamma=0.9, seed=1, reward_range=(-1.0, 1.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # HiGHS takes every option it is given: no "unrecognized options" warning
        result = linear_programming(mdp)
    exact = policy_iteration(mdp)
    assert result.method == "linear_programming"
    assert result.converged is True
    assert isinstance(result.iterations, int) and result.iterations > 0  # the simplex iterations HiGHS reports
    TV = result.Q.max(axis=1)
    assert result.residual == float(np.max(np.abs(TV - result.V)))  # max|T V - V| of its values, as documented
    assert 0.0 < result.residual <= 1e-9
    assert result.V.dtype == np.float64 and result.error_bound <= 1e-9
    assert np.max(np.abs(result.V - exact.V)) <= result.error_bound + exact.error_bound
    assert result.guarantee.startswith("linear_programming: max|V - V*| <= ")


def test_a_gamma_1_lp_reports_the_bellman_residual_of_its_values():
    P = np.zeros((3, 2, 3))
    P[0, 0, 1] = P[0, 1, 2] = 1.0  # state 0: a0 to 1 (cost 1), a1 to the goal 2 (cost 3)
    P[1, 0, 2] = P[1, 1, 0] = 1.0  # state 1: a0 to the goal (cost 1), a1 back to 0 (cost 1)
    R = np.array([[-1.0, -3.0], [-1.0, -1.0], [0.0, 0.0]])
    mdp = MDP(sp.csr_array(P.reshape(6, 3)), R, 1.0, terminal=np.array([False, False, True]))
    result = linear_programming(mdp)
    np.testing.assert_allclose(result.V, [-2.0, -1.0, 0.0], atol=1e-9)
    np.testing.assert_array_equal(result.policy[:2], [0, 0])
    TV = np.where(mdp.terminal, 0.0, result.Q.max(axis=1))
    assert result.residual == pytest.approx(float(np.max(np.abs(TV - result.V))), abs=1e-12)
    assert result.residual <= 1e-9 and result.method == "linear_programming" and result.converged is True


def test_a_masked_action_puts_no_constraint_on_its_state():
    """A masked action's reward is stored as 0; were its row in the LP, V(s) >= 0 would hold where V* < 0."""
    P = np.zeros((2, 2, 2))
    P[0, 0, 1] = 1.0  # state 0: a0 to state 1 (reward -1); a1 masked
    P[1, 0, 1] = P[1, 1, 1] = 1.0  # state 1: both actions stay (rewards -1 and -2)
    mask = np.array([[True, False], [True, True]])
    mdp = MDP(sp.csr_array(P.reshape(4, 2)), np.array([[-1.0, 5.0], [-1.0, -2.0]]), 0.5, action_mask=mask)
    result = linear_programming(mdp)
    np.testing.assert_allclose(result.V, [-2.0, -2.0], atol=1e-9)  # V(1) = -1 / (1 - 0.5), V(0) = -1 + 0.5 V(1)
    np.testing.assert_array_equal(result.policy, [0, 0])
    assert np.isneginf(result.Q[0, 1])


def test_a_zero_reward_end_component_shares_one_value_in_the_lp():
    P = np.zeros((4, 2, 4))
    P[0, 0, 1] = P[1, 0, 2] = P[2, 0, 0] = 1.0  # a0: the zero-reward cycle 0 -> 1 -> 2 -> 0
    P[0, 1, 3] = P[1, 1, 3] = P[2, 1, 3] = 1.0  # a1: to the goal 3, at costs 2, 1 and 5
    R = np.array([[0.0, -2.0], [0.0, -1.0], [0.0, -5.0], [10.0, 10.0]])  # the goal is worth 10
    mdp = MDP(sp.csr_array(P.reshape(8, 4)), R, 1.0, terminal=np.arange(4) == 3)
    result = linear_programming(mdp)
    np.testing.assert_allclose(result.V, [9.0, 9.0, 9.0, 10.0], atol=1e-9)  # walk to 1 for free, exit at cost 1
    np.testing.assert_array_equal(result.policy[:3], [0, 1, 0])
    assert result.error_bound <= 1e-9


# --- the time limit ------------------------------------------------------------------------------


def test_running_out_of_time_is_a_runtime_error_naming_the_limit():
    mdp = random_mdp(2000, 4, 3, gamma=0.99, seed=3)
    with pytest.raises(RuntimeError) as error:
        linear_programming(mdp, time_limit=0.0)
    message = str(error.value)
    assert message.startswith(HEAD)
    assert message.endswith("): it ran past time_limit=0 s; give more time, or use policy_iteration")


def test_a_generous_time_limit_changes_nothing():
    mdp = three_states()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        timed = linear_programming(mdp, time_limit=60)
    np.testing.assert_array_equal(timed.V, linear_programming(mdp).V)


# --- when HiGHS fails ----------------------------------------------------------------------------


def test_a_failed_discounted_lp_names_scale_conditioning_and_the_solvers_that_serve_instead():
    message = str(beyond_highs())
    assert message.startswith(HEAD)
    assert message.endswith(": the values reach about 1e+12 (max|R| = 1e+06, 1 / (1 - gamma) = 1e+06" + ADVICE)


def test_a_failure_within_the_time_limit_is_blamed_on_scale_not_time():
    message = str(beyond_highs(time_limit=600))
    assert "time_limit" not in message
    assert message.endswith(": the values reach about 1e+12 (max|R| = 1e+06, 1 / (1 - gamma) = 1e+06" + ADVICE)


def test_a_failed_lp_at_gamma_1_quotes_max_r_times_the_steps_to_an_exit_and_no_shift():
    """At gamma = 1 there is no 1 / (1 - gamma) to quote, and no scale before the solve: the values are
    max|R| times the expected steps to an exit (here 1e9 steps, values ~6e8 from rewards below 1). The
    message says so, and does not advise a reward shift (at gamma = 1 it can change the optimal policy)."""
    mdp = leaky()
    with pytest.raises(RuntimeError) as error:
        linear_programming(mdp)
    message = str(error.value)
    reward = float(np.abs(mdp.R).max())
    assert reward < 1.0
    assert message.startswith(HEAD)
    assert message.endswith(f"): at gamma = 1 the values reach max|R| = {reward:.3g} times the expected steps to a terminal "
                            "state, large where an exit is unlikely and badly conditioned for the LP's 1e-10 tolerances; "
                            "use policy_iteration (exact sparse solves, a certified bound) or value_iteration instead")
    assert "1 / (1 - gamma)" not in message and "shift" not in message
