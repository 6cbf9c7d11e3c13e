"""The finite MDP itself: transitions, rewards, terminal states, action masks, and I/O.

An :class:`MDP` holds ``S`` states and ``A`` actions. Transitions are one
``scipy.sparse`` CSR matrix of shape ``(S*A, S)``: row ``s*A + a`` is the
next-state distribution of action ``a`` in state ``s``. ``R[s, a]`` is the
expected reward of taking ``a`` in ``s``. A *terminal* state ends the episode:
its rows are empty, so its value is its reward ``max_a R[s, a]`` and nothing
follows. Every other row sums to 1 (within ``ROW_SUM_TOL``; the exact sums are
kept and enter every error bound, see :mod:`marl.mdp.backup`).

An *action mask* (``action_mask[s, a]`` False: action ``a`` does not exist in
state ``s``) gives states fewer actions, as in the gambler's problem where the
stakes run up to ``min(s, goal - s)``. A masked action's row is dropped and its
Q-value is ``-inf``, so no solver ever picks it.

:meth:`MDP.from_arrays` reads pymdptoolbox's layouts (``P`` as an ``(A, S, S)``
array or a list of ``A`` sparse ``(S, S)`` matrices; ``R`` as ``(S,)``,
``(S, A)`` or ``(A, S, S)``), :meth:`MDP.to_arrays` gives them back, and
:meth:`MDP.save` / :func:`load` keep an MDP in one ``.npz`` file (written
atomically).
"""

from __future__ import annotations

import ast
import io
import json
import os
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph

from marl.files import write_atomic

#: Rows must sum to 1 (non-terminal) within this tolerance; probabilities lie in [0, 1] within it.
ROW_SUM_TOL = 1e-9

#: Relative size of a Q difference treated as round-off when breaking ties / improving policies.
ROUNDOFF = 1e-12

#: The unit round-off of float64 (half the machine epsilon): ``fl(x op y) = (x op y)(1 + e)``, ``|e| <= UNIT``.
UNIT = float(np.finfo(np.float64).eps) / 2.0

FORMAT = "marl-arena mdp v1"


