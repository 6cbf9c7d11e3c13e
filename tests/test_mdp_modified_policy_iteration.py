"""marl.mdp.modified_policy_iteration: the backups it counts, its two starts (the documented constant lower
bound, and the best-first pass that is checked and falls back to it), terminal states keeping their own
rewards, the default tol, its warning, and the input it refuses."""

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
    (((0.3, 0.1), (-0.6, 0.2), (-2.5, -2.5)), 2),  # a terminal reward below c lowers c: min R / (1 - gamma) is then no lower bound
])
def test_modified_policy_iteration_starts_from_the_documented_lower_bound(rewards, terminal):
    from marl.mdp import modified_policy_iteration
    from marl.mdp.backup import q_values
    from marl.warnings import MarlWarning

    mdp = three_states(rewards, 0.5, terminal)
    live = mdp.R[mdp.action_mask & ~mdp.terminal[:, None]]
    V0 = np.full(3, min(0.0, live.min() / (1 - 0.5), mdp.R[mdp.terminal].min(initial=0.0)))
    if terminal is not None:
        V0[terminal] = mdp.R[terminal].max()
    TV0 = q_values(mdp, V0).max(axis=1)
    assert np.all(TV0 >= V0 - 1e-15)  # the start is a sub-solution: T V0 >= V0
    with pytest.warns(MarlWarning) as record:
        result = modified_policy_iteration(mdp, tol=1e-9, max_iter=1, start="lower")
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

    with pytest.warns(MarlWarning):  # one step from the start: terminals start at their own rewards, state 0 at -4
        first = modified_policy_iteration(mdp, tol=1e-10, max_iter=1, start="lower")
    assert first.residual == pytest.approx(0.5 * (0.5 * 10 - 0.5 * 4) + 4, rel=1e-12, abs=0.0)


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


def test_the_best_first_start_pays_on_a_maze():
    """The issue's case, small: on a maze the constant start is still 78 off after one backup, the
    best-first start is at V* (policy iteration's values) to round-off, proved by that one backup."""
    from marl.mdp import grid_maze, modified_policy_iteration, policy_iteration
    from marl.warnings import MarlWarning

    mdp = grid_maze(2000, seed=1)
    exact = policy_iteration(mdp).V
    with pytest.warns(MarlWarning):
        lower = modified_policy_iteration(mdp, max_iter=1, start="lower")
    assert lower.error_bound > 50 and lower.guarantee.endswith("started from the constant lower bound")
    best = modified_policy_iteration(mdp, max_iter=1)  # "auto": the maze has terminal states
    assert best.converged and best.iterations == 1 and best.error_bound < 1e-11
    assert "started best-first (1417 states raised, work of 18.1 backups)" in best.guarantee
    assert np.max(np.abs(best.V - exact)) <= best.error_bound + 1e-11  # PI's own values: exact to about 1e-11
    assert np.array_equal(best.policy, policy_iteration(mdp).policy) or best.policy_gap < 1e-9


def test_the_best_first_pass_keeps_a_sub_solution_below_v_star_and_keeps_to_its_budget():
    from marl.mdp import grid_maze, policy_iteration
    from marl.mdp.backup import backup_error, q_values
    from marl.mdp.discounted import is_sub_solution, lower_start
    from marl.mdp.kernels import best_first_pass

    mdp = grid_maze(400, seed=3)
    exact = policy_iteration(mdp).V
    c = lower_start(mdp)
    tiny = backup_error(mdp, 1.0)
    runs = {}
    for budget in (1.5, 5.0, np.inf):
        V = c.copy()
        order, work = best_first_pass(mdp, V, tiny, budget)
        TV = q_values(mdp, V).max(axis=1)
        assert is_sub_solution(mdp, V, TV) and np.all(V >= c) and np.all(V <= exact + 1e-10)
        closed = np.sort(order[~mdp.terminal[order]])
        assert np.unique(order).size == order.size and np.all(np.isin(closed, np.flatnonzero(V > c)))  # once each
        assert mdp.terminal[order[0]] and V[order[0]] == 1.0  # the best state first: the goal
        assert np.all(np.diff(V[order[:5]]) <= 0)  # then down the values
        assert work <= budget + 0.2  # it stops at the first closing past the budget (one closing: < 0.2 backups here)
        runs[budget] = (V, work)
    assert 1.5 <= runs[1.5][1] and 5.0 <= runs[5.0][1] < runs[np.inf][1] == pytest.approx(21.18, abs=0.01)
    assert np.array_equal(np.sort(order[~mdp.terminal[order]]), np.flatnonzero(V > c))  # unbounded: the heap empties
    gap = {b: float(np.max(exact - V)) for b, (V, _) in runs.items()}
    assert gap[1.5] > gap[5.0] > gap[np.inf] and gap[np.inf] < 1e-12  # more work, closer; unbounded: V* itself


def test_a_best_first_start_that_fails_its_check_falls_back_to_the_lower_bound(monkeypatch):
    import marl.mdp.discounted as discounted
    from marl.mdp import grid_maze
    from marl.warnings import MarlWarning

    mdp = grid_maze(400, seed=3)

    def too_high(mdp_, V, tiny=0.0, budget=np.inf):  # a "start" above V*: T V0 < V0 somewhere
        V[~mdp_.terminal] = 5.0
        return np.flatnonzero(~mdp_.terminal), 1.0

    with pytest.warns(MarlWarning):
        lower = discounted.modified_policy_iteration(mdp, max_iter=1, start="lower")
    monkeypatch.setattr(discounted, "best_first_pass", too_high)
    with pytest.warns(MarlWarning):
        fallback = discounted.modified_policy_iteration(mdp, max_iter=1, start="best-first")
    assert fallback.guarantee.endswith("the best-first start failed its check (T V0 >= V0); started from the "
                                       "constant lower bound")
    assert fallback.residual == lower.residual and fallback.error_bound == lower.error_bound
    assert np.array_equal(fallback.V, lower.V)


def test_auto_starts_best_first_only_where_there_are_terminal_states():
    from marl.mdp import modified_policy_iteration, random_mdp

    free = modified_policy_iteration(random_mdp(50, 3, 3, gamma=0.9, seed=2), tol=1e-9)
    assert free.guarantee.endswith("started from the constant lower bound")
    goals = modified_policy_iteration(random_mdp(50, 3, 3, gamma=0.9, seed=2, n_terminal=3), tol=1e-9)
    assert "; started best-first (" in goals.guarantee
    with pytest.raises(ValueError) as error:
        modified_policy_iteration(three_states(), start="upper")
    assert str(error.value) == "start: must be one of ('auto', 'best-first', 'lower'), got 'upper'"
