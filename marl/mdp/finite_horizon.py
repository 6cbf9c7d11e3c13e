"""Finite-horizon MDPs: backward induction over a fixed number of stages.

With ``H`` stages left nothing is stationary: the best action depends on the time that
remains. :func:`finite_horizon` computes, from the final values ``V[H]`` (0 unless
given) backwards, ``Q[t] = R + gamma P V[t + 1]``, ``V[t] = max_a Q[t]`` and the greedy
``policy[t]`` (Puterman 1994, Sec. 4.5; pymdptoolbox's ``FiniteHorizon``). The result is
exact up to round-off, which the error bound accumulates stage by stage.
"""

from __future__ import annotations

import numpy as np

from marl.mdp.backup import SolveResult, backup_error, greedy_policy
from marl.mdp.model import MDP


def finite_horizon(mdp: MDP, horizon: int, final_values: np.ndarray | None = None) -> SolveResult:
    """Optimal values and policy for ``horizon`` stages.

    Returns V of shape (horizon + 1, S) (``V[t]``: the optimal value at time t, with
    ``horizon - t`` decisions left; ``V[horizon] = final_values``), policy (horizon, S) and
    Q (horizon, S, A). A terminal state is worth its reward at every stage before the last.
    error_bound bounds the accumulated round-off; policy_gap is 0 (backward induction is exact).
    """
    if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
        raise ValueError(f"horizon: must be a positive integer number of stages, got {horizon!r}")
    S, A = mdp.shape
    V = np.zeros((horizon + 1, S))
    if final_values is not None:
        final = np.asarray(final_values, dtype=np.float64)
        if final.shape != (S,) or not np.all(np.isfinite(final)):
            raise ValueError(f"final_values: must be a finite array of shape ({S},), got {final.shape}")
        V[horizon] = final
    Q = np.zeros((horizon, S, A))
    policy = np.zeros((horizon, S), dtype=np.int64)
    bound = 0.0
    growth = max(1.0, mdp.gamma * mdp.row_sum_range[1])
    for t in range(horizon - 1, -1, -1):
        Q[t] = mdp.R_masked + mdp.gamma * (mdp.P @ V[t + 1]).reshape(S, A)
        V[t] = Q[t].max(axis=1)
        policy[t] = greedy_policy(Q[t])
        bound = bound * growth + backup_error(mdp, float(np.abs(V[t + 1]).max(initial=0.0)))
    return SolveResult(V, policy, Q, horizon, 0.0, bound, "finite_horizon", True, [], 0.0,
                       f"finite_horizon: backward induction over {horizon} stages, exact up to round-off "
                       f"(max|V - V*| <= {bound:.3g} at every stage); the policy is optimal at every stage")
