"""Average reward: the best long-run reward per step (gain) and its bias, by relative value iteration.

Some problems have no end and no natural discount: the warehouse's objective is a
delivery *rate*. For a unichain or communicating MDP the optimal gain ``g*`` is the
same from every state, and ``g* + h(s) = max_a R(s, a) + sum_s' P(s'|s, a) h(s')``
defines the bias ``h`` up to a constant (Puterman 1994, Ch. 8).

:func:`relative_value_iteration` iterates ``h <- (1 - tau) h + tau T h`` (the aperiodicity
transform, Puterman Sec. 8.5.4, so that periodic chains converge too) and subtracts
``h(ref)`` each time. For *any* ``h``, ``min(T h - h) <= g* <= max(T h - h)`` (Odoni 1969),
and the greedy policy of ``h`` earns at least the lower end; iteration stops when the
span is at most ``2 tol`` (round-off included). The MDP's gamma is not used.
"""

from __future__ import annotations

import warnings

import numpy as np

from marl.mdp.backup import SolveResult, backup_error, greedy_policy, max_over_actions
from marl.mdp.model import MDP, UNIT
from marl.warnings import MarlWarning


def relative_value_iteration(mdp: MDP, tol: float = 1e-8, max_iter: int = 1_000_000, tau: float = 0.5,
                             ref: int = 0) -> SolveResult:
    """Optimal gain (``result.gain``) and bias (``result.V``, 0 at state ``ref``) of a unichain /
    communicating MDP without terminal states.

    error_bound: proved bound on |gain - g*|; policy_gap: on g* - g_pi for the returned
    policy. A multichain MDP whose optimal gain differs between states never closes the
    gap: the result then has converged=False (and a MarlWarning).
    """
    if mdp.terminal.any():
        raise ValueError("mdp: average reward needs an MDP without terminal states (a terminal ends the long run)")
    if isinstance(tol, bool) or not isinstance(tol, (int, float, np.floating)) or not tol > 0 or not np.isfinite(tol):
        raise ValueError(f"tol: must be a positive finite number, got {tol!r}")
    if isinstance(tau, bool) or not isinstance(tau, (int, float, np.floating)) or not 0.0 < tau <= 1.0:
        raise ValueError(f"tau: must lie in (0, 1] (the aperiodicity transform's weight), got {tau!r}")
    if isinstance(ref, bool) or not isinstance(ref, (int, np.integer)) or not 0 <= ref < mdp.n_states:
        raise ValueError(f"ref: must be a state index in [0, {mdp.n_states - 1}], got {ref!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise ValueError(f"max_iter: must be a positive integer, got {max_iter!r}")
    S, A = mdp.shape
    s_min, s_max = mdp.row_sum_range
    defect = max(1.0 - s_min, s_max - 1.0, 0.0)
    h = np.zeros(S)
    history: list[float] = []
    converged = False
    for sweep in range(1, max_iter + 1):
        h_of_Q = h  # Q, the bracket and the policy gap below all belong to this h
        Q = mdp.R_masked + (mdp.P @ h).reshape(S, A)
        Th = max_over_actions(Q)
        d = Th - h
        scale = float(np.abs(h).max(initial=0.0))
        E = backup_error(mdp, scale) + defect * scale + UNIT * float(np.abs(d).max(initial=0.0))
        lo, hi = float(d.min()) - E, float(d.max()) + E
        history.append((hi - lo) / 2.0)
        if (hi - lo) / 2.0 <= tol:
            converged = True
            break
        h = (1.0 - tau) * h + tau * Th
        h -= h[ref]
    if not converged:
        warnings.warn(f"relative_value_iteration: {max_iter} sweeps did not reach tol={tol:g} (gain bound "
                      f"{(hi - lo) / 2:.3g}; a multichain MDP may have no single optimal gain)", MarlWarning, stacklevel=2)
    gain = lo + (hi - lo) / 2.0
    bound = (hi - lo) / 2.0
    policy = greedy_policy(Q)
    gap = hi - float(np.min(Q[np.arange(S), policy] - h_of_Q)) + E
    return SolveResult(h_of_Q, policy, Q, sweep, float(np.max(np.abs(d))), bound, "relative_value_iteration", converged,
                       history, gap,
                       f"relative_value_iteration: |gain - g*| <= {bound:.3g} (proved, round-off included), gain "
                       f"{gain:.10g} per step; the returned policy's gain is within {gap:.3g} of g*", gain=gain)
