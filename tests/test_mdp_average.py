"""marl.mdp.relative_value_iteration (average reward): hand-computed gains, the discounted limit, the
best gain over every policy, the documented iteration sweep by sweep (its gain bracket, policy
gap and warning), a run stopped early still bounding its gap, and the input it refuses."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from marl.mdp import MDP, chain, forest, policy_iteration, relative_value_iteration
from mdp_cases import three_states

def test_average_reward_of_a_hand_computed_two_state_cycle():
    # s0 -> s1 earns 1 (one action); s1: a0 -> s0 earns 3, a1 stays and earns 1.5.
    # The cycle earns (1 + 3) / 2 = 2 per step (period 2), staying earns 1.5: g* = 2, h(s1) - h(s0) = 1.
    P = sp.csr_array(np.array([[0, 1], [0, 1], [1, 0], [0, 1]], dtype=float))
    mdp = MDP(P, np.array([[1.0, 1.0], [3.0, 1.5]]), 0.99, action_mask=np.array([[True, False], [True, True]]))
    result = relative_value_iteration(mdp, tol=1e-10)
    assert result.gain == pytest.approx(2.0, abs=1e-10) and result.error_bound <= 1e-10
    np.testing.assert_allclose(result.V, [0.0, 1.0], atol=1e-9)
    assert list(result.policy) == [0, 0] and result.policy_gap <= 1e-9
    with pytest.raises(ValueError, match="average reward needs an MDP without terminal states"):
        relative_value_iteration(chain(5))


def test_average_reward_agrees_with_the_discounted_limit():
    mdp = forest(S=5, p=0.1, gamma=0.9)
    result = relative_value_iteration(mdp, tol=1e-10)
    # (1 - gamma) V*_gamma -> g* as gamma -> 1 (Puterman Cor. 8.2.5)
    near = policy_iteration(mdp.with_gamma(0.99999))
    assert np.max(np.abs((1 - 0.99999) * near.V - result.gain)) < 1e-3


def cycle() -> MDP:
    # 0 -> 1 -> 0 for sure; staying in 1 earns 2, moving 1 each
    P = np.array([[[0, 1], [0, 1]], [[0, 1], [1, 0]]], dtype=float)
    return MDP.from_arrays(P, np.array([[1.0, 1.0], [2.0, 1.0]]), 1.0)


@pytest.mark.parametrize("kwargs, message", [
    ({"tol": 0.0}, "tol: must be a positive finite number, got 0.0"),
    ({"tol": -1e-3}, "tol: must be a positive finite number, got -0.001"),
    ({"tol": float("inf")}, "tol: must be a positive finite number, got inf"),
    ({"tol": True}, "tol: must be a positive finite number, got True"),
    ({"tol": "1e-6"}, "tol: must be a positive finite number, got '1e-6'"),
    ({"tau": 0.0}, "tau: must lie in (0, 1] (the aperiodicity transform's weight), got 0.0"),
    ({"tau": 1.5}, "tau: must lie in (0, 1] (the aperiodicity transform's weight), got 1.5"),
    ({"tau": True}, "tau: must lie in (0, 1] (the aperiodicity transform's weight), got True"),
    ({"tau": "0.5"}, "tau: must lie in (0, 1] (the aperiodicity transform's weight), got '0.5'"),
    ({"ref": 2}, "ref: must be a state index in [0, 1], got 2"),
    ({"ref": -1}, "ref: must be a state index in [0, 1], got -1"),
    ({"ref": True}, "ref: must be a state index in [0, 1], got True"),
    ({"ref": 1.0}, "ref: must be a state index in [0, 1], got 1.0"),
    ({"max_iter": 0}, "max_iter: must be a positive integer, got 0"),
    ({"max_iter": True}, "max_iter: must be a positive integer, got True"),
    ({"max_iter": 5.0}, "max_iter: must be a positive integer, got 5.0"),
])
def test_relative_value_iteration_rejects_bad_input(kwargs, message):
    from marl.mdp import relative_value_iteration

    with pytest.raises(ValueError) as error:
        relative_value_iteration(cycle(), **kwargs)
    assert str(error.value) == message


def test_relative_value_iteration_refuses_terminal_states_and_takes_the_edge_values():
    from marl.mdp import chain, relative_value_iteration

    with pytest.raises(ValueError) as error:
        relative_value_iteration(chain(3))
    assert str(error.value) == "mdp: average reward needs an MDP without terminal states (a terminal ends the long run)"
    result = relative_value_iteration(cycle(), tau=1.0, ref=1, max_iter=10_000)  # tau 1: the plain iteration
    assert result.gain == pytest.approx(2.0, abs=1e-7) and result.V[1] == 0.0
    assert result.error_bound <= 1e-8 and result.converged  # the default tol is 1e-8
    from marl.warnings import MarlWarning

    with pytest.warns(MarlWarning, match="relative_value_iteration: 1 sweeps did not reach tol=1e-08"):
        one = relative_value_iteration(cycle(), max_iter=1)
    assert one.iterations == 1 and not one.converged


def rvi_by_hand(mdp: MDP, sweeps: int, tau: float, ref: int):
    """The iteration of marl.mdp.average's docstring, written out: the bracket [lo, hi] of the gain
    after each sweep, widened by the round-off E of that sweep."""
    from marl.mdp.backup import backup_error
    from marl.mdp.model import UNIT

    S, A = mdp.shape
    s_min, s_max = mdp.row_sum_range
    defect = max(1.0 - s_min, s_max - 1.0, 0.0)
    h = np.zeros(S)
    halves = []
    for _ in range(sweeps):
        Q = mdp.R_masked + (mdp.P @ h).reshape(S, A)
        Th = Q.max(axis=1)
        d = Th - h
        scale = float(np.abs(h).max())
        E = backup_error(mdp, scale) + defect * scale + UNIT * float(np.abs(d).max())
        lo, hi = float(d.min()) - E, float(d.max()) + E
        halves.append((hi - lo) / 2.0)
        last_h = h
        h = (1.0 - tau) * h + tau * Th
        h -= h[ref]
    policy = Q.argmax(axis=1)
    gap = hi - float(np.min(Q[np.arange(S), policy] - last_h)) + E
    return last_h, Q, d, lo, hi, halves, gap


@pytest.mark.parametrize("sweeps, tau, ref", [(1, 0.5, 0), (2, 0.5, 0), (3, 0.3, 2), (5, 1.0, 1)])
def test_relative_value_iteration_reports_the_bracket_of_its_last_sweep(sweeps, tau, ref):
    from marl.mdp import relative_value_iteration
    from marl.warnings import MarlWarning

    mdp = three_states(gamma=1.0)
    h, Q, d, lo, hi, halves, gap = rvi_by_hand(mdp, sweeps, tau, ref)
    with pytest.warns(MarlWarning) as record:
        result = relative_value_iteration(mdp, tol=1e-12, max_iter=sweeps, tau=tau, ref=ref)
    assert result.converged is False and result.iterations == sweeps and result.method == "relative_value_iteration"
    assert result.history == pytest.approx(halves, rel=1e-12, abs=0.0)
    assert result.error_bound == pytest.approx((hi - lo) / 2.0, rel=1e-12, abs=0.0)
    assert result.gain == pytest.approx(lo + (hi - lo) / 2.0, rel=1e-12, abs=0.0)
    assert result.policy_gap == pytest.approx(gap, rel=1e-12, abs=0.0)
    assert result.residual == pytest.approx(float(np.max(np.abs(d))), rel=1e-12, abs=0.0)
    np.testing.assert_allclose(result.V, h, rtol=1e-12, atol=0.0)
    np.testing.assert_allclose(result.Q, Q, rtol=1e-12, atol=0.0)
    message = str(record[0].message)
    assert message.startswith(f"relative_value_iteration: {sweeps} sweeps did not reach tol=1e-12 (gain bound ")
    assert f"(gain bound {(hi - lo) / 2:.3g};" in message and "marl/mdp" not in record[0].filename.replace("\\", "/")


def test_relative_value_iteration_finds_the_best_gain():
    from itertools import product

    from marl.mdp import relative_value_iteration

    mdp = three_states(gamma=1.0)
    gains = []
    for policy in product(range(2), repeat=3):  # every deterministic policy's gain, from its stationary distribution
        P_pi = mdp.policy_matrix(np.array(policy)).toarray()
        w, v = np.linalg.eig(P_pi.T)
        pi = np.real(v[:, np.argmin(np.abs(w - 1))])
        pi /= pi.sum()
        gains.append(float(pi @ mdp.R[np.arange(3), list(policy)]))
    best = max(gains)
    result = relative_value_iteration(mdp)
    assert result.converged is True and result.error_bound <= 1e-8
    assert result.history[-1] == result.error_bound and result.iterations == len(result.history)
    assert abs(result.gain - best) <= result.error_bound
    assert result.history[-2] > 1e-8  # it stops at the first sweep within the default tol 1e-8
    assert gains[int(np.ravel_multi_index(result.policy, (2, 2, 2)))] >= best - result.policy_gap
    assert f"gain {result.gain:.10g} per step" in result.guarantee


def test_relative_value_iteration_stopped_early_still_bounds_its_policy_gap():
    """A bug the mutation run found: a run stopped by max_iter computed the policy gap with the bias
    one sweep after the one its Q-values came from, and could claim less than the true gap."""
    import warnings
    from itertools import product

    from marl.mdp import random_mdp, relative_value_iteration

    mdp = random_mdp(4, 2, 2, gamma=1.0, seed=47)
    gains = {}
    for policy in product(range(2), repeat=4):
        P_pi = mdp.policy_matrix(np.array(policy)).toarray()
        w, v = np.linalg.eig(P_pi.T)
        pi = np.real(v[:, np.argmin(np.abs(w - 1))])
        gains[policy] = float(pi @ mdp.R[np.arange(4), list(policy)] / pi.sum())
    best = max(gains.values())
    for sweeps in (1, 2, 3):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = relative_value_iteration(mdp, tol=1e-12, max_iter=sweeps)
        assert best - gains[tuple(int(a) for a in result.policy)] <= result.policy_gap + 1e-12
        np.testing.assert_allclose(result.Q, mdp.R_masked + (mdp.P @ result.V).reshape(4, 2), rtol=1e-12)


def test_relative_value_iteration_stops_at_the_first_sweep_within_tol():
    mdp = three_states(gamma=1.0)
    for tol in (1e-3, 1e-6, 1e-9):
        result = relative_value_iteration(mdp, tol=tol)
        assert result.converged and result.error_bound <= tol < result.history[-2]
        assert result.history[-1] == result.error_bound


def test_relative_value_iteration_warns_at_the_callers_line():
    # (mutmut's trampolines add a frame: under mutation testing this test fails on the unmutated code too.)
    from marl.warnings import MarlWarning

    mdp = three_states(gamma=1.0)
    with pytest.warns(MarlWarning, match="relative_value_iteration") as caught:
        relative_value_iteration(mdp, tol=1e-12, max_iter=3)
    assert caught[0].filename == __file__  # stacklevel: the warning points at the caller's line
