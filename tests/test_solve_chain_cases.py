"""marl.mdp.evaluate.solve_chain, the solve behind evaluate_policy and policy iteration, on hand-made chains:
which method ``"auto"`` picks (LU up to DIRECT_SOLVE_MAX_STATES states and always at gamma = 1, sweeps above
that), ``"iterative"`` returning the midpoint of MacQueen's box after the sweeps its ``tol`` needs (not an
LU solve), its refusal at gamma = 1 word for word, and solve_chain's own defaults (``method="auto"``,
``tol=1e-12``) as a direct caller gets them."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from marl.mdp import DIRECT_SOLVE_MAX_STATES, MDP, evaluate_policy, policy_iteration
from marl.mdp.evaluate import policy_table, solve_chain


def step_then_loop() -> MDP:
    """gamma 1/2, one action: "a" moves to "b" earning 2, "b" stays earning 1. Exact V = (3, 2).

    Sweeps from 0: T0 = (2, 1), d = (2, 1): MacQueen's box is T0 + [1, 2] (k = 1), half-width 1/2,
    midpoint (3.5, 2.5). The value scale is max|R| / (1 - gamma) = 4, so tol = 0.2 (0.8 >= 1/2)
    stops there; tol = 0.1 (0.4 < 1/2) takes a second sweep: T(2, 1) = (2.5, 1.5), d = (1/2, 1/2),
    a box of width 0 around the exact (3, 2)."""
    P = sp.csr_array(np.array([[0.0, 1.0], [0.0, 1.0]]))
    return MDP(P, np.array([[2.0], [1.0]]), 0.5, state_labels=["a", "b"])


def lonely_earner(n_states: int) -> MDP:
    """gamma 1/2, one action, every state stays where it is; state 0 earns 1, the others 0. Exact V =
    (2, 0, ..., 0); one sweep from 0 gives T0 = (1, 0, ...), d in [0, 1], the box T0 + [0, 1] and its
    midpoint (1.5, 0.5, ..., 0.5), half-width 1/2 <= tol * 2 for tol = 0.3."""
    R = np.zeros((n_states, 1))
    R[0, 0] = 1.0
    return MDP(sp.identity(n_states, format="csr"), R, 0.5)


def midpoint_of_one_sweep(n_states: int) -> np.ndarray:
    out = np.full(n_states, 0.5)
    out[0] = 1.5
    return out


def exact_lonely(n_states: int) -> np.ndarray:
    out = np.zeros(n_states)
    out[0] = 2.0
    return out


ONE = np.zeros(2, dtype=np.int64)


# --- method="iterative" ---------------------------------------------------------------------------


@pytest.mark.parametrize("tol, expected", [(0.2, [3.5, 2.5]), (0.1, [3.0, 2.0])])
def test_iterative_evaluation_returns_the_box_midpoint_its_tol_allows(tol, expected):
    """Not the LU solution (3, 2): after one sweep the midpoint (3.5, 2.5) is within tol * 4 = 0.8."""
    V = evaluate_policy(step_then_loop(), ONE, method="iterative", tol=tol)
    np.testing.assert_allclose(V, expected, rtol=0, atol=1e-12)
    direct = evaluate_policy(step_then_loop(), ONE, method="direct", tol=tol)
    np.testing.assert_allclose(direct, [3.0, 2.0], rtol=0, atol=1e-15)


def test_iterative_evaluation_at_gamma_one_is_refused_word_for_word():
    """The sweeps' error bound divides by 1 - gamma: a proper chain at gamma = 1 is refused, not swept."""
    mdp = MDP(sp.csr_array(np.array([[0.0, 1.0], [0.0, 0.0]])), np.array([[1.0], [2.0]]), 1.0,
              np.array([False, True]))
    with pytest.raises(ValueError) as error:
        evaluate_policy(mdp, ONE, method="iterative")
    assert str(error.value) == ("method: 'iterative' evaluation needs gamma < 1 (its error bound uses 1 - gamma); "
                                "use 'direct'")
    np.testing.assert_array_equal(evaluate_policy(mdp, ONE), [3.0, 2.0])  # auto: direct, 1 + 2


