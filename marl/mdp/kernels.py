"""The Gauss-Seidel sweep as one compiled loop (numba), with the same Python loop as its twin.

A Gauss-Seidel sweep updates the states in order and uses each new value at once, so it
cannot be a single mat-vec. :func:`gauss_seidel_sweep` also computes, in the same pass,
the Jacobi backup ``T W`` of the sweep's starting vector ``W``: the stopping rule needs it
(MacQueen's bounds are stated for ``T W - W``), and reading each row once for both costs
little more than reading it for one. Sums run in row order, one product at a time, so the
round-off bound of :func:`marl.mdp.backup.backup_error` applies to both outputs.
"""

from __future__ import annotations

import math

import numpy as np

try:
    from numba import njit
except ImportError:  # numba missing: the Python loop below runs instead (correct, slow)
    njit = None


def _sweep(indptr, indices, data, R, gamma, n_actions, W, new):
    """Fill ``new`` with the Gauss-Seidel sweep of W (in place, state by state); return T W."""
    S = W.shape[0]
    TW = np.empty(S)
    for s in range(S):
        best_j = -math.inf
        best_g = -math.inf
        for a in range(n_actions):
            row = s * n_actions + a
            r = R[s, a]
            if r == -math.inf:
                continue
            acc_j = 0.0
            acc_g = 0.0
            for k in range(indptr[row], indptr[row + 1]):
                acc_j += data[k] * W[indices[k]]
                acc_g += data[k] * new[indices[k]]
            q_j = r + gamma * acc_j
            q_g = r + gamma * acc_g
            if q_j > best_j:
                best_j = q_j
            if q_g > best_g:
                best_g = q_g
        TW[s] = best_j
        new[s] = best_g
    return TW


_compiled = njit(cache=True, nogil=True)(_sweep) if njit is not None else None


def gauss_seidel_sweep(mdp, W: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(T W, W')``: the Jacobi backup of W and the Gauss-Seidel iterate that follows W."""
    P = mdp.P
    new = np.array(W, dtype=np.float64)
    fn = _compiled if _compiled is not None else _sweep
    TW = fn(P.indptr, P.indices, P.data, mdp.R_masked, mdp.gamma, mdp.n_actions, np.asarray(W, dtype=np.float64), new)
    return TW, new
