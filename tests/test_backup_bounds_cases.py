"""marl.mdp.backup's certified bounds on hand-made MDPs whose V* and V_pi are known in closed form:
MacQueen's box around V* (Puterman 1994, Thm 6.6.6, widened by row sums that differ from 1 and by
round-off), the lower bound on V_pi of one policy, Singh & Yee's greedy gap bound, the midpoint of a
box, the a priori value scale and tol floor, and discounted.finish, which puts them into a SolveResult.

Each bound is checked twice: it is *valid* (it contains the hand-computed V* / lies below V_pi) and it
is the *documented* expression (the module docstring of marl.mdp.backup), evaluated here in exact
rational arithmetic from the same float inputs: ``E`` = backup_error, ``d = TW - W`` widened by ``E``
and one rounding of ``max|d|``, ``k = g / (1 - g)`` with ``g = gamma * sigma`` per side, a slack of
``4 u`` times the sizes involved. The cases put a state at ``TW = 0`` so that the round-off terms are
the whole value there and a changed term moves the result by far more than the comparison's 1e-12.
The lower bound on V_pi is also checked against the theorem's bound in exact arithmetic on seeded
random cases: its own float64 rounding must be covered by its slack.
"""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import pytest

from marl.mdp import MDP
from marl.mdp.backup import (
    backup_error,
    certify,
    greedy_gap_bound,
    macqueen_box,
    midpoint,
    policy_lower_bound,
    q_values,
    max_over_actions,
    tol_floor,
    value_scale,
)
from marl.mdp.discounted import finish
from marl.mdp.model import UNIT

GAMMA = 0.99
DELTA = 5e-10  # rows may sum to 1 within ROW_SUM_TOL = 1e-9: sigma_min != sigma_max by ~1e-9
R_SMALL = 2.0 ** -10  # every value below 1, so a max(1, ...) anywhere shows


def loops(rewards, probabilities, gamma=GAMMA) -> MDP:
    """One action per state, a self-loop of the given probability: V*(s) = r_s / (1 - gamma p_s)."""
    P = np.diag(np.asarray(probabilities, dtype=float))[None]
    return MDP.from_arrays(P, np.asarray(rewards, dtype=float)[:, None], gamma)


def loops_v_star(rewards, probabilities, gamma=GAMMA):
    return np.array([r / (1.0 - gamma * p) for r, p in zip(rewards, probabilities)])


def exits(r0=1.0, t1=0.25, r2=0.5, t3=0.125, gamma=0.9) -> MDP:
    """s0 -> s1 (terminal, reward t1), s2 -> s3 (terminal, reward t3): V* = (r0 + g t1, t1, r2 + g t3, t3)."""
    P = np.zeros((1, 4, 4))
    P[0, 0, 1] = P[0, 2, 3] = 1.0
    R = np.array([[r0], [t1], [r2], [t3]])
    return MDP.from_arrays(P, R, gamma, terminal=np.array([False, True, False, True]))


def exits_v_star(r0=1.0, t1=0.25, r2=0.5, t3=0.125, gamma=0.9):
    return np.array([r0 + gamma * t1, t1, r2 + gamma * t3, t3])


PROBS = (1.0 - DELTA, 1.0 + DELTA)
# (name, mdp, W, V*): d = TW - W with min 0 (lo < 0, 0 <= hi < 1), max 0 (hi > 0 small, lo << 0),
# all d < 0 (hi < 0: W above V*), all d > 0 (lo > 0, below 1), and an MDP with exits.
CASES = [
    ("d>=0", loops([0.0, R_SMALL], PROBS), np.zeros(2), loops_v_star([0.0, R_SMALL], PROBS)),
    ("d<=0", loops([0.0, -R_SMALL], PROBS), np.zeros(2), loops_v_star([0.0, -R_SMALL], PROBS)),
    ("d<0", loops([R_SMALL, R_SMALL], PROBS), np.array([0.5, 0.5]), loops_v_star([R_SMALL, R_SMALL], PROBS)),
    ("d>0", loops([R_SMALL, 2 * R_SMALL], PROBS), np.zeros(2), loops_v_star([R_SMALL, 2 * R_SMALL], PROBS)),
    ("exits", exits(), np.zeros(4), exits_v_star()),
]
IDS = [c[0] for c in CASES]


