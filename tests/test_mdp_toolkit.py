"""marl.mdp as a toolkit: pymdptoolbox layouts in and out, .npz files, action masks, the solvers
agreeing (LP, PI, VI, modified PI, Gauss-Seidel), stochastic policies, Q-values and near-optimal
actions (margins, ties, a result's error bound)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from marl import gridworld
from marl.mdp import (
    MDP,
    chain,
    evaluate_policy,
    finite_horizon,
    forest,
    linear_programming,
    load,
    modified_policy_iteration,
    near_optimal_actions,
    policy_iteration,
    policy_q_values,
    random_mdp,
    value_iteration,
)


def two_state() -> MDP:
    # s0: a0 stays (reward 1), a1 -> s1 (reward 0). s1: a0 stays (reward 3), a1 -> s0 (reward 0).
    P = np.array([[[1, 0], [0, 1]], [[1, 0], [0, 1]]], dtype=float)  # P[a][s, s'] for a0 = stay
    P[1] = [[0, 1], [1, 0]]
    return MDP.from_arrays(P, np.array([[1.0, 0.0], [3.0, 0.0]]), 1.0)


# --- arrays in, arrays out, files -------------------------------------------------------------


def test_from_arrays_reads_every_pymdptoolbox_layout():
    P = np.array([[[0.5, 0.5], [0.0, 1.0]], [[1.0, 0.0], [0.2, 0.8]]])  # (A, S, S)
    R_sa = np.array([[1.0, 2.0], [0.5, -1.0]])
    dense = MDP.from_arrays(P, R_sa, 0.9)
    listed = MDP.from_arrays([sp.csr_matrix(P[0]), sp.csr_array(P[1])], R_sa, 0.9)
    assert (dense.P != listed.P).nnz == 0
    assert dense.P[0 * 2 + 1, 0] == 1.0 and dense.P[1 * 2 + 1, 1] == 0.8  # row s*A + a is P[a][s]
    by_state = MDP.from_arrays(P, np.array([4.0, 5.0]), 0.9)
    np.testing.assert_array_equal(by_state.R, [[4, 4], [5, 5]])
    R_ass = np.stack([np.array([[2.0, 4.0], [0.0, 6.0]]), np.array([[1.0, 9.0], [10.0, 0.0]])])
    per_transition = MDP.from_arrays(P, R_ass, 0.9)
    np.testing.assert_allclose(per_transition.R, [[3.0, 1.0], [6.0, 2.0]])  # expected over s'
    P_back, R_back = dense.to_arrays(dense=True)
    np.testing.assert_array_equal(P_back, P)
    np.testing.assert_array_equal(R_back, R_sa)
    mats, _ = dense.to_arrays()
    assert len(mats) == 2 and sp.issparse(mats[0]) and np.allclose(mats[1].toarray(), P[1])


@pytest.mark.parametrize(
    "P, R, message",
    [
        (np.ones((2, 2)), np.zeros(2), r"P: an array must have shape \(n_actions, n_states, n_states\)"),
        (np.ones((1, 2, 2)) / 2, np.zeros(3), r"R: must have shape \(2,\), \(2, 1\) or \(1, 2, 2\)"),
        ("nope", np.zeros(2), "P: must be an"),
    ],
)
def test_from_arrays_errors_name_the_parameter(P, R, message):
    with pytest.raises(ValueError, match=message):
        MDP.from_arrays(P, R, 0.9)


def test_save_and_load_round_trip(tmp_path):
    world = gridworld.shipped("classic")
    mdp = world.mdp
    path = mdp.save(tmp_path / "classic.npz")
    back = load(path)
    assert (back.P != mdp.P).nnz == 0 and np.array_equal(back.R, mdp.R) and back.gamma == mdp.gamma
    assert np.array_equal(back.terminal, mdp.terminal) and back.state_labels == mdp.state_labels
    assert back.action_labels == mdp.action_labels and isinstance(back.state_labels[0], tuple)
    assert [p.name for p in tmp_path.iterdir()] == ["classic.npz"]  # written atomically, nothing left over
    masked = MDP(mdp.P, mdp.R, 0.9, mdp.terminal, action_mask=np.tile([True, True, False, True], (mdp.n_states, 1)))
    assert np.array_equal(load(masked.save(tmp_path / "m.npz")).action_mask, masked.action_mask)
    with pytest.raises(ValueError, match=r"path: an MDP file must end in .npz"):
        mdp.save(tmp_path / "classic.json")
    with pytest.raises(ValueError, match="path: no such MDP file"):
        load(tmp_path / "missing.npz")


# --- action masks -----------------------------------------------------------------------------


def test_masked_actions_are_never_chosen_and_their_rows_are_ignored():
    base = random_mdp(30, 3, 2, gamma=0.9, seed=1)
    R = base.R.copy()
    R[:, 2] = 100.0  # the best action everywhere, but masked in the even states
    mask = np.ones((30, 3), dtype=bool)
    mask[::2, 2] = False
    mdp = MDP(base.P, R, 0.9, action_mask=mask)
    assert mdp.P[[0 * 3 + 2]].nnz == 0  # the masked row is dropped
    penalised = R.copy()
    penalised[~mask] = -1e6  # the classic encoding of a missing action: a reward no policy takes
    reference = policy_iteration(MDP(base.P, penalised, 0.9))
    assert np.any(reference.policy[1::2] == 2)
    for result in (value_iteration(mdp, tol=1e-9), policy_iteration(mdp), linear_programming(mdp)):
        assert np.all(result.policy[::2] != 2)
        np.testing.assert_array_equal(result.policy, reference.policy)
        np.testing.assert_allclose(result.V, reference.V, atol=1e-7)
        assert np.all(np.isneginf(result.Q[::2, 2]))
    with pytest.raises(ValueError, match="which its action_mask forbids"):
        evaluate_policy(mdp, np.full(30, 2))
    with pytest.raises(ValueError, match="every non-terminal state needs an action"):
        MDP(base.P, R, 0.9, action_mask=np.zeros((30, 3), dtype=bool))


# --- the solvers agree ------------------------------------------------------------------------


@pytest.mark.parametrize("name", gridworld.shipped_names())
def test_lp_pi_vi_mpi_agree_on_every_shipped_world(name):
    mdp = gridworld.shipped(name).mdp
    exact = policy_iteration(mdp)
    solvers = [value_iteration(mdp, tol=1e-9), linear_programming(mdp)]
    if mdp.gamma < 1:
        solvers += [value_iteration(mdp, tol=1e-9, method="gauss-seidel"), modified_policy_iteration(mdp, tol=1e-9)]
    for result in solvers:
        assert np.max(np.abs(result.V - exact.V)) <= result.error_bound + exact.error_bound + 1e-12, result.method
        assert result.error_bound <= 1e-7
        np.testing.assert_allclose(evaluate_policy(mdp, result.policy), exact.V, atol=1e-7)


@pytest.mark.parametrize("seed, gamma, n_terminal", [(0, 0.5, 0), (1, 0.9, 1), (2, 0.99, 2), (3, 0.999, 0)])
def test_lp_pi_vi_mpi_gauss_seidel_agree_on_random_mdps(seed, gamma, n_terminal):
    mdp = random_mdp(100, 4, 3, gamma=gamma, seed=seed, n_terminal=n_terminal, reward_range=(-1.0, 1.0))
    exact = policy_iteration(mdp)
    for result in (value_iteration(mdp, tol=1e-7), value_iteration(mdp, tol=1e-7, method="gauss-seidel"),
                   modified_policy_iteration(mdp, tol=1e-7), linear_programming(mdp)):
        error = np.max(np.abs(result.V - exact.V))
        assert error <= result.error_bound + exact.error_bound and result.error_bound <= 1e-6, result.method
        assert np.max(exact.V - evaluate_policy(mdp, result.policy)) <= result.policy_gap + 1e-9


def test_gauss_seidel_needs_fewer_sweeps_on_a_long_chain():
    mdp = chain(300, gamma=0.99)
    jacobi = value_iteration(mdp, tol=1e-6)
    gs = value_iteration(mdp, tol=1e-6, method="gauss-seidel")
    assert gs.iterations < jacobi.iterations
    assert np.max(np.abs(gs.V - jacobi.V)) <= gs.error_bound + jacobi.error_bound


# --- policies given as tables, Q-values, near-optimal actions ----------------------------------


def test_stochastic_policy_evaluation():
    mdp = two_state().with_gamma(0.5)
    # Uniform policy: V0 = 1/2 (1 + V0/2) + 1/2 (0 + V1/2), V1 = 1/2 (3 + V1/2) + 1/2 (0 + V0/2).
    M = np.array([[1 - 0.25, -0.25], [-0.25, 1 - 0.25]])
    expected = np.linalg.solve(M, [0.5, 1.5])
    np.testing.assert_allclose(evaluate_policy(mdp, np.full((2, 2), 0.5)), expected, atol=1e-12)
    one_hot = np.eye(2)[[1, 0]]
    np.testing.assert_allclose(evaluate_policy(mdp, one_hot), evaluate_policy(mdp, np.array([1, 0])), atol=1e-12)
    with pytest.raises(ValueError, match="probabilities must sum to 1; state 0 sums to 0.9"):
        evaluate_policy(mdp, np.array([[0.5, 0.4], [0.5, 0.5]]))


def test_q_values_and_near_optimal_actions():
    mdp = two_state().with_gamma(0.5)
    result = policy_iteration(mdp)
    Q = policy_q_values(mdp, result.policy)
    np.testing.assert_allclose(Q, result.Q, atol=1e-12)
    # V* = (3, 6): s0 moving gives 0 + 6/2 = 3, staying 1 + 3/2 = 2.5; s1 staying 3 + 3 = 6, moving 0 + 1.5.
    np.testing.assert_allclose(result.V, [3.0, 6.0], atol=1e-12)
    np.testing.assert_array_equal(near_optimal_actions(result, margin=0.0), [[False, True], [True, False]])
    np.testing.assert_array_equal(near_optimal_actions(Q, margin=0.6), [[True, True], [True, False]])
    with pytest.raises(ValueError, match="margin: must be a finite number >= 0"):
        near_optimal_actions(Q, margin=-1)


def test_near_optimal_actions_margins_and_ties():
    from marl.mdp import near_optimal_actions

    Q = np.array([[1.0, 0.5, 1.0], [2.0, -np.inf, 1.9]])
    np.testing.assert_array_equal(near_optimal_actions(Q), [[True, False, True], [True, False, False]])
    np.testing.assert_array_equal(near_optimal_actions(Q, margin=0.1), [[True, False, True], [True, False, True]])
    np.testing.assert_array_equal(near_optimal_actions([[3, 2]], margin=1), [[True, True]])  # ints, exactly on the margin
    # the round-off slack is relative: 1e-12 of a large value, 1e-12 absolute near zero
    np.testing.assert_array_equal(near_optimal_actions(np.array([[1e6, 1e6 - 5e-7]])), [[True, True]])
    np.testing.assert_array_equal(near_optimal_actions(np.array([[1e6, 1e6 - 5e-6]])), [[True, False]])
    np.testing.assert_array_equal(near_optimal_actions(np.array([[0.0, -1.5e-12]])), [[True, False]])
    np.testing.assert_array_equal(near_optimal_actions(np.array([[0.0, -1e-12]])), [[True, True]])  # the edge is in
    with pytest.raises(ValueError) as error:
        near_optimal_actions(np.zeros(3))
    assert str(error.value) == "source: must be a SolveResult or an (S, A) array of Q-values, got shape (3,)"
    with pytest.raises(ValueError, match=r"margin: must be a finite number >= 0, got True"):
        near_optimal_actions(Q, margin=True)


def test_near_optimal_actions_of_a_result_widen_by_twice_its_error_bound():
    from marl.mdp import near_optimal_actions
    from marl.mdp.backup import SolveResult

    Q = np.array([[1.0, 0.99], [0.0, -0.025]])
    result = SolveResult(np.zeros(2), np.zeros(2, dtype=np.int64), Q, 1, 0.0, 0.01, "test")
    np.testing.assert_array_equal(near_optimal_actions(result), [[True, True], [True, False]])  # 0.01 <= 2 x 0.01 < 0.025
    np.testing.assert_array_equal(near_optimal_actions(result, margin=0.02), [[True, True], [True, True]])


def test_forest_matches_pymdptoolbox():
    pytest.importorskip("mdptoolbox")
    import mdptoolbox.example
    import mdptoolbox.mdp

    P, R = mdptoolbox.example.forest(S=5, r1=4, r2=2, p=0.1)
    ours = forest(S=5, r1=4, r2=2, p=0.1, gamma=0.9)
    P_ours, R_ours = ours.to_arrays(dense=True)
    np.testing.assert_allclose(P_ours, P)
    np.testing.assert_allclose(R_ours, R)
    theirs = mdptoolbox.mdp.PolicyIteration(P, R, 0.9)
    theirs.run()
    np.testing.assert_allclose(policy_iteration(ours).V, theirs.V, atol=1e-9)
    fh = mdptoolbox.mdp.FiniteHorizon(P, R, 0.9, 10)
    fh.run()
    np.testing.assert_allclose(finite_horizon(ours, 10).V.T, fh.V, atol=1e-12)
