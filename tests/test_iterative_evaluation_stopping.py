"""marl.mdp.evaluate_policy(method="iterative"): where MacQueen's bound stops the sweeps and what the
box midpoint returns, on chains of self-loops whose answers are known by hand.

On two separate loops (state 0 earns r, state 1 earns 0, both stay forever) sweep k from V = 0 gives
TV = (r (1 - g^k) / (1 - g), 0) and d = TV - V = (r g^(k-1), 0), so MacQueen's box is
[TV, TV + r g^k / (1 - g)] and its midpoint is off by exactly the half-width h_k = r g^k / (2 (1 - g))
in both states: state 1 (true value 0) returns h_k itself, which shows after which sweep the
evaluation stopped. It must be the first sweep whose proved error (h_k plus the round-off allowance
E / (1 - g), E = backup_error(mdp, max|V|)) is within tol times the value scale max(1, max|R| / (1 - g)).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from marl.mdp import MDP, evaluate_policy
from marl.mdp.backup import backup_error


def two_loops(r: float, gamma: float, unused_reward: float | None = None) -> MDP:
    """States 0 and 1 each stay put; state 0 earns r, state 1 earns 0. With ``unused_reward`` a second
    action (also staying) earns it in both states: the policy [0, 0] never takes it, but it sets the
    MDP's reward scale and so the round-off allowance of every backup."""
    A = 1 if unused_reward is None else 2
    P = sp.csr_array((np.ones(2 * A), (np.arange(2 * A), np.repeat([0, 1], A))), shape=(2 * A, 2))
    R = np.array([[r], [0.0]]) if unused_reward is None else np.array([[r, unused_reward], [0.0, unused_reward]])
    return MDP(P, R, gamma)


def first_sweep_within(mdp: MDP, r: float, gamma: float, tol: float) -> int:
    """The first k whose proved half-width h_k + E_k / (1 - g) is <= tol * scale (by the closed form above)."""
    scale = max(1.0, r / (1.0 - gamma))
    for k in range(1, 200):
        W = r * (1.0 - gamma ** (k - 1)) / (1.0 - gamma)  # max|V| before sweep k
        if r * gamma**k / (2.0 * (1.0 - gamma)) + backup_error(mdp, W) / (1.0 - gamma) <= tol * scale:
            return k
    raise AssertionError("no sweep meets tol")


@pytest.mark.parametrize("r, gamma, tol, unused_reward, k", [
    # scale = 2, tol * scale = 0.022: h_6 = 1/64 <= 0.022 < h_5 = 1/32
    (1.0, 0.5, 0.011, None, 6),
    # scale = max(1, 0.2) = 1, tol * scale = 0.015: h_3 = 0.0125 <= 0.015 < h_2 = 0.025
    (0.1, 0.5, 0.015, None, 3),
    # gamma = 0.8, scale = 5, tol * scale = 0.05: h_k = 2.5 * 0.8^k: h_18 = 0.045 <= 0.05 < h_17 = 0.056
    (1.0, 0.8, 0.01, None, 18),
    # tiny rewards: E is of order 1e-26, so tol = 2e-15 is met at h_16 = 1.5e-15 < 2e-15 < h_15 = 3.1e-15
    (1e-10, 0.5, 2e-15, None, 16),
    # an unused reward of 7.27e11 makes E = 2.45e-4 (E / (1 - g) = 4.9e-4): tol * scale = 0.0012 is met at
    # h_11 + 4.9e-4 = 9.8e-4, not at h_10 + 4.9e-4 = 1.47e-3 (though h_10 alone = 9.8e-4 would be)
    (1.0, 0.5, 0.0006, 7.27e11, 11),
    # E / (1 - g) = 4.9e-4 again: tol * scale = 0.0032 is met at h_9 + 4.9e-4 = 2.44e-3, not at h_8 + 4.9e-4
    (1.0, 0.5, 0.0016, 7.27e11, 9),
])
def test_iterative_evaluation_stops_at_the_first_sweep_that_meets_tol(r, gamma, tol, unused_reward, k):
    mdp = two_loops(r, gamma, unused_reward)
    assert first_sweep_within(mdp, r, gamma, tol) == k  # the hand count in the comment agrees with the closed form
    V = evaluate_policy(mdp, np.array([0, 0]), method="iterative", tol=tol)
    h = r * gamma**k / (2.0 * (1.0 - gamma))
    np.testing.assert_allclose(V, [r / (1.0 - gamma) - h, h], rtol=1e-9, atol=0.0)
    assert np.max(np.abs(V - [r / (1.0 - gamma), 0.0])) <= tol * max(1.0, r / (1.0 - gamma))


