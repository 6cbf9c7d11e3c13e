"""Undiscounted (gamma = 1) total-reward MDPs: end components and interval iteration.

At gamma = 1 nothing contracts, and what makes the problem well posed is structure,
not a living cost. An *end component* is a set of states with, for each, a non-empty
set of actions that never leave the set, such that the set is strongly connected
under them: a policy can stay there forever (de Alfaro 1997). The maximal ones (MECs)
come from repeated strongly-connected-component splits (:func:`maximal_end_components`).

What an end component does to V*:

* **cycles earning positive reward** (an EC whose best long-run reward per step is
  > 0, found by a small LP over its state-action frequencies) make V* = +inf: refused,
  with the states named. Cycles whose rewards cancel (gain 0, rewards not all 0)
  make the total reward oscillate: refused too.
* **zero-reward cycles** (an EC of actions with reward exactly 0, as in goal-only
  problems: AIMA's 4x3 world with living reward 0, any reach-the-goal MDP) let a policy
  stay forever and collect 0. Each maximal one is *collapsed* (Haddad & Monmege 2014;
  Baier et al. CAV 2017): all its states share one value, the best of staying (0) and
  of its exit actions (those that leave it with positive probability). The solvers use
  this collapsed Bellman operator ``T'`` on the original state space.
* cycles with negative gain are left alone: a policy that stays there earns -inf, so
  after collapsing, every policy that never ends is worse than some policy that does,
  and the collapsed problem is a stochastic shortest path problem in the sense of
  Bertsekas & Tsitsiklis (1991): ``T'`` has the unique fixed point V*, reached by value
  iteration from any start.

A state from which neither a terminal state nor a zero-reward cycle can be reached has
V* = -inf: refused.

Interval iteration (:func:`interval_iteration`) runs value iteration from a lower and an
upper bound at once: ``L <= V* <= U`` holds at every sweep (``T'`` is monotone, and each
backup is rounded outwards by its float64 error bound), and both converge to V*. It
stops when ``max(U - L) <= 2 tol`` and returns the midpoint, a certificate rather than an
estimate. The start: ``U0 = max(0, largest terminal reward)`` (valid when no non-terminal
action has a positive reward) and ``L0`` the certified value of a proper policy.
At gamma = 1 the rows are taken as summing to exactly 1: their defect (at most
``ROW_SUM_TOL``) enters the rounding term instead of acting as a leak.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph
import scipy.sparse.linalg as spla

from marl.mdp.backup import SolveResult, backup_error, certify, describe, q_values
from marl.mdp.model import MDP, ROUNDOFF, UNIT, reaching
from marl.warnings import MarlWarning

#: A cycle's gain counts as zero (or positive) above ``-GAIN_TOL * max|R|``.
GAIN_TOL = 1e-9


# --- maximal end components ---------------------------------------------------------------------


def maximal_end_components(pair_node: np.ndarray, succ: sp.csr_array, active: np.ndarray, n_nodes: int):
    """The MECs of a graph of (node, action) pairs.

    pair_node: (n_pairs,) the node each pair belongs to; succ: (n_pairs, n_nodes) sparse, its
    non-zeros are the pair's possible successors; active: (n_pairs,) pairs that may be used.
    Returns ``(label, internal)``: label (n_nodes,) the MEC of each node (-1: none), internal
    (n_pairs,) True for the pairs that stay inside their node's MEC.
    """
    active = active.copy()
    pattern = sp.csr_array((np.ones(succ.nnz), succ.indices, succ.indptr), shape=succ.shape)
    row_of = np.repeat(np.arange(succ.shape[0]), np.diff(succ.indptr))
    while True:
        while True:  # drop pairs that can step to a node with no usable pair left
            alive = np.bincount(pair_node[active], minlength=n_nodes) > 0
            leaks = active & ((pattern @ (~alive).astype(np.float64)) > 0)
            if not leaks.any():
                break
            active &= ~leaks
        if not active.any():
            return np.full(n_nodes, -1, dtype=np.int64), active
        keep = active[row_of]
        graph = sp.csr_array(
            (np.ones(int(keep.sum()), dtype=bool), (pair_node[row_of[keep]], succ.indices[keep])), shape=(n_nodes, n_nodes)
        )
        _, scc = csgraph.connected_components(graph, directed=True, connection="strong")
        crosses = np.zeros(succ.shape[0], dtype=bool)
        cross_nnz = keep & (scc[succ.indices] != scc[pair_node[row_of]])
        crosses[row_of[cross_nnz]] = True
        crosses &= active
        if not crosses.any():
            break
        active &= ~crosses
    alive = np.bincount(pair_node[active], minlength=n_nodes) > 0
    label = np.full(n_nodes, -1, dtype=np.int64)
    _, compact = np.unique(scc[alive], return_inverse=True)
    label[alive] = compact
    return label, active


# --- the collapsed problem ----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class EndComponents:
    """The zero-reward MECs of an MDP and the collapsed operator T' built on them.

    mec: (S,) the zero-reward MEC of each state, -1 for none. rep: (n_mecs,) one state of
    each (its representative). node_of: (S,) the state whose value each state shares (itself,
    or its MEC's representative). exit_rows / exit_mec: the flat (state, action) rows that
    leave a MEC with positive probability, and their MEC. internal_rows: (S*A,) True for the
    zero-reward actions that stay inside a MEC.
    """

    mdp: MDP
    mec: np.ndarray
    rep: np.ndarray
    node_of: np.ndarray
    exit_rows: np.ndarray
    exit_mec: np.ndarray
    internal_rows: np.ndarray

    @property
    def n_mecs(self) -> int:
        return int(self.rep.size)

    @property
    def members(self) -> np.ndarray:
        return self.mec >= 0

    def collapse(self, P_rows: sp.csr_array) -> sp.csr_array:
        """Rows of P with each column moved to the state whose value it shares."""
        if not self.n_mecs:
            return P_rows
        P_rows = sp.csr_array(P_rows)
        return sp.csr_array((P_rows.data, self.node_of[P_rows.indices], P_rows.indptr), shape=P_rows.shape)

    def best(self, Q: np.ndarray):
        """``(T'V, choice)`` from ``Q = q_values(V)``: the collapsed max and, per state, the flat
        row that attains it (-1: stay in the zero-reward MEC forever, worth 0)."""
        S, A = Q.shape
        arg = np.argmax(Q, axis=1)
        TV = Q[np.arange(S), arg]
        choice = np.arange(S) * A + arg
        if self.n_mecs:
            vals = Q.ravel()[self.exit_rows]
            best = np.zeros(self.n_mecs)
            np.maximum.at(best, self.exit_mec, vals)
            pick = np.full(self.n_mecs, -1, dtype=np.int64)
            wins = np.flatnonzero((vals >= best[self.exit_mec]) & (vals > 0.0))[::-1]
            pick[self.exit_mec[wins]] = self.exit_rows[wins]
            m = self.members
            TV[m] = best[self.mec[m]]
            choice[m] = pick[self.mec[m]]
        return TV, choice

    def choice_values(self, Q: np.ndarray, choice: np.ndarray) -> np.ndarray:
        """``T'_pi V``: the Q of each state's chosen row (0 where it stays)."""
        flat = Q.ravel()
        return np.where(choice >= 0, flat[np.maximum(choice, 0)], 0.0)

    def actions(self, choice: np.ndarray) -> np.ndarray:
        """A deterministic policy of the original MDP that earns what ``choice`` earns.

        Outside MECs: the chosen action. In a MEC that exits by row ``t*A + a``: state t takes
        a and every other member walks to t by zero-reward actions inside the MEC (a
        breadth-first layering, so it gets there with probability 1). A MEC that stays
        takes any of its internal actions forever."""
        mdp = self.mdp
        S, A = mdp.shape
        policy = np.where(choice >= 0, choice % A, 0).astype(np.int64)
        if not self.n_mecs:
            return policy
        internal = self.internal_rows.reshape(S, A)
        for m in range(self.n_mecs):
            members = np.flatnonzero(self.mec == m)
            target_row = choice[members[0]]
            first_internal = np.argmax(internal[members], axis=1)
            if target_row < 0:
                policy[members] = first_internal
                continue
            t = target_row // A
            layer = np.full(S, -1, dtype=np.int64)
            layer[t] = 0
            policy[t] = target_row % A
            frontier = np.zeros(S)
            k = 0
            while (layer[members] < 0).any():
                k += 1
                frontier[:] = layer == k - 1
                hits = ((mdp.P @ frontier).reshape(S, A) > 0) & internal
                new = members[(layer[members] < 0) & hits[members].any(axis=1)]
                if not new.size:  # cannot happen inside an end component
                    raise RuntimeError("end component: a member cannot reach its exit state")
                layer[new] = k
                policy[new] = np.argmax(hits[new], axis=1)
        return policy

    def evaluate(self, choice: np.ndarray, rewards: np.ndarray | None = None, steps: bool = False):
        """``(V, bound)``: the value of a collapsed policy (a sparse solve) and a proved bound on
        its distance to the exact value (``steps``: ``(V, bound, h)``, h as below). At gamma = 1
        the policy must be proper (end, or stay).

        The bound: with residual r = T_pi V - V (rounding included), |V - V_pi| <= max|r| * max h,
        where h = (I - gamma P_pi)^-1 1 is the expected (discounted) number of steps; h is
        solved too, and ``h~ - gamma P h~ >= 1/2`` is checked, which proves ``h <= 2 h~``."""
        mdp = self.mdp
        S, A = mdp.shape
        stay = choice < 0
        rows = np.maximum(choice, 0)
        P_sel = mdp.P[rows]
        if stay.any():
            P_sel = sp.csr_array(P_sel.multiply((~stay)[:, None]))
        P_sel = self.collapse(P_sel)
        R_sel = np.where(stay, 0.0, mdp.R.ravel()[rows])
        if mdp.terminal.any():
            R_sel[mdp.terminal] = mdp.R[mdp.terminal].max(axis=1)
        system = (sp.identity(S, format="csr") - mdp.gamma * P_sel).tocsc()
        ones = np.where(mdp.terminal, 0.0, 1.0)
        ones[stay] = 1.0
        solution = spla.spsolve(system, np.column_stack([R_sel, ones]))
        solution = np.asarray(solution, dtype=np.float64).reshape(S, 2)
        V, h = solution[:, 0], solution[:, 1]
        V[mdp.terminal] = R_sel[mdp.terminal]
        if not (np.all(np.isfinite(V)) and np.all(np.isfinite(h))):
            raise ValueError("policy: its linear system is singular (at gamma = 1 the policy never ends from some state)")
        scale = float(np.abs(V).max(initial=0.0))
        E = backup_error(mdp, scale) + _defect(mdp) * scale
        r = float(np.max(np.abs(R_sel + mdp.gamma * (P_sel @ V) - V), initial=0.0)) + E
        g = h - mdp.gamma * (P_sel @ h)
        E_h = backup_error(mdp, float(np.abs(h).max(initial=0.0)))
        live = ~mdp.terminal
        if live.any() and (g[live] - E_h).min() < 0.5:
            return (V, float("inf"), h) if steps else (V, float("inf"))
        bound = r * 2.0 * float(h.max(initial=1.0))
        return (V, bound, h) if steps else (V, bound)


def _defect(mdp: MDP) -> float:
    """How far the active rows' exact sums may be from 1 (taken as 1 at gamma = 1)."""
    s_min, s_max = mdp.row_sum_range
    return max(1.0 - s_min, s_max - 1.0, 0.0) if mdp.gamma == 1.0 else 0.0


def trivial_components(mdp: MDP) -> EndComponents:
    """No collapsing (gamma < 1: discounting alone makes the problem well posed)."""
    S, A = mdp.shape
    empty = np.zeros(0, dtype=np.int64)
    return EndComponents(mdp, np.full(S, -1, dtype=np.int64), empty, np.arange(S), empty, empty, np.zeros(S * A, dtype=bool))


def end_components(mdp: MDP) -> EndComponents:
    """Analyse a gamma = 1 MDP (cached): collapse its zero-reward MECs, refuse what is ill posed.

    Raises ValueError naming the states when a cycle earns positive reward (V* = +inf), when
    rewards of both signs cancel on a cycle (the total oscillates), or when some state can
    reach neither a terminal state nor a zero-reward cycle (V* = -inf). gamma < 1: trivial."""
    if mdp.gamma < 1.0:
        return trivial_components(mdp)
    if "structure" not in mdp._cache:
        mdp._cache["structure"] = _analyse(mdp)
    return mdp._cache["structure"]


def _analyse(mdp: MDP) -> EndComponents:
    S, A = mdp.shape
    P = mdp.P
    state_of_row = np.repeat(np.arange(S), A)
    active = mdp.active_rows
    zero = active & (mdp.R.ravel() == 0.0)
    mec, internal = maximal_end_components(state_of_row, P, zero, S)
    n = int(mec.max(initial=-1)) + 1
    rep = np.array([int(np.flatnonzero(mec == m)[0]) for m in range(n)], dtype=np.int64) if n else np.zeros(0, dtype=np.int64)
    node_of = np.arange(S)
    members = mec >= 0
    node_of[members] = rep[mec[members]]
    in_mec = members[state_of_row]
    exit_mask = active & in_mec & ~internal
    exit_rows = np.flatnonzero(exit_mask)
    ec = EndComponents(mdp, mec, rep, node_of, exit_rows, mec[exit_rows // A], internal)
    _refuse_earning_cycles(mdp, ec, state_of_row, active)
    _refuse_dead_ends(mdp, ec)
    return ec


def _refuse_earning_cycles(mdp: MDP, ec: EndComponents, state_of_row: np.ndarray, active: np.ndarray) -> None:
    """Refuse cycles of the collapsed problem with gain >= 0 that are not all-zero (collapsed already)."""
    S, A = mdp.shape
    is_exit = np.zeros(S * A, dtype=bool)
    is_exit[ec.exit_rows] = True
    usable = active & (~ec.members[state_of_row] | is_exit)
    pair_node = ec.node_of[state_of_row]
    succ = ec.collapse(mdp.P)
    label, internal = maximal_end_components(pair_node, succ, usable, S)
    R = mdp.R.ravel()
    scale = max(1.0, float(np.abs(R[active]).max(initial=0.0)))
    for m in np.unique(label[label >= 0]):
        rows = np.flatnonzero(internal & (label[pair_node] == m))
        if not (R[rows] > 0).any():
            continue  # rewards <= 0 and no zero-reward cycle left: gain < 0, harmless
        gain, support, used = _best_gain(succ, pair_node, rows, R[rows], S)
        if gain > -GAIN_TOL * scale:
            states = sorted({int(s) for s in support} | {int(t) for t in np.flatnonzero(np.isin(ec.node_of, support))})
            names = ", ".join(repr(mdp.state_labels[s]) for s in states[:12]) + (" ..." if len(states) > 12 else "")
            # A cycle whose own rewards are all >= 0 (and not all 0) earns, however little: +1e-10
            # a step is within GAIN_TOL of 0 but no cancelling (issue 31); "cancel" needs both signs.
            if gain > GAIN_TOL * scale or not (R[rows[used]] < 0).any():
                why = f"earning {gain:.4g} per step on average, so V* = +inf there"
            else:
                why = "with rewards of both signs that cancel on average, so the total reward oscillates and V* is undefined"
            raise ValueError(
                f"gamma = 1: a policy can cycle forever through states {names} ({len(states)} states) without reaching a "
                f"terminal state, {why}; give them an exit, make the cycle's rewards negative, or use gamma < 1"
            )


def _best_gain(succ: sp.csr_array, pair_node: np.ndarray, rows: np.ndarray, rewards: np.ndarray, n_nodes: int):
    """The best long-run reward per step of the end component made of ``rows`` (an LP over
    state-action frequencies x: flow in = flow out at every node, sum x = 1), the nodes its
    optimal frequencies use, and which of ``rows`` they use (a mask)."""
    from scipy.optimize import linprog  # loaded when an LP is solved: scipy.optimize costs ~0.3 s to import

    nodes, local = np.unique(pair_node[rows], return_inverse=True)
    k = rows.size
    out = sp.csr_array((np.ones(k), (local, np.arange(k))), shape=(nodes.size, k))
    inflow = sp.csr_array(succ[rows][:, nodes]).T
    A_eq = sp.vstack([out - inflow, sp.csr_array(np.ones((1, k)))]).tocsr()
    b_eq = np.zeros(nodes.size + 1)
    b_eq[-1] = 1.0
    res = linprog(-rewards, A_eq=A_eq, b_eq=b_eq, bounds=(0, None), method="highs")
    if res.status != 0:
        raise RuntimeError(f"end component gain LP failed: {res.message}")
    used = res.x > 1e-9
    return -float(res.fun), nodes[local[used]], used


def _refuse_dead_ends(mdp: MDP, ec: EndComponents) -> None:
    exits = mdp.terminal | ec.members
    reach = reaching(mdp.state_graph(), exits)
    if not reach.all():
        s = int(np.flatnonzero(~reach)[0])
        raise ValueError(
            f"gamma = 1: no terminal state is reachable from state {mdp.state_labels[s]!r} ({int((~reach).sum())} such "
            f"states), and no zero-reward cycle either: every policy collects -inf there. An undiscounted MDP needs an "
            f"exit from every state (or use gamma < 1)"
        )


def proper_policy(mdp: MDP) -> np.ndarray:
    """A policy that reaches a terminal state from every state (each state moves to one nearer an exit).

    Breadth-first layers from the terminal states backwards: a state in layer k gets an
    action with positive probability of entering layer k - 1, so every state keeps a
    positive chance of exiting within S steps. Raises ValueError if some state has no exit.
    """
    policy = np.zeros(mdp.n_states, dtype=np.int64)
    reached, action = _exit_layers(mdp, mdp.terminal, mdp.action_mask)
    policy[reached] = action[reached]
    return policy


def proper_choice(ec: EndComponents) -> np.ndarray:
    """A collapsed policy that ends from every state: zero-reward MECs stay, every other state
    takes an action with a positive chance of entering a state nearer to an exit (BFS layers)."""
    mdp = ec.mdp
    S, A = mdp.shape
    exits = mdp.terminal | ec.members
    choice = np.arange(S) * A
    choice[ec.members] = -1
    reached, action = _exit_layers(mdp, exits, mdp.action_mask & ~mdp.terminal[:, None])
    choice[reached] = np.flatnonzero(reached) * A + action[reached]
    return choice


def _exit_layers(mdp: MDP, exits: np.ndarray, allowed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Breadth-first layers from ``exits`` backwards, as the two functions above use them:
    ``(reached, action)``: the states layered after the exits, and for each one the first allowed
    action with a positive chance of entering the layer before. Raises ValueError naming a
    state from which no exit can be reached."""
    S, A = mdp.shape
    layer = np.full(S, -1, dtype=np.int64)
    layer[exits] = 0
    action = np.zeros(S, dtype=np.int64)
    k = 0
    while True:
        k += 1
        frontier = (layer == k - 1).astype(np.float64)
        hits = ((mdp.P @ frontier).reshape(S, A) > 0) & allowed
        new = (layer < 0) & hits.any(axis=1)
        if not new.any():
            break
        layer[new] = k
        action[new] = np.argmax(hits[new], axis=1)
    if (layer < 0).any():
        s = int(np.flatnonzero(layer < 0)[0])
        raise ValueError(f"no terminal state is reachable from state {mdp.state_labels[s]!r}")
    return layer > 0, action


# --- interval iteration ------------------------------------------------------------------------


def _upper_start(mdp: MDP) -> float:
    live = mdp.R[mdp.action_mask & ~mdp.terminal[:, None]]
    if live.size and live.max() > 0.0:
        raise ValueError(
            f"gamma = 1: value_iteration's certificate (interval iteration) needs an a priori upper bound, which it has "
            f"when no non-terminal action earns a positive reward; the largest here is {live.max():g}. "
            f"Use policy_iteration or linear_programming, or move the reward onto a terminal state"
        )
    ends = mdp.R[mdp.terminal]
    return max(0.0, float(ends.max(initial=0.0)))


def _policy_bounds(ec: EndComponents, choice: np.ndarray):
    """``(lower, upper candidate)`` from the evaluation of a collapsed policy: ``V_pi - b`` is a
    proved lower bound on V*; ``V_pi + b + c h`` (h its expected steps to the end, c a few
    rounding units) is an *upper* bound too when the policy is optimal, which
    :func:`_verified_upper` then proves (None where the policy never ends)."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", spla.MatrixRankWarning)
            V_pi, b, h = ec.evaluate(choice, steps=True)
    except ValueError:
        return None, None
    if not np.isfinite(b):
        return None, None
    mdp = ec.mdp
    scale = max(1.0, float(np.abs(V_pi).max(initial=0.0)))
    c = 8.0 * (backup_error(mdp, scale) + _defect(mdp) * scale) + b
    return V_pi - b, V_pi + b + c * np.maximum(h, 1.0)


def _verified_upper(ec: EndComponents, U: np.ndarray | None, terminal_value: np.ndarray) -> np.ndarray | None:
    """``U`` if it provably bounds V* from above, else None.

    After the zero-reward end components are collapsed the problem is a stochastic shortest
    path problem (module docstring): T' is monotone with the unique fixed point V*, reached
    from any start, so ``T'U <= U`` gives ``V* = lim T'^k U <= U``. Checked with the backup's
    rounding bound added, so a float ``T'U`` that only looks below ``U`` is refused. This is
    what lets a loop that loses 1e-10 a step beside an exit worth -1 be certified at once (the
    exit's evaluation is a super-solution) where sweeping the upper bound down from 0 would take
    1e10 sweeps (issue 31)."""
    if U is None or not np.all(np.isfinite(U)):
        return None
    mdp = ec.mdp
    S, A = mdp.shape
    U = np.array(U, dtype=np.float64)
    U[mdp.terminal] = terminal_value
    scale = float(np.abs(U).max(initial=0.0))
    E = backup_error(mdp, scale) + _defect(mdp) * scale
    TU, _ = ec.best(mdp.R_masked + (mdp.P @ U).reshape(S, A))
    live = ~mdp.terminal
    return U if np.all(TU[live] + E <= U[live]) else None


def interval_iteration(mdp: MDP, tol: float, max_iter: int, L0: np.ndarray | None = None, warn: bool = True,
                       U0: np.ndarray | None = None) -> SolveResult:
    """Value iteration at gamma = 1 from a lower and an upper bound at once (see the module docstring).

    ``U0``: a candidate upper bound, used where :func:`_verified_upper` proves it one. Whenever
    the width fails to halve over 50 sweeps, the greedy policy of the lower bound is evaluated
    and its bounds are offered the same way, so a near-zero loss per step (a cycle that loses
    1e-10 a step) does not make the upper bound crawl down (the returned V is then the midpoint
    of those bounds, within a few rounding units of the policy's value)."""
    ec = end_components(mdp)
    S, A = mdp.shape
    terminal_value = mdp.R[mdp.terminal].max(axis=1) if mdp.terminal.any() else np.zeros(0)
    U = np.full(S, _upper_start(mdp))
    if L0 is None:
        V0, b0 = ec.evaluate(proper_choice(ec))
        L0 = V0 - b0
    verified = _verified_upper(ec, U0, terminal_value)
    if verified is not None:
        U = np.minimum(U, verified)
    L = np.minimum(np.asarray(L0, dtype=np.float64), U)
    L[mdp.terminal] = U[mdp.terminal] = terminal_value
    history: list[float] = []
    width = float("inf")
    checkpoint, converged = float("inf"), False
    for sweep in range(1, max_iter + 1):
        scale = max(float(np.abs(L).max(initial=0.0)), float(np.abs(U).max(initial=0.0)))
        E = backup_error(mdp, scale) + _defect(mdp) * scale
        both = mdp.P @ np.column_stack([L, U])
        QL = mdp.R_masked + both[:, 0].reshape(S, A)
        QU = mdp.R_masked + both[:, 1].reshape(S, A)
        TL, _ = ec.best(QL)
        TU, _ = ec.best(QU)
        L = np.maximum(L, TL - E)
        U = np.minimum(U, TU + E)
        L[mdp.terminal] = U[mdp.terminal] = terminal_value
        width = float(np.max(U - L, initial=0.0))
        history.append(width / 2.0)
        if width <= 2.0 * tol:
            converged = True
            break
        if sweep == 1:
            pace = width  # the width the next 50 sweeps should at least halve
        if sweep % 50 == 0:  # rounding has the last word: stop once the width no longer shrinks
            slow, pace = width > pace / 2.0, width
            if slow:  # try the bounds of the lower bound's greedy policy
                lower, upper = _policy_bounds(ec, ec.best(mdp.R_masked + (mdp.P @ L).reshape(S, A))[1])
                upper = _verified_upper(ec, upper, terminal_value)
                if upper is not None:
                    L, U = np.maximum(L, np.minimum(lower, upper)), np.minimum(U, upper)
                    width = float(np.max(U - L, initial=0.0))
                    history[-1] = width / 2.0
                    if width <= 2.0 * tol:
                        converged = True
                        break
            if width >= checkpoint:
                break
            checkpoint = width
    if not converged and warn:
        warnings.warn(f"value_iteration: interval iteration stopped after {sweep} sweeps at error bound {width / 2:.3g} "
                      f"(tol {tol:g})", MarlWarning, stacklevel=3)
    V = L + (U - L) / 2.0
    bound = float(np.max(np.maximum(V - L, U - V), initial=0.0)) + UNIT * float(np.abs(V).max(initial=0.0))
    Q = q_values(mdp, V)
    _, choice = ec.best(q_values(mdp, L))
    policy = ec.actions(choice)
    V_pi, b_pi = ec.evaluate(choice)
    gap = float(np.max(U - (V_pi - b_pi), initial=0.0))
    residual = float(np.max(np.abs(ec.best(Q)[0] - V), initial=0.0))
    return SolveResult(
        V, policy, Q, sweep, residual, bound, "value_iteration", converged, history, max(gap, 0.0),
        describe("interval iteration (gamma = 1)", bound, gap, f"{ec.n_mecs} zero-reward end components collapsed"),
    )


def bellman_error_bound(mdp: MDP, V: np.ndarray) -> float:
    """A proved bound on ``max|V - V*|`` for any value vector V (one backup; gamma = 1 via interval
    iteration, :func:`total_reward_bound`). It lives here, not beside the backup, because the
    undiscounted case needs the end components."""
    if mdp.gamma == 1.0:
        return total_reward_bound(mdp, np.asarray(V, dtype=np.float64))
    return certify(mdp, np.asarray(V, dtype=np.float64))[0]


def total_reward_bound(mdp: MDP, V: np.ndarray, max_iter: int = 100_000) -> float:
    """A proved bound on max|V - V*| for any V at gamma = 1, by interval iteration started
    from the certified value of V's greedy policy (or of a proper policy)."""
    ec = end_components(mdp)
    _, choice = ec.best(q_values(mdp, V))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", spla.MatrixRankWarning)
            V_pi, b = ec.evaluate(choice)
    except ValueError:  # V's greedy policy never ends from some state: its system is singular
        V_pi, b = V, float("inf")
    upper = None
    if np.isfinite(b):
        _, upper = _policy_bounds(ec, choice)
    else:
        V_pi, b = ec.evaluate(proper_choice(ec))
    floor = 1e-14 * max(1.0, float(np.abs(V).max(initial=0.0)))
    result = interval_iteration(mdp, floor, max_iter, L0=V_pi - b, warn=False, U0=upper)
    lower = result.V - result.error_bound
    upper = result.V + result.error_bound
    return float(np.max(np.maximum(V - lower, upper - V), initial=0.0))


def improvement_slack(V: np.ndarray) -> float:
    """The Q difference policy iteration treats as round-off."""
    return 10.0 * ROUNDOFF * max(1.0, float(np.abs(V).max(initial=0.0)))
