"""Solvers for the optimal values and policy: value, policy and modified policy iteration, LP.

Each returns a :class:`~marl.mdp.backup.SolveResult` whose ``error_bound`` and
``policy_gap`` are proved (float64 round-off included, see :mod:`marl.mdp.backup`):

* :func:`value_iteration`: Jacobi sweeps (one sparse mat-vec each) or Gauss-Seidel
  sweeps (states updated in order, each new value used at once; a compiled loop).
  gamma < 1: stops when MacQueen's box around V* is at most ``2 tol`` wide and returns
  its midpoint. gamma = 1: interval iteration (:mod:`marl.mdp.structure`). Out of
  sweeps: ``converged=False``, the midpoint of the last box and *its* half-width.
* :func:`policy_iteration` (Howard 1960): exact evaluation, greedy improvement until no
  action is better by more than round-off; the policy is optimal.
* :func:`modified_policy_iteration` (Puterman & Shin 1978): greedy step, then ``m - 1``
  sweeps of the greedy policy's own backup; the same stopping rule as value iteration.
* :func:`linear_programming`: the primal LP ``min sum V s.t. V >= R + gamma P V`` solved by
  scipy's HiGHS, certified afterwards by one backup of its solution.

At gamma = 1 policy iteration and the LP work on the collapsed problem (zero-reward end
components share one value); value iteration needs gamma < 1 for Gauss-Seidel and MPI.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.sparse as sp

from marl.mdp.backup import (
    SolveResult,
    backup_error,
    certify,
    check_tol,
    greedy_gap_bound,
    describe,
    greedy_policy,
    macqueen_box,
    max_over_actions,
    midpoint,
    q_values,
)
from marl.mdp.evaluate import solve_chain
from marl.mdp.kernels import best_first_pass, gauss_seidel_sweep
from marl.mdp.model import MDP, UNIT
from marl.mdp.structure import (
    EndComponents,
    _upper_start,
    end_components,
    improvement_slack,
    interval_iteration,
    proper_choice,
    total_reward_bound,
)
from marl.warnings import MarlWarning

VI_METHODS = ("jacobi", "gauss-seidel")


def _check_max_iter(max_iter) -> int:
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise ValueError(f"max_iter: must be a positive integer, got {max_iter!r}")
    return int(max_iter)


def _start(mdp: MDP, V0) -> np.ndarray:
    V = np.zeros(mdp.n_states) if V0 is None else np.array(V0, dtype=np.float64)
    if V.shape != (mdp.n_states,):
        raise ValueError(f"V0: must have shape ({mdp.n_states},), got {V.shape}")
    return V


def _certify(mdp: MDP, V: np.ndarray, TV: np.ndarray, history: list) -> tuple[np.ndarray, float, float]:
    """What one backup V -> TV proves (gamma < 1): the midpoint of MacQueen's box around V*, its
    half-width (the error bound, appended to ``history``) and the residual max|TV - V|; the
    stopping step of value iteration and modified policy iteration alike."""
    lower, upper = macqueen_box(mdp, V, TV)
    estimate, bound = midpoint(lower, upper)
    history.append(bound)
    return estimate, bound, float(np.max(np.abs(TV - V), initial=0.0))


def value_iteration(mdp: MDP, tol: float = 1e-8, max_iter: int = 1_000_000, V0: np.ndarray | None = None,
                    method: str = "jacobi") -> SolveResult:
    """Value iteration with a stopping rule that proves ``max|V - V*| <= tol``.

    method: ``"jacobi"`` (every state from the previous sweep: one sparse mat-vec) or
    ``"gauss-seidel"`` (states in order, new values used at once; gamma < 1). The stopping
    test uses the Jacobi backup of each sweep's start either way; MacQueen's span bound removes
    the near-constant error of Jacobi iterates on fast-mixing MDPs, which Gauss-Seidel iterates
    do not have, so there Gauss-Seidel takes far more sweeps (docs/mdp.md, "Which solver"). gamma = 1 runs interval
    iteration on the collapsed problem (V0 is not used: it starts from proved bounds).
    A ``tol`` below what float64 can certify is refused (ValueError naming the smallest).
    If ``max_iter`` sweeps do not reach ``tol``, the result has ``converged=False``, its
    ``error_bound`` is that of the returned V, and a MarlWarning is issued.
    """
    if method not in VI_METHODS:
        raise ValueError(f"method: must be one of {VI_METHODS}, got {method!r}")
    tol = check_tol(mdp, tol)
    max_iter = _check_max_iter(max_iter)
    if mdp.gamma == 1.0:
        if method != "jacobi":
            raise ValueError("method: 'gauss-seidel' needs gamma < 1; at gamma = 1 value iteration is interval iteration")
        if V0 is not None:
            raise ValueError("V0: not used at gamma = 1 (interval iteration starts from proved lower and upper bounds)")
        return interval_iteration(mdp, tol, max_iter)
    V = _start(mdp, V0)
    history: list[float] = []
    converged = False
    for sweep in range(1, max_iter + 1):
        if method == "jacobi":
            TV = max_over_actions(q_values(mdp, V))
            nxt = TV
        else:
            TV, nxt = gauss_seidel_sweep(mdp, V)
        estimate, bound, residual = _certify(mdp, V, TV, history)
        if bound <= tol:
            converged = True
            break
        V = nxt
    if not converged:
        warnings.warn(f"value_iteration: {max_iter} sweeps did not reach tol={tol:g} (error bound {bound:.3g})",
                      MarlWarning, stacklevel=2)
    name = "value_iteration" if method == "jacobi" else "value_iteration (gauss-seidel)"
    return finish(mdp, estimate, sweep, residual, bound, name, converged, history)


def finish(mdp: MDP, V, iterations, residual, bound, method, converged, history=(), policy=None, note="") -> SolveResult:
    """The result of a gamma < 1 solver: Q of V, a greedy policy, and the certificate of both
    (``residual`` None: max|T V - V| from this Q)."""
    Q = q_values(mdp, V)
    if residual is None:
        residual = float(np.max(np.abs(max_over_actions(Q) - V), initial=0.0))
    if policy is None:
        policy = greedy_policy(Q)
    bound2, gap, _ = certify(mdp, V, policy, Q)
    bound = min(bound, bound2)
    gap = min(gap, greedy_gap_bound(mdp, V, Q, policy, bound))
    return SolveResult(V, policy, Q, int(iterations), float(residual), float(bound), method, bool(converged),
                       list(history), gap, describe(method, bound, gap, note))


# --- policy iteration -------------------------------------------------------------------------


def _evaluate(mdp: MDP, ec: EndComponents, choice: np.ndarray, method: str):
    if mdp.gamma == 1.0:
        return ec.evaluate(choice)
    P_sel, R_sel = mdp.P[choice], mdp.R.ravel()[choice]
    if mdp.terminal.any():
        R_sel = np.where(mdp.terminal, mdp.R.max(axis=1), R_sel)
    return solve_chain(mdp, P_sel, R_sel, method), None


def policy_iteration(mdp: MDP, policy0=None, max_iter: int = 10_000, method: str = "auto") -> SolveResult:
    """Howard's policy iteration: exact evaluation (sparse solve), greedy improvement, until stable.

    An action replaces the current one only if it is better by more than round-off, so
    the loop cannot cycle on ties; the final policy is optimal (the policy_gap certifies it
    at gamma < 1). Start: ``policy0`` if given; at gamma = 1 a proper policy (each state steps
    towards an exit, zero-reward end components stay), otherwise the greedy policy of R.
    error_bound: gamma < 1, one more backup of the final values (MacQueen, round-off included);
    gamma = 1, interval iteration started from them when an a priori upper bound exists, else
    the proved distance to V_pi of the returned policy.
    """
    if method not in ("auto", "direct", "iterative"):
        raise ValueError(f"method: must be one of 'auto', 'direct', 'iterative', got {method!r}")
    max_iter = _check_max_iter(max_iter)
    ec = end_components(mdp)
    S, A = mdp.shape
    if policy0 is not None:
        choice = np.arange(S) * A + mdp.check_policy(policy0)
        if ec.n_mecs:
            choice[ec.members] = -1
    elif mdp.gamma == 1.0:
        choice = proper_choice(ec)
    else:
        choice = np.arange(S) * A + greedy_policy(mdp.R_masked)
    stable = False
    for iteration in range(1, max_iter + 1):
        V, _ = _evaluate(mdp, ec, choice, method)
        Q = q_values(mdp, V)
        TV, best = ec.best(Q)
        improve = TV > ec.choice_values(Q, choice) + improvement_slack(V)
        if not improve.any():
            stable = True
            break
        choice = np.where(improve, best, choice)
    policy = ec.actions(choice)
    residual = float(np.max(np.abs(TV - V), initial=0.0))
    if mdp.gamma < 1.0:
        return finish(mdp, V, iteration, residual, np.inf, "policy_iteration", stable, policy=policy,
                      note="the policy is optimal (no action improves it by more than round-off)")
    return _total_reward_result(mdp, ec, V, Q, choice, policy, iteration, residual, "policy_iteration", stable)


def _total_reward_result(mdp, ec, V, Q, choice, policy, iterations, residual, method, converged) -> SolveResult:
    """Certify a gamma = 1 solution: against V* when an a priori upper bound exists, else against V_pi."""
    V_pi, b_pi = ec.evaluate(choice)
    try:
        _upper_start(mdp)
    except ValueError:
        bound = float(np.max(np.abs(V - V_pi), initial=0.0)) + b_pi
        return SolveResult(V, policy, Q, iterations, residual, bound, method, converged, [], float("nan"),
                           f"{method} (gamma = 1): max|V - V_pi| <= {bound:.3g} for the returned policy pi (proved); "
                           f"pi is optimal by the solver's termination, not certified independently (positive "
                           f"non-terminal rewards leave no a priori upper bound for interval iteration)")
    bound = total_reward_bound(mdp, V)
    gap = max(0.0, float(np.max(V + bound - (V_pi - b_pi), initial=0.0)))
    return SolveResult(V, policy, Q, iterations, residual, bound, method, converged, [], gap,
                       describe(f"{method} (gamma = 1)", bound, gap, f"{ec.n_mecs} zero-reward end components collapsed"))


# --- modified policy iteration -------------------------------------------------------------------


def modified_policy_iteration(mdp: MDP, tol: float = 1e-8, m: int = 20, max_iter: int = 100_000,
                              start: str = "auto") -> SolveResult:
    """Modified policy iteration (Puterman 1994, Sec. 6.5): per outer step one greedy backup,
    then ``m - 1`` backups of that greedy policy alone (cheaper: no max over actions).

    It starts from a sub-solution V0 (T V0 >= V0, so V0 <= V* and the iterates increase to V*,
    Puterman Thm 6.5.5) and stops by the value-iteration rule on each greedy backup;
    ``iterations`` counts the backups after the start. gamma < 1.

    start: ``"lower"``, the constant ``c = min(0, min live R / (1 - gamma), min terminal R)`` (terminal
    states at their own rewards), a sub-solution of every MDP. ``"best-first"``: c raised one state
    at a time, best state first (Dijkstra's order by value, from the terminal states outward;
    :func:`marl.mdp.kernels.best_first_pass`), reading at most as many entries of P as ``m``
    backups. Each update sets a state to the value of staying put until it leaves (a limit of
    its own backups), so a sub-solution stays one; the result is checked (T V0 >= V0 up to the
    backup's round-off) and c is used if the check fails. ``"auto"`` (the default): best-first
    when the MDP has terminal states (goals to reach), else c. On the 10^5- and 10^6-cell
    mazes one backup of the best-first start proves it within 2e-13 of V*, where c is
    still 49 and 56 off after 300 (docs/mdp.md, "Modified policy iteration's start").
    """
    if mdp.gamma == 1.0:
        raise ValueError("mdp: modified_policy_iteration needs gamma < 1; use value_iteration or policy_iteration")
    tol = check_tol(mdp, tol)
    if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 1:
        raise ValueError(f"m: must be a positive integer (backups per policy), got {m!r}")
    max_iter = _check_max_iter(max_iter)
    if start not in MPI_STARTS:
        raise ValueError(f"start: must be one of {MPI_STARTS}, got {start!r}")
    S, A = mdp.shape
    if start == "auto":
        start = "best-first" if mdp.terminal.any() else "lower"
    V, Q, note = _mpi_start(mdp, start, int(m))
    history: list[float] = []
    sweeps, converged = 0, False
    for outer in range(1, max_iter + 1):
        if Q is None:
            Q = q_values(mdp, V)
        TV = max_over_actions(Q)
        sweeps += 1
        estimate, bound, residual = _certify(mdp, V, TV, history)
        if bound <= tol:
            converged = True
            break
        rows = np.arange(S) * A + np.argmax(Q, axis=1)
        P_pi, R_pi = mdp.P[rows], mdp.R.ravel()[rows]
        V, Q = TV, None
        for _ in range(m - 1):
            V = R_pi + mdp.gamma * (P_pi @ V)
            sweeps += 1
    if not converged:
        warnings.warn(f"modified_policy_iteration: {max_iter} outer steps did not reach tol={tol:g} "
                      f"(error bound {bound:.3g})", MarlWarning, stacklevel=2)
    return finish(mdp, estimate, sweeps, residual, bound, "modified_policy_iteration", converged, history, note=note)


MPI_STARTS = ("auto", "best-first", "lower")


def lower_start(mdp: MDP) -> np.ndarray:
    """The constant sub-solution ``c = min(0, min live R / (1 - gamma), min terminal R)``, terminal states
    at their own rewards: ``R + gamma P c >= c`` wherever ``c <= min R / (1 - gamma)`` and ``c <= 0``
    (rows sum to at most 1), and every terminal value is at least c."""
    live = mdp.R[mdp.action_mask & ~mdp.terminal[:, None]]
    ends = mdp.R[mdp.terminal].max(axis=1) if mdp.terminal.any() else np.zeros(0)
    c = min(0.0, float(live.min(initial=0.0)) / (1.0 - mdp.gamma), float(ends.min(initial=0.0)))
    V = np.full(mdp.n_states, c)
    V[mdp.terminal] = ends
    return V


def is_sub_solution(mdp: MDP, V: np.ndarray, TV: np.ndarray) -> bool:
    """``T V >= V`` in every live state, up to the computed backup's round-off."""
    d = (TV - V)[~mdp.terminal]
    slack = backup_error(mdp, float(np.abs(V).max(initial=0.0))) + UNIT * float(np.abs(d).max(initial=0.0))
    return bool(d.min(initial=0.0) >= -slack)


def _mpi_start(mdp: MDP, start: str, m: int):
    """``(V0, Q of V0 or None, a note for the guarantee)``: the best-first start if it checks out, else c."""
    V = lower_start(mdp)
    if start == "lower":
        return V, None, "started from the constant lower bound"
    W = V.copy()
    _, work = best_first_pass(mdp, W, backup_error(mdp, float(np.abs(V).max(initial=0.0))), budget=m)
    Q = q_values(mdp, W)
    if is_sub_solution(mdp, W, max_over_actions(Q)):
        return W, Q, f"started best-first ({np.count_nonzero(W > V)} states raised, work of {work:.3g} backups)"
    return V, None, "the best-first start failed its check (T V0 >= V0); started from the constant lower bound"


# --- linear programming --------------------------------------------------------------------------


def linear_programming(mdp: MDP, time_limit: float | None = None) -> SolveResult:
    """The primal LP of an MDP (d'Epenoux 1963; Puterman 1994, Sec. 6.9), solved by HiGHS.

    ``min sum_s V(s)`` subject to ``V(s) >= R(s, a) + gamma sum_s' P(s'|s, a) V(s')`` for every
    available action (at gamma = 1: over the collapsed problem, with ``V >= 0`` for a
    zero-reward end component, whose states share one variable). The LP's own tolerances
    are about 1e-9; the result's error_bound is proved afterwards from one backup.
    time_limit: seconds HiGHS may take (None: no limit); running out raises RuntimeError.
    """
    from scipy.optimize import linprog  # loaded when an LP is solved: scipy.optimize costs ~0.3 s to import

    ec = end_components(mdp)
    S, A = mdp.shape
    state_of_row = np.repeat(np.arange(S), A)
    rows = np.flatnonzero(mdp.active_rows & ~ec.members[state_of_row])
    rows = np.sort(np.concatenate([rows, ec.exit_rows]))
    P_rows = ec.collapse(mdp.P[rows])
    owner = ec.node_of[state_of_row[rows]]
    A_ub = (mdp.gamma * P_rows - sp.csr_array((np.ones(rows.size), (np.arange(rows.size), owner)), shape=(rows.size, S))).tocsr()
    b_ub = -mdp.R.ravel()[rows]
    c = np.ones(S)
    lo, hi = np.full(S, -np.inf), np.full(S, np.inf)
    if ec.n_mecs:
        follower = ec.members & (ec.node_of != np.arange(S))
        c[follower] = 0.0
        lo[follower] = hi[follower] = 0.0
        lo[ec.rep] = 0.0
    if mdp.terminal.any():
        lo[mdp.terminal] = hi[mdp.terminal] = mdp.R[mdp.terminal].max(axis=1)
    options = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}
    if time_limit is not None:
        options["time_limit"] = float(time_limit)
    res = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=np.column_stack([lo, hi]), method="highs", options=options)
    if res.status != 0:
        raise RuntimeError(_lp_failure(mdp, res, time_limit))
    V = np.asarray(res.x, dtype=np.float64)[ec.node_of]
    iterations = int(getattr(res, "nit", 0))
    if mdp.gamma < 1.0:
        return finish(mdp, V, iterations, None, np.inf, "linear_programming", True)
    Q = q_values(mdp, V)
    TV, choice = ec.best(Q)
    residual = float(np.max(np.abs(TV - V), initial=0.0))
    return _total_reward_result(mdp, ec, V, Q, choice, ec.actions(choice), iterations, residual, "linear_programming", True)


