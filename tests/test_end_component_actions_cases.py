"""marl.mdp.EndComponents on a hand-made gamma = 1 MDP with one zero-reward end component: ``best``'s
collapsed max and choice (the first best exit row on ties; -1, "stay", when no exit earns more than
0), ``actions``' policy of the original MDP (the exit state takes the exit action, the other members
walk to it; a staying MEC takes its internal action), its RuntimeError when a MEC's chosen row is no
exit of it, and the cache of :func:`end_components`."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from marl.mdp import MDP, end_components, q_values


def swap_pair(exit_rewards=(0.0, 0.0), goal_rewards=(1.0, 1.0)) -> MDP:
    """gamma = 1, two actions. s0 and s1 swap places for free (action 0: one zero-reward MEC); action 1
    leaves it: s0 -> g2, s1 -> g3 (terminal), earning ``exit_rewards``; g2 and g3 are worth ``goal_rewards``.
    Flat rows: s0's exit is row 1, s1's exit row 3."""
    P = np.zeros((4, 2, 4))
    P[0, 0, 1] = P[1, 0, 0] = P[0, 1, 2] = P[1, 1, 3] = 1.0
    R = np.array([[0.0, exit_rewards[0]], [0.0, exit_rewards[1]], [goal_rewards[0]] * 2, [goal_rewards[1]] * 2])
    return MDP(sp.csr_array(P.reshape(8, 4)), R, 1.0, np.array([False, False, True, True]))


def line_of_three() -> MDP:
    """gamma = 1, two actions. s0 <-> s1 <-> s2 free moves (action 0 of s0 -> s1, action 0 of s1 -> s0,
    action 1 of s1 -> s2, action 0 of s2 -> s1): one zero-reward MEC {s0, s1, s2}; its only exit is
    action 1 of s2 -> the terminal g3 (row 5). s0's action 1 stays put (internal too)."""
    P = np.zeros((4, 2, 4))
    P[0, 0, 1] = P[0, 1, 0] = P[1, 0, 0] = P[1, 1, 2] = P[2, 0, 1] = P[2, 1, 3] = 1.0
    R = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 0.5], [2.0, 2.0]])
    return MDP(sp.csr_array(P.reshape(8, 4)), R, 1.0, np.array([False, False, False, True]))


def test_the_swap_pair_is_one_end_component_with_two_exits():
    ec = end_components(swap_pair())
    assert ec.n_mecs == 1
    np.testing.assert_array_equal(ec.mec, [0, 0, -1, -1])
    np.testing.assert_array_equal(ec.exit_rows, [1, 3])


# --- best ----------------------------------------------------------------------------------------


def test_best_takes_the_first_of_tied_exit_rows():
    """Both exits are worth 1 (0 on the way, then a goal worth 1): the MEC's value is 1 and both members
    choose row 1 (s0's exit), the first of the two; the goals choose their first action."""
    mdp = swap_pair()
    TV, choice = end_components(mdp).best(q_values(mdp, np.array([0.0, 0.0, 1.0, 1.0])))
    np.testing.assert_array_equal(TV, [1.0, 1.0, 1.0, 1.0])
    np.testing.assert_array_equal(choice, [1, 1, 4, 6])


def test_best_takes_the_better_exit_row():
    mdp = swap_pair(goal_rewards=(1.0, 2.0))
    TV, choice = end_components(mdp).best(q_values(mdp, np.array([0.0, 0.0, 1.0, 2.0])))
    np.testing.assert_array_equal(TV, [2.0, 2.0, 1.0, 2.0])
    np.testing.assert_array_equal(choice, [3, 3, 4, 6])


@pytest.mark.parametrize("goal", [0.0, -1.0])
def test_best_stays_in_the_end_component_unless_an_exit_earns_more_than_zero(goal):
    """Exits worth exactly 0 (or less) do not beat staying forever (worth 0): the members' choice is -1."""
    mdp = swap_pair(goal_rewards=(goal, goal))
    TV, choice = end_components(mdp).best(q_values(mdp, np.array([0.0, 0.0, goal, goal])))
    np.testing.assert_array_equal(TV, [0.0, 0.0, goal, goal])
    np.testing.assert_array_equal(choice, [-1, -1, 4, 6])
    assert choice.dtype == np.int64


# --- actions -------------------------------------------------------------------------------------


@pytest.mark.parametrize("choice, policy", [
    ([1, 1, 4, 6], [1, 0, 0, 0]),    # exit by s0: s0 exits, s1 walks to s0
    ([3, 3, 4, 6], [0, 1, 0, 0]),    # exit by s1: s1 exits, s0 walks to s1
    ([-1, -1, 4, 6], [0, 0, 0, 0]),  # stay: each member takes its internal action 0
])
def test_actions_exit_the_end_component_where_its_choice_says(choice, policy):
    ec = end_components(swap_pair())
    result = ec.actions(np.array(choice))
    assert result.dtype == np.int64
    np.testing.assert_array_equal(result, policy)


def test_actions_walk_every_member_to_the_exit_state_by_free_moves():
    """In the line s0 - s1 - s2 exiting from s2: s2 exits (action 1), s1 steps to s2 (action 1), s0 to s1
    (action 0); a policy that ends in the goal, worth its 2.5 from every member."""
    mdp = line_of_three()
    ec = end_components(mdp)
    np.testing.assert_array_equal(ec.mec, [0, 0, 0, -1])
    TV, choice = ec.best(q_values(mdp, np.array([0.0, 0.0, 0.0, 2.0])))
    np.testing.assert_array_equal(choice, [5, 5, 5, 6])
    np.testing.assert_array_equal(ec.actions(choice), [0, 1, 1, 0])


def test_actions_refuse_a_choice_that_is_no_exit_of_the_end_component():
    """A member's chosen row must leave its own MEC: row 4 (the goal g2's action) cannot be walked to."""
    ec = end_components(swap_pair())
    with pytest.raises(RuntimeError) as error:
        ec.actions(np.array([4, 4, 4, 6]))
    assert str(error.value) == "end component: a member cannot reach its exit state"


# --- the cache -----------------------------------------------------------------------------------


def test_end_components_analyses_an_mdp_once():
    """The analysis is cached on the MDP: a second call returns the very same object."""
    mdp = swap_pair()
    first = end_components(mdp)
    assert end_components(mdp) is first
    assert end_components(swap_pair()) is not first  # another MDP gets its own
