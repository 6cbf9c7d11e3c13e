"""What marl.mdp.policy_iteration reports at gamma < 1, on small hand-made cases: its method name and
guarantee string (the note that the policy is optimal), the residual max|T V - V| of its final values,
the policy it kept (on a tie it keeps policy0's action, not the first greedy one), and the exact
round-off threshold (an action better by exactly 10 * ROUNDOFF does not replace the current one)."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from marl.mdp import MDP, ROUNDOFF, evaluate_policy, policy_iteration
from marl.mdp.backup import describe
from mdp_cases import three_states

NOTE = "the policy is optimal (no action improves it by more than round-off)"


def two_actions_to_a_goal(r0: float, r1: float, gamma: float = 0.9) -> MDP:
    """s0's two actions both go to the terminal s1 (worth 0), earning r0 and r1: Q(s0, a) = R exactly."""
    P = np.array([[[0.0, 1.0], [0.0, 1.0]], [[0.0, 0.0], [0.0, 0.0]]])
    return MDP(sp.csr_array(P.reshape(4, 2)), np.array([[r0, r1], [0.0, 0.0]]), gamma, np.array([False, True]))


def test_policy_iteration_names_itself_and_says_its_policy_is_optimal():
    result = policy_iteration(three_states())
    assert result.method == "policy_iteration" and result.converged is True
    assert result.guarantee == describe("policy_iteration", result.error_bound, result.policy_gap, NOTE)
    assert result.guarantee.endswith("; " + NOTE)
    assert result.guarantee.startswith(f"policy_iteration: max|V - V*| <= {result.error_bound:.3g} (proved")


def test_policy_iterations_residual_is_max_abs_tv_minus_v_of_its_final_values():
    """residual = max_s |max_a Q(s, a) - V(s)| for the returned V and Q: round-off small, as V is V_pi*."""
    result = policy_iteration(three_states(gamma=0.95))
    expected = float(np.max(np.abs(result.Q.max(axis=1) - result.V)))
    assert result.residual == expected
    assert result.residual < 1e-12


def test_policy_iterations_residual_after_one_iteration_is_that_of_policy0():
    """Stopped after one evaluation of a non-optimal policy0, the residual is max|T V_pi0 - V_pi0|, far from 0."""
    mdp = three_states()
    start = np.array([1, 0, 1])
    one = policy_iteration(mdp, policy0=start, max_iter=1)
    V = evaluate_policy(mdp, start, method="direct")
    np.testing.assert_allclose(one.V, V, rtol=0, atol=1e-12)
    assert one.residual == float(np.max(np.abs(one.Q.max(axis=1) - one.V)))
    assert 0.01 < one.residual < 1.0


def test_on_a_tie_policy_iteration_keeps_the_action_of_policy0():
    """Both actions earn 0.5: neither improves on the other, so the returned policy is policy0's (action 1
    in s0), not the first greedy action; it is optimal, with V = (0.5, 0)."""
    mdp = two_actions_to_a_goal(0.5, 0.5)
    result = policy_iteration(mdp, policy0=np.array([1, 1]))
    assert result.iterations == 1 and result.converged is True
    assert result.policy.tolist() == [1, 1]
    np.testing.assert_array_equal(result.V, [0.5, 0.0])
    assert result.policy_gap <= 1e-12
    assert policy_iteration(mdp, policy0=np.array([0, 0])).policy.tolist() == [0, 0]


def test_an_action_better_by_exactly_the_round_off_threshold_does_not_replace_the_current_one():
    """max|V| = 0.5 <= 1, so the threshold is 10 * ROUNDOFF: with R(s0, 1) = 0.5 + threshold (rounded)
    Q(s0, 1) equals Q(s0, 0) + threshold exactly, and the strict test keeps action 0."""
    threshold = 10.0 * ROUNDOFF
    mdp = two_actions_to_a_goal(0.5, 0.5 + threshold)
    result = policy_iteration(mdp, policy0=np.array([0, 0]))
    assert result.policy.tolist() == [0, 0] and result.iterations == 1
    above = two_actions_to_a_goal(0.5, 0.5 + 2.0 * threshold)
    assert policy_iteration(above, policy0=np.array([0, 0])).policy.tolist() == [1, 0]
