"""marl.mdp.modified_policy_iteration: the backups it counts, its start at the documented lower bound,
terminal states keeping their own rewards, the default tol, its warning, and the input it refuses."""

from __future__ import annotations

import numpy as np
import pytest

from marl.mdp import MDP
from mdp_cases import three_states

def test_modified_policy_iteration_counts_its_backups_and_meets_its_bound():
    from marl.mdp import modified_policy_iteration, policy_iteration

    mdp = three_states()
    exact = policy_iteration(mdp).V
    result = modified_policy_iteration(mdp, tol=1e-9)
    assert result.method == "modified_policy_iteration" and result.converged is True
    outer = len(result.history)
    assert result.iterations == 20 * (outer - 1) + 1  # m = 20 by default: the last step stops after its greedy backup
    assert result.history[-1] <= 1e-9 < result.history[-2] and result.error_bound <= 1e-9  # stops at the first step within tol
    assert all(isinstance(b, float) for b in result.history)
    assert np.max(np.abs(result.V - exact)) <= result.error_bound
    five = modified_policy_iteration(mdp, tol=1e-9, m=5)
    assert five.iterations == 5 * (len(five.history) - 1) + 1 and np.max(np.abs(five.V - exact)) <= five.error_bound
    one = modified_policy_iteration(mdp, tol=1e-9, m=1)  # m = 1: value iteration from the lower bound
    assert one.iterations == len(one.history)


@pytest.mark.parametrize("rewards, terminal", [
    (((0.3, 0.1), (-0.6, 0.2), (0.45, -0.25)), None),  # a negative reward: start at min R / (1 - gamma)
    (((0.3, 0.1), (0.6, 0.2), (0.45, 0.25)), None),  # rewards >= 0: start at 0
    (((0.3, 0.1), (-0.6, 0.2), (2.5, 2.5)), 2),  # a terminal state starts at its reward
    (((0.3, 0.1), (-0.6, 0.2), (-2.5, -2.5)), 2),  # a terminal reward below every live one is no part of the start
])
def test_modified_policy_iteration_starts_from_the_documented_lower_bound(rewards, terminal):
    from marl.mdp import modified_policy_iteration
    from marl.mdp.backup import q_values
    from marl.warnings import MarlWarning

    mdp = three_states(rewards, 0.5, terminal)
    live = mdp.R[mdp.action_mask & ~mdp.terminal[:, None]]
    V0 = np.full(3, min(0.0, live.min()) / (1 - 0.5))
    if terminal is not None:
        V0[terminal] = mdp.R[terminal].max()
    TV0 = q_values(mdp, V0).max(axis=1)
    with pytest.warns(MarlWarning) as record:
        result = modified_policy_iteration(mdp, tol=1e-9, max_iter=1)
    assert result.residual == pytest.approx(np.max(np.abs(TV0 - V0)), rel=1e-12, abs=0.0)
    assert result.iterations == 20 and len(result.history) == 1 and result.converged is False
    assert str(record[0].message).startswith("modified_policy_iteration: 1 outer steps did not reach tol=1e-09 (error bound ")
    assert "marl/mdp" not in record[0].filename.replace("\\", "/")  # the warning points at the caller, not at marl.mdp


def test_modified_policy_iteration_terminal_states_keep_their_own_rewards():
    from marl.mdp import modified_policy_iteration

    P = np.zeros((1, 3, 3))
    P[0, 0, 1], P[0, 0, 2] = 0.5, 0.5  # state 0 ends in 1 (worth 10) or 2 (worth -4)
    mdp = MDP.from_arrays(P, np.array([0.0, 10.0, -4.0]), 0.5, terminal=np.array([False, True, True]))
    result = modified_policy_iteration(mdp, tol=1e-10, max_iter=3)
    np.testing.assert_allclose(result.V, [0.5 * (0.5 * 10 - 0.5 * 4), 10.0, -4.0], atol=1e-9)
    from marl.warnings import MarlWarning

    with pytest.warns(MarlWarning):  # one step from the start: terminals start at their own rewards, state 0 at 0
        first = modified_policy_iteration(mdp, tol=1e-10, max_iter=1)
    assert first.residual == pytest.approx(0.5 * (0.5 * 10 - 0.5 * 4), rel=1e-12, abs=0.0)


def test_modified_policy_iteration_of_terminal_states_only():
    from marl.mdp import modified_policy_iteration

    mdp = MDP.from_arrays(np.zeros((1, 2, 2)), np.array([3.0, -1.0]), 0.9, terminal=np.array([True, True]))
    np.testing.assert_allclose(modified_policy_iteration(mdp).V, [3.0, -1.0])


@pytest.mark.parametrize("kwargs, message", [
    ({"m": 0}, "m: must be a positive integer (backups per policy), got 0"),
    ({"m": True}, "m: must be a positive integer (backups per policy), got True"),
    ({"m": 2.0}, "m: must be a positive integer (backups per policy), got 2.0"),
])
def test_modified_policy_iteration_rejects_bad_input(kwargs, message):
    from marl.mdp import modified_policy_iteration

    with pytest.raises(ValueError) as error:
        modified_policy_iteration(three_states(), **kwargs)
    assert str(error.value) == message
    with pytest.raises(ValueError) as error:
        modified_policy_iteration(three_states(gamma=1.0))
    assert str(error.value) == "mdp: modified_policy_iteration needs gamma < 1; use value_iteration or policy_iteration"


def test_modified_policy_iteration_default_tol_is_1e_8():
    from marl.mdp import modified_policy_iteration

    result = modified_policy_iteration(three_states(gamma=0.99), m=2)  # bounds 12, 0.12, ..., 1.1e-7, 1.1e-9
    assert result.history[-1] <= 1e-8 < result.history[-2] and len(result.history) == 6
