"""marl.mdp.structure: the arrays an EndComponents carries (gamma < 1: trivial; gamma = 1 without a
zero-reward pair: no MECs), and ``EndComponents.evaluate``'s proved bound pinned on small chains: the
row-sum defect term at gamma = 1 (and none at gamma < 1), the value scale, a MEC that stays, and the
expected-steps check that gives up (bound inf) when the steps cannot be trusted in float64."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from marl.mdp import MDP, end_components, maximal_end_components
from marl.mdp.backup import backup_error


def dense_mdp(P, R, terminal, gamma=1.0) -> MDP:
    P = np.asarray(P, dtype=float)
    S, A, _ = P.shape
    return MDP(sp.csr_array(P.reshape(S * A, S)), np.asarray(R, dtype=float), gamma, np.asarray(terminal, dtype=bool))


def row_defect(mdp: MDP) -> float:
    """How far the active rows' proved sums lie from 1, from the public ``row_sum_range``."""
    lo, hi = mdp.row_sum_range
    return max(1.0 - lo, hi - 1.0, 0.0)


def expected_bound(mdp: MDP, ec, choice, V, h, defect: float) -> float:
    """The documented bound, recomputed: (max residual + rounding(max|V|) + defect * max|V|) * 2 * max h."""
    S, A = mdp.shape
    P_sel = ec.collapse(mdp.P[np.maximum(choice, 0)])
    R_sel = mdp.R.ravel()[np.maximum(choice, 0)]
    R_sel[mdp.terminal] = mdp.R[mdp.terminal].max(axis=1)
    scale = float(np.abs(V).max())
    residual = float(np.max(np.abs(R_sel + mdp.gamma * (P_sel @ V) - V)))
    return (residual + backup_error(mdp, scale) + defect * scale) * 2.0 * float(h.max())


# --- the arrays --------------------------------------------------------------------------------


def test_end_components_below_gamma_one_are_trivial_arrays_of_the_documented_types():
    """gamma < 1: no collapsing. Every state is its own node, no MEC (-1), empty int64 exits, and an
    all-False bool ``internal_rows`` of one entry per (state, action)."""
    mdp = dense_mdp([[[1, 0, 0], [0, 1, 0]], [[0, 0, 1], [1, 0, 0]], [[0, 0, 0], [0, 0, 0]]],
                    [[0, 0], [0, -1], [1, 1]], [False, False, True], gamma=0.9)
    ec = end_components(mdp)
    assert ec.n_mecs == 0
    assert ec.mec.dtype == np.int64 and ec.mec.tolist() == [-1, -1, -1]
    assert not ec.members.any()
    assert ec.node_of.tolist() == [0, 1, 2]
    for name in ("rep", "exit_rows", "exit_mec"):
        array = getattr(ec, name)
        assert isinstance(array, np.ndarray) and array.dtype == np.int64 and array.shape == (0,), name
    assert ec.internal_rows.dtype == bool and ec.internal_rows.shape == (6,) and not ec.internal_rows.any()


def test_a_gamma_one_mdp_without_zero_reward_actions_has_no_mecs_and_int64_arrays():
    # s0 -> s1 -> s2 (terminal), every action costs 1: no zero-reward pair, so no MEC at all.
    mdp = dense_mdp([[[0, 1, 0]], [[0, 0, 1]], [[0, 0, 0]]], [[-1], [-1], [0]], [False, False, True])
    ec = end_components(mdp)
    assert ec.n_mecs == 0
    assert ec.mec.dtype == np.int64 and ec.mec.tolist() == [-1, -1, -1]
    assert ec.rep.dtype == np.int64 and ec.rep.shape == (0,)
    assert ec.node_of.tolist() == [0, 1, 2]
    # maximal_end_components itself: no usable pair gives label -1 everywhere, no internal pair
    label, internal = maximal_end_components(np.arange(3), mdp.P, np.zeros(3, dtype=bool), 3)
    assert label.dtype == np.int64 and label.tolist() == [-1, -1, -1]
    assert internal.dtype == bool and not internal.any()


# --- the bound ---------------------------------------------------------------------------------


def test_a_mec_that_stays_is_worth_zero_with_one_expected_step():
    """s0: a0 -> terminal s1 (reward -0.5), a1 loops at reward 0 (a zero-reward MEC). The choice -1
    (stay) is worth 0 whatever s0's other rewards are, counts as one step (h = 1), and the bound is
    the rounding alone times 2 * max h = 2: V = (0, -1) is exact, so the residual is 0."""
    mdp = dense_mdp([[[0, 1], [1, 0]], [[0, 0], [0, 0]]], [[-0.5, 0], [-1, -1]], [False, True])
    ec = end_components(mdp)
    assert ec.mec.tolist() == [0, -1]
    choice = np.array([-1, 2])
    V, bound, h = ec.evaluate(choice, steps=True)
    np.testing.assert_array_equal(V, [0.0, -1.0])
    np.testing.assert_array_equal(h, [1.0, 0.0])
    assert bound == (backup_error(mdp, 1.0) + row_defect(mdp) * 1.0) * 2.0 * 1.0
    V2, bound2 = ec.evaluate(choice)
    np.testing.assert_array_equal(V2, V)
    assert bound2 == bound