@pytest.mark.parametrize("tol", [0.0006, 0.0016, 0.01])
def test_the_round_off_allowance_widens_the_box_on_both_sides(tol):
    """A huge reward on an action the policy never takes makes the round-off allowance E large; it widens
    MacQueen's box by E below and above alike, so the midpoint does not move: the zero-reward loop still
    returns exactly the half-width r g^k / (2 (1 - g)) of the sweep it stopped at, not h_k + E or h_k - E."""
    r, gamma = 1.0, 0.5
    mdp = two_loops(r, gamma, unused_reward=7.27e11)
    E = backup_error(mdp, 2.0)
    assert 2e-4 < E < 3e-4
    V = evaluate_policy(mdp, np.array([0, 0]), method="iterative", tol=tol)
    k = round(np.log(V[1] * 2.0 * (1.0 - gamma) / r) / np.log(gamma))
    assert k == first_sweep_within(mdp, r, gamma, tol)
    assert abs(V[1] - r * gamma**k / (2.0 * (1.0 - gamma))) <= 1e-6 * E


def loop_chain(rewards, probs, gamma: float, terminal=None) -> MDP:
    """One action; state i stays put with probability probs[i] (rows may sum to 1 within 1e-9) and earns rewards[i]."""
    n = len(rewards)
    P = sp.csr_array((np.array(probs, dtype=float), (np.arange(n), np.arange(n))), shape=(n, n))
    if terminal is not None:
        P = sp.csr_array(P.multiply(~np.asarray(terminal)[:, None]))
    return MDP(P, np.array(rewards, dtype=float)[:, None], gamma, None if terminal is None else np.asarray(terminal))


@pytest.mark.parametrize("rewards, probs", [
    # all rewards in (0, 1): the lowest sits on the smallest row sum, the highest on the largest
    ((0.2, 0.6, 0.4), (1 - 5e-10, 1 + 5e-10, 1.0)),
    # all rewards negative: the lowest sits on the largest row sum, the highest on the smallest
    ((-0.6, -0.2, -0.4), (1 + 5e-10, 1 - 5e-10, 1.0)),
    # mixed signs, both extremes on the largest row sum; a middle state holds the smallest
    ((-1.0, 2.0, 0.5), (1 + 5e-10, 1 + 5e-10, 1 - 5e-10)),
    # rewards above 1: the lowest on the smallest row sum, the highest on the largest
    ((1.5, 3.0, 2.0), (1 - 5e-10, 1 + 5e-10, 1.0)),
    # rewards below -1: the lowest on the largest row sum, the highest on the smallest
    ((-3.0, -1.5, -2.0), (1 + 5e-10, 1 - 5e-10, 1.0)),
])
def test_one_sweep_box_uses_the_row_sum_bound_that_makes_it_valid(rewards, probs):
    """With tol = 1 the first sweep (from V = 0: TV = R, d = R) already meets tol. MacQueen's box for row sums in
    [s_min, s_max] takes, for a lower bound lo = min d, g s_min if lo >= 0 else g s_max (and for the upper bound
    hi = max d, g s_max if hi >= 0 else g s_min). Here the states with the extreme rewards are loops on exactly those
    row sums, so both ends of the box are exact values r / (1 - g p): the midpoint is
    R + ((V*_lo - r_lo) + (V*_hi - r_hi)) / 2. At gamma = 1 - 1e-6 a row sum 5e-10 off 1 moves g p / (1 - g p)
    by 1e-3 relative, so a bound built on the wrong row sum shows."""
    gamma = 1.0 - 1e-6
    mdp = loop_chain(rewards, probs, gamma)
    r, p = np.array(rewards), np.array(probs)
    exact = r / (1.0 - gamma * p)
    np.testing.assert_allclose(evaluate_policy(mdp, np.zeros(3, dtype=int), method="direct"), exact, rtol=1e-9)
    lo, hi = int(np.argmin(r)), int(np.argmax(r))
    expected = r + ((exact[lo] - r[lo]) + (exact[hi] - r[hi])) / 2.0
    V = evaluate_policy(mdp, np.zeros(3, dtype=int), method="iterative", tol=1.0)
    np.testing.assert_allclose(V, expected, rtol=1e-7)
    assert np.all(np.abs(V - exact) <= (exact[hi] - exact[lo]) / 2.0 * (1 + 1e-9))