def documented_box(mdp, W, TW):
    """MacQueen's box as marl.mdp.backup documents it, in exact arithmetic from the float inputs."""
    u, gamma = F(UNIT), F(mdp.gamma)
    E = F(backup_error(mdp, float(np.abs(W).max())))
    d = [F(t) - F(w) for t, w in zip(TW, W)]
    E_d = E + u * max(abs(x) for x in d)
    lo, hi = min(d) - E_d, max(d) + E_d
    if mdp.terminal.any():
        lo, hi = min(lo, F(0)), max(hi, F(0))
    s_min, s_max = (F(s) for s in mdp.row_sum_range)
    g_lo = gamma * (s_min if lo >= 0 else s_max)
    g_hi = gamma * (s_max if hi >= 0 else s_min)
    add_lo, add_hi = lo * g_lo / (1 - g_lo), hi * g_hi / (1 - g_hi)
    lower, upper = [], []
    for s, t in enumerate(TW):
        slack = 4 * u * (abs(F(t)) + max(abs(add_lo), abs(add_hi)))
        if mdp.terminal[s]:
            lower.append(F(mdp.R[s].max()))
            upper.append(F(mdp.R[s].max()))
        else:
            lower.append(F(t) - E + add_lo - slack)
            upper.append(F(t) + E + add_hi + slack)
    return lower, upper


def documented_policy_lower_bound(mdp, V, Q, policy):
    u, gamma = F(UNIT), F(mdp.gamma)
    TpiV = [F(Q[s, a]) for s, a in enumerate(policy)]
    E = F(backup_error(mdp, float(np.abs(V).max())))
    d = [t - F(v) for t, v in zip(TpiV, V)]
    lo = min(d) - E - u * max(abs(x) for x in d)
    if mdp.terminal.any():
        lo = min(lo, F(0))
    s_min, s_max = (F(s) for s in mdp.row_sum_range)
    g = gamma * (s_min if lo >= 0 else s_max)
    add = lo * g / (1 - g)
    return [F(mdp.R[s].max()) if mdp.terminal[s] else t - E + add - 4 * u * (abs(t) + abs(add))
            for s, t in enumerate(TpiV)]


def assert_matches(actual, expected, rtol=1e-12):
    for s, (a, e) in enumerate(zip(actual, expected)):
        assert abs(F(float(a)) - e) <= F(rtol) * abs(e), (s, float(a), float(e))


# --- MacQueen's box ----------------------------------------------------------------------------


@pytest.mark.parametrize("name, mdp, W, v_star", CASES, ids=IDS)
def test_macqueens_box_contains_v_star_and_is_the_documented_box(name, mdp, W, v_star):
    TW = max_over_actions(q_values(mdp, W))
    lower, upper = macqueen_box(mdp, W, TW)
    assert np.all(lower <= v_star) and np.all(v_star <= upper)
    expected_lower, expected_upper = documented_box(mdp, W, TW)
    assert_matches(lower, expected_lower)
    assert_matches(upper, expected_upper)


def test_macqueens_box_by_hand_on_self_loops():
    """Rows summing to exactly 1, W = 0: TW = R, d = R, and the box is R + k [min R, max R] up to round-off."""
    mdp = loops([0.0, 0.25], [1.0, 1.0], gamma=0.5)  # k = 1
    lower, upper = macqueen_box(mdp, np.zeros(2), np.array([0.0, 0.25]))
    np.testing.assert_allclose(lower, [0.0, 0.25], atol=1e-15)
    np.testing.assert_allclose(upper, [0.25, 0.5], atol=1e-15)
    assert lower[0] < 0.0 < 0.25 < upper[0]  # the round-off widening points outwards on both sides


def test_macqueens_box_with_exits_adds_zero_to_the_difference_range():
    """W = 0 below V* with every d > 0: an exit state may still follow, so the lower side adds k * 0, not
    k * min d (which would put the lower bound above V*(s0) = 1 + 0.9 * 0.25)."""
    mdp = exits()
    TW = max_over_actions(q_values(mdp, np.zeros(4)))
    lower, upper = macqueen_box(mdp, np.zeros(4), TW)
    assert 1.0 - 1e-14 < lower[0] <= 1.0
    assert lower[1] == upper[1] == 0.25 and lower[3] == upper[3] == 0.125


