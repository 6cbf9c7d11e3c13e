"""marl.mdp at gamma = 1: goal-only problems (the gambler, AIMA's 4x3 world with R = 0), end
components, refusal of ill-posed problems, the certificates of policy iteration and the LP (against
the policy when rewards are positive, against V* with costs), the error bound of any V, and
interval iteration's certificate."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from marl import gridworld
from marl.mdp import (
    MDP,
    end_components,
    evaluate_policy,
    gambler,
    linear_programming,
    policy_iteration,
    value_iteration,
)


def dense_mdp(P, R, terminal=None) -> MDP:
    P = np.asarray(P, dtype=float)
    S, A, _ = P.shape
    return MDP(sp.csr_array(P.reshape(S * A, S)), np.asarray(R, dtype=float), 1.0, terminal)


# --- the gambler's problem (Sutton & Barto, Example 4.3) -----------------------------------------


def bold_play_values(p: float, goal: int = 100) -> np.ndarray:
    """Probability of reaching the goal by bold play (stake min(s, goal - s)): a linear system
    solved densely, independent of marl.mdp. Bold play is optimal for p < 1/2 (Dubins & Savage)."""
    S = goal + 1
    M, b = np.eye(S), np.zeros(S)
    b[goal] = 1.0
    for s in range(1, goal):
        stake = min(s, goal - s)
        M[s, s + stake] -= p
        M[s, s - stake] -= 1 - p
    return np.linalg.solve(M, b)


@pytest.fixture(scope="module")
def gambler_solutions():
    mdp = gambler(0.4, 100)
    return mdp, value_iteration(mdp, tol=1e-12), policy_iteration(mdp), linear_programming(mdp)


def test_gambler_reproduces_sutton_barto_figure_4_3(gambler_solutions):
    mdp, vi, pi, lp = gambler_solutions
    bold = bold_play_values(0.4)
    for result in (vi, pi, lp):
        np.testing.assert_allclose(result.V, bold, atol=1e-9)
    # The figure's landmarks: V(25) = p^2, V(50) = p, V(75) = p + (1 - p) p; values rise from 0 to 1.
    np.testing.assert_allclose(vi.V[[25, 50, 75]], [0.16, 0.4, 0.64], atol=1e-12)
    assert np.all(np.diff(vi.V) > 0)
    assert vi.error_bound <= 1e-12 and vi.converged
    # The figure's policy spikes: stake everything at 50, stake 25 at 25 and at 75.
    stakes = vi.policy + 1
    assert stakes[50] == 50 and stakes[25] == 25 and stakes[75] == 25
    # Every state's action is one the mask allows, and the policy earns V*.
    assert all(1 <= stakes[s] <= min(s, 100 - s) for s in range(1, 100))
    np.testing.assert_allclose(evaluate_policy(mdp, vi.policy), bold, atol=1e-9)


def test_gambler_has_no_end_components_and_masks_its_stakes():
    mdp = gambler(0.4, 100)
    assert end_components(mdp).n_mecs == 0
    assert mdp.action_mask[1].sum() == 1 and mdp.action_mask[50].sum() == 50 and mdp.action_mask[99].sum() == 1
    assert np.all(np.isneginf(value_iteration(mdp, tol=1e-9).Q[1, 1:]))  # stakes above 1 do not exist at capital 1


# --- AIMA's 4x3 world with living reward 0 -------------------------------------------------------


def test_aima_world_with_zero_living_reward_solves_to_one_everywhere():
    world = gridworld.from_spec({"layout": ["...+", ".#.-", "...."], "living_reward": 0.0, "gamma": 1.0,
                                 "slip": 0.1, "terminals": {"+": 1.0, "-": -1.0}})
    mdp = world.mdp
    ec = end_components(mdp)
    assert ec.n_mecs >= 1  # bumping into walls lets a policy wait forever at no cost
    for result in (value_iteration(mdp, tol=1e-10), policy_iteration(mdp), linear_programming(mdp)):
        live = ~mdp.terminal
        np.testing.assert_allclose(result.V[live], 1.0, atol=1e-9)
        # the returned policy of the original MDP earns it: it reaches +1 with probability 1
        np.testing.assert_allclose(evaluate_policy(mdp, result.policy)[live], 1.0, atol=1e-9)
    fire = world.index[(1, 3)]
    assert value_iteration(mdp, tol=1e-10).V[fire] == -1.0


# --- zero-reward end components, refusals -------------------------------------------------------


def test_zero_reward_cycle_is_worth_zero_when_every_exit_loses():
    # s0: a0 stays (reward 0), a1 -> terminal s1 worth -1. Staying forever is optimal: V(s0) = 0.
    mdp = dense_mdp([[[1, 0], [0, 1]], [[0, 0], [0, 0]]], [[0, 0], [-1, -1]], np.array([False, True]))
    for result in (value_iteration(mdp, tol=1e-12), policy_iteration(mdp), linear_programming(mdp)):
        np.testing.assert_allclose(result.V, [0.0, -1.0], atol=1e-12)
        assert result.policy[0] == 0


def test_a_zero_reward_cycle_beside_a_terminal_is_accepted_and_left_by_its_best_exit():
    # The structure module's promise: s0 <-> s1 cycle at reward 0 (a0), beside terminals s2 (worth +1,
    # a1 from s0) and s3 (worth -1, a1 from s1). Accepted (one zero-reward MEC, collapsed); every
    # member is worth the best exit, +1, and the policy walks to s0 and leaves to s2.
    mdp = dense_mdp([[[0, 1, 0, 0], [0, 0, 1, 0]], [[1, 0, 0, 0], [0, 0, 0, 1]], [[0] * 4] * 2, [[0] * 4] * 2],
                    [[0, 0], [0, 0], [1, 1], [-1, -1]], np.array([False, False, True, True]))
    ec = end_components(mdp)
    assert ec.n_mecs == 1 and ec.mec.tolist() == [0, 0, -1, -1]
    for result in (value_iteration(mdp, tol=1e-12), policy_iteration(mdp), linear_programming(mdp)):
        np.testing.assert_allclose(result.V, [1.0, 1.0, 1.0, -1.0], atol=1e-12)
        assert result.policy[:2].tolist() == [1, 0]  # s0 exits to +1, s1 walks to s0


def test_the_end_component_evaluation_bound_is_twice_the_residual_times_the_expected_steps():
    """``EndComponents.evaluate``'s bound, pinned: (max residual + the backup's rounding) * 2 * max h,
    h the expected steps to the end. On a chain s0 -> s1 -> s2 (terminal) costing 1 a step the values
    (-2, -1, 0) are exact in float64, so the residual is 0 and h = (2, 1, 0)."""
    from marl.mdp.backup import backup_error
    from marl.mdp.structure import _defect

    mdp = dense_mdp([[[0, 1, 0]], [[0, 0, 1]], [[0, 0, 0]]], [[-1], [-1], [0]], np.array([False, False, True]))
    ec = end_components(mdp)
    V, bound = ec.evaluate(np.array([0, 1, 2]))
    np.testing.assert_array_equal(V, [-2.0, -1.0, 0.0])
    rounding = backup_error(mdp, 2.0) + _defect(mdp) * 2.0
    assert rounding > 0
    assert bound == rounding * 2.0 * 2.0


def test_a_loop_earning_a_tiny_positive_reward_is_refused_as_earning_not_as_cancelling():
    # +1e-10 a step is within the gain LP's tolerance of 0, but nothing cancels: V* = +inf.
    mdp = dense_mdp([[[1, 0], [0, 1]], [[0, 0], [0, 0]]], [[1e-10, -1], [-1, -1]], np.array([False, True]))
    with pytest.raises(ValueError) as error:
        value_iteration(mdp)
    assert "earning 1e-10 per step on average, so V* = +inf there" in str(error.value)


def test_a_loop_losing_a_tiny_reward_beside_an_exit_is_certified_as_tightly_as_it_is_solved():
    # s0: a0 loops losing 1e-10 a step (gain < 0: allowed), a1 exits to the terminal s1 worth -1.
    # V* = (-1, -1). Sweeping the upper bound down from 0 would take 1e10 sweeps; the exit's own
    # evaluation is a verified super-solution (T'U <= U), so every solver proves the answer at once.
    mdp = dense_mdp([[[1, 0], [0, 1]], [[0, 0], [0, 0]]], [[-1e-10, 0], [-1, -1]], np.array([False, True]))
    for result in (policy_iteration(mdp), linear_programming(mdp), value_iteration(mdp, tol=1e-12)):
        np.testing.assert_allclose(result.V, [-1.0, -1.0], rtol=0, atol=1e-13)
        assert result.policy[0] == 1 and result.converged
        assert result.error_bound < 1e-13 and result.policy_gap < 1e-13, (result.method, result.error_bound, result.policy_gap)
    assert value_iteration(mdp, tol=1e-12).iterations <= 50


def test_a_candidate_upper_bound_is_used_only_when_it_is_proved_one():
    from marl.mdp.structure import _verified_upper

    mdp = dense_mdp([[[1, 0], [0, 1]], [[0, 0], [0, 0]]], [[-1e-10, 0], [-1, -1]], np.array([False, True]))
    ec = end_components(mdp)
    terminal = np.array([-1.0])
    assert _verified_upper(ec, np.array([-1.0 + 1e-14, -1.0]), terminal) is not None
    assert _verified_upper(ec, np.array([-1.0 - 1e-12, -1.0]), terminal) is None  # below V*: T'U > U there
    assert _verified_upper(ec, np.array([-1.0, -1.0]), terminal) is None  # equality: rounding could hide a violation
    assert _verified_upper(ec, None, terminal) is None


def test_a_cycle_that_earns_is_refused_naming_its_states():
    # s0 <-> s1 earns +1 per step; s2 could exit to the terminal s3.
    mdp = dense_mdp(
        [[[0, 1, 0, 0], [0, 0, 1, 0]], [[1, 0, 0, 0], [1, 0, 0, 0]], [[0, 0, 0, 1], [1, 0, 0, 0]], [[0] * 4, [0] * 4]],
        [[1, 1], [1, 1], [-1, -1], [0, 0]], np.array([False, False, False, True]),
    )
    for solve in (value_iteration, policy_iteration, linear_programming):
        with pytest.raises(ValueError, match=r"cycle forever through states 0, 1 \(2 states\).*earning 1 per step.*\+inf"):
            solve(mdp)


def test_a_grid_cell_with_positive_reward_is_refused_at_gamma_one():
    spec = {"layout": ["$..+", ".#.-", "...."], "living_reward": -0.04, "gamma": 1.0, "slip": 0.1,
            "terminals": {"+": 1.0, "-": -1.0}, "rewards": {"$": 0.5}}
    with pytest.raises(ValueError, match=r"cycle forever through states \(0, 0\)"):
        gridworld.from_spec(spec)


def test_rewards_that_cancel_on_a_cycle_are_refused():
    # s0 -> s1 earns +1, s1 -> s0 costs 1: the total oscillates. s0 could also exit.
    mdp = dense_mdp([[[0, 1, 0], [0, 0, 1]], [[1, 0, 0], [1, 0, 0]], [[0] * 3, [0] * 3]],
                    [[1, -5], [-1, -1], [0, 0]], np.array([False, False, True]))
    with pytest.raises(ValueError, match="cancel on average, so the total reward oscillates"):
        end_components(mdp)


def test_a_losing_cycle_with_a_positive_step_is_allowed():
    # s0 -> s1 earns +1, s1 -> s0 costs 2 (gain -1/2 per step): harmless; s1 can exit to +3.
    mdp = dense_mdp([[[0, 1, 0], [0, 1, 0]], [[1, 0, 0], [0, 0, 1]], [[0] * 3, [0] * 3]],
                    [[1, 1], [-2, -2], [3, 3]], np.array([False, False, True]))
    for result in (policy_iteration(mdp), linear_programming(mdp)):
        np.testing.assert_allclose(result.V, [2.0, 1.0, 3.0], atol=1e-9)  # s0: +1 then s1: -2 + 3
    with pytest.raises(ValueError, match="Use policy_iteration or linear_programming"):
        value_iteration(mdp)  # interval iteration has no a priori upper bound here


def test_a_state_without_any_exit_is_refused():
    mdp = dense_mdp([[[0, 1, 0]], [[1, 0, 0]], [[0, 0, 0]]], [[-1], [-1], [0]], np.array([False, False, True]))
    with pytest.raises(ValueError, match="no terminal state is reachable from state 0"):
        end_components(mdp)


# --- certificates of policy iteration and the LP; the bound of any V ---------------------------------


def earning_path() -> MDP:
    # 0 -a0-> 1 earns 1, 0 -a1-> end earns 0.5; 1 -a0-> end earns 2, 1 -a1-> end earns 0; end = 2.
    P = np.zeros((2, 3, 3))
    P[0, 0, 1], P[1, 0, 2], P[0, 1, 2], P[1, 1, 2] = 1.0, 1.0, 1.0, 1.0
    return MDP.from_arrays(P, np.array([[1.0, 0.5], [2.0, 0.0], [0.0, 0.0]]), 1.0, terminal=np.array([False, False, True]))


def paying_path() -> MDP:
    # the same moves with costs: 0 -a0-> 1 costs 1, 0 -a1-> end costs 5; 1 -a0-> end costs 1, 1 -a1-> 0 costs 1.
    P = np.zeros((2, 3, 3))
    P[0, 0, 1], P[1, 0, 2], P[0, 1, 2], P[1, 1, 0] = 1.0, 1.0, 1.0, 1.0
    return MDP.from_arrays(P, np.array([[-1.0, -5.0], [-1.0, -1.0], [0.0, 0.0]]), 1.0, terminal=np.array([False, False, True]))


@pytest.mark.parametrize("solver", ["policy_iteration", "linear_programming"])
def test_gamma_1_with_positive_rewards_certifies_against_the_policy(solver):
    import marl.mdp as mdp_module

    result = getattr(mdp_module, solver)(earning_path())
    np.testing.assert_allclose(result.V, [3.0, 2.0, 0.0], atol=1e-9)
    np.testing.assert_array_equal(result.policy[:2], [0, 0])
    np.testing.assert_allclose(result.Q[:2], [[3.0, 0.5], [2.0, 0.0]], atol=1e-9)
    assert result.method == solver and result.converged is True and result.history == []
    assert isinstance(result.iterations, int) and result.iterations >= (solver == "policy_iteration")
    assert isinstance(result.residual, float)
    assert 0.0 < result.error_bound < 1e-9 and np.isnan(result.policy_gap)
    assert result.guarantee.startswith(f"{solver} (gamma = 1): max|V - V_pi| <= {result.error_bound:.3g} for the returned policy")
    assert "not certified independently" in result.guarantee


@pytest.mark.parametrize("solver", ["policy_iteration", "linear_programming"])
def test_gamma_1_with_costs_certifies_against_v_star(solver):
    import marl.mdp as mdp_module

    result = getattr(mdp_module, solver)(paying_path())
    np.testing.assert_allclose(result.V, [-2.0, -1.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(result.Q[:2], [[-2.0, -5.0], [-1.0, -3.0]], atol=1e-9)
    assert isinstance(result.iterations, int) and isinstance(result.residual, float)
    np.testing.assert_array_equal(result.policy[:2], [0, 0])
    assert result.method == solver and result.converged is True and result.history == []
    assert 0.0 < result.error_bound < 1e-9
    assert result.error_bound <= result.policy_gap < 1e-9  # V_pi is certified from below too: the gap adds its bound
    assert result.guarantee.startswith(f"{solver} (gamma = 1): max|V - V*| <= {result.error_bound:.3g}")
    assert "zero-reward end components collapsed" in result.guarantee


def test_total_reward_bound_measures_the_distance_to_v_star():
    from marl.mdp import bellman_error_bound

    mdp = paying_path()
    exact = np.array([-2.0, -1.0, 0.0])
    assert bellman_error_bound(mdp, exact) < 1e-9
    for shift in (0.25, -0.25):
        off = exact + np.array([shift, shift, 0.0])
        assert abs(shift) - 1e-9 <= bellman_error_bound(mdp, off) <= abs(shift) + 1e-6


def test_total_reward_bound_of_a_v_whose_greedy_policy_never_ends():
    """A bug the mutation run found: at gamma = 1, a V whose greedy policy loops for ever (here
    0 -> 1 -> 0) made bellman_error_bound raise "its linear system is singular" instead of falling
    back to a proper policy as documented."""
    from marl.mdp import bellman_error_bound

    looping = np.array([1.0, 2.0, 0.0])  # V* + 3 off the exit: going round looks better than leaving
    assert 3.0 - 1e-9 <= bellman_error_bound(paying_path(), looping) <= 3.0 + 1e-6


# --- interval iteration brackets V* on random MDPs with end components ---------------------------


def random_goal_mdp(seed: int, S: int, A: int) -> MDP:
    """Random gamma = 1 MDP: 1-2 terminals worth [-1, 1]; each action has 1-3 successors, some
    are self-loops; rewards 0 (half the actions) or negative, so zero-reward cycles abound."""
    rng = np.random.default_rng(seed)
    n_term = int(rng.integers(1, 3))
    terminal = np.zeros(S, dtype=bool)
    terminal[S - n_term:] = True
    rows, cols, vals = [], [], []
    for s in range(S - n_term):
        for a in range(A):
            k = int(rng.integers(1, 4))
            succ = np.array([s]) if rng.random() < 0.25 else rng.choice(S, size=k, replace=False)
            p = rng.dirichlet(np.ones(succ.size))
            rows += [s * A + a] * succ.size
            cols += list(succ)
            vals += list(p)
    P = sp.csr_array((vals, (rows, cols)), shape=(S * A, S))
    R = np.where(rng.random((S, A)) < 0.5, 0.0, -rng.uniform(0.05, 1.0, (S, A)))
    R[terminal] = rng.uniform(-1, 1, size=(n_term, 1))
    return MDP(P, R, 1.0, terminal)


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), S=st.integers(3, 25), A=st.integers(1, 4))
def test_interval_iteration_brackets_the_optimum(seed, S, A):
    mdp = random_goal_mdp(seed, S, A)
    try:
        end_components(mdp)
    except ValueError:
        assume(False)  # some state has no exit at all
    vi = value_iteration(mdp, tol=1e-9)
    pi, lp = policy_iteration(mdp), linear_programming(mdp)
    assert vi.converged and vi.error_bound <= 1e-9
    for other in (pi, lp):
        assert np.max(np.abs(vi.V - other.V)) <= vi.error_bound + other.error_bound + 1e-12
    assert all(a >= b for a, b in zip(vi.history, vi.history[1:]))  # L only rises, U only falls
    shortfall = np.max(pi.V - evaluate_policy(mdp, vi.policy))
    assert shortfall <= vi.policy_gap + pi.error_bound + 1e-12


def test_an_evaluation_of_a_policy_that_never_ends_is_refused_in_words():
    # s0's chosen row loops forever (a policy that never ends): I - P_pi is singular at gamma = 1.
    mdp = dense_mdp([[[1, 0], [0, 1]], [[0, 0], [0, 0]]], [[-1e-10, 0], [-1, -1]], np.array([False, True]))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ValueError) as error:
            end_components(mdp).evaluate(np.array([0, 2]))
    assert str(error.value) == "policy: its linear system is singular (at gamma = 1 the policy never ends from some state)"


def test_a_policys_bounds_are_its_value_less_and_plus_its_proof_and_a_margin_per_expected_step():
    """``_policy_bounds``' formula, pinned on the chain s0 -> s1 -> s2 (terminal), a cost of 1 a step:
    lower = V_pi - b, upper = V_pi + b + c * max(h, 1) with c = 8 * rounding(scale) + b, h = (2, 1, 0)."""
    from marl.mdp.backup import backup_error
    from marl.mdp.structure import _defect, _policy_bounds, _verified_upper

    mdp = dense_mdp([[[0, 1, 0]], [[0, 0, 1]], [[0, 0, 0]]], [[-1], [-1], [0]], np.array([False, False, True]))
    ec = end_components(mdp)
    V, b = ec.evaluate(np.array([0, 1, 2]))
    lower, upper = _policy_bounds(ec, np.array([0, 1, 2]))
    c = 8.0 * (backup_error(mdp, 2.0) + _defect(mdp) * 2.0) + b
    np.testing.assert_array_equal(lower, V - b)
    np.testing.assert_array_equal(upper, V + b + c * np.array([2.0, 1.0, 1.0]))
    assert _verified_upper(ec, upper, np.array([0.0])) is not None  # the optimal policy's upper candidate is proved
    scale = float(np.abs(upper).max())
    E = backup_error(mdp, scale) + _defect(mdp) * scale
    level = V + np.array([0.9, 0.9, 0.0]) * E  # T'U = U on the live states: not below U by the rounding E
    assert _verified_upper(ec, level, np.array([0.0])) is None
