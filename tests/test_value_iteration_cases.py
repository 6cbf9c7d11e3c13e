"""marl.mdp.value_iteration on small hand-made cases: its defaults (tol 1e-8, max_iter 10^6), the
refusals at gamma = 1 (Gauss-Seidel, V0) with their exact messages, how it counts sweeps (one error
bound in ``history`` per sweep, ``iterations`` equal to their number), its inclusive tol, the method
name each variant reports, and the warning out of sweeps (pointing at the caller's line)."""

from __future__ import annotations

import inspect

import numpy as np
import pytest
import scipy.sparse as sp

from marl.mdp import MDP, policy_iteration, value_iteration
from marl.warnings import MarlWarning
from mdp_cases import three_states

METHODS = ["jacobi", "gauss-seidel"]


def goal_at_gamma_one() -> MDP:
    """gamma = 1: s0 moves to the terminal s1 (worth 1) by either action; V* = (1, 1)."""
    P = np.array([[[0.0, 1.0], [0.0, 1.0]], [[0.0, 0.0], [0.0, 0.0]]])
    return MDP(sp.csr_array(P.reshape(4, 2)), np.array([[0.0, 0.0], [1.0, 1.0]]), 1.0, np.array([False, True]))


# --- defaults ----------------------------------------------------------------------------------


def test_value_iterations_default_tol_is_1e_8():
    """Called without tol it runs exactly the sweeps of tol=1e-8 and proves the result within 1e-8."""
    mdp = three_states()
    default = value_iteration(mdp)
    explicit = value_iteration(mdp, tol=1e-8)
    assert default.converged is True and default.error_bound <= 1e-8
    assert default.history == explicit.history and default.iterations == explicit.iterations
    assert value_iteration(mdp, tol=1e-4).iterations < default.iterations  # tol changes the count
    np.testing.assert_array_equal(default.V, explicit.V)


def test_value_iterations_default_max_iter_is_a_million_sweeps():
    """The default cap on sweeps (running into it behaviourally takes 10^6 sweeps, too slow for a unit test)."""
    assert inspect.signature(value_iteration).parameters["max_iter"].default == 1_000_000


# --- refusals at gamma = 1 -----------------------------------------------------------------------


def test_value_iteration_refuses_gauss_seidel_at_gamma_one():
    with pytest.raises(ValueError) as error:
        value_iteration(goal_at_gamma_one(), method="gauss-seidel")
    assert str(error.value) == "method: 'gauss-seidel' needs gamma < 1; at gamma = 1 value iteration is interval iteration"


def test_value_iteration_refuses_v0_at_gamma_one():
    with pytest.raises(ValueError) as error:
        value_iteration(goal_at_gamma_one(), V0=np.zeros(2))
    assert str(error.value) == "V0: not used at gamma = 1 (interval iteration starts from proved lower and upper bounds)"


def test_value_iteration_at_gamma_one_without_v0_solves_the_goal():
    result = value_iteration(goal_at_gamma_one(), tol=1e-9)
    assert result.converged is True
    np.testing.assert_allclose(result.V, [1.0, 1.0], rtol=0, atol=1e-9)


# --- sweeps, history and the stopping rule ---------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_one_sweep_reports_one_iteration_and_one_bound(method):
    """max_iter=1: exactly one sweep from V0 = 0, not converged, a history of its one bound."""
    with pytest.warns(MarlWarning):
        one = value_iteration(three_states(), tol=1e-9, max_iter=1, method=method)
    assert one.iterations == 1 and one.converged is False and isinstance(one.converged, bool)
    assert len(one.history) == 1 and one.error_bound <= one.history[0]


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("max_iter", [2, 5])
def test_out_of_sweeps_value_iteration_ran_exactly_max_iter_sweeps(method, max_iter):
    with pytest.warns(MarlWarning):
        result = value_iteration(three_states(), tol=1e-9, max_iter=max_iter, method=method)
    assert result.iterations == max_iter and len(result.history) == max_iter and result.converged is False


@pytest.mark.parametrize("method", METHODS)
def test_converged_value_iteration_has_one_history_entry_per_sweep(method):
    """iterations counts the sweeps; history holds each sweep's bound, only the last one within tol."""
    result = value_iteration(three_states(), tol=1e-9, method=method)
    assert result.converged is True and result.iterations >= 5
    assert len(result.history) == result.iterations
    assert result.history[-1] <= 1e-9 < min(result.history[:-1])
    with pytest.warns(MarlWarning):
        short = value_iteration(three_states(), tol=1e-9, max_iter=result.iterations - 1, method=method)
    assert short.history == result.history[:-1]  # the same sweeps, one fewer


@pytest.mark.parametrize("method", METHODS)
def test_value_iteration_stops_when_its_bound_equals_tol(method):
    """tol is inclusive: a first bound exactly equal to tol stops value iteration after one sweep."""
    mdp = three_states()
    with pytest.warns(MarlWarning):
        first = value_iteration(mdp, tol=1e-9, max_iter=1, method=method)
    bound = first.history[0]
    result = value_iteration(mdp, tol=bound, method=method)
    assert result.converged is True and result.iterations == 1 and result.history == [bound]


@pytest.mark.parametrize("method", METHODS)
def test_value_iteration_starts_from_v0(method):
    """From V0 = V* the first sweep proves the tol; from 0 it does not; and a V0 changes the first bound."""
    mdp = three_states()
    exact = policy_iteration(mdp).V
    warm = value_iteration(mdp, tol=1e-9, V0=exact, method=method)
    assert warm.iterations == 1 and warm.converged is True and len(warm.history) == 1
    with pytest.warns(MarlWarning):
        cold = value_iteration(mdp, tol=1e-9, max_iter=1, method=method)
    assert cold.history[0] > 1e-3 > warm.history[0]


# --- the method it reports --------------------------------------------------------------------------


@pytest.mark.parametrize("method, name", [("jacobi", "value_iteration"),
                                          ("gauss-seidel", "value_iteration (gauss-seidel)")])
def test_value_iteration_reports_its_variant_by_name(method, name):
    result = value_iteration(three_states(), tol=1e-9, method=method)
    assert result.method == name
    assert result.guarantee.startswith(f"{name}: max|V - V*| <= {result.error_bound:.3g} (proved")


def test_value_iterations_default_method_is_jacobi():
    assert value_iteration(three_states(), tol=1e-9).method == "value_iteration"


# --- the warning out of sweeps -------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_value_iterations_warning_points_at_the_callers_line_and_names_the_sweeps(method):
    with pytest.warns(MarlWarning) as record:
        result = value_iteration(three_states(), tol=1e-9, max_iter=3, method=method)
    assert len(record) == 1 and record[0].filename == __file__
    assert str(record[0].message) == (f"value_iteration: 3 sweeps did not reach tol=1e-09 "
                                      f"(error bound {result.history[-1]:.3g})")