def test_macqueens_box_is_exact_for_zero_rewards_and_w_zero():
    """No reward, W = 0: nothing is rounded (every term is 0), so the box is the single point V* = 0."""
    mdp = loops([0.0, 0.0], PROBS)
    lower, upper = macqueen_box(mdp, np.zeros(2), np.zeros(2))
    assert np.all(lower == 0.0) and np.all(upper == 0.0)


# --- the lower bound on V_pi ------------------------------------------------------------------


@pytest.mark.parametrize("name, mdp, W, v_star", CASES, ids=IDS)
def test_policy_lower_bound_lies_below_v_pi_and_is_the_documented_bound(name, mdp, W, v_star):
    Q = q_values(mdp, W)
    policy = np.zeros(mdp.n_states, dtype=np.int64)  # one action: pi is optimal, V_pi = V*
    lower = policy_lower_bound(mdp, W, Q, policy)
    assert np.all(lower <= v_star)
    assert_matches(lower, documented_policy_lower_bound(mdp, W, Q, policy))


def rigorous_policy_lower_bound(mdp, V, Q, policy):
    """The theorem's bound in exact arithmetic, before any allowance for rounding the bound itself:
    TpiV - E + k (min(TpiV - V) - E), k = g / (1 - g). The float64 result must not exceed it."""
    TpiV = [F(Q[s, a]) for s, a in enumerate(policy)]
    E = F(backup_error(mdp, float(np.abs(V).max())))
    lo = min(t - F(v) for t, v in zip(TpiV, V)) - E
    s_min, s_max = (F(s) for s in mdp.row_sum_range)
    g = F(mdp.gamma) * (s_min if lo >= 0 else s_max)
    return [t - E + lo * g / (1 - g) for t in TpiV]


def test_policy_lower_bound_never_exceeds_the_exact_bound_after_its_own_rounding():
    """Seeded self-loop MDPs of every scale, a state with TpiV = 0 and a random V: the float64 bound,
    whose own rounding (a few units of round-off) is covered by its slack, stays at or below the
    exact-arithmetic bound in every state."""
    rng = np.random.default_rng(1)
    for _ in range(400):
        gamma = float(rng.uniform(0.05, 0.99))
        rewards = rng.normal(size=3) * 10.0 ** rng.integers(-3, 4)
        V = rng.normal(size=3) * 10.0 ** rng.integers(-3, 4)
        rewards[0] = V[0] = 0.0
        mdp = loops(list(rewards), [1.0] * 3, gamma=gamma)
        Q = q_values(mdp, V)
        policy = np.zeros(3, dtype=np.int64)
        lower = policy_lower_bound(mdp, V, Q, policy)
        for got, bound in zip(lower, rigorous_policy_lower_bound(mdp, V, Q, policy)):
            assert F(float(got)) <= bound, (gamma, rewards, V)


def test_policy_lower_bound_gives_each_terminal_state_its_own_reward():
    mdp = exits(t1=0.25, t3=-0.75)
    lower = policy_lower_bound(mdp, np.zeros(4), q_values(mdp, np.zeros(4)), np.zeros(4, dtype=np.int64))
    assert lower[1] == 0.25 and lower[3] == -0.75


def test_policy_lower_bound_of_a_worse_action_is_below_its_value():
    """Two actions in a single state: stay for 1/4 or stay for 0. The lower bound for 'stay for 0'
    is about 0 (V_pi = 0), not the optimal 0.25 / (1 - gamma)."""
    P = np.array([[[1.0]], [[1.0]]])
    mdp = MDP.from_arrays(P, np.array([[0.25, 0.0]]), 0.5)
    V = np.array([0.5])  # V* = 0.5
    lower = policy_lower_bound(mdp, V, q_values(mdp, V), np.array([1]))
    assert -1e-14 < lower[0] <= 0.0  # TpiV = 0.25, d = -0.25, k = 1: 0.25 - 0.25 = V_pi


# --- certify ------------------------------------------------------------------------------------


