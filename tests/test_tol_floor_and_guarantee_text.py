"""marl.mdp.backup on a one-state MDP whose numbers are worked out by hand: check_tol's refusal of a tol
below the float64 floor (the floor itself is allowed) and its message word for word, q_values' float64
Q and its shape error, and the guarantee text of a result (describe: no dangling "; " without an extra)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from marl.mdp import MDP, q_values, tol_floor, value_iteration
from marl.mdp.backup import check_tol, describe
from marl.mdp.model import UNIT


def one_loop(gamma: float = 0.5) -> MDP:
    """One state that stays, earning 1: V* = 1 / (1 - gamma)."""
    return MDP(sp.csr_array(np.eye(1)), np.array([[1.0]]), gamma)


# --- check_tol ------------------------------------------------------------------------------------


def test_the_tol_floor_of_one_loop_by_hand():
    """Row sums in 1 +- 1.01 u, value scale 1 / (1 - 1/2) = 2, one successor: E = (1 + 2) u (1 + 2) 1.01
    = 9.09 u; k = 1, so the floor is 2 (1 + 1) E = 36.36 u (about 4e-15)."""
    np.testing.assert_allclose(tol_floor(one_loop()), 36.36 * UNIT, rtol=1e-12)


@pytest.mark.parametrize("gamma, message", [
    (0.5, "tol: must be at least 4e-15 on this MDP, got 1e-15: float64 round-off in a backup (about 1e-15), "
          "amplified by 1/(1 - gamma) = 2, cannot be certified below that"),
    # E = 3 u (1 + 4) 1.01 = 15.15 u (about 2e-15), k = 3: floor 8 E = 121.2 u (about 1.3e-14)
    (0.75, "tol: must be at least 1.3e-14 on this MDP, got 1e-15: float64 round-off in a backup (about 2e-15), "
           "amplified by 1/(1 - gamma) = 4, cannot be certified below that"),
])
def test_a_tol_below_the_floor_is_refused_word_for_word(gamma, message):
    with pytest.raises(ValueError) as error:
        value_iteration(one_loop(gamma), tol=1e-15)
    assert str(error.value) == message
    with pytest.raises(ValueError) as error:
        check_tol(one_loop(gamma), 1e-15)
    assert str(error.value) == message


def test_the_floor_itself_is_an_allowed_tol():
    """The refusal is for tol < floor: tol = tol_floor(mdp) is checked through and reaches its bound."""
    mdp = one_loop()
    floor = tol_floor(mdp)
    assert check_tol(mdp, floor) == floor
    result = value_iteration(mdp, tol=floor)
    assert result.converged and result.error_bound <= floor
    np.testing.assert_allclose(result.V, [2.0], rtol=0, atol=floor)


# --- q_values ------------------------------------------------------------------------------------


@pytest.mark.parametrize("V", [np.array([2.0], dtype=np.longdouble), np.array([2.0], dtype=np.float32), [2], (2.0,)],
                         ids=["longdouble", "float32", "int_list", "float_tuple"])
def test_q_values_are_float64_whatever_V_is_given_as(V):
    """Q = 1 + 0.5 * 2 = 2 from a V of any real dtype or a plain sequence; the Q is float64 (an
    extended-precision V is read as float64, not carried into the Q)."""
    Q = q_values(one_loop(), V)
    assert Q.dtype == np.float64 and Q.shape == (1, 1)
    assert Q[0, 0] == 2.0


def test_q_values_of_a_V_of_the_wrong_shape_say_the_shape_needed():
    with pytest.raises(ValueError) as error:
        q_values(one_loop(), np.zeros(2))
    assert str(error.value) == "V: must have shape (1,), got (2,)"
    with pytest.raises(ValueError) as error:
        q_values(one_loop(), np.zeros((1, 1)))
    assert str(error.value) == "V: must have shape (1,), got (1, 1)"


# --- the guarantee text ----------------------------------------------------------------------------


def test_describe_without_an_extra_ends_with_the_guarantee():
    assert describe("m", 0.5, float("nan")) == "m: max|V - V*| <= 0.5 (proved, float64 round-off included)"
    assert describe("m", 0.5, 0.25) == ("m: max|V - V*| <= 0.5 (proved, float64 round-off included); "
                                        "the returned policy is within 0.25 of optimal in every state")
    assert describe("m", 0.5, 0.25, "") == describe("m", 0.5, 0.25)


def test_describe_appends_an_extra_after_a_semicolon():
    assert describe("m", 1e-9, float("inf"), "2 zero-reward end components collapsed") == (
        "m: max|V - V*| <= 1e-09 (proved, float64 round-off included); 2 zero-reward end components collapsed")


def test_value_iterations_guarantee_has_no_extra():
    result = value_iteration(one_loop(), tol=1e-6)
    assert result.guarantee == (
        f"value_iteration: max|V - V*| <= {result.error_bound:.3g} (proved, float64 round-off included); "
        f"the returned policy is within {result.policy_gap:.3g} of optimal in every state")