@dataclass(frozen=True, eq=False)
class MDP:
    """A finite MDP (S, A, P, R, gamma) with a terminal mask, an action mask and labels.

    P: transitions, sparse of shape (S*A, S); row ``s*A + a`` is P(. | s, a). Stored as
       canonical CSR (sorted indices, duplicates summed). Rows of terminal states and of
       masked actions are empty; all other rows sum to 1 within ``ROW_SUM_TOL``. A P that is
       already canonical float64 CSR with no explicit zeros is kept, not copied (a large model
       is not held twice): the MDP then shares its arrays, so change neither after building it
       (the checks ran on what it held then); ``terminal`` likewise.
    R: expected reward R(s, a), shape (S, A). For a terminal state it is the terminal reward.
       Entries of masked actions are ignored (stored as 0).
    gamma: discount in [0, 1]. gamma = 1 is solved as a total-reward problem
       (see :mod:`marl.mdp.structure`).
    terminal: bool (S,), True where the episode ends. Defaults to all False.
    state_labels / action_labels: names for printing (e.g. grid cells, "north").
    action_mask: bool (S, A), True where the action exists. Defaults to all True; every
       non-terminal state needs at least one action.
    """

    P: sp.csr_array
    R: np.ndarray
    gamma: float
    terminal: np.ndarray | None = None
    state_labels: Sequence | None = None
    action_labels: Sequence | None = None
    action_mask: np.ndarray | None = None

    def __post_init__(self) -> None:
        R = np.array(self.R, dtype=np.float64)
        if R.ndim != 2 or R.shape[0] < 1 or R.shape[1] < 1:
            raise ValueError(f"R: must be a 2-d array of shape (n_states, n_actions) with both >= 1, got shape {R.shape}")
        S, A = R.shape
        gamma = self.gamma
        if isinstance(gamma, bool) or not isinstance(gamma, (int, float, np.floating)) or not 0.0 <= gamma <= 1.0:
            raise ValueError(f"gamma: must be a number in [0, 1], got {gamma!r}")
        object.__setattr__(self, "gamma", float(gamma))
        if self.terminal is None:
            terminal = np.zeros(S, dtype=bool)
        else:
            terminal = np.asarray(self.terminal)
            if terminal.shape != (S,) or terminal.dtype != bool:
                raise ValueError(f"terminal: must be a bool array of shape ({S},), got {terminal.dtype} {terminal.shape}")
        object.__setattr__(self, "terminal", terminal)
        if self.action_mask is None:
            mask = np.ones((S, A), dtype=bool)
        else:
            mask = np.asarray(self.action_mask)
            if mask.shape != (S, A) or mask.dtype != bool:
                raise ValueError(f"action_mask: must be a bool array of shape ({S}, {A}), got {mask.dtype} {mask.shape}")
            mask = mask.copy()
        mask[terminal] = True  # a terminal's "actions" only carry its reward
        object.__setattr__(self, "action_mask", mask)
        R[~mask] = 0.0
        if not np.all(np.isfinite(R)):
            raise ValueError("R: every expected reward must be a finite number")
        object.__setattr__(self, "R", R)
        for name, labels, n in (("state_labels", self.state_labels, S), ("action_labels", self.action_labels, A)):
            labels = list(range(n)) if labels is None else list(labels)
            if len(labels) != n:
                raise ValueError(f"{name}: need {n} labels, got {len(labels)}")
            object.__setattr__(self, name, labels)
        P = _canonical_transitions(self.P, S, A)
        if not mask.all():
            P = _drop_rows(P, ~mask.ravel())
        object.__setattr__(self, "P", P)
        dead = ~terminal & ~mask.any(axis=1)
        if dead.any():
            s = int(np.flatnonzero(dead)[0])
            raise ValueError(f"action_mask: every non-terminal state needs an action; state {self.state_labels[s]!r} has none")
        object.__setattr__(self, "_cache", {})
        self._check_rows()
        self._check_contraction()

    def _check_rows(self) -> None:
        """Rows sum to 1 (a terminal's: 0) within ROW_SUM_TOL; the same sums give :attr:`row_sum_range`."""
        S, A = self.shape
        sums = row_sums(self.P)
        expected = (np.repeat(~self.terminal, A) & self.action_mask.ravel()).astype(np.float64)
        bad = np.flatnonzero(np.abs(sums - expected) > ROW_SUM_TOL)
        if bad.size:
            row = int(bad[0])
            s, a = divmod(row, A)
            kind = "a terminal state's row must be empty (sum 0)" if self.terminal[s] else "rows must sum to 1"
            raise ValueError(
                f"P: {kind} within {ROW_SUM_TOL:g}; the row of state {self.state_labels[s]!r}, action "
                f"{self.action_labels[a]!r} sums to {sums[row]:.12g} ({bad.size} bad rows in all)"
            )
        active = self.active_rows
        if not active.any():
            self._cache["row_sum_range"] = (1.0, 1.0)
        else:
            slack = np.diff(self.P.indptr)[active] * UNIT * 1.01
            self._cache["row_sum_range"] = (float(np.min(sums[active] - slack)), float(np.max(sums[active] + slack)))

    def _check_contraction(self) -> None:
        """gamma < 1 needs gamma times every row sum below 1: rows may sum to 1 + ROW_SUM_TOL, and
        with gamma that close to 1 the discounted values are not defined (a loop earning +1 would be
        worth -1e9 by the linear solve, and the bounds divide by zero)."""
        if self.gamma == 1.0:
            return
        sigma_max = self.row_sum_range[1]
        if self.gamma * sigma_max >= 1.0:
            raise ValueError(
                f"gamma: {self.gamma!r} times the largest row sum of P ({sigma_max:.17g}, with its round-off) is "
                f">= 1, so the discounted values are not defined; make the rows sum to 1 more exactly, take a "
                f"smaller gamma, or gamma=1 (the total-reward solvers)"
            )

    # --- shape and views --------------------------------------------------------------------

    @property
    def n_states(self) -> int:
        return self.R.shape[0]

    @property
    def n_actions(self) -> int:
        return self.R.shape[1]

    @property
    def shape(self) -> tuple[int, int]:
        return self.R.shape

    @property
    def R_masked(self) -> np.ndarray:
        """R with ``-inf`` on masked actions: the rewards every backup adds (so a max never picks them)."""
        if "R_masked" not in self._cache:
            self._cache["R_masked"] = np.where(self.action_mask, self.R, -np.inf)
        return self._cache["R_masked"]

    @property
    def active_rows(self) -> np.ndarray:
        """Bool (S*A,): rows of available actions of non-terminal states (the rows that sum to 1)."""
        if "active_rows" not in self._cache:
            self._cache["active_rows"] = (self.action_mask & ~self.terminal[:, None]).ravel()
        return self._cache["active_rows"]

    @property
    def row_sum_range(self) -> tuple[float, float]:
        """``(sigma_min, sigma_max)``: proved bounds on the exact row sums of the active rows.

        The sums are computed in float64 and widened by the round-off of that summation
        (``nnz * UNIT`` each), so the exact sum of every active row lies in the range (computed
        with the rows' check, at construction: the discount's check reads it).
        """
        return self._cache["row_sum_range"]

    @property
    def max_row_nnz(self) -> int:
        """The most successors any (state, action) has (the length of the longest sum in a backup)."""
        return int(np.diff(self.P.indptr).max(initial=0))

    def policy_rows(self, policy: np.ndarray) -> np.ndarray:
        """The flat row indices ``s*A + policy[s]`` of a deterministic policy."""
        return np.arange(self.n_states) * self.n_actions + self.check_policy(policy)

    def policy_matrix(self, policy: np.ndarray) -> sp.csr_array:
        """The (S, S) transition matrix of a deterministic policy."""
        return self.P[self.policy_rows(policy)]

    def check_policy(self, policy) -> np.ndarray:
        """A policy as an int array of shape (S,) with available actions; a clear error otherwise."""
        arr = np.asarray(policy)
        if arr.shape != (self.n_states,) or not np.issubdtype(arr.dtype, np.integer):
            raise ValueError(f"policy: must be an integer array of shape ({self.n_states},), got {arr.dtype} {arr.shape}")
        if arr.size and (arr.min() < 0 or arr.max() >= self.n_actions):
            raise ValueError(f"policy: actions must lie in [0, {self.n_actions - 1}], got values in [{arr.min()}, {arr.max()}]")
        arr = arr.astype(np.int64, copy=False)
        masked = ~self.action_mask[np.arange(self.n_states), arr]
        if masked.any():
            s = int(np.flatnonzero(masked)[0])
            raise ValueError(f"policy: state {self.state_labels[s]!r} takes action {self.action_labels[arr[s]]!r}, which its action_mask forbids")
        return arr

    def state_graph(self) -> sp.csr_array:
        """(S, S) adjacency: True where some available action moves s to s' with positive probability."""
        S, A = self.shape
        rows = np.repeat(np.arange(S), np.diff(self.P.indptr).reshape(S, A).sum(axis=1))
        mask = self.P.data > 0
        # bool: parallel edges (several actions to one s') are summed as a logical or (int8 wrapped at 256)
        return sp.csr_array((np.ones(int(mask.sum()), dtype=bool), (rows[mask], self.P.indices[mask])), shape=(S, S))

    def states_reaching_exit(self, graph: sp.csr_array | None = None) -> np.ndarray:
        """Bool (S,): True where some policy reaches a terminal state with positive probability."""
        return reaching(graph if graph is not None else self.state_graph(), self.terminal)

    def with_gamma(self, gamma: float) -> "MDP":
        """The same MDP with another discount."""
        return MDP(self.P, self.R, gamma, self.terminal, self.state_labels, self.action_labels, self.action_mask)

    # --- arrays in, arrays out (pymdptoolbox's layouts) --------------------------------------

    @classmethod
    def from_arrays(cls, P, R, gamma: float, terminal=None, action_mask=None, state_labels=None, action_labels=None) -> "MDP":
        """An MDP from pymdptoolbox / MDPtoolbox layouts.

        P: an ``(A, S, S)`` array, or a sequence of ``A`` (S, S) matrices (dense or scipy.sparse):
           ``P[a][s, s']`` is P(s' | s, a).
        R: ``(S,)`` (reward of the state, every action), ``(S, A)``, or ``(A, S, S)`` / a sequence
           of ``A`` (S, S) matrices of rewards ``R[a][s, s']`` of the transition, taken in
           expectation over s' here.
        """
        mats = _action_matrices(P, "P")
        A = len(mats)
        S = mats[0].shape[0]
        for a, m in enumerate(mats):
            if m.shape != (S, S):
                raise ValueError(f"P: every action's matrix must be square and of the same shape ({S}, {S}); action {a} has {m.shape}")
        coo = [m.tocoo() for m in mats]
        rows = np.concatenate([c.row.astype(np.int64) * A + a for a, c in enumerate(coo)])
        cols = np.concatenate([c.col for c in coo])
        vals = np.concatenate([c.data for c in coo]).astype(np.float64)
        flat = sp.csr_array((vals, (rows, cols)), shape=(S * A, S))
        if isinstance(R, (list, tuple)) or (isinstance(R, np.ndarray) and R.ndim == 3):
            rmats = _action_matrices(R, "R")
            if len(rmats) != A or any(m.shape != (S, S) for m in rmats):
                raise ValueError(f"R: a per-transition reward needs {A} matrices of shape ({S}, {S}), one per action")
            R2 = np.stack([np.asarray(mats[a].multiply(rmats[a]).sum(axis=1)).ravel() for a in range(A)], axis=1)
        else:
            R2 = np.asarray(R, dtype=np.float64)
            if R2.shape == (S,):
                R2 = np.repeat(R2[:, None], A, axis=1)
            elif R2.shape != (S, A):
                raise ValueError(f"R: must have shape ({S},), ({S}, {A}) or ({A}, {S}, {S}), got {R2.shape}")
        return cls(flat, R2, gamma, terminal, state_labels, action_labels, action_mask)

    def to_arrays(self, dense: bool = False):
        """``(P, R)``: P as a list of A sparse (S, S) CSR matrices (``dense=True``: an (A, S, S)
        ndarray), R as an (S, A) array (0 on masked actions): pymdptoolbox's layout."""
        S, A = self.shape
        mats = [sp.csr_array(self.P[np.arange(S) * A + a]) for a in range(A)]
        if dense:
            return np.stack([m.toarray() for m in mats]), self.R.copy()
        return mats, self.R.copy()

    # --- files --------------------------------------------------------------------------------

    def save(self, path: str | os.PathLike) -> Path:
        """Write the MDP to one ``.npz`` file, atomically (labels are stored as Python literals)."""
        path = Path(path)
        if path.suffix != ".npz":
            raise ValueError(f"path: an MDP file must end in .npz, got {str(path)!r}")
        meta = {"format": FORMAT, "state_labels": [_literal(x) for x in self.state_labels],
                "action_labels": [_literal(x) for x in self.action_labels]}
        buffer = io.BytesIO()
        np.savez_compressed(
            buffer, data=self.P.data, indices=self.P.indices, indptr=self.P.indptr, shape=np.array(self.P.shape),
            R=self.R, gamma=np.array(self.gamma), terminal=self.terminal, action_mask=self.action_mask,
            meta=np.array(json.dumps(meta)),
        )
        return write_atomic(path, lambda tmp: Path(tmp).write_bytes(buffer.getvalue()))