@pytest.mark.parametrize("name, mdp, W, v_star", CASES, ids=IDS)
def test_certify_bounds_the_error_of_w_and_the_gap_of_its_greedy_policy(name, mdp, W, v_star):
    bound, gap, Q = certify(mdp, W)
    assert np.max(np.abs(W - v_star)) <= bound
    lower, upper = macqueen_box(mdp, W, max_over_actions(Q))
    assert bound == np.max(np.maximum(W - lower, upper - W))
    assert gap >= 0.0


# --- Singh & Yee's greedy gap bound --------------------------------------------------------------


def documented_greedy_gap(mdp, V, Q, policy, bound):
    E = F(backup_error(mdp, float(np.abs(V).max())))
    TV = max_over_actions(Q)
    delta = max(F(TV[s]) - F(Q[s, a]) for s, a in enumerate(policy)) + 2 * E
    g = F(mdp.gamma) * F(mdp.row_sum_range[1])
    return (2 * g * F(bound) + delta) / (1 - g)


def two_actions(gamma=0.9, p=1.0 + DELTA) -> MDP:
    """One state, stay for 0.25 or stay for 0.125 (rows summing to p)."""
    P = np.array([[[p]], [[p]]])
    return MDP.from_arrays(P, np.array([[0.25, 0.125]]), gamma)


@pytest.mark.parametrize("action, bound", [(0, 0.0), (0, 1e-3), (1, 0.0), (1, 2e-3)])
def test_greedy_gap_bound_is_singh_and_yees_bound_rounded_up(action, bound):
    """(2 g bound + delta) / (1 - g) with delta = the policy's shortfall in Q plus 2 E, never below the
    exact value of that expression and above it by round-off only."""
    mdp = two_actions()
    V = np.array([0.5])
    Q = q_values(mdp, V)
    policy = np.array([action])
    got = greedy_gap_bound(mdp, V, Q, policy, bound)
    exact = documented_greedy_gap(mdp, V, Q, policy, bound)
    assert exact <= F(got) <= exact * (1 + F(1e-13))


def test_greedy_gap_bound_is_zero_with_nothing_to_round():
    mdp = loops([0.0, 0.0], [1.0, 1.0])
    V = np.zeros(2)
    assert greedy_gap_bound(mdp, V, q_values(mdp, V), np.zeros(2, dtype=np.int64), 0.0) == 0.0


@pytest.mark.parametrize("bound", [float("inf"), float("nan")])
def test_greedy_gap_bound_of_an_unknown_bound_is_infinite(bound):
    mdp = two_actions()
    V = np.array([0.5])
    assert greedy_gap_bound(mdp, V, q_values(mdp, V), np.array([0]), bound) == float("inf")


@pytest.mark.parametrize("all_terminal", [False, True])
def test_greedy_gap_bound_at_gamma_one_is_infinite(all_terminal):
    """Singh & Yee need gamma sigma < 1; at gamma = 1 the bound is inf, even with rows summing to exactly
    1 (no active rows at all: sigma = 1, g = 1 exactly)."""
    if all_terminal:
        mdp = MDP.from_arrays(np.zeros((1, 2, 2)), np.array([[1.0], [2.0]]), 1.0, terminal=np.array([True, True]))
    else:
        mdp = loops([0.0, -1.0], [1.0, 1.0], gamma=1.0)
    V = np.zeros(2)
    assert greedy_gap_bound(mdp, V, q_values(mdp, V), np.zeros(2, dtype=np.int64), 0.5) == float("inf")


# --- midpoint -------------------------------------------------------------------------------------


def test_midpoint_of_a_box_with_exact_midpoint():
    mid, dist = midpoint(np.array([1.0, 3.0]), np.array([3.0, 5.0]))
    np.testing.assert_array_equal(mid, [2.0, 4.0])
    assert 1.0 < dist <= 1.0 + 1e-14  # the exact half-width 1 plus a rounding of the midpoint


def test_midpoint_of_a_box_centred_on_zero_is_its_half_width_exactly():
    half = 2.0 ** -10
    mid, dist = midpoint(np.array([-half, -half / 2]), np.array([half, half / 2]))
    np.testing.assert_array_equal(mid, [0.0, 0.0])
    assert dist == half