def test_the_rounding_term_is_taken_at_the_values_own_scale_below_one():
    """A chain costing 0.25 a step: V = (-0.5, -0.25, 0) exactly, h = (2, 1, 0); the rounding term is
    that of max|V| = 0.5, not of 1."""
    mdp = dense_mdp([[[0, 1, 0]], [[0, 0, 1]], [[0, 0, 0]]], [[-0.25], [-0.25], [0]], [False, False, True])
    ec = end_components(mdp)
    V, bound, h = ec.evaluate(np.array([0, 1, 2]), steps=True)
    np.testing.assert_array_equal(V, [-0.5, -0.25, 0.0])
    np.testing.assert_array_equal(h, [2.0, 1.0, 0.0])
    assert bound == (backup_error(mdp, 0.5) + row_defect(mdp) * 0.5) * 2.0 * 2.0
    assert bound < (backup_error(mdp, 1.0) + row_defect(mdp) * 1.0) * 2.0 * 2.0


@pytest.mark.parametrize("probabilities, side", [
    ((1.0 - 4e-10, 0.0), "below"),  # s0's row sums to 1 - 4e-10
    ((0.5 + 2e-10, 0.5 + 2e-10), "above"),  # s0's row sums to 1 + 4e-10
])
def test_at_gamma_one_a_rows_defect_enters_the_bound(probabilities, side):
    """At gamma = 1 rows are taken as summing to 1 and their defect (within ROW_SUM_TOL) enters the
    rounding term as defect * max|V|, whichever side of 1 the sum falls on."""
    p1, p2 = probabilities
    # s0 -> s1 with p1 (and -> the terminal s2 with p2), s1 -> s2; each step costs 1.
    mdp = dense_mdp([[[0, p1, p2]], [[0, 0, 1]], [[0, 0, 0]]], [[-1], [-1], [0]], [False, False, True])
    lo, hi = mdp.row_sum_range
    assert (1.0 - lo if side == "below" else hi - 1.0) == pytest.approx(4e-10, rel=1e-5)
    ec = end_components(mdp)
    choice = np.array([0, 1, 2])
    V, bound, h = ec.evaluate(choice, steps=True)
    scale = float(np.abs(V).max())
    assert bound >= 4e-10 * scale * 2.0 * float(h.max())  # the defect alone is covered
    assert bound == pytest.approx(expected_bound(mdp, ec, choice, V, h, row_defect(mdp)), rel=1e-12)


def test_below_gamma_one_the_row_defect_is_not_added():
    """gamma < 1 (trivial components): the leak of a row summing to 1 - 4e-10 is part of the model
    (discounting already contracts), so the bound is residual + rounding only."""
    mdp = dense_mdp([[[0, 1.0 - 4e-10, 0]], [[0, 0, 1]], [[0, 0, 0]]], [[-1], [-1], [0]], [False, False, True],
                    gamma=0.9)
    ec = end_components(mdp)
    choice = np.array([0, 1, 2])
    V, bound, h = ec.evaluate(choice, steps=True)
    np.testing.assert_allclose(V, [-1 - 0.9 * (1 - 4e-10), -1.0, 0.0], rtol=1e-15)
    assert bound == pytest.approx(expected_bound(mdp, ec, choice, V, h, 0.0), rel=1e-12)
    assert bound < 1e-14  # far below the 4e-10 defect


def nearly_endless() -> MDP:
    """s0 loops with probability 1 - 2**-53 and ends (terminal s1) with 2**-53, costing 1 a step:
    about 9e15 expected steps, beyond what float64 can certify."""
    return dense_mdp([[[1.0 - 2.0**-53, 2.0**-53]], [[0, 0]]], [[-1], [0]], [False, True])


def test_a_policy_whose_expected_steps_cannot_be_certified_gets_an_infinite_bound():
    """The check ``h~ - P h~ >= 1/2`` (rounding of the h solve included) fails when h is ~9e15: the
    rounding of one backup of h exceeds 1/2. The bound is then inf, in the same 2- or 3-tuple shape
    as a finite one."""
    mdp = nearly_endless()
    ec = end_components(mdp)
    choice = np.array([0, 1])
    result = ec.evaluate(choice)
    assert isinstance(result, tuple) and len(result) == 2
    V, bound = result
    assert bound == float("inf")
    assert np.all(np.isfinite(V)) and V[0] == pytest.approx(-(2.0**53), rel=1e-6)
    result = ec.evaluate(choice, steps=True)
    assert isinstance(result, tuple) and len(result) == 3
    V, bound, h = result
    assert bound == float("inf")
    assert h[0] == pytest.approx(2.0**53, rel=1e-6) and h[1] == 0.0
    assert backup_error(mdp, float(h.max())) > 0.5  # why: one backup of h may be off by more than 1/2


def test_the_expected_steps_check_accepts_exactly_one_half():
    """The documented check is ``h~ - P h~ - rounding >= 1/2``: at exactly 1/2 the bound stays finite.
    s0 -> terminal s1 gives h = (1, 0), so h - P h = 1; s1's reward is chosen so that the rounding of
    one backup of h (max h = 1) is exactly 1/2."""
    mdp = dense_mdp([[[0, 1]], [[0, 0]]], [[-1], [1486336510683331.0]], [False, True])
    assert backup_error(mdp, 1.0) == 0.5
    V, bound, h = end_components(mdp).evaluate(np.array([0, 1]), steps=True)
    np.testing.assert_array_equal(h, [1.0, 0.0])
    assert np.isfinite(bound) and bound > 0