#: The entries :meth:`MDP.save` writes.
_ENTRIES = ("meta", "data", "indices", "indptr", "shape", "R", "gamma", "terminal", "action_mask")

#: What reading a damaged or foreign ``.npz`` can raise, from zipfile, numpy, json, ast and scipy.
_READ_ERRORS = (OSError, EOFError, KeyError, ValueError, TypeError, SyntaxError, IndexError, zipfile.BadZipFile)


def load(path: str | os.PathLike) -> MDP:
    """An MDP written by :meth:`MDP.save`.

    A file that is not one (truncated, empty, another ``.npz``, garbage, arrays that do not fit
    together, a pickled array) raises one ValueError that names the path and what is wrong,
    never the zip / numpy / scipy message alone."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"path: no such MDP file {str(path)!r}")
    what = f"path: {str(path)!r} is not a readable {FORMAT!r} file"
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{what}: it is not a zip archive, as every .npz file is (empty, truncated or another kind of file)")
    try:
        with np.load(path, allow_pickle=False) as f:
            missing = [name for name in _ENTRIES if name not in f.files]
            if "meta" in missing:
                raise ValueError(f"{what}: it has no 'meta' entry (its entries are {sorted(f.files)})")
            meta = json.loads(str(f["meta"]))
            if not isinstance(meta, dict) or meta.get("format") != FORMAT:
                found = meta.get("format") if isinstance(meta, dict) else None
                raise ValueError(f"path: {str(path)!r} is not a {FORMAT!r} file (format {found!r})")
            if missing:
                raise ValueError(f"{what}: the entries {missing} are missing")
            arrays = {name: f[name] for name in _ENTRIES if name != "meta"}
            states = [_unliteral(x) for x in meta["state_labels"]]
            actions = [_unliteral(x) for x in meta["action_labels"]]
    except ValueError as error:
        if str(error).startswith("path: "):
            raise
        raise ValueError(f"{what}: {_reason(error)}") from None
    except _READ_ERRORS as error:
        raise ValueError(f"{what}: {_reason(error)}") from None
    try:
        P = sp.csr_array((arrays["data"], arrays["indices"], arrays["indptr"]), shape=tuple(int(n) for n in arrays["shape"]))
        return MDP(P, arrays["R"], float(arrays["gamma"]), arrays["terminal"].astype(bool), states, actions,
                   arrays["action_mask"].astype(bool))
    except _READ_ERRORS as error:
        raise ValueError(f"{what}: its arrays do not make an MDP ({_reason(error)})") from None


def _reason(error: BaseException) -> str:
    """An exception as ``Type: message``."""
    return f"{type(error).__name__}: {error}"


def _literal(label) -> str:
    text = repr(label)
    try:
        ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return repr(str(label))
    return text


def _unliteral(text: str):
    return ast.literal_eval(text)


def _action_matrices(P, name: str) -> list:
    if isinstance(P, np.ndarray):
        if P.ndim != 3:
            raise ValueError(f"{name}: an array must have shape (n_actions, n_states, n_states), got {P.shape}")
        return [sp.csr_array(P[a].astype(np.float64)) for a in range(P.shape[0])]
    if isinstance(P, (list, tuple)) and P:
        return [sp.csr_array(m, dtype=np.float64) if sp.issparse(m) else sp.csr_array(np.asarray(m, dtype=np.float64)) for m in P]
    raise ValueError(f"{name}: must be an (A, S, S) array or a non-empty list of A (S, S) matrices, got {type(P).__name__}")


def _canonical_transitions(P, S: int, A: int) -> sp.csr_array:
    if not sp.issparse(P):
        raise ValueError(f"P: must be a scipy.sparse matrix of shape ({S * A}, {S}), got {type(P).__name__}")
    if P.shape != (S * A, S):
        raise ValueError(f"P: shape must be (n_states * n_actions, n_states) = ({S * A}, {S}) to match R, got {P.shape}")
    P = sp.csr_array(P, dtype=np.float64)
    if not P.has_canonical_format:
        P = P.copy()
        P.sum_duplicates()  # also sorts the indices
    if not np.all(np.isfinite(P.data)):
        raise ValueError("P: every probability must be a finite number")
    if P.data.size and (P.data.min() < -ROW_SUM_TOL or P.data.max() > 1.0 + ROW_SUM_TOL):
        raise ValueError(f"P: probabilities must lie in [0, 1], got values in [{P.data.min():g}, {P.data.max():g}]")
    if P.data.size and (P.data == 0).any():
        P = P.copy()
        P.eliminate_zeros()
    return P


def _drop_rows(P: sp.csr_array, drop: np.ndarray) -> sp.csr_array:
    """P with the rows in ``drop`` emptied (same shape)."""
    keep = ~np.repeat(drop, np.diff(P.indptr))
    counts = np.diff(P.indptr) * ~drop
    indptr = np.concatenate([[0], np.cumsum(counts)])
    return sp.csr_array((P.data[keep], P.indices[keep], indptr), shape=P.shape)


def row_sums(P: sp.csr_array) -> np.ndarray:
    """The float64 sum of each row of a CSR matrix (0 for an empty row)."""
    nnz = np.diff(P.indptr)
    sums = np.zeros(P.shape[0])
    nonempty = nnz > 0
    if P.data.size:
        sums[nonempty] = np.add.reduceat(P.data, P.indptr[:-1][nonempty])
    return sums


def reaching(graph: sp.csr_array, targets: np.ndarray) -> np.ndarray:
    """Bool (S,): True where a path in ``graph`` leads to a target (one breadth-first search)."""
    S = graph.shape[0]
    if not targets.any():
        return np.zeros(S, dtype=bool)
    g = graph.tocoo()  # reverse the edges and add a super-source S linked to every target
    t = np.flatnonzero(targets)
    rows = np.concatenate([g.col, np.full(t.size, S)])
    cols = np.concatenate([g.row, t])
    rev = sp.csr_array((np.ones(rows.size, dtype=bool), (rows, cols)), shape=(S + 1, S + 1))
    order = csgraph.breadth_first_order(rev, S, directed=True, return_predecessors=False)
    reach = np.zeros(S + 1, dtype=bool)
    reach[order] = True
    return reach[:S]