# --- method="auto": the threshold -----------------------------------------------------------------


def test_auto_solves_directly_up_to_the_threshold_and_sweeps_above_it():
    """DIRECT_SOLVE_MAX_STATES states: the exact LU values (2, 0, ...) whatever the tol; one state more:
    the sweeps, stopped by tol = 0.3 after one sweep at the midpoint (1.5, 0.5, ..., 0.5)."""
    n = DIRECT_SOLVE_MAX_STATES
    policy = np.zeros(n, dtype=np.int64)
    np.testing.assert_allclose(evaluate_policy(lonely_earner(n), policy, tol=0.3), exact_lonely(n), rtol=0, atol=1e-15)
    big = lonely_earner(n + 1)
    policy = np.zeros(n + 1, dtype=np.int64)
    np.testing.assert_allclose(evaluate_policy(big, policy, tol=0.3), midpoint_of_one_sweep(n + 1), rtol=0, atol=1e-12)
    direct = evaluate_policy(big, policy, method="direct", tol=0.3)
    np.testing.assert_allclose(direct, exact_lonely(n + 1), rtol=0, atol=1e-15)


def test_auto_solves_directly_at_gamma_one_however_many_states():
    """At gamma = 1 the sweeps are not allowed, so "auto" takes the LU even above the threshold: every
    state steps to the terminal "end" (worth 2) earning 1, so each is worth exactly 3."""
    n = DIRECT_SOLVE_MAX_STATES + 1
    rows = np.arange(n - 1)
    P = sp.csr_array((np.ones(n - 1), (rows, np.full(n - 1, n - 1))), shape=(n, n))
    R = np.ones((n, 1))
    R[-1, 0] = 2.0
    terminal = np.zeros(n, dtype=bool)
    terminal[-1] = True
    V = evaluate_policy(MDP(P, R, 1.0, terminal), np.zeros(n, dtype=np.int64))
    expected = np.full(n, 3.0)
    expected[-1] = 2.0
    np.testing.assert_array_equal(V, expected)


# --- solve_chain's own defaults -------------------------------------------------------------------


def test_solve_chain_defaults_to_auto():
    """Called without a method, solve_chain sweeps above DIRECT_SOLVE_MAX_STATES states (gamma < 1), as
    ``method="auto"`` does: tol = 0.3 stops it at the one-sweep midpoint, not at the LU values."""
    mdp = lonely_earner(DIRECT_SOLVE_MAX_STATES + 1)
    P_pi, R_pi = policy_table(mdp, np.zeros(mdp.n_states, dtype=np.int64))
    V = solve_chain(mdp, P_pi, R_pi, tol=0.3)
    np.testing.assert_allclose(V, midpoint_of_one_sweep(mdp.n_states), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(V, solve_chain(mdp, P_pi, R_pi, "auto", 0.3))


def test_solve_chain_default_tol_is_one_in_a_trillion_of_the_value_scale():
    """``method="iterative"`` without a tol: 1e-12 of the value scale 4, so the sweeps go on until the box
    closes on (3, 2) (a tol near 1 would stop at the first sweep's midpoint (3.5, 2.5))."""
    mdp = step_then_loop()
    P_pi, R_pi = policy_table(mdp, ONE)
    np.testing.assert_allclose(solve_chain(mdp, P_pi, R_pi, "iterative"), [3.0, 2.0], rtol=0, atol=4e-12)


def test_policy_iteration_with_iterative_evaluation_gets_the_exact_values():
    """Policy iteration evaluates with solve_chain's default tol: its values are the LU ones within 1e-12
    of the value scale, and its error bound says so."""
    result = policy_iteration(step_then_loop(), method="iterative")
    np.testing.assert_allclose(result.V, [3.0, 2.0], rtol=0, atol=4e-12)
    assert result.error_bound <= 4e-12
