"""marl.mdp.evaluate_policy: iterative evaluation within its tolerance, deterministic and stochastic
policies by hand, the stochastic tables it refuses, its methods, and a policy that never ends at gamma = 1."""

from __future__ import annotations

import numpy as np
import pytest

from mdp_cases import masked_two, three_states

@pytest.mark.parametrize("rewards, terminal, gamma", [
    (((0.3, 0.1), (-0.6, 0.2), (0.45, -0.25)), None, 0.99),
    (((0.3, 0.1), (0.6, 0.2), (0.45, 0.25)), None, 0.99),
    (((-0.3, -0.1), (-0.6, -0.2), (-0.45, -0.25)), None, 0.995),
    (((0.3, 0.1), (-0.6, 0.2), (2.5, 2.5)), 2, 0.99),
    (((-0.3, -0.1), (-0.6, -0.2), (-3.0, -3.0)), 2, 0.99),
])
@pytest.mark.parametrize("tol", [1e-3, 1e-6])
def test_iterative_evaluation_meets_its_tolerance(rewards, terminal, gamma, tol):
    from marl.mdp import evaluate_policy

    mdp = three_states(rewards, gamma, terminal)
    for policy in ([0, 0, 0], [1, 0, 1], [0, 1, 1]):
        exact = evaluate_policy(mdp, np.array(policy), method="direct")
        approx = evaluate_policy(mdp, np.array(policy), method="iterative", tol=tol)
        scale = max(1.0, np.abs(mdp.R).max() / (1 - gamma))
        assert np.max(np.abs(approx - exact)) <= tol * scale


def test_stochastic_and_deterministic_values():
    from marl.mdp import evaluate_policy

    mdp = masked_two()
    # s: stay, earning 1 (V = 2 at gamma 0.5); t: 1/4 of "x" (0 reward, to s/t evenly), 3/4 of "y" (2, stay in t)
    # V_t = 0.25 * (0 + 0.5 * (2 + V_t) / 2) + 0.75 * (2 + 0.5 V_t)  =>  V_t = 26 / 9
    np.testing.assert_allclose(evaluate_policy(mdp, np.array([[1.0, 0.0], [0.25, 0.75]])), [2.0, 26 / 9], rtol=1e-12)
    np.testing.assert_allclose(evaluate_policy(mdp, np.array([[1, 0], [0, 1]])), [2.0, 4.0], rtol=1e-12)  # integer table
    np.testing.assert_allclose(evaluate_policy(mdp, np.array([0, 1])), [2.0, 4.0], rtol=1e-12)
    with pytest.raises(ValueError) as error:
        evaluate_policy(mdp, np.array([0, 0]), method="lu")
    assert str(error.value) == "method: must be one of 'auto', 'direct', 'iterative', got 'lu'"
    with pytest.raises(ValueError) as error:
        evaluate_policy(mdp.with_gamma(1.0), np.array([0, 0]))
    assert str(error.value) == ("policy: at gamma = 1 a policy may loop forever only where it earns exactly 0; from state 's' "
                                "it never reaches a terminal state and keeps earning 1")


@pytest.mark.parametrize("policy, message", [
    (np.ones((2, 3)), "policy: a stochastic policy must be a (2, 2) array of probabilities, got float64 (2, 3)"),
    (np.array([["a", "b"], ["c", "d"]]), "policy: a stochastic policy must be a (2, 2) array of probabilities, got <U1 (2, 2)"),
    (np.array([[np.nan, 0], [0.5, 0.5]]), "policy: probabilities must be finite and >= 0"),
    (np.array([[1.5, -0.5], [0.5, 0.5]]), "policy: probabilities must be finite and >= 0"),
    (np.array([[0.9, 0], [0.5, 0.5]]), "policy: each state's probabilities must sum to 1; state 's' sums to 0.9"),
    (np.array([[0.5, 0.5], [0.5, 0.5]]), "policy: state 's' gives probability to an action its action_mask forbids"),
])
def test_stochastic_policies_are_checked(policy, message):
    from marl.mdp import evaluate_policy

    with pytest.raises(ValueError) as error:
        evaluate_policy(masked_two(), policy)
    assert str(error.value) == message
