"""marl.mdp: hand-checked MDPs, guaranteed stopping, the error bound of any value vector, VI = PI =
evaluate_policy, proper policies, validation (the MDP's and the solvers' arguments)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from marl.mdp import (
    MDP,
    bellman_error_bound,
    evaluate_policy,
    greedy_policy,
    policy_iteration,
    proper_policy,
    q_values,
    random_mdp,
    value_iteration,
)
from marl.warnings import MarlWarning
from mdp_cases import masked_two


def mdp_from_dense(P: list[list[list[float]]], R, gamma, terminal=None) -> MDP:
    """P[s][a] is the next-state distribution of action a in state s."""
    P = np.asarray(P, dtype=float)
    S, A, _ = P.shape
    return MDP(sp.csr_array(P.reshape(S * A, S)), np.asarray(R, dtype=float), gamma, terminal)


# --- small MDPs worked out by hand ------------------------------------------------------------


def two_state_discounted() -> MDP:
    # s0: a0 moves to s1 (reward 1), a1 stays in s0 (reward 0). s1: both actions stay, reward 2.
    # gamma = 1/2: V(s1) = 2 / (1 - 1/2) = 4; V(s0) = max(1 + 4/2, 0 + V(s0)/2) = 3.
    return mdp_from_dense([[[0, 1], [1, 0]], [[0, 1], [0, 1]]], [[1, 0], [2, 2]], 0.5)


def three_state_episodic() -> MDP:
    # gamma = 1, living reward -1, s2 terminal worth 10.
    # s1: a0 -> s2 surely: V(s1) = -1 + 10 = 9 (a1 -> s0 is worse).
    # s0: a0 -> s1: -1 + 9 = 8;  a1 -> s2 w.p. 0.6, stays w.p. 0.4: V = -1 + 6 + 0.4 V -> V = 25/3.
    return mdp_from_dense(
        [[[0, 1, 0], [0.4, 0, 0.6]], [[0, 0, 1], [1, 0, 0]], [[0, 0, 0], [0, 0, 0]]],
        [[-1, -1], [-1, -1], [10, 10]],
        1.0,
        np.array([False, False, True]),
    )


def markov_chain() -> MDP:
    # One action. s0 (reward 1) stays w.p. 1/2 or moves to the absorbing s1 (reward 0); gamma 0.9:
    # V(s0) = 1 + 0.9 * 0.5 * V(s0) -> V(s0) = 1 / 0.55.
    return mdp_from_dense([[[0.5, 0.5]], [[0, 1]]], [[1], [0]], 0.9)


HAND_CHECKED = [
    (two_state_discounted, [3.0, 4.0], [0, 0]),
    (three_state_episodic, [25 / 3, 9.0, 10.0], [1, 0]),
    (markov_chain, [1 / 0.55, 0.0], [0, 0]),
]


@pytest.mark.parametrize("build, values, policy", HAND_CHECKED)
def test_hand_checked_values(build, values, policy):
    mdp = build()
    for result in (value_iteration(mdp, tol=1e-10), policy_iteration(mdp)):
        np.testing.assert_allclose(result.V, values, atol=1e-9)
        assert list(result.policy[: len(policy)]) == policy
        assert result.converged
    np.testing.assert_allclose(evaluate_policy(mdp, np.array(policy + [0] * (mdp.n_states - len(policy)))), values, atol=1e-12)


def test_q_values_is_one_backup():
    mdp = three_state_episodic()
    Q = q_values(mdp, np.array([25 / 3, 9.0, 10.0]))
    # Q(s0, a0) = -1 + 9; Q(s0, a1) = -1 + 0.4 * 25/3 + 0.6 * 10; Q(s1, a1) = -1 + 25/3; terminal = 10.
    np.testing.assert_allclose(Q, [[8.0, 25 / 3], [9.0, -1 + 25 / 3], [10.0, 10.0]], atol=1e-12)


def test_q_values_discount_the_next_state_value():
    # s0: a0 -> s1 (reward 1), a1 -> s0 or s1 (1/2 each, reward 0); s1 absorbing, reward 2.
    P = np.array([[0, 1], [0.5, 0.5], [0, 1], [0, 1]], dtype=float)
    mdp = MDP(sp.csr_array(P), np.array([[1.0, 0.0], [2.0, 2.0]]), 0.9)
    V = np.array([3.0, 20.0])
    Q = q_values(mdp, V)
    np.testing.assert_allclose(Q, [[1 + 0.9 * 20, 0.9 * (0.5 * 3 + 0.5 * 20)], [2 + 0.9 * 20, 2 + 0.9 * 20]], atol=1e-12)


def test_ties_go_to_the_lowest_action():
    Q = np.array([[1.0, 1.0, 0.5], [0.0, 2.0, 2.0 + 1e-15], [3.0, 2.0, 1.0]])
    assert list(greedy_policy(Q)) == [0, 1, 0]
    assert list(greedy_policy(np.array([[0.0, 0.1]]), atol=0.2)) == [0]


# --- the stopping rule is a guarantee ----------------------------------------------------------


def slow_chain(gamma: float) -> MDP:
    """A ring of 50 states that mixes slowly: change between sweeps badly underestimates the error."""
    S = 50
    rows, cols, vals = [], [], []
    for s in range(S):
        for a, step in enumerate((1, -1)):
            rows += [s * 2 + a, s * 2 + a]
            cols += [(s + step) % S, s]
            vals += [0.9, 0.1]
    P = sp.csr_array((vals, (rows, cols)), shape=(2 * S, S))
    R = np.zeros((S, 2))
    R[0] = 1.0
    return MDP(P, R, gamma)


@pytest.mark.parametrize("gamma", [0.9, 0.99, 0.999])
@pytest.mark.parametrize("tol", [1e-2, 1e-5, 1e-8])
def test_value_iteration_error_is_within_tol(gamma, tol):
    mdp = slow_chain(gamma)
    exact = policy_iteration(mdp).V
    result = value_iteration(mdp, tol=tol)
    error = np.max(np.abs(result.V - exact))
    assert error <= tol
    assert error <= result.error_bound + 1e-12  # the bound is honest
    assert result.error_bound <= tol


def test_episodic_value_iteration_error_is_within_tol():
    mdp = three_state_episodic()
    for tol in (1e-1, 1e-4, 1e-9):
        result = value_iteration(mdp, tol=tol)
        assert np.max(np.abs(result.V - [25 / 3, 9.0, 10.0])) <= tol
        assert result.V[2] == 10.0  # a terminal's value is its reward, exactly


def test_bellman_error_bound_holds_for_arbitrary_values():
    rng = np.random.default_rng(3)
    for gamma in (0.5, 0.95):
        mdp = random_mdp(40, 3, 2, gamma=gamma, seed=rng)
        exact = policy_iteration(mdp).V
        for _ in range(5):
            V = exact + rng.normal(scale=0.3, size=exact.shape)
            assert np.max(np.abs(V - exact)) <= bellman_error_bound(mdp, V) + 1e-12
    mdp = three_state_episodic()
    V = np.array([5.0, 8.0, 10.0])
    assert np.max(np.abs(V - [25 / 3, 9.0, 10.0])) <= bellman_error_bound(mdp, V)


def test_bellman_error_bound_is_the_distance_to_v_star_not_the_policy_gap():
    from marl.mdp import bellman_error_bound, policy_iteration

    mdp = MDP.from_arrays(np.array([[[0.1, 0.9], [0.7, 0.3]], [[0.3, 0.7], [0.2, 0.8]]]),
                          np.array([[0.3, 1.1], [2.7, -0.4]]), 0.9)
    V = policy_iteration(mdp).V
    shifted = V + 5.0  # its greedy policy is optimal (gap 0), but it is 5 away from V*
    assert 5.0 - 1e-9 <= bellman_error_bound(mdp, shifted) <= 5.0 + 1e-6
    assert bellman_error_bound(mdp, list(V)) < 1e-9


def test_max_iter_reached_warns_and_says_not_converged():
    with pytest.warns(MarlWarning, match="did not reach"):
        result = value_iteration(slow_chain(0.999), tol=1e-9, max_iter=5)
    assert not result.converged and result.iterations == 5 and result.error_bound > 1e-9


# --- VI, PI and evaluate_policy agree on random sparse MDPs ------------------------------------


@settings(max_examples=60, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    n_states=st.integers(1, 40),
    n_actions=st.integers(1, 5),
    n_successors=st.integers(1, 3),
    gamma=st.sampled_from([0.0, 0.3, 0.9, 0.99]),
)
def test_solvers_agree_on_random_discounted_mdps(seed, n_states, n_actions, n_successors, gamma):
    mdp = random_mdp(n_states, n_actions, n_successors, gamma=gamma, seed=seed, reward_range=(-1.0, 1.0))
    vi = value_iteration(mdp, tol=1e-8)  # interval iteration: its certificate, not a sweep count, decides
    pi = policy_iteration(mdp)
    assert np.max(np.abs(vi.V - pi.V)) <= 1e-8 + pi.error_bound
    assert np.max(np.abs(evaluate_policy(mdp, vi.policy) - pi.V)) <= 1e-8 + pi.error_bound
    assert np.max(np.abs(evaluate_policy(mdp, pi.policy) - pi.V)) <= 1e-8


@settings(max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    n_states=st.integers(2, 40),
    n_actions=st.integers(1, 4),
    n_terminal=st.integers(1, 3),
)
def test_solvers_agree_on_random_episodic_mdps(seed, n_states, n_actions, n_terminal):
    rng = np.random.default_rng(seed)
    base = random_mdp(n_states, n_actions, 3, gamma=1.0, seed=rng, n_terminal=min(n_terminal, n_states - 1), reward_range=(-1.0, -0.05))
    assume(base.states_reaching_exit().all())
    R = base.R.copy()
    R[base.terminal] = rng.uniform(-5, 5, size=(int(base.terminal.sum()), 1))  # terminal rewards of either sign
    mdp = MDP(base.P, R, 1.0, base.terminal)
    vi = value_iteration(mdp, tol=1e-8)  # interval iteration: its certificate, not a sweep count, decides
    pi = policy_iteration(mdp)
    assert np.max(np.abs(vi.V - pi.V)) <= 1e-8 + pi.error_bound
    assert np.max(np.abs(evaluate_policy(mdp, vi.policy) - pi.V)) <= 1e-8 + pi.error_bound


def test_iterative_and_direct_evaluation_agree():
    mdp = random_mdp(3000, 5, 3, gamma=0.99, seed=7)
    policy = greedy_policy(mdp.R)
    direct = evaluate_policy(mdp, policy, method="direct")
    iterative = evaluate_policy(mdp, policy, method="iterative")
    assert np.max(np.abs(direct - iterative)) <= 1e-8


def test_proper_policy_reaches_an_exit():
    mdp = three_state_episodic()
    V = evaluate_policy(mdp, proper_policy(mdp))  # would be singular for an improper policy
    assert np.all(np.isfinite(V))


def test_proper_policy_takes_the_action_that_leads_out():
    from marl.mdp import proper_policy

    # state 0: action 0 stays for ever, action 1 moves to 1; state 1: action 0 stays, action 1 ends (state 2)
    P = np.zeros((2, 3, 3))
    P[0, 0, 0], P[0, 1, 1] = 1.0, 1.0
    P[1, 0, 1], P[1, 1, 2] = 1.0, 1.0
    mdp = MDP.from_arrays(P, np.zeros((3, 2)), 1.0, terminal=np.array([False, False, True]))
    np.testing.assert_array_equal(proper_policy(mdp), [1, 1, 0])
    stuck = MDP.from_arrays(P[:1], np.zeros(3), 1.0, terminal=np.array([False, False, True]))
    with pytest.raises(ValueError, match="no terminal state is reachable from state 0"):
        proper_policy(stuck)


def test_exit_layers_name_the_state_that_cannot_reach_an_exit():
    from marl.mdp import proper_policy

    P = np.zeros((1, 3, 3))
    P[0, 1, 1], P[0, 2, 0] = 1.0, 1.0  # 0 is terminal, 2 reaches it, 1 loops for ever
    mdp = MDP.from_arrays(P, np.zeros(3), 1.0, terminal=np.array([True, False, False]), state_labels=["end", "loop", "way"])
    with pytest.raises(ValueError, match="no terminal state is reachable from state 'loop'"):
        proper_policy(mdp)


# --- validation -------------------------------------------------------------------------------


def test_rows_must_sum_to_one():
    with pytest.raises(ValueError, match=r"rows must sum to 1 .* state 0, action 1 sums to 0.9"):
        mdp_from_dense([[[1, 0], [0.5, 0.4]], [[0, 1], [0, 1]]], [[0, 0], [0, 0]], 0.9)


def test_probabilities_must_lie_in_unit_interval():
    with pytest.raises(ValueError, match=r"probabilities must lie in \[0, 1\]"):
        mdp_from_dense([[[1.5, -0.5]], [[0, 1]]], [[0], [0]], 0.9)


def test_terminal_rows_must_be_empty():
    with pytest.raises(ValueError, match="terminal state's row must be empty"):
        mdp_from_dense([[[1, 0]], [[0, 1]]], [[0], [0]], 0.9, np.array([False, True]))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(gamma=1.5), r"gamma: must be a number in \[0, 1\]"),
        (dict(gamma=-0.1), r"gamma: must be a number in \[0, 1\]"),
        (dict(R=np.zeros((3, 2))), r"P: shape must be .* \(6, 3\)"),
        (dict(R=np.zeros(2)), "R: must be a 2-d array"),
        (dict(R=np.array([[np.nan, 0.0], [0.0, 0.0]])), "R: every expected reward must be a finite"),
        (dict(terminal=np.array([1, 0])), "terminal: must be a bool array"),
        (dict(P=np.eye(4, 2)), "P: must be a scipy.sparse matrix"),
        (dict(state_labels=["only one"]), "state_labels: need 2 labels"),
    ],
)
def test_bad_mdp_arguments(kwargs, message):
    good = two_state_discounted()
    args = dict(P=good.P, R=good.R, gamma=0.5, terminal=None, state_labels=None)
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        MDP(**args)


def test_gamma_one_needs_a_reachable_exit():
    # s0 and s1 swap forever; the terminal s2 is unreachable from them.
    mdp = mdp_from_dense([[[0, 1, 0]], [[1, 0, 0]], [[0, 0, 0]]], [[-1], [-1], [0]], 1.0, np.array([False, False, True]))
    for solve in (value_iteration, policy_iteration):
        with pytest.raises(ValueError, match="no terminal state is reachable from state 0"):
            solve(mdp)


def test_gamma_one_solves_a_goal_only_problem():
    # No living cost: s0 -> s1 (terminal, worth 1). Well posed (no cycle), so V = [1, 1].
    mdp = mdp_from_dense([[[0, 1]], [[0, 0]]], [[0.0], [1.0]], 1.0, np.array([False, True]))
    for result in (value_iteration(mdp, tol=1e-12), policy_iteration(mdp)):
        np.testing.assert_allclose(result.V, [1.0, 1.0], atol=1e-12)


def test_improper_policy_is_rejected_at_gamma_one():
    mdp = three_state_episodic()
    with pytest.raises(ValueError, match="never reaches a terminal state and keeps earning -1"):
        evaluate_policy(mdp, np.array([0, 1, 0]))  # s0 -> s1 -> s0 -> ... never exits


@pytest.mark.parametrize(
    "policy, message",
    [(np.array([0, 2]), r"actions must lie in \[0, 1\]"), (np.array([0.0, 1.0]), "integer array"), (np.array([0]), r"shape \(2,\)")],
)
def test_bad_policies(policy, message):
    with pytest.raises(ValueError, match=message):
        evaluate_policy(two_state_discounted(), policy)


def test_bad_tol():
    with pytest.raises(ValueError, match="tol: must be a positive"):
        value_iteration(two_state_discounted(), tol=0)


@pytest.mark.parametrize("kwargs, message", [
    (dict(tol=0), "tol: must be a positive finite number, got 0"),
    (dict(tol=True), "tol: must be a positive finite number, got True"),
    (dict(max_iter=0), "max_iter: must be a positive integer, got 0"),
    (dict(max_iter=True), "max_iter: must be a positive integer, got True"),
    (dict(method="x"), "method: must be one of ('jacobi', 'gauss-seidel'), got 'x'"),
])
def test_value_iteration_refuses_bad_input(kwargs, message):
    from marl.mdp import value_iteration

    with pytest.raises(ValueError) as error:
        value_iteration(masked_two(), **kwargs)
    assert str(error.value) == message


@pytest.mark.parametrize("kwargs, message", [
    (dict(max_iter=0), "max_iter: must be a positive integer, got 0"),
    (dict(method="x"), "method: must be one of 'auto', 'direct', 'iterative', got 'x'"),
])
def test_policy_iteration_refuses_bad_input(kwargs, message):
    from marl.mdp import policy_iteration

    with pytest.raises(ValueError) as error:
        policy_iteration(masked_two(), **kwargs)
    assert str(error.value) == message


def test_a_linear_program_beyond_highs_says_why_and_which_solver_serves():
    """Values of 1e12 at gamma = 0.999999 are beyond HiGHS's tolerances (issue 31): the error names
    the scale and the conditioning and points to policy iteration, which solves the same model."""
    from marl.mdp import MDP, linear_programming, policy_iteration, random_mdp

    base = random_mdp(100, 3, 3, gamma=0.999999, seed=11)
    mdp = MDP(base.P, base.R * 1e3 + 1e6, base.gamma)
    with pytest.raises(RuntimeError) as error:
        linear_programming(mdp)
    message = str(error.value)
    assert message.startswith("linear_programming: HiGHS did not solve the LP (")
    assert "the values reach about 1e+12 (max|R| = 1e+06, 1 / (1 - gamma) = 1e+06)" in message
    assert "use policy_iteration" in message
    result = policy_iteration(mdp)
    assert result.error_bound < 1e-8 * float(np.abs(result.V).max())
