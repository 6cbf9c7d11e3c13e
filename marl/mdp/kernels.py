"""The Gauss-Seidel sweep and the best-first start of modified policy iteration as compiled
loops (numba), with the same Python loops as their twins.

A Gauss-Seidel sweep updates the states in order and uses each new value at once, so it
cannot be a single mat-vec. :func:`gauss_seidel_sweep` also computes, in the same pass,
the Jacobi backup ``T W`` of the sweep's starting vector ``W``: the stopping rule needs it
(MacQueen's bounds are stated for ``T W - W``), and reading each row once for both costs
little more than reading it for one. Sums run in row order, one product at a time, so the
round-off bound of :func:`marl.mdp.backup.backup_error` applies to both outputs.

:func:`best_first_pass` updates one state at a time, each to the value of staying put until it
leaves (:func:`_stay_update`), best state first (the start of
:func:`marl.mdp.discounted.modified_policy_iteration`, where the reason it keeps a lower bound a
lower bound is given).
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


def _jit(fn):
    return njit(cache=True, nogil=True)(fn) if njit is not None else fn


@_jit
def _stay_update(u, indptr, indices, data, R, gamma, n_actions, V):
    """max over actions of ``(R(u, a) + gamma sum_{s' != u} P(s'|u, a) V(s')) / (1 - gamma P(u|u, a))``: the
    limit of backing up state u alone, again and again (its own value is the unknown)."""
    best = -math.inf
    for a in range(n_actions):
        r = R[u, a]
        if r == -math.inf:
            continue
        row = u * n_actions + a
        acc = 0.0
        stay = 0.0
        for k in range(indptr[row], indptr[row + 1]):
            j = indices[k]
            if j == u:
                stay += data[k]
            else:
                acc += data[k] * V[j]
        q = (r + gamma * acc) / (1.0 - gamma * stay)
        if q > best:
            best = q
    return best


@_jit
def _sift_up(heap, pos, V, i):
    s = heap[i]
    while i > 0:
        parent = (i - 1) >> 1
        q = heap[parent]
        if V[q] >= V[s]:
            break
        heap[i] = q
        pos[q] = i
        i = parent
    heap[i] = s
    pos[s] = i


@_jit
def _sift_down(heap, pos, V, i, n):
    s = heap[i]
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and V[heap[c + 1]] > V[heap[c]]:
            c += 1
        if V[heap[c]] <= V[s]:
            break
        heap[i] = heap[c]
        pos[heap[i]] = i
        i = c
    heap[i] = s
    pos[s] = i


@_jit
def _best_first(indptr, indices, data, R, gamma, n_actions, terminal, V, t_indptr, t_indices, tiny, budget):
    """Raise V in place, best state first (Dijkstra's order, by value); ``(the closed states in the order they were
    last closed, the entries of P read)``.

    One pass over the states in index order, then a max-heap of the states whose value rose: the
    best is closed, and every predecessor of it (the rows of ``t_indices`` pointing into it) is
    updated, and enters or climbs the heap if its value rose by more than ``tiny`` (a backup's round-off:
    smaller rises are not pursued, and leaving them out keeps V a sub-solution all the same); a closed
    state that rises opens again. It stops when no state rises, or once ``budget`` entries are read."""
    S = V.shape[0]
    heap = np.empty(S, dtype=np.int64)
    pos = np.full(S, -1, dtype=np.int64)
    n = 0
    for s in range(S):
        if not terminal[s]:
            new = _stay_update(s, indptr, indices, data, R, gamma, n_actions, V)
            if not new > V[s] + tiny:
                continue
            V[s] = new
        heap[n] = s
        n += 1
        _sift_up(heap, pos, V, n - 1)
    rank = np.full(S, -1, dtype=np.int64)
    done = 0
    work = indptr[S * n_actions]  # the first pass read every row once
    while n > 0 and work < budget:
        s = heap[0]
        n -= 1
        if n > 0:
            heap[0] = heap[n]
            _sift_down(heap, pos, V, 0, n)
        pos[s] = -1
        rank[s] = done
        done += 1
        last = -1
        for k in range(t_indptr[s], t_indptr[s + 1]):  # the rows into s, in order: a state's rows side by side
            u = t_indices[k] // n_actions
            if u == last or u == s or terminal[u]:
                continue
            last = u
            new = _stay_update(u, indptr, indices, data, R, gamma, n_actions, V)
            work += indptr[(u + 1) * n_actions] - indptr[u * n_actions]
            if new > V[u] + tiny:
                V[u] = new
                if pos[u] < 0:  # open, or closed before and opened again by the rise
                    heap[n] = u
                    n += 1
                    _sift_up(heap, pos, V, n - 1)
                else:
                    _sift_up(heap, pos, V, pos[u])
    closed = np.flatnonzero(rank >= 0)
    return closed[np.argsort(rank[closed])], work


def best_first_pass(mdp, V: np.ndarray, tiny: float = 0.0, budget: float = np.inf) -> tuple[np.ndarray, float]:
    """Raise V (in place) by single-state updates, best state first: ``(the states closed, terminal ones
    included, in the order they were last closed; the work, in backups: entries of P read / nnz(P))``. Rises of at most ``tiny`` are left
    out; the pass stops once it has read ``budget`` backups' worth of entries (it starts with one)."""
    P = mdp.P
    T = P.T.tocsr()  # the rows of P that point into each state: the predecessors to update
    T.sort_indices()
    order, work = _best_first(P.indptr, P.indices, P.data, mdp.R_masked, mdp.gamma, mdp.n_actions, mdp.terminal, V,
                              T.indptr, T.indices, float(tiny), float(budget) * P.nnz)
    return order, work / max(P.nnz, 1)

