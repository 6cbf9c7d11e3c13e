"""marl.mdp.policy_iteration on small hand-made cases: where it starts (``policy0``, used as given at
gamma < 1; zero-reward end components start at "stay" at gamma = 1), what one iteration returns (the
exact value of the start, converged=False), how it counts iterations, the methods it accepts and
honours (``"iterative"`` evaluates by sweeps, like evaluate_policy), a terminal state's value (its
largest reward, whatever action the start gives it), and the round-off threshold below which an
action does not replace the current one (10 * ROUNDOFF * max(1, max|V|))."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
import scipy.sparse as sp

from marl.mdp import MDP, evaluate_policy, policy_iteration, policy_q_values
from mdp_cases import three_states


def dense_mdp(P, R, terminal=None, gamma=0.9) -> MDP:
    """An MDP from a dense (S, A, S) array of transitions."""
    P = np.asarray(P, dtype=float)
    S, A, _ = P.shape
    term = None if terminal is None else np.asarray(terminal, dtype=bool)
    return MDP(sp.csr_array(P.reshape(S * A, S)), np.asarray(R, dtype=float), gamma, term)


# --- the start and one iteration (gamma < 1) ----------------------------------------------------


def test_policy_iteration_started_at_the_optimal_policy_stops_after_one_evaluation():
    mdp = three_states()
    optimal = policy_iteration(mdp)
    assert optimal.converged is True and optimal.policy.tolist() != [0, 0, 0]  # the start below uses action 1
    warm = policy_iteration(mdp, policy0=optimal.policy)
    assert warm.iterations == 1 and warm.converged is True
    np.testing.assert_array_equal(warm.policy, optimal.policy)
    np.testing.assert_allclose(warm.V, evaluate_policy(mdp, optimal.policy, method="direct"), rtol=0, atol=1e-12)


@pytest.mark.parametrize("policy0", [[1, 0, 1], [0, 1, 1], [1, 1, 0]])
def test_one_iteration_of_policy_iteration_returns_the_value_of_policy0_and_its_improvement(policy0):
    """max_iter=1: V is V_pi0 (one exact evaluation), converged is False (the start is not optimal),
    and the policy switches exactly where another action beats Q_pi0 by more than round-off."""
    mdp = three_states()
    start = np.array(policy0)
    optimal = policy_iteration(mdp).policy
    assert start.tolist() != optimal.tolist()
    one = policy_iteration(mdp, policy0=start, max_iter=1)
    assert one.iterations == 1 and one.converged is False
    np.testing.assert_allclose(one.V, evaluate_policy(mdp, start, method="direct"), rtol=0, atol=1e-12)
    Q = policy_q_values(mdp, start)
    improve = Q.max(axis=1) > Q[np.arange(3), start] + 1e-9
    np.testing.assert_array_equal(one.policy, np.where(improve, Q.argmax(axis=1), start))
    full = policy_iteration(mdp, policy0=start)
    assert full.converged is True and full.iterations >= 2
    np.testing.assert_array_equal(full.policy, optimal)


def test_policy_iteration_refuses_a_bad_policy0_naming_it():
    with pytest.raises(ValueError) as error:
        policy_iteration(three_states(), policy0=np.array([0, 2, 0]))
    assert str(error.value) == "policy: actions must lie in [0, 1], got values in [0, 2]"


def test_policy_iterations_default_max_iter_is_ten_thousand_evaluations():
    """The default cap on evaluations (running into it behaviourally needs a 10^4-state chain and 10^4
    sparse solves, too slow for a unit test)."""
    assert inspect.signature(policy_iteration).parameters["max_iter"].default == 10_000


# --- a terminal state's value ------------------------------------------------------------------


def test_a_terminal_state_is_worth_its_largest_reward_whatever_action_policy0_gives_it():
    # s0: both actions -> s1 (terminal) earning 0; s1's rewards are 1 and 3, so V(s1) = 3 and V(s0) = 0.5 * 3.
    mdp = dense_mdp([[[0, 1], [0, 1]], [[0, 0], [0, 0]]], [[0.0, 0.0], [1.0, 3.0]], [False, True], gamma=0.5)
    one = policy_iteration(mdp, policy0=np.array([0, 0]), max_iter=1)
    np.testing.assert_allclose(one.V, [1.5, 3.0], rtol=0, atol=1e-15)
    full = policy_iteration(mdp, policy0=np.array([0, 0]))
    np.testing.assert_allclose(full.V, [1.5, 3.0], rtol=0, atol=1e-15)
    assert full.converged is True


# --- gamma = 1: zero-reward end components start at "stay" ------------------------------------


def mec_to_goal() -> MDP:
    """gamma = 1. s0 and s1 swap places for free (action 0: a zero-reward end component); action 1 of
    either goes to the terminal goal s2, worth 1. V* = (1, 1, 1); staying forever is worth 0."""
    P = [[[0, 1, 0], [0, 0, 1]], [[1, 0, 0], [0, 0, 1]], [[0, 0, 0], [0, 0, 0]]]
    return dense_mdp(P, [[0.0, 0.0], [0.0, 0.0], [1.0, 1.0]], [False, False, True], gamma=1.0)


@pytest.mark.parametrize("policy0", [[0, 0, 0], [1, 1, 0], [1, 0, 0]])
def test_at_gamma_one_policy0_starts_end_component_members_at_stay(policy0):
    """Members of a zero-reward end component share one value, so the start puts them at "stay" (worth 0)
    whatever policy0 says: one iteration returns V = (0, 0, 1), not converged; the next reaches V*."""
    mdp = mec_to_goal()
    one = policy_iteration(mdp, policy0=np.array(policy0), max_iter=1)
    assert one.iterations == 1
    assert one.converged is False  # exactly False (a bool), not merely falsy
    np.testing.assert_allclose(one.V, [0.0, 0.0, 1.0], rtol=0, atol=1e-15)
    full = policy_iteration(mdp, policy0=np.array(policy0))
    assert full.iterations == 2 and full.converged is True
    np.testing.assert_allclose(full.V, [1.0, 1.0, 1.0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(evaluate_policy(mdp, full.policy), [1.0, 1.0, 1.0], rtol=0, atol=1e-12)


def test_at_gamma_one_policy_iteration_out_of_iterations_says_converged_false():
    one = policy_iteration(mec_to_goal(), max_iter=1)  # the proper start stays in the end component
    assert one.converged is False and isinstance(one.converged, bool)
    np.testing.assert_allclose(one.V, [0.0, 0.0, 1.0], rtol=0, atol=1e-15)


# --- methods -----------------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["auto", "direct", "iterative"])
def test_policy_iteration_accepts_each_documented_method(method):
    mdp = three_states()
    result = policy_iteration(mdp, method=method)
    assert result.converged is True
    np.testing.assert_array_equal(result.policy, policy_iteration(mdp).policy)
    np.testing.assert_allclose(result.V, evaluate_policy(mdp, result.policy, method="direct"), rtol=0, atol=1e-9)


@pytest.mark.parametrize("method", ["DIRECT", "Iterative", "lu", ""])
def test_policy_iteration_refuses_other_methods_naming_them(method):
    with pytest.raises(ValueError) as error:
        policy_iteration(three_states(), method=method)
    assert str(error.value) == f"method: must be one of 'auto', 'direct', 'iterative', got {method!r}"


@pytest.mark.parametrize("method", ["direct", "iterative"])
def test_policy_iteration_evaluates_with_the_method_it_is_given(method):
    """Each evaluation is evaluate_policy's with the same method: the final V is bit for bit the one
    evaluate_policy(method=...) gives the returned policy (sweeps and LU differ in the last bits)."""
    mdp = three_states(gamma=0.99)
    result = policy_iteration(mdp, method=method)
    np.testing.assert_array_equal(result.V, evaluate_policy(mdp, result.policy, method=method))
    other = "iterative" if method == "direct" else "direct"
    assert not np.array_equal(evaluate_policy(mdp, result.policy, method=other), result.V)  # the check can tell


# --- the round-off threshold of an improvement --------------------------------------------------


@pytest.mark.parametrize("base, better_by, switches", [
    (0.5, 1.05e-11, True),   # max|V| <= 1: the threshold is 10 * ROUNDOFF = 1e-11
    (0.5, 0.95e-11, False),
    (1000.0, 1.2e-8, True),  # max|V| = 1000: the threshold is 1e-11 * 1000 = 1e-8
    (1000.0, 1e-9, False),
])
def test_an_action_replaces_the_current_one_only_if_better_by_more_than_round_off(base, better_by, switches):
    """s0's two actions both end in the terminal s1 (worth 0), earning ``base`` and ``base + better_by``:
    Q = R exactly. From policy0 = action 0, action 1 takes over iff it is better by more than
    10 * ROUNDOFF * max(1, max|V|)."""
    mdp = dense_mdp([[[0, 1], [0, 1]], [[0, 0], [0, 0]]], [[base, base + better_by], [0.0, 0.0]], [False, True])
    result = policy_iteration(mdp, policy0=np.array([0, 0]))
    assert result.converged is True
    assert result.policy.tolist() == ([1, 0] if switches else [0, 0])
    assert result.iterations == (2 if switches else 1)
