"""The one Bellman backup, the result object every solver returns, and the bounds it carries.

Every solver works with ``Q = R + gamma * (P @ V).reshape(S, A)``: one sparse mat-vec
and no Python loop over states.

Bounds that hold in floating point (gamma < 1)
----------------------------------------------
For any vector ``W`` with ``d = T W - W``, MacQueen's bounds (Puterman 1994, Thm 6.6.6)
put ``V*`` in the box ``[T W + k m, T W + k M]`` with ``m = min d``, ``M = max d`` and
``k = gamma / (1 - gamma)``. That theorem assumes rows that sum to exactly 1 and exact
arithmetic; here neither is assumed:

* *Row sums.* Every active row's exact sum lies in ``[sigma_min, sigma_max]``
  (:attr:`MDP.row_sum_range`, widened by the round-off of computing it). One backup
  maps a difference vector in ``[m, M]`` into ``[gamma lo(m), gamma hi(M)]`` with
  ``lo(m) = sigma_min m`` for ``m >= 0`` and ``sigma_max m`` otherwise (and the other
  way round for ``hi``), so the geometric series uses ``g = gamma * sigma`` per side.
  Terminal states (empty rows) add ``0`` to ``[m, M]``.
* *Rounding.* The computed backup ``T~W`` differs from ``T W`` by at most
  ``E = (n + 2) u (max|R| + max|W|)`` (``n`` the longest row, ``u`` the unit
  round-off; a sum of ``n`` products has error at most ``n u`` times the sum of their
  sizes, plus one rounding each for the ``gamma *`` and the ``R +``). The box is
  widened by ``E`` on the ``T W`` side and ``d``'s range by ``E`` too, so the half-width
  gains about ``(1 + k) E``: the floor below which float64 cannot certify anything.
  :func:`tol_floor` computes it a priori (with ``max|V*| <= max|R| / (1 - gamma)``) and
  the solvers refuse a smaller ``tol`` up front.

The policy of a result
----------------------
A greedy policy of a ``V`` with ``max|V - V*| <= eps`` is ``2 gamma eps / (1 - gamma)``-
optimal (Singh & Yee 1994). The solvers certify much better than that: the same
theorem applied to the one policy ``pi`` (a Markov chain) gives a lower bound on
``V_pi`` from ``T_pi V``, and ``policy_gap = max(U* - L_pi)`` bounds ``V* - V_pi``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from marl.mdp.model import MDP, ROUNDOFF, UNIT


@dataclass(frozen=True, eq=False)
class SolveResult:
    """What every solver returns.

    V: state values (S,) (finite horizon: (H + 1, S), one row per stage; average reward: the
       bias h, 0 at the reference state). policy: actions (S,) (finite horizon: (H, S)).
    Q: action values (S, A) of V (finite horizon: (H, S, A)); ``-inf`` on masked actions.
    iterations: sweeps, policy evaluations, simplex iterations or stages, per ``method``.
    residual: the final Bellman residual max|T V - V| of the last iterate.
    error_bound: a proved bound on max|V - V*| (average reward: on |gain - gain*|), including
       floating-point rounding; for policy iteration at gamma = 1 a bound on max|V - V_pi|.
    policy_gap: a proved bound on max_s (V*(s) - V_pi(s)) for the returned policy (average
       reward: on gain* - gain_pi); 0.0 where the solver's termination proves optimality.
    converged: True when error_bound reached the requested tol (PI: the policy was stable).
    guarantee: the statement above in words, with the numbers.
    gain: the optimal long-run reward per step (average-reward solver only, else None).
    history: the error bound after each sweep (iterative solvers).
    """

    V: np.ndarray
    policy: np.ndarray
    Q: np.ndarray
    iterations: int
    residual: float
    error_bound: float
    method: str
    converged: bool = True
    history: list[float] = field(default_factory=list, repr=False)
    policy_gap: float = float("nan")
    guarantee: str = ""
    gain: float | None = None


# --- backups ---------------------------------------------------------------------------------


def q_values(mdp: MDP, V: np.ndarray) -> np.ndarray:
    """One Bellman backup: ``Q[s, a] = R[s, a] + gamma * sum_s' P(s' | s, a) V[s']`` (``-inf`` if masked)."""
    V = np.asarray(V, dtype=np.float64)
    if V.shape != (mdp.n_states,):
        raise ValueError(f"V: must have shape ({mdp.n_states},), got {V.shape}")
    return mdp.R_masked + mdp.gamma * (mdp.P @ V).reshape(mdp.shape)


def max_over_actions(Q: np.ndarray) -> np.ndarray:
    """Row maxima of an (S, A) array; a column-wise reduce is ~2x faster than ``max(axis=1)`` for small A."""
    return np.maximum.reduce([Q[:, a] for a in range(Q.shape[1])]) if Q.shape[1] > 1 else Q[:, 0].copy()


def greedy_policy(Q: np.ndarray, atol: float = 0.0) -> np.ndarray:
    """The greedy actions of Q; among actions within ``atol`` (+ round-off) of the best, the lowest index."""
    Q = np.asarray(Q, dtype=np.float64)
    best = Q.max(axis=1, keepdims=True)
    finite = np.abs(best[np.isfinite(best)])
    slack = atol + ROUNDOFF * max(1.0, float(finite.max(initial=0.0)))
    return np.argmax(Q >= best - slack, axis=1).astype(np.int64)


def backup_error(mdp: MDP, W_scale: float) -> float:
    """A bound on |T~W - T W| for the computed backup of any W with max|W| <= W_scale."""
    finite = mdp.R[mdp.action_mask]
    r_scale = float(np.abs(finite).max(initial=0.0))
    return (mdp.max_row_nnz + 2) * UNIT * (r_scale + max(1.0, mdp.row_sum_range[1]) * W_scale) * 1.01


def value_scale(mdp: MDP) -> float:
    """An a priori bound on max|V*| (gamma < 1): max|R| / (1 - gamma sigma_max) + max|terminal R|."""
    g = mdp.gamma * mdp.row_sum_range[1]
    live = mdp.R[mdp.action_mask & ~mdp.terminal[:, None]]
    ends = mdp.R[mdp.terminal]
    return float(np.abs(live).max(initial=0.0)) / (1.0 - g) + float(np.abs(ends).max(initial=0.0))


def tol_floor(mdp: MDP) -> float:
    """The smallest tol value iteration can certify in float64 on this MDP (gamma < 1).

    Twice the rounding part ``(1 + k) E`` of the half-width (the other half is the noise
    rounding leaves in ``d``), with ``E`` for ``max|W| = max|V*|`` bounded a priori."""
    g = mdp.gamma * mdp.row_sum_range[1]
    k = g / (1.0 - g)
    return 2.0 * (1.0 + k) * backup_error(mdp, value_scale(mdp))


def check_tol(mdp: MDP, tol) -> float:
    """Validate ``tol``: a positive finite number that float64 can certify on this MDP."""
    if isinstance(tol, bool) or not isinstance(tol, (int, float, np.floating)) or not tol > 0 or not np.isfinite(tol):
        raise ValueError(f"tol: must be a positive finite number, got {tol!r}")
    if mdp.gamma < 1.0:
        floor = tol_floor(mdp)
        if tol < floor:
            raise ValueError(
                f"tol: must be at least {floor:.2g} on this MDP, got {tol:g}: float64 round-off in a backup "
                f"(about {backup_error(mdp, value_scale(mdp)):.1g}), amplified by 1/(1 - gamma) = "
                f"{1.0 / (1.0 - mdp.gamma):.4g}, cannot be certified below that"
            )
    return float(tol)


def _has_exits(mdp: MDP) -> bool:
    return bool(mdp.terminal.any())


def macqueen_box(mdp: MDP, W: np.ndarray, TW: np.ndarray, E: float | None = None):
    """Proved bounds (L, U) on V* (gamma < 1) from any W and its computed backup TW (round-off included)."""
    if E is None:
        E = backup_error(mdp, float(np.abs(W).max(initial=0.0)))
    d = TW - W
    E_d = E + UNIT * float(np.abs(d).max(initial=0.0))
    lo, hi = float(d.min()) - E_d, float(d.max()) + E_d
    if _has_exits(mdp):
        lo, hi = min(lo, 0.0), max(hi, 0.0)
    s_min, s_max = mdp.row_sum_range
    g_lo = mdp.gamma * (s_min if lo >= 0 else s_max)
    g_hi = mdp.gamma * (s_max if hi >= 0 else s_min)
    add_lo, add_hi = lo * g_lo / (1.0 - g_lo), hi * g_hi / (1.0 - g_hi)
    slack = 4.0 * UNIT * (np.abs(TW) + max(abs(add_lo), abs(add_hi)))
    lower = TW - E + add_lo - slack
    upper = TW + E + add_hi + slack
    if _has_exits(mdp):  # nothing follows a terminal state: its value is exactly its reward
        exact = mdp.R[mdp.terminal].max(axis=1)
        lower[mdp.terminal] = exact
        upper[mdp.terminal] = exact
    return lower, upper


def midpoint(lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, float]:
    """The midpoint of a box and its proved distance to anything in the box (round-off included)."""
    mid = lower + (upper - lower) / 2.0
    half = float(np.max(np.maximum(mid - lower, upper - mid), initial=0.0))
    return mid, half + UNIT * float(np.abs(mid).max(initial=0.0))


def policy_lower_bound(mdp: MDP, V: np.ndarray, Q: np.ndarray, policy: np.ndarray) -> np.ndarray:
    """A proved lower bound on V_pi (gamma < 1) from V and its computed Q = q_values(V)."""
    S = mdp.n_states
    TpiV = Q[np.arange(S), policy]
    E = backup_error(mdp, float(np.abs(V).max(initial=0.0)))
    d = TpiV - V
    lo = float(d.min()) - E - UNIT * float(np.abs(d).max(initial=0.0))
    if _has_exits(mdp):
        lo = min(lo, 0.0)
    s_min, s_max = mdp.row_sum_range
    g = mdp.gamma * (s_min if lo >= 0 else s_max)
    lower = TpiV - E + lo * g / (1.0 - g) - 4.0 * UNIT * (np.abs(TpiV) + abs(lo * g / (1.0 - g)))
    if _has_exits(mdp):
        lower[mdp.terminal] = mdp.R[mdp.terminal].max(axis=1)
    return lower


def certify(mdp: MDP, V: np.ndarray, policy: np.ndarray | None = None, Q: np.ndarray | None = None):
    """``(error_bound, policy_gap, Q)`` for any V (gamma < 1): max|V - V*| and V* - V_pi, proved.

    One backup of V gives the box [L, U] around V*; V's distance to it is the error bound.
    ``policy`` defaults to the greedy policy of that backup."""
    if Q is None:
        Q = q_values(mdp, V)
    TV = max_over_actions(Q)
    lower, upper = macqueen_box(mdp, V, TV)
    bound = float(np.max(np.maximum(V - lower, upper - V), initial=0.0))
    if policy is None:
        policy = greedy_policy(Q)
    gap = float(np.max(upper - policy_lower_bound(mdp, V, Q, policy), initial=0.0))
    return bound, max(gap, 0.0), Q


def greedy_gap_bound(mdp: MDP, V: np.ndarray, Q: np.ndarray, policy: np.ndarray, bound: float) -> float:
    """Singh & Yee's bound for a policy that is greedy up to ``delta`` w.r.t. a V within ``bound``
    of V*: ``V* - V_pi <= (2 gamma bound + delta) / (1 - gamma)``, with delta measured (round-off included)."""
    if not np.isfinite(bound) or mdp.gamma * mdp.row_sum_range[1] >= 1.0:
        return float("inf")
    S = mdp.n_states
    E = backup_error(mdp, float(np.abs(V).max(initial=0.0)))
    delta = float(np.max(max_over_actions(Q) - Q[np.arange(S), policy], initial=0.0)) + 2.0 * E
    g = mdp.gamma * mdp.row_sum_range[1]
    return (2.0 * g * bound + delta) / (1.0 - g) * (1.0 + 4.0 * UNIT)


def describe(method: str, error_bound: float, policy_gap: float, extra: str = "") -> str:
    """The guarantee string of a result."""
    text = f"{method}: max|V - V*| <= {error_bound:.3g} (proved, float64 round-off included)"
    if np.isfinite(policy_gap):
        text += f"; the returned policy is within {policy_gap:.3g} of optimal in every state"
    return text + (f"; {extra}" if extra else "")
