"""Evaluating given policies: deterministic or stochastic, their Q-values, near-optimal actions.

:func:`evaluate_policy` takes a deterministic policy (an int array (S,)) or a stochastic
one (an (S, A) table of probabilities, rows summing to 1, zero on masked actions) and
returns ``V_pi``, the solution of ``(I - gamma P_pi) V = R_pi``. At gamma = 1 a policy
may stay forever only on states whose rewards under it are exactly 0 (its value there is
0, the total of a zero-reward cycle); elsewhere it must reach a terminal state.

:func:`policy_q_values` gives ``Q_pi = R + gamma P V_pi`` and :func:`near_optimal_actions`
the actions within a margin of the best (MDPtoolbox's ``mdp_eval_policy_optimality``).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as spla

from marl.mdp.backup import SolveResult, backup_error, q_values
from marl.mdp.model import MDP, ROW_SUM_TOL

#: Above this many states evaluate_policy(method="auto") sweeps instead of factorising: the sparse
#: LU of a random (expander-like) MDP fills in catastrophically (a minute at 10^4 states).
DIRECT_SOLVE_MAX_STATES = 5_000


def policy_table(mdp: MDP, policy) -> tuple[sp.csr_array, np.ndarray]:
    """``(P_pi, R_pi)`` of a deterministic (S,) or stochastic (S, A) policy, validated."""
    arr = np.asarray(policy)
    S, A = mdp.shape
    if arr.ndim == 2:
        if arr.shape != (S, A) or not np.issubdtype(arr.dtype, np.floating) and not np.issubdtype(arr.dtype, np.integer):
            raise ValueError(f"policy: a stochastic policy must be a ({S}, {A}) array of probabilities, got {arr.dtype} {arr.shape}")
        probs = arr.astype(np.float64)
        if not np.all(np.isfinite(probs)) or probs.min(initial=0.0) < 0.0:
            raise ValueError("policy: probabilities must be finite and >= 0")
        live = ~mdp.terminal
        sums = probs.sum(axis=1)
        bad = live & (np.abs(sums - 1.0) > ROW_SUM_TOL)
        if bad.any():
            s = int(np.flatnonzero(bad)[0])
            raise ValueError(f"policy: each state's probabilities must sum to 1; state {mdp.state_labels[s]!r} sums to {sums[s]:.12g}")
        masked = live & ((probs > 0) & ~mdp.action_mask).any(axis=1)
        if masked.any():
            s = int(np.flatnonzero(masked)[0])
            raise ValueError(f"policy: state {mdp.state_labels[s]!r} gives probability to an action its action_mask forbids")
        weights = sp.diags_array(probs.ravel())
        rows = np.repeat(np.arange(S), A)
        gather = sp.csr_array((np.ones(S * A), (rows, np.arange(S * A))), shape=(S, S * A))
        P_pi = sp.csr_array(gather @ weights @ mdp.P)
        R_pi = np.where(live, (probs * mdp.R).sum(axis=1), mdp.R.max(axis=1))
        return P_pi, R_pi
    arr = mdp.check_policy(arr)
    rows = np.arange(S) * A + arr
    R_pi = mdp.R.ravel()[rows]
    if mdp.terminal.any():
        R_pi = np.where(mdp.terminal, mdp.R.max(axis=1), R_pi)
    return mdp.P[rows], R_pi


def evaluate_policy(mdp: MDP, policy, method: str = "auto", tol: float = 1e-12) -> np.ndarray:
    """V_pi, the exact value of a deterministic (S,) or stochastic (S, A) policy.

    method: ``"direct"`` (sparse LU, exact to round-off), ``"iterative"`` (gamma < 1 only:
    fixed-point sweeps stopped by MacQueen's bound once the proved error is below ``tol``
    times the value scale ``max|R| / (1 - gamma)``; falls back to LU if that takes over
    10^5 sweeps) or ``"auto"`` (direct up to DIRECT_SOLVE_MAX_STATES states or at gamma = 1).
    At gamma = 1 the policy must reach a terminal state from every state where its rewards
    are not all 0; otherwise a ValueError names a state it never leaves.
    """
    if method not in ("auto", "direct", "iterative"):
        raise ValueError(f"method: must be one of 'auto', 'direct', 'iterative', got {method!r}")
    P_pi, R_pi = policy_table(mdp, policy)
    return solve_chain(mdp, P_pi, R_pi, method, tol)


def solve_chain(mdp: MDP, P_pi: sp.csr_array, R_pi: np.ndarray, method: str = "auto", tol: float = 1e-12) -> np.ndarray:
    """Solve ``(I - gamma P_pi) V = R_pi`` (gamma = 1: zero-reward closed classes valued 0)."""
    S = mdp.n_states
    V = np.zeros(S)
    solve = np.ones(S, dtype=bool)
    if mdp.gamma == 1.0:
        closed = _closed_classes(P_pi) & ~mdp.terminal
        if closed.any():
            bad = closed & (R_pi != 0.0)
            if bad.any():
                s = int(np.flatnonzero(bad)[0])
                raise ValueError(
                    f"policy: at gamma = 1 a policy may loop forever only where it earns exactly 0; from state "
                    f"{mdp.state_labels[s]!r} it never reaches a terminal state and keeps earning {R_pi[s]:g}"
                )
            solve = ~closed  # zero-reward closed classes are worth 0; every other state ends up in one or exits
    if method == "auto":
        method = "direct" if S <= DIRECT_SOLVE_MAX_STATES or mdp.gamma == 1.0 else "iterative"
    if method == "iterative":
        if mdp.gamma == 1.0:
            raise ValueError("method: 'iterative' evaluation needs gamma < 1 (its error bound uses 1 - gamma); use 'direct'")
        out = _iterative_evaluation(mdp, P_pi, R_pi, tol)
        if out is not None:
            return out
    idx = np.flatnonzero(solve)
    sub = P_pi[idx][:, idx] if idx.size < S else P_pi
    system = (sp.identity(idx.size, format="csr") - mdp.gamma * sub).tocsc()
    V[idx] = np.asarray(spla.spsolve(system, R_pi[idx]), dtype=np.float64).reshape(idx.size)
    return V


def _closed_classes(P_pi: sp.csr_array) -> np.ndarray:
    """Bool (S,): states in a closed communicating class of the chain (no way out of it)."""
    S = P_pi.shape[0]
    n, label = csgraph.connected_components(P_pi, directed=True, connection="strong")
    coo = P_pi.tocoo()
    leaves = np.zeros(n, dtype=bool)
    leaves[label[coo.row[(label[coo.row] != label[coo.col]) & (coo.data > 0)]]] = True
    has_edges = np.zeros(n, dtype=bool)
    has_edges[label[coo.row[coo.data > 0]]] = True
    return (~leaves & has_edges)[label] if S else np.zeros(0, dtype=bool)


def _iterative_evaluation(mdp: MDP, P_pi, R_pi, tol, max_sweeps: int = 100_000) -> np.ndarray | None:
    """Sweeps ``V <- R_pi + gamma P_pi V`` stopped by MacQueen's bound for one chain (round-off
    included); the box midpoint once its half-width is below ``tol`` times the value scale,
    or None if ``max_sweeps`` did not get there (the caller then solves directly)."""
    gamma = mdp.gamma
    s_min, s_max = mdp.row_sum_range
    exits = bool(mdp.terminal.any())
    scale = max(1.0, float(np.abs(R_pi).max(initial=0.0)) / (1.0 - gamma * s_max))
    V = np.zeros(R_pi.size)
    for _ in range(max_sweeps):
        TV = R_pi + gamma * (P_pi @ V)
        E = backup_error(mdp, float(np.abs(V).max(initial=0.0)))
        d = TV - V
        lo, hi = float(d.min()) - E, float(d.max()) + E
        if exits:
            lo, hi = min(lo, 0.0), max(hi, 0.0)
        g_lo = gamma * (s_min if lo >= 0 else s_max)
        g_hi = gamma * (s_max if hi >= 0 else s_min)
        a, b = lo * g_lo / (1.0 - g_lo), hi * g_hi / (1.0 - g_hi)
        if (b - a) / 2.0 + E <= tol * scale:
            V = TV + (a + b) / 2.0
            V[mdp.terminal] = TV[mdp.terminal]  # a terminal's value is its reward, exactly: the box is for the others
            return V
        V = TV
    return None


def policy_q_values(mdp: MDP, policy) -> np.ndarray:
    """Q_pi (S, A): the value of taking each action once, then following ``policy``."""
    return q_values(mdp, evaluate_policy(mdp, policy))


def near_optimal_actions(source, margin: float = 0.0) -> np.ndarray:
    """Bool (S, A): the actions whose Q is within ``margin`` of the best in their state.

    source: a :class:`SolveResult` (its Q; the margin is widened by ``2 * error_bound``, so
    no action that is truly within ``margin`` is missed) or an (S, A) array of Q-values."""
    if isinstance(margin, bool) or not isinstance(margin, (int, float, np.floating)) or not margin >= 0 or not np.isfinite(margin):
        raise ValueError(f"margin: must be a finite number >= 0, got {margin!r}")
    if isinstance(source, SolveResult):
        Q, widen = source.Q, 2.0 * source.error_bound
    else:
        Q, widen = np.asarray(source, dtype=np.float64), 0.0
    if Q.ndim != 2:
        raise ValueError(f"source: must be a SolveResult or an (S, A) array of Q-values, got shape {Q.shape}")
    best = Q.max(axis=1, keepdims=True)
    slack = 1e-12 * np.maximum(1.0, np.abs(best))
    return np.isfinite(Q) & (Q >= best - margin - widen - slack)
