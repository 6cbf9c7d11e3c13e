"""marl.mdp at gamma = 1: which cycles ``end_components`` refuses and how it says so. Cycles that run
through a collapsed zero-reward end component, the gain threshold ``-GAIN_TOL * max(1, max|R|)``
(strictly above it: refused), "earning" against "cancel" (``GAIN_TOL * scale``, and whether the
cycle's own rewards have both signs), the twelve state names a message lists, the count of states
without an exit, and an MDP whose every state is terminal."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from marl.mdp import MDP, end_components, linear_programming, policy_iteration, value_iteration
from marl.mdp.structure import GAIN_TOL

TAIL = "give them an exit, make the cycle's rewards negative, or use gamma < 1"


def dense_mdp(P, R, terminal, labels=None) -> MDP:
    P = np.asarray(P, dtype=float)
    S, A, _ = P.shape
    return MDP(sp.csr_array(P.reshape(S * A, S)), np.asarray(R, dtype=float), 1.0, np.asarray(terminal, dtype=bool), labels)


def cycle(rewards, exit_reward=-1.0, labels=None) -> MDP:
    """States 0..n-1 on a ring: action 0 steps i -> i+1 (mod n) earning ``rewards[i]``, action 1 ends
    (terminal state n, worth 0) earning ``exit_reward``."""
    n = len(rewards)
    S = n + 1
    P, R = np.zeros((S, 2, S)), np.zeros((S, 2))
    for i, r in enumerate(rewards):
        P[i, 0, (i + 1) % n], R[i, 0] = 1.0, r
        P[i, 1, n], R[i, 1] = 1.0, exit_reward
    return dense_mdp(P, R, np.arange(S) == n, labels)


def refusal(mdp: MDP) -> str:
    with pytest.raises(ValueError) as error:
        end_components(mdp)
    return str(error.value)


def cycle_message(names: str, count: int, why: str) -> str:
    return (f"gamma = 1: a policy can cycle forever through states {names} ({count} states) without reaching a "
            f"terminal state, {why}; {TAIL}")


EARNING = "earning {} per step on average, so V* = +inf there"
CANCEL = "with rewards of both signs that cancel on average, so the total reward oscillates and V* is undefined"


# --- cycles through a collapsed zero-reward end component ------------------------------------------


def through_a_zero_reward_mec(back_reward: float) -> MDP:
    """s0 <-> s1 at reward 0 (a0 each: a zero-reward MEC). s1 a1 -> s2 earning 1, s2 a0 -> s0 earning
    ``back_reward``; s0 a1 and s2 a1 end (terminal s3) earning -1 and 0.5."""
    P = np.zeros((4, 2, 4))
    P[0, 0, 1] = P[0, 1, 3] = P[1, 0, 0] = P[1, 1, 2] = P[2, 0, 0] = P[2, 1, 3] = 1.0
    R = [[0, -1], [0, 1], [back_reward, 0.5], [0, 0]]
    return dense_mdp(P, R, [False, False, False, True])


def test_an_earning_cycle_through_a_zero_reward_end_component_is_refused_naming_every_member():
    """The cycle MEC -> s2 -> MEC earns 1 in two steps: V* = +inf. It leaves the MEC by s1's exit
    action, and the message names every state the policy cycles through: both MEC members and s2."""
    mdp = through_a_zero_reward_mec(0.0)
    assert refusal(mdp) == cycle_message("0, 1, 2", 3, EARNING.format(0.5))


def test_a_losing_cycle_through_a_zero_reward_end_component_is_accepted_and_solved():
    """With s2 -> s0 costing 2 the same cycle loses 1/2 a step: allowed (the MEC's own free actions
    are not part of it). By hand: V(s2) = max(-2 + V(s0), 0.5) = 0.5, V(s0) = V(s1) = max(0, -1,
    1 + V(s2)) = 1.5."""
    mdp = through_a_zero_reward_mec(-2.0)
    ec = end_components(mdp)
    assert ec.mec.tolist() == [0, 0, -1, -1]
    for result in (policy_iteration(mdp), linear_programming(mdp)):
        np.testing.assert_allclose(result.V, [1.5, 1.5, 0.5, 0.0], atol=1e-9)
        assert result.policy[1:3].tolist() == [1, 1]  # s1 leaves to s2, s2 ends


def test_a_cycle_of_a_free_step_and_a_tiny_loss_is_accepted():
    """s0 -> s1 free (no zero-reward cycle: s1 has no free action), s1 -> s0 costs 1e-10: the cycle's
    rewards are all <= 0 and it loses, however little, so it is harmless. s1 ends to the terminal
    s2 (worth 1) at a cost of 0.5: V* = (0.5, 0.5, 1)."""
    P = np.zeros((3, 2, 3))
    P[0, 0, 1] = P[0, 1, 2] = P[1, 0, 0] = P[1, 1, 2] = 1.0
    mdp = dense_mdp(P, [[0, -1], [-1e-10, -0.5], [1, 1]], [False, False, True])
    assert end_components(mdp).n_mecs == 0
    for result in (policy_iteration(mdp), linear_programming(mdp)):
        np.testing.assert_allclose(result.V, [0.5, 0.5, 1.0], atol=1e-9)


@pytest.mark.parametrize("earning_first", [True, False])
def test_an_earning_cycle_is_refused_beside_a_harmless_one(earning_first):
    """Two separate rings, s0 <-> s1 and s2 <-> s3: one loses 1 a step (harmless), the other earns
    1 a step. Whichever is examined first, the earning one is found and named."""
    P = np.zeros((5, 2, 5))
    P[0, 0, 1] = P[1, 0, 0] = P[2, 0, 3] = P[3, 0, 2] = 1.0
    P[:4, 1, 4] = 1.0
    R = np.zeros((5, 2))
    R[:4, 1] = -1.0  # ending costs 1
    R[:2, 0], R[2:4, 0] = (1.0, -1.0) if earning_first else (-1.0, 1.0)
    mdp = dense_mdp(P, R, np.arange(5) == 4)
    names = "0, 1" if earning_first else "2, 3"
    assert refusal(mdp) == cycle_message(names, 2, EARNING.format(1))


# --- the gain threshold --------------------------------------------------------------------------


def test_a_cycle_losing_exactly_the_tolerance_is_accepted():
    """Gain exactly ``-GAIN_TOL * 1`` (2 GAIN_TOL then -4 GAIN_TOL; max|R| = 1): not above the
    threshold, so accepted. V* by hand: s1 ends (-1); s0 steps to s1: -1 + 2 GAIN_TOL."""
    mdp = cycle([2 * GAIN_TOL, -4 * GAIN_TOL])
    end_components(mdp)
    np.testing.assert_allclose(policy_iteration(mdp).V, [-1 + 2 * GAIN_TOL, -1.0, 0.0], rtol=0, atol=1e-12)


def test_the_tolerance_scales_with_the_largest_reward_not_below_one():
    """max|R| = 1 + 3e-9: the threshold is -GAIN_TOL * (1 + 3e-9), and a ring losing 1.5e-9 a step
    (+1, then -(1 + 3e-9)) is below it: accepted. V* = (0, -1, 0): s0 earns 1 and s1 ends."""
    mdp = cycle([1.0, -(1.0 + 3e-9)])
    end_components(mdp)
    np.testing.assert_allclose(policy_iteration(mdp).V, [0.0, -1.0, 0.0], atol=1e-9)


def test_with_large_rewards_a_loss_within_the_scaled_tolerance_is_refused_as_cancelling():
    """max|R| = 100: the threshold is -1e-7, and a ring of +100 then -(100 + 1e-7) loses only 5e-8
    a step: within it, so its rewards count as cancelling."""
    assert refusal(cycle([100.0, -(100.0 + 1e-7)])) == cycle_message("0, 1", 2, CANCEL)


# --- earning or cancelling -----------------------------------------------------------------------


def test_a_ring_gaining_exactly_the_tolerance_with_a_negative_step_cancels():
    """Gain exactly ``+GAIN_TOL * 1`` (4 GAIN_TOL then -2 GAIN_TOL): earning only strictly above the
    tolerance, and the ring has a negative step, so it is refused as cancelling."""
    assert refusal(cycle([4 * GAIN_TOL, -2 * GAIN_TOL])) == cycle_message("0, 1", 2, CANCEL)


def test_with_large_rewards_a_small_gain_with_a_negative_step_cancels():
    """max|R| = 100: +100 then -(100 - 1e-7) gains 5e-8 a step, below GAIN_TOL * 100 = 1e-7: cancelling."""
    assert refusal(cycle([100.0, -(100.0 - 1e-7)])) == cycle_message("0, 1", 2, CANCEL)


def test_a_ring_of_a_free_step_and_a_tiny_gain_earns():
    """0 then +1e-10: within the tolerance of 0, but no step is negative, so nothing cancels: it
    earns 5e-11 a step and V* = +inf."""
    assert refusal(cycle([0.0, 1e-10])) == cycle_message("0, 1", 2, EARNING.format("5e-11"))


# --- the states a message names ----------------------------------------------------------------


@pytest.mark.parametrize("n", [12, 13])
def test_a_refusal_names_at_most_twelve_states_then_an_ellipsis(n):
    labels = [f"s{i}" for i in range(n)] + ["end"]
    mdp = cycle([1.0] * n, labels=labels)
    shown = ", ".join(repr(f"s{i}") for i in range(min(n, 12))) + (" ..." if n > 12 else "")
    assert refusal(mdp) == cycle_message(shown, n, EARNING.format(1))


def test_a_dead_end_refusal_counts_the_states_without_an_exit():
    """s0 -> s1 -> s2 -> s0 costs 1 a step with no way out (3 states); s3 ends at the terminal s4."""
    P = np.zeros((5, 1, 5))
    P[0, 0, 1] = P[1, 0, 2] = P[2, 0, 0] = P[3, 0, 4] = 1.0
    mdp = dense_mdp(P, [[-1], [-1], [-1], [-1], [0]], np.arange(5) == 4, labels=["a", "b", "c", "d", "end"])
    assert refusal(mdp) == (
        "gamma = 1: no terminal state is reachable from state 'a' (3 such states), and no zero-reward cycle "
        "either: every policy collects -inf there. An undiscounted MDP needs an exit from every state (or use gamma < 1)"
    )


def test_an_mdp_whose_every_state_is_terminal_is_solved_at_gamma_one():
    """No live state at all: nothing to refuse, and each state is worth its best terminal reward."""
    mdp = MDP(sp.csr_array((4, 2)), np.array([[1.0, 2.0], [-1.0, -3.0]]), 1.0, np.array([True, True]))
    ec = end_components(mdp)
    assert ec.n_mecs == 0
    for result in (value_iteration(mdp), policy_iteration(mdp)):
        np.testing.assert_array_equal(result.V, [2.0, -1.0])
