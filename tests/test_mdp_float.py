"""marl.mdp: the promised bounds hold in floating point (the issue's three repros), checked against
an independent long-double solver; what is guaranteed about the returned policy."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
import scipy.sparse as sp

from marl.mdp import MDP, evaluate_policy, policy_iteration, random_mdp, tol_floor, value_iteration
from marl.warnings import MarlWarning


def csr_matvec_longdouble(P: sp.csr_array, V: np.ndarray) -> np.ndarray:
    """P @ V with every product and sum in long double (scipy.sparse has no long-double kernels)."""
    products = P.data.astype(np.longdouble) * V[P.indices]
    out = np.zeros(P.shape[0], dtype=np.longdouble)
    nonempty = np.diff(P.indptr) > 0
    out[nonempty] = np.add.reduceat(products, P.indptr[:-1][nonempty])
    return out


def exact_chain_values(P: sp.csr_array, R: np.ndarray, gamma: float) -> np.ndarray:
    """The solution of (I - gamma P) V = R for the stored (float64) entries, to long-double
    accuracy: a float64 LU, refined with residuals computed in long double."""
    S = P.shape[0]
    dense = np.eye(S) - gamma * P.toarray()
    R_ld = np.asarray(R, dtype=np.longdouble)
    g = np.longdouble(gamma)
    V = np.linalg.solve(dense, np.asarray(R, dtype=np.float64)).astype(np.longdouble)
    for _ in range(6):
        residual = R_ld - (V - g * csr_matvec_longdouble(P, V))
        V = V + np.linalg.solve(dense, residual.astype(np.float64)).astype(np.longdouble)
    return V


def exact_optimum(mdp: MDP) -> np.ndarray:
    """V* in long double: policy iteration's policy, evaluated in long double and checked optimal there."""
    pi = policy_iteration(mdp)
    S, A = mdp.shape
    rows = np.arange(S) * A + pi.policy
    R_pi = np.where(mdp.terminal, mdp.R.max(axis=1), mdp.R.ravel()[rows])
    V = exact_chain_values(mdp.P[rows], R_pi, mdp.gamma)
    Q = mdp.R.astype(np.longdouble) + np.longdouble(mdp.gamma) * csr_matvec_longdouble(mdp.P, V).reshape(S, A)
    assert float(np.max(Q.max(axis=1) - V)) <= 1e-12 * max(1.0, float(np.abs(V).max()))  # no action improves
    return V


def true_error(V: np.ndarray, exact: np.ndarray) -> float:
    return float(np.max(np.abs(V.astype(np.longdouble) - exact)))


# --- bug 1: running out of sweeps ---------------------------------------------------------------


def test_unconverged_result_reports_the_bound_of_what_it_returns():
    mdp = random_mdp(1000, gamma=0.99, seed=0)
    with pytest.warns(MarlWarning, match="did not reach"):
        r = value_iteration(mdp, tol=1e-6, max_iter=5)
    assert not r.converged and r.iterations == 5
    exact = policy_iteration(mdp).V
    error = float(np.max(np.abs(r.V - exact)))
    assert error <= r.error_bound  # was: bound 8.9, error 82.1
    assert f"{r.error_bound:.3g}" in r.guarantee


# --- bug 2: rows that sum to 1 only within the accepted slack -----------------------------------


def test_row_sum_defect_enters_the_bound():
    d = 1 - 5e-10
    mdp = MDP(sp.csr_array(np.full((2, 2), d / 2)), np.ones((2, 1)), 0.9999)
    r = value_iteration(mdp, tol=1e-6)
    p = Fraction(d / 2)  # the exact value of the stored entries
    exact = float(1 / (1 - Fraction(0.9999) * 2 * p))  # 9999.95..., not 10000
    assert abs(exact - 9999.95) < 1e-3
    assert np.max(np.abs(r.V - exact)) <= r.error_bound <= 1e-6  # was: V = 10000.0000, bound 0.0