def _lp_failure(mdp: MDP, res, time_limit) -> str:
    """Why HiGHS may have failed, in the model's numbers, and which solver serves instead.

    HiGHS works to absolute tolerances (1e-10 here) on values that reach about
    ``max|R| / (1 - gamma)``, in constraints ``V(s) - gamma P V >= R`` whose conditioning
    grows like ``1 / (1 - gamma)``: values of 1e12, or gamma within 1e-6 of 1, are beyond it
    (``random_mdp(100, 3, 3, gamma=0.999999)`` with rewards ``R * 1e3 + 1e6`` failed with
    "HiGHS Status 0: Not Set", issue 31). Policy iteration's sparse solves and value
    iteration's certified sweeps do not depend on those tolerances."""
    head = f"linear_programming: HiGHS did not solve the LP ({res.message})"
    if res.status == 1 and time_limit is not None:
        return f"{head}: it ran past time_limit={time_limit:g} s; give more time, or use policy_iteration"
    reward = float(np.abs(mdp.R_masked[np.isfinite(mdp.R_masked)]).max(initial=0.0))
    instead = "use policy_iteration (exact sparse solves, a certified bound) or value_iteration instead"
    if mdp.gamma == 1.0:  # the values are max|R| times the expected steps to an exit, unknown before the solve
        return (f"{head}: at gamma = 1 the values reach max|R| = {reward:.3g} times the expected steps to a terminal "
                "state, large where an exit is unlikely and badly conditioned for the LP's 1e-10 tolerances; " + instead)
    horizon = 1.0 / (1.0 - mdp.gamma)
    return (f"{head}: the values reach about {reward * horizon:.3g} (max|R| = {reward:.3g}, 1 / (1 - gamma) = "
            f"{horizon:.3g}), too large or too badly conditioned for the LP's 1e-10 tolerances; {instead}, or shift "
            "the rewards by a constant (R - c leaves the optimal policy unchanged and V* lower by c / (1 - gamma))")
