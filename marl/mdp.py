"""Finite MDPs with sparse transitions, and exact solvers with guaranteed accuracy.

An :class:`MDP` holds ``S`` states and ``A`` actions. Transitions are one
``scipy.sparse`` CSR matrix of shape ``(S*A, S)``: row ``s*A + a`` is the
next-state distribution of action ``a`` in state ``s``. ``R[s, a]`` is the
expected reward of taking ``a`` in ``s``. A *terminal* state ends the episode:
its rows are empty (all zero, the sub-stochastic rows of the MDP), so its
value is its reward ``R[s, a]`` and nothing follows. Every other row sums to 1.

The solvers share one Bellman backup, ``Q = R + gamma * (P @ V).reshape(S, A)``:
one sparse mat-vec per sweep and no Python loop over states.

Guaranteed stopping rules
-------------------------
:func:`value_iteration` stops only when a *proved* bound says
``max|V - V*| <= tol``; a small change between sweeps is not enough (at
gamma = 0.99 a change of 1e-6 can hide an error of 1e-4).

* ``gamma < 1`` (MacQueen's bounds, Puterman 1994, Thm 6.6.6). With
  ``d = T W - W`` for any ``W``::

      T W + gamma/(1-gamma) * min(d)  <=  V*  <=  T W + gamma/(1-gamma) * max(d)

  We return the midpoint of that box, whose error is at most
  ``gamma/(1-gamma) * span(d)/2``. The span of ``d`` shrinks with the mixing
  rate of the chain, usually far faster than ``max|d|``, which is why this
  rule needs a small fraction of the sweeps of the textbook
  ``max|d| < tol (1-gamma)/(2 gamma)`` rule. Terminal (empty) rows act like an
  absorbing zero-reward state whose ``d`` is 0, so ``0`` joins the min/max
  whenever the MDP has terminal states.

* ``gamma = 1`` (episodic MDPs; stochastic-shortest-path theory, Bertsekas &
  Tsitsiklis 1991). Contraction arguments fail, so we require what makes the
  problem well posed: every non-terminal reward is at most ``-c < 0`` (so a
  policy that never ends has return -inf) and an exit is reachable from every
  state (so some policy ends). Let ``Rmax = max(0, terminal rewards)``. A
  policy visiting ``n(s)`` states in expectation collects at most
  ``-c (n(s) - 1) + Rmax``. For any ``W`` with ``d = T W - W``,
  ``m = min(min d, 0)`` and ``M = max(max d, 0)``, the greedy policy ``pi``
  satisfies ``V_pi - W = N_pi d >= m n_pi``, which with the return bound gives
  ``n_pi(s) <= (Rmax + c - W(s)) / (c + m)`` whenever ``c + m > 0`` (``pi``
  is then proper), hence the lower bound
  ``L = W + m (Rmax + c - W) / (c + m) <= V_pi <= V*``. For the optimal policy,
  ``V* - W = N_* (T_* W - W) <= M n_*`` with ``n_*(s) <= (Rmax + c - L(s)) / c``,
  hence ``U = W + M (Rmax + c - L) / c >= V*``. We return the midpoint of
  ``[L, U]``; its error is at most ``max (U - L) / 2``.

:func:`policy_iteration` evaluates each policy exactly (a sparse linear
solve) and improves it until no action is better by more than round-off; its
result carries the same kind of bound, computed from one more backup of its
final values.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as spla

from marl.warnings import MarlWarning

#: Rows must sum to 1 (non-terminal) within this tolerance; probabilities lie in [0, 1] within it.
ROW_SUM_TOL = 1e-9

#: Relative size of a Q difference treated as round-off when breaking ties / improving policies.
ROUNDOFF = 1e-12


# --- the MDP ---------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class MDP:
    """A finite MDP (S, A, P, R, gamma) with a terminal mask and labels.

    P: transitions, sparse of shape (S*A, S); row ``s*A + a`` is P(. | s, a). Stored as
       canonical CSR (sorted indices, duplicates summed). Rows of terminal states are empty;
       all other rows sum to 1 within ``ROW_SUM_TOL``.
    R: expected reward R(s, a), shape (S, A). For a terminal state it is the terminal reward.
    gamma: discount in [0, 1]. gamma = 1 needs an episodic MDP (see the module docstring).
    terminal: bool (S,), True where the episode ends. Defaults to all False.
    state_labels / action_labels: names for printing (e.g. grid cells, "north").
    """

    P: sp.csr_array
    R: np.ndarray
    gamma: float
    terminal: np.ndarray | None = None
    state_labels: Sequence | None = None
    action_labels: Sequence | None = None

    def __post_init__(self) -> None:
        R = np.asarray(self.R, dtype=np.float64)
        if R.ndim != 2 or R.shape[0] < 1 or R.shape[1] < 1:
            raise ValueError(f"R: must be a 2-d array of shape (n_states, n_actions) with both >= 1, got shape {R.shape}")
        if not np.all(np.isfinite(R)):
            raise ValueError("R: every expected reward must be a finite number")
        S, A = R.shape
        object.__setattr__(self, "R", R)
        gamma = self.gamma
        if isinstance(gamma, bool) or not isinstance(gamma, (int, float, np.floating)) or not 0.0 <= gamma <= 1.0:
            raise ValueError(f"gamma: must be a number in [0, 1], got {gamma!r}")
        object.__setattr__(self, "gamma", float(gamma))
        object.__setattr__(self, "P", _canonical_transitions(self.P, S, A))
        if self.terminal is None:
            terminal = np.zeros(S, dtype=bool)
        else:
            terminal = np.asarray(self.terminal)
            if terminal.shape != (S,) or terminal.dtype != bool:
                raise ValueError(f"terminal: must be a bool array of shape ({S},), got {terminal.dtype} {terminal.shape}")
        object.__setattr__(self, "terminal", terminal)
        for name, labels, n in (("state_labels", self.state_labels, S), ("action_labels", self.action_labels, A)):
            if labels is None:
                labels = list(range(n))
            labels = list(labels)
            if len(labels) != n:
                raise ValueError(f"{name}: need {n} labels, got {len(labels)}")
            object.__setattr__(self, name, labels)
        self._check_rows()

    def _check_rows(self) -> None:
        S, A = self.shape
        row_sums = _row_sums(self.P)
        expected = np.repeat(np.where(self.terminal, 0.0, 1.0), A)
        bad = np.flatnonzero(np.abs(row_sums - expected) > ROW_SUM_TOL)
        if bad.size:
            row = int(bad[0])
            s, a = divmod(row, A)
            kind = "a terminal state's row must be empty (sum 0)" if self.terminal[s] else "rows must sum to 1"
            raise ValueError(
                f"P: {kind} within {ROW_SUM_TOL:g}; the row of state {self.state_labels[s]!r}, action "
                f"{self.action_labels[a]!r} sums to {row_sums[row]:.12g} ({bad.size} bad rows in all)"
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

    def policy_matrix(self, policy: np.ndarray) -> sp.csr_array:
        """The (S, S) transition matrix of a deterministic policy."""
        policy = self.check_policy(policy)
        return self.P[np.arange(self.n_states) * self.n_actions + policy]

    def check_policy(self, policy) -> np.ndarray:
        """A policy as an int array of shape (S,) with entries in [0, A); a clear error otherwise."""
        arr = np.asarray(policy)
        if arr.shape != (self.n_states,) or not np.issubdtype(arr.dtype, np.integer):
            raise ValueError(f"policy: must be an integer array of shape ({self.n_states},), got {arr.dtype} {arr.shape}")
        if arr.size and (arr.min() < 0 or arr.max() >= self.n_actions):
            raise ValueError(f"policy: actions must lie in [0, {self.n_actions - 1}], got values in [{arr.min()}, {arr.max()}]")
        return arr.astype(np.int64, copy=False)

    def state_graph(self) -> sp.csr_array:
        """(S, S) adjacency: True where some action moves s to s' with positive probability."""
        S, A = self.shape
        rows = np.repeat(np.arange(S), np.diff(self.P.indptr).reshape(S, A).sum(axis=1))
        mask = self.P.data > 0
        return sp.csr_array(
            (np.ones(int(mask.sum()), dtype=np.int8), (rows[mask], self.P.indices[mask])), shape=(S, S)
        )

    # --- episodic checks (gamma = 1) ---------------------------------------------------------

    def states_reaching_exit(self, graph: sp.csr_array | None = None) -> np.ndarray:
        """Bool (S,): True where some policy reaches a terminal state with positive probability."""
        return reaching(graph if graph is not None else self.state_graph(), self.terminal)

    def episodic_constants(self) -> tuple[float, float]:
        """``(c, Rmax)`` of the gamma = 1 bound, after checking the MDP is a well-posed episodic one.

        c: the smallest per-step cost, ``-max R`` over non-terminal states (must be > 0);
        Rmax: ``max(0, largest terminal reward)``. Raises ValueError naming the offending state.
        """
        nonterminal = ~self.terminal
        if nonterminal.any():
            worst = np.flatnonzero(nonterminal)[np.argmax(self.R[nonterminal].max(axis=1))]
            c = -float(self.R[worst].max())
            if c <= 0:
                raise ValueError(
                    f"gamma = 1: every non-terminal reward must be negative (a living cost) so that a "
                    f"policy that never ends has return -inf; state {self.state_labels[worst]!r} has reward "
                    f"{-c:g}. Use gamma < 1 or a negative living reward"
                )
        else:
            c = 1.0
        reach = self.states_reaching_exit()
        if not reach.all():
            s = int(np.flatnonzero(~reach)[0])
            raise ValueError(
                f"gamma = 1: no terminal state is reachable from state {self.state_labels[s]!r} "
                f"({int((~reach).sum())} such states); an episodic MDP needs an exit from every state"
            )
        r_max = max(0.0, float(self.R[self.terminal].max())) if self.terminal.any() else 0.0
        return c, r_max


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
    return P