def test_midpoint_distance_covers_every_corner_after_rounding():
    rng = np.random.default_rng(5)
    lower = rng.normal(size=50) * 1e6
    upper = lower + rng.random(50) * 1e-3
    mid, dist = midpoint(lower, upper)
    worst = max(max(F(m) - F(lo), F(up) - F(m)) for m, lo, up in zip(mid, lower, upper))
    assert worst <= F(dist) <= worst + F(1e-8)


def test_midpoint_of_an_empty_box():
    mid, dist = midpoint(np.zeros(0), np.zeros(0))
    assert mid.shape == (0,) and dist == 0.0


# --- value scale and tol floor -------------------------------------------------------------------


def test_value_scale_of_zero_rewards_is_zero():
    assert value_scale(loops([0.0, 0.0], [1.0, 1.0])) == 0.0


def test_value_scale_is_max_live_reward_over_one_minus_g_plus_max_terminal_reward():
    """Live rewards 1 and 0.5, terminal rewards 0.25 and -3: max|V*| <= 1 / (1 - 0.9 sigma_max) + 3."""
    mdp = exits(r0=1.0, t1=0.25, r2=0.5, t3=-3.0)
    g = 0.9 * mdp.row_sum_range[1]
    assert value_scale(mdp) == pytest.approx(1.0 / (1.0 - g) + 3.0, rel=1e-14)
    assert value_scale(mdp) >= np.max(np.abs(exits_v_star(r0=1.0, t1=0.25, r2=0.5, t3=-3.0)))
    terminal_only = exits(r0=0.0, t1=10.0, r2=0.0, t3=0.0)
    assert value_scale(terminal_only) == 10.0  # V*(s1) = 10, V*(s0) = 9


def test_value_scale_uses_the_largest_row_sum():
    mdp = loops([R_SMALL, R_SMALL], PROBS)
    g = F(GAMMA) * F(mdp.row_sum_range[1])
    assert abs(F(value_scale(mdp)) - F(R_SMALL) / (1 - g)) <= F(1e-13) * F(value_scale(mdp))
    assert value_scale(mdp) >= loops_v_star([R_SMALL, R_SMALL], PROBS).max()


@pytest.mark.parametrize("mdp", [loops([R_SMALL, -1.0], PROBS), exits()], ids=["loops", "exits"])
def test_tol_floor_is_twice_one_plus_k_times_the_backup_error_at_value_scale(mdp):
    g = F(mdp.gamma) * F(mdp.row_sum_range[1])
    expected = 2 * (1 + g / (1 - g)) * F(backup_error(mdp, value_scale(mdp)))
    assert abs(F(tol_floor(mdp)) - expected) <= F(1e-13) * expected


# --- finish ------------------------------------------------------------------------------------------


def test_finish_certifies_the_policy_it_is_given_not_the_greedy_one():
    """A non-greedy policy handed to finish: its policy_gap must cover V* - V_pi = (0.25 - 0.125) / (1 - 0.9)."""
    mdp = two_actions(p=1.0)
    V = np.array([2.5])  # V* = 0.25 / (1 - 0.9)
    result = finish(mdp, V, 1, None, np.inf, "hand", True, policy=np.array([1]))
    assert result.policy.tolist() == [1]
    assert result.policy_gap >= 2.5 - 1.25
    assert result.policy_gap == pytest.approx(1.25, rel=1e-9)
    assert result.error_bound <= 1e-12


def test_finish_writes_the_guarantee_with_the_method_and_no_note_by_default():
    mdp = two_actions(p=1.0)
    result = finish(mdp, np.array([2.5]), 3, None, np.inf, "hand", True)
    assert result.guarantee == (
        f"hand: max|V - V*| <= {result.error_bound:.3g} (proved, float64 round-off included); "
        f"the returned policy is within {result.policy_gap:.3g} of optimal in every state"
    )
    assert result.iterations == 3 and result.method == "hand" and result.policy.tolist() == [0]
    noted = finish(mdp, np.array([2.5]), 3, None, np.inf, "hand", True, note="a note")
    assert noted.guarantee == result.guarantee + "; a note"