@pytest.mark.parametrize("probs", [(1 - 5e-10, 1 + 5e-10), (1 + 4e-10, 1 + 5e-10), (1 - 5e-10, 1 - 4e-10)])
def test_the_value_scale_uses_the_largest_row_sum(probs):
    """The scale is max(1, max|R| / (1 - g s_max)). Put tol just above / just below what makes the first sweep's
    half-width (exact[hi] - exact[lo]) / 2 pass: it stops after sweep 1 (the one-sweep midpoint) in the first case
    and not in the second. A scale off by 1e-4 relative (at gamma = 1 - 1e-6, 1 - g / s_max instead of
    1 - g s_max) moves one of the two."""
    gamma = 1.0 - 1e-6
    rewards = (0.2, 0.6)
    mdp = loop_chain(rewards, probs, gamma)
    r, p = np.array(rewards), np.array(probs)
    exact = r / (1.0 - gamma * p)
    s_max = max(probs)
    scale = max(1.0, r.max() / (1.0 - gamma * s_max))
    half = (exact[1] - exact[0]) / 2.0
    one_sweep = r + ((exact[0] - r[0]) + (exact[1] - r[1])) / 2.0
    above = evaluate_policy(mdp, np.array([0, 0]), method="iterative", tol=half / scale * (1 + 1e-5))
    np.testing.assert_allclose(above, one_sweep, rtol=1e-8)
    below = evaluate_policy(mdp, np.array([0, 0]), method="iterative", tol=half / scale * (1 - 1e-5))
    assert np.max(np.abs(below - one_sweep) / np.abs(one_sweep)) > 1e-8
    assert np.max(np.abs(below - exact)) <= half * (1 - 1e-5)


def test_a_terminal_state_keeps_zero_inside_the_first_box():
    """A terminal state's row is empty, so its d is not bounded by the row sums: with an exit the box of the
    first sweep is stretched to take in 0. State 0 loops earning 1, state 1 is terminal worth 0.9, gamma = 0.5,
    scale = 2, tol = 0.3: sweep 1 gives TV = d = (1, 0.9), lo = min(0.9, 0) = 0, hi = 1, the box [TV, TV + 1]
    (half-width 0.5 <= 0.6), so V(0) = 1.5, 0.5 from the exact 2, while the terminal state keeps its exact
    value 0.9: the box bounds the others, a terminal's value is its reward."""
    mdp = loop_chain((1.0, 0.9), (1.0, 0.0), 0.5, terminal=[False, True])
    np.testing.assert_allclose(evaluate_policy(mdp, np.array([0, 0]), method="direct"), [2.0, 0.9], rtol=1e-12)
    V = evaluate_policy(mdp, np.array([0, 0]), method="iterative", tol=0.3)
    np.testing.assert_allclose(V, [1.5, 0.9], rtol=1e-12)
    assert V[1] == 0.9
    assert np.max(np.abs(V - [2.0, 0.9])) <= 0.3 * 2.0


def test_a_terminal_state_keeps_zero_inside_the_first_box_for_negative_rewards():
    """The mirror case: state 0 loops earning -1, the terminal state is worth -0.9: hi = max(-0.9, 0) = 0,
    lo = -1, the box [TV - 1, TV], V = (-1.5, -0.9)."""
    mdp = loop_chain((-1.0, -0.9), (1.0, 0.0), 0.5, terminal=[False, True])
    V = evaluate_policy(mdp, np.array([0, 0]), method="iterative", tol=0.3)
    np.testing.assert_allclose(V, [-1.5, -0.9], rtol=1e-12)
    assert V[1] == -0.9
    assert np.max(np.abs(V - [-2.0, -0.9])) <= 0.3 * 2.0