def _row_sums(P: sp.csr_array) -> np.ndarray:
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
    # Reverse the edges and add a super-source S linked to every target.
    g = graph.tocoo()
    t = np.flatnonzero(targets)
    rows = np.concatenate([g.col, np.full(t.size, S)])
    cols = np.concatenate([g.row, t])
    rev = sp.csr_array((np.ones(rows.size, dtype=np.int8), (rows, cols)), shape=(S + 1, S + 1))
    order = csgraph.breadth_first_order(rev, S, directed=True, return_predecessors=False)
    reach = np.zeros(S + 1, dtype=bool)
    reach[order] = True
    return reach[:S]


# --- results -----------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class SolveResult:
    """What a solver returns.

    V: state values (S,). policy: greedy actions (S,), ties broken towards the lowest
    action index (actions whose Q lies within the accuracy of V of the best count as tied).
    Q: action values (S, A) of V. iterations: sweeps (VI) or policy evaluations (PI).
    residual: the final Bellman residual max|T V_prev - V_prev| (VI: the last sweep's change;
    PI: max|T V - V| of the final values). error_bound: a proved bound on max|V - V*|.
    converged: True when error_bound <= the requested tol (PI: when the policy was stable).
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


# --- backups and bounds ---------------------------------------------------------------------


def q_values(mdp: MDP, V: np.ndarray) -> np.ndarray:
    """One Bellman backup: ``Q[s, a] = R[s, a] + gamma * sum_s' P(s' | s, a) V[s']`` (one mat-vec)."""
    V = np.asarray(V, dtype=np.float64)
    if V.shape != (mdp.n_states,):
        raise ValueError(f"V: must have shape ({mdp.n_states},), got {V.shape}")
    return mdp.R + mdp.gamma * (mdp.P @ V).reshape(mdp.shape)


def _max_over_actions(Q: np.ndarray) -> np.ndarray:
    """Row maxima of an (S, A) array; a column-wise reduce is ~2x faster than ``max(axis=1)`` for small A."""
    return np.maximum.reduce([Q[:, a] for a in range(Q.shape[1])]) if Q.shape[1] > 1 else Q[:, 0].copy()


def greedy_policy(Q: np.ndarray, atol: float = 0.0) -> np.ndarray:
    """The greedy actions of Q; among actions within ``atol`` (+ round-off) of the best, the lowest index."""
    Q = np.asarray(Q, dtype=np.float64)
    best = Q.max(axis=1, keepdims=True)
    slack = atol + ROUNDOFF * max(1.0, float(np.abs(best).max(initial=0.0)))
    return np.argmax(Q >= best - slack, axis=1).astype(np.int64)


def _has_exits(mdp: MDP) -> bool:
    return bool(mdp.terminal.any())


def _bounds(mdp: MDP, W: np.ndarray, TW: np.ndarray, episodic: tuple[float, float] | None):
    """Proved lower/upper bounds (L, U) on V* from W and its backup TW (see the module docstring)."""
    d = TW - W
    lo, hi = float(d.min()), float(d.max())
    if mdp.gamma < 1.0:
        if _has_exits(mdp):
            lo, hi = min(lo, 0.0), max(hi, 0.0)
        k = mdp.gamma / (1.0 - mdp.gamma)
        lower, upper = TW + k * lo, TW + k * hi
    else:
        c, r_max = episodic
        m, M = min(lo, 0.0), max(hi, 0.0)
        if c + m <= 0.0:
            return np.full_like(W, -np.inf), np.full_like(W, np.inf)
        lower = W + m * np.maximum(r_max + c - W, 0.0) / (c + m)
        upper = W + M * np.maximum(r_max + c - lower, 0.0) / c
    if _has_exits(mdp):  # nothing follows a terminal state: its value is exactly its reward
        exact = mdp.R[mdp.terminal].max(axis=1)
        lower[mdp.terminal] = exact
        upper[mdp.terminal] = exact
    return lower, upper


def bellman_error_bound(mdp: MDP, V: np.ndarray) -> float:
    """A proved bound on ``max|V - V*|`` for any value vector V (one backup)."""
    episodic = mdp.episodic_constants() if mdp.gamma == 1.0 else None
    TV = q_values(mdp, V).max(axis=1)
    lower, upper = _bounds(mdp, V, TV, episodic)
    return float(np.max(np.maximum(V - lower, upper - V)))


# --- value iteration -------------------------------------------------------------------------


def value_iteration(mdp: MDP, tol: float = 1e-8, max_iter: int = 1_000_000, V0: np.ndarray | None = None) -> SolveResult:
    """Value iteration with a stopping rule that proves ``max|V - V*| <= tol``.

    Each sweep is one sparse mat-vec ``P @ V``. After each sweep the bounds of the
    module docstring give a box ``[L, U]`` around V*; iteration stops once its
    half-width is at most ``tol`` and returns the box's midpoint. gamma = 1 requires
    an episodic MDP (negative non-terminal rewards, an exit reachable everywhere) and
    raises ValueError otherwise. If ``max_iter`` sweeps do not reach ``tol``, the
    result has ``converged=False`` and a MarlWarning is issued.
    """
    _check_tol(tol)
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise ValueError(f"max_iter: must be a positive integer, got {max_iter!r}")
    episodic = mdp.episodic_constants() if mdp.gamma == 1.0 else None
    V = np.zeros(mdp.n_states) if V0 is None else np.array(V0, dtype=np.float64)
    if V.shape != (mdp.n_states,):
        raise ValueError(f"V0: must have shape ({mdp.n_states},), got {V.shape}")
    history: list[float] = []
    bound, residual, estimate = np.inf, np.inf, V
    for sweep in range(1, max_iter + 1):
        TV = _max_over_actions(q_values(mdp, V))
        residual = float(np.max(np.abs(TV - V)))
        lower, upper = _bounds(mdp, V, TV, episodic)
        bound = float(np.max(upper - lower)) / 2.0
        history.append(bound)
        if bound <= tol:
            estimate = (lower + upper) / 2.0
            break
        V = TV
    else:
        estimate = TV
        warnings.warn(
            f"value_iteration: {max_iter} sweeps did not reach tol={tol:g} (error bound {bound:.3g})",
            MarlWarning,
            stacklevel=2,
        )
    return _result(mdp, estimate, sweep, residual, bound, "value_iteration", bound <= tol, history)


def _result(mdp, V, iterations, residual, bound, method, converged, history=()) -> SolveResult:
    Q = q_values(mdp, V)
    policy = greedy_policy(Q, atol=2.0 * mdp.gamma * bound if np.isfinite(bound) else 0.0)
    return SolveResult(V, policy, Q, int(iterations), float(residual), float(bound), method, bool(converged), list(history))


def _check_tol(tol) -> None:
    if isinstance(tol, bool) or not isinstance(tol, (int, float, np.floating)) or not tol > 0 or not np.isfinite(tol):
        raise ValueError(f"tol: must be a positive finite number, got {tol!r}")


# --- policy evaluation and policy iteration ---------------------------------------------------

#: Above this many states evaluate_policy(method="auto") sweeps instead of factorising: the sparse
#: LU of a random (expander-like) MDP fills in catastrophically (a minute at 10^4 states).
DIRECT_SOLVE_MAX_STATES = 5_000


def evaluate_policy(mdp: MDP, policy, method: str = "auto", tol: float = 1e-12) -> np.ndarray:
    """V_pi, the exact value of a deterministic policy: solve ``(I - gamma P_pi) V = R_pi``.

    method: ``"direct"`` (sparse LU, exact to round-off), ``"iterative"`` (gamma < 1 only:
    fixed-point sweeps stopped by MacQueen's bound once the proved error is below ``tol``
    times the value scale ``max|R| / (1 - gamma)``; falls back to LU if that takes over
    10^5 sweeps) or ``"auto"`` (direct up to DIRECT_SOLVE_MAX_STATES states or at gamma = 1).
    At gamma = 1 the policy must reach a terminal state from every state (be proper);
    otherwise the system is singular and a ValueError names a state it never leaves.
    """
    if method not in ("auto", "direct", "iterative"):
        raise ValueError(f"method: must be one of 'auto', 'direct', 'iterative', got {method!r}")
    policy = mdp.check_policy(policy)
    S = mdp.n_states
    P_pi = mdp.policy_matrix(policy)
    R_pi = mdp.R[np.arange(S), policy]
    if mdp.gamma == 1.0:
        reach = reaching(P_pi, mdp.terminal)
        if not reach.all():
            s = int(np.flatnonzero(~reach)[0])
            raise ValueError(
                f"policy: at gamma = 1 a policy must reach a terminal state from every state; from state "
                f"{mdp.state_labels[s]!r} it never does ({int((~reach).sum())} such states)"
            )
    if method == "auto":
        method = "direct" if S <= DIRECT_SOLVE_MAX_STATES or mdp.gamma == 1.0 else "iterative"
    if method == "iterative":
        if mdp.gamma == 1.0:
            raise ValueError("method: 'iterative' evaluation needs gamma < 1 (its error bound uses 1 - gamma); use 'direct'")
        V = _iterative_evaluation(P_pi, R_pi, mdp.gamma, tol)
        if V is not None:
            return V
    system = (sp.identity(S, format="csr") - mdp.gamma * P_pi).tocsc()
    return np.asarray(spla.spsolve(system, R_pi), dtype=np.float64).reshape(S)


def _iterative_evaluation(P_pi, R_pi, gamma, tol, max_sweeps: int = 100_000) -> np.ndarray | None:
    """Sweeps ``V <- R_pi + gamma P_pi V`` stopped by MacQueen's bound (exact for one policy):
    ``V_pi`` lies in ``[TV + k min d, TV + k max d]`` with ``k = gamma/(1-gamma)``, ``d = TV - V``.
    Returns the box midpoint once its half-width is below ``tol`` times the value scale, or
    None if ``max_sweeps`` did not get there (the caller then solves directly)."""
    k = gamma / (1.0 - gamma)
    scale = max(1.0, float(np.abs(R_pi).max()) / (1.0 - gamma))
    exits = bool((_row_sums(P_pi) < 0.5).any())
    V = np.zeros(R_pi.size)
    for _ in range(max_sweeps):
        TV = R_pi + gamma * (P_pi @ V)
        d = TV - V
        lo, hi = float(d.min()), float(d.max())
        if exits:
            lo, hi = min(lo, 0.0), max(hi, 0.0)
        if k * (hi - lo) / 2.0 <= tol * scale:
            return TV + k * (hi + lo) / 2.0
        V = TV
    return None


def policy_iteration(mdp: MDP, policy0=None, max_iter: int = 10_000, method: str = "auto") -> SolveResult:
    """Howard's policy iteration: exact evaluation (sparse solve), greedy improvement, until stable.

    An action replaces the current one only if it is better by more than round-off, so
    the loop cannot cycle on ties. The start policy: ``policy0`` if given; at gamma = 1 a
    proper policy (each state steps towards an exit), otherwise the greedy policy of R.
    The result's error_bound comes from one more backup of the final values.
    """
    episodic = mdp.episodic_constants() if mdp.gamma == 1.0 else None
    if policy0 is not None:
        policy = mdp.check_policy(policy0).copy()
    elif episodic is not None:
        policy = proper_policy(mdp)
    else:
        policy = greedy_policy(mdp.R)
    rows = np.arange(mdp.n_states)
    stable = False
    for iteration in range(1, max_iter + 1):
        V = evaluate_policy(mdp, policy, method=method)
        Q = q_values(mdp, V)
        best = Q.max(axis=1)
        slack = 1e-11 * max(1.0, float(np.abs(best).max()))
        improve = Q[rows, policy] < best - slack
        if not improve.any():
            stable = True
            break
        policy = np.where(improve, np.argmax(Q, axis=1), policy)
    TV = Q.max(axis=1)
    residual = float(np.max(np.abs(TV - V)))
    lower, upper = _bounds(mdp, V, TV, episodic)
    bound = float(np.max(np.maximum(V - lower, upper - V)))
    return _result(mdp, V, iteration, residual, bound, "policy_iteration", stable)


def proper_policy(mdp: MDP) -> np.ndarray:
    """A policy that reaches a terminal state from every state (each state moves to one nearer an exit).

    Breadth-first layers from the terminal states backwards: a state in layer k gets an
    action with positive probability of entering layer k - 1, so every state keeps a
    positive chance of exiting within S steps. Raises ValueError if some state has no exit.
    """
    S, A = mdp.shape
    layer = np.full(S, -1, dtype=np.int64)
    layer[mdp.terminal] = 0
    policy = np.zeros(S, dtype=np.int64)
    P = mdp.P
    k = 0
    while True:
        k += 1
        frontier = (layer == k - 1).astype(np.float64)
        hits = (P @ frontier).reshape(S, A) > 0  # (s, a) that can enter the frontier
        new = (layer < 0) & hits.any(axis=1)
        if not new.any():
            break
        layer[new] = k
        policy[new] = np.argmax(hits[new], axis=1)
    if (layer < 0).any():
        s = int(np.flatnonzero(layer < 0)[0])
        raise ValueError(f"no terminal state is reachable from state {mdp.state_labels[s]!r}")
    return policy


# --- random MDPs (property tests, benchmarks) ---------------------------------------------------


def random_mdp(
    n_states: int,
    n_actions: int = 5,
    n_successors: int = 3,
    gamma: float = 0.95,
    seed: int | np.random.Generator = 0,
    n_terminal: int = 0,
    reward_range: tuple[float, float] = (0.0, 1.0),
) -> MDP:
    """A random sparse MDP: each (s, a) moves to ``n_successors`` random states (fewer when some
    coincide) with Dirichlet(1) probabilities; rewards uniform in ``reward_range``.

    ``n_terminal`` > 0 marks the last states terminal (empty rows). Built vectorised, so
    10^6 states take seconds.
    """
    for name, value, low in (("n_states", n_states, 1), ("n_actions", n_actions, 1), ("n_successors", n_successors, 1)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
            raise ValueError(f"{name}: must be an integer >= {low}, got {value!r}")
    if not 0 <= n_terminal < n_states:
        raise ValueError(f"n_terminal: must lie in [0, n_states - 1] = [0, {n_states - 1}], got {n_terminal!r}")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    S, A, K = int(n_states), int(n_actions), int(n_successors)
    rows = np.repeat(np.arange(S * A), K)
    cols = rng.integers(0, S, size=S * A * K)
    probs = rng.exponential(size=(S * A, K))
    probs /= probs.sum(axis=1, keepdims=True)
    terminal = np.zeros(S, dtype=bool)
    if n_terminal:
        terminal[S - n_terminal :] = True
    keep = ~np.repeat(terminal, A * K)
    P = sp.csr_array((probs.ravel()[keep], (rows[keep], cols[keep])), shape=(S * A, S))
    low, high = reward_range
    R = rng.uniform(low, high, size=(S, A))
    if n_terminal:
        R[terminal] = R[terminal, :1]  # a terminal's reward does not depend on the action
    return MDP(P, R, gamma, terminal)