def thirds_chain(S: int = 1000, seed: int = 0) -> MDP:
    """Each state moves to three distinct random states with probability float(1/3) each:
    rows sum to 1 - 5.6e-17 exactly."""
    rng = np.random.default_rng(seed)
    cols = np.stack([rng.choice(S, size=3, replace=False) for _ in range(S)])
    P = sp.csr_array((np.full(3 * S, 1 / 3), (np.repeat(np.arange(S), 3), cols.ravel())), shape=(S, S))
    return MDP(P, rng.uniform(0, 1, size=(S, 1)), 0.9999)


def test_thirds_at_gamma_0_9999_refuse_an_uncertifiable_tol_and_keep_the_bound_above_it():
    mdp = thirds_chain()
    assert Fraction(1 / 3) * 3 != 1  # the stored rows really do not sum to 1
    with pytest.raises(ValueError, match=r"tol: must be at least \S+ on this MDP, got 1e-09"):
        value_iteration(mdp, tol=1e-9)  # was: bound 7.1e-10, true error 4.6e-9
    exact = exact_chain_values(mdp.P, mdp.R[:, 0], mdp.gamma)
    for tol in (1.01 * tol_floor(mdp), 1e-6):
        r = value_iteration(mdp, tol=tol)
        assert r.converged and true_error(r.V, exact) <= r.error_bound <= tol


# --- bug 3: rounding ---------------------------------------------------------------------------


def test_tol_below_float64_floor_is_refused_with_the_smallest_attainable():
    mdp = random_mdp(1000, 5, 3, gamma=0.9999, seed=7, n_terminal=50)
    with pytest.raises(ValueError, match=r"tol: must be at least (\S+) on this MDP, got 1e-09") as info:
        value_iteration(mdp, tol=1e-9)  # was: 294,587 sweeps, bound 0.0, true error 1.5e-9
    floor = float(str(info.value).split("at least ")[1].split(" ")[0])
    assert floor == pytest.approx(tol_floor(mdp), rel=0.05) and 1e-9 < floor < 1e-6


@pytest.mark.parametrize("gamma, n_terminal", [(0.99, 6), (0.9999, 0)])
def test_rounding_term_keeps_the_bound_honest_near_the_floor(gamma, n_terminal):
    mdp = random_mdp(120, 5, 3, gamma=gamma, seed=7, n_terminal=n_terminal)
    exact = exact_optimum(mdp)
    tol = 1.5 * tol_floor(mdp)
    r = value_iteration(mdp, tol=tol)
    assert r.converged and true_error(r.V, exact) <= r.error_bound <= tol
    assert r.error_bound > 0.0


# --- the policy's guarantee ----------------------------------------------------------------------


@pytest.mark.parametrize("gamma, tol", [(0.9, 1e-3), (0.99, 1e-6), (0.999, 1e-8)])
def test_value_iteration_policy_gap_is_proved_and_beats_the_textbook_bound(gamma, tol):
    mdp = random_mdp(400, 4, 3, gamma=gamma, seed=3, reward_range=(-1.0, 1.0))
    r = value_iteration(mdp, tol=tol)
    exact = policy_iteration(mdp).V
    shortfall = float(np.max(exact - evaluate_policy(mdp, r.policy)))
    assert shortfall <= r.policy_gap + 1e-12
    assert r.policy_gap <= 2 * gamma * r.error_bound / (1 - gamma) + 1e-12  # Singh & Yee's bound, or better
    assert "within" in r.guarantee and f"{r.error_bound:.3g}" in r.guarantee


def test_policy_iteration_is_exactly_optimal_in_the_same_result_shape():
    mdp = random_mdp(400, 4, 3, gamma=0.99, seed=5)
    vi, pi = value_iteration(mdp, tol=1e-8), policy_iteration(mdp)
    assert type(vi) is type(pi) and pi.converged
    assert pi.policy_gap <= 1e-9 and pi.error_bound <= 1e-9
    assert np.max(np.abs(evaluate_policy(mdp, pi.policy) - pi.V)) <= 1e-9
