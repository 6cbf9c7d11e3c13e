"""Example MDPs: random sparse ones, the textbook ones, and the structured ones benchmarks need.

* :func:`random_mdp`: sparse random MDPs (Dirichlet(1) rows) for property tests and benchmarks.
* :func:`gambler`: Sutton & Barto's gambler's problem (Example 4.3): a goal-only,
  undiscounted MDP with a different number of stakes in every state (an action mask).
* :func:`forest`: pymdptoolbox's forest-management example (``mdptoolbox.example.forest``).
* :func:`grid_maze`: a perfect maze (a random spanning tree of a lattice, carved into a grid)
  with slippery moves, a goal and pits: long corridors mix slowly, the hard case for
  value iteration that random MDPs hide. Built vectorised (10^6 states in seconds).
* :func:`chain`: a long corridor with one goal at its end: the slowest-mixing case of all.

Moves in :func:`grid_maze` and :func:`chain` follow :mod:`marl.motion`'s model (intended
direction with ``1 - 2 slip``, each perpendicular side with ``slip``, a blocked move stays).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.csgraph as csgraph

from marl.mdp.model import MDP


def gambler(p_heads: float = 0.4, goal: int = 100) -> MDP:
    """The gambler's problem (Sutton & Barto 2018, Example 4.3).

    States: capital 0..goal; 0 and ``goal`` are terminal, worth 0 and 1 (the reward of
    reaching the goal), so V*(s) is the highest probability of reaching the goal. In state
    s the stakes are 1..min(s, goal - s) (an action mask); a stake wins with probability
    ``p_heads``. gamma = 1 and no other reward: the problem needs the structural gamma = 1
    rules. For p_heads < 1/2 bold play (stake everything that is useful) is optimal.
    """
    if isinstance(p_heads, bool) or not isinstance(p_heads, (int, float)) or not 0.0 < p_heads < 1.0:
        raise ValueError(f"p_heads: must lie in (0, 1), got {p_heads!r}")
    if isinstance(goal, bool) or not isinstance(goal, int) or goal < 2:
        raise ValueError(f"goal: must be an integer >= 2, got {goal!r}")
    S, A = goal + 1, goal // 2
    s = np.arange(S)[:, None]
    stake = np.arange(1, A + 1)[None, :]
    mask = (stake <= np.minimum(s, goal - s))
    terminal = np.zeros(S, dtype=bool)
    terminal[[0, goal]] = True
    mask[terminal] = True
    live = mask & ~terminal[:, None]
    ss, aa = np.nonzero(live)
    st = aa + 1
    rows = np.concatenate([ss * A + aa, ss * A + aa])
    cols = np.concatenate([ss + st, ss - st])
    probs = np.concatenate([np.full(ss.size, float(p_heads)), np.full(ss.size, 1.0 - p_heads)])
    P = sp.csr_array((probs, (rows, cols)), shape=(S * A, S))
    R = np.zeros((S, A))
    R[goal] = 1.0
    return MDP(P, R, 1.0, terminal, state_labels=list(range(S)), action_labels=[f"stake {k}" for k in range(1, A + 1)],
               action_mask=mask)


def forest(S: int = 3, r1: float = 4.0, r2: float = 2.0, p: float = 0.1, gamma: float = 0.9) -> MDP:
    """pymdptoolbox's forest management: each year wait (0) or cut (1); a fire (probability p)
    resets the forest to its youngest state; waiting in the oldest state earns r1, cutting
    there r2, cutting elsewhere 1 (cutting the youngest earns 0)."""
    if isinstance(S, bool) or not isinstance(S, int) or S < 2:
        raise ValueError(f"S: must be an integer >= 2, got {S!r}")
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"p: must lie in [0, 1], got {p!r}")
    wait = np.zeros((S, S))
    wait[:, 0] = p
    wait[np.arange(S - 1), np.arange(1, S)] = 1.0 - p
    wait[S - 1, S - 1] = 1.0 - p
    cut = np.zeros((S, S))
    cut[:, 0] = 1.0
    R = np.zeros((S, 2))
    R[S - 1, 0] = r1
    R[1:, 1] = 1.0
    R[S - 1, 1] = r2
    return MDP.from_arrays(np.stack([wait, cut]), R, gamma, action_labels=["wait", "cut"])


def maze_layout(side: int, seed: int = 0) -> np.ndarray:
    """A perfect maze as a bool (H, W) array, True on free cells, H = W = 2 * side + 1."""
    rng = np.random.default_rng(seed)
    n = side * side
    idx = np.arange(n).reshape(side, side)
    right = np.column_stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()])
    down = np.column_stack([idx[:-1, :].ravel(), idx[1:, :].ravel()])
    edges = np.vstack([right, down])
    weights = rng.uniform(1.0, 2.0, size=len(edges))
    graph = sp.csr_array((weights, (edges[:, 0], edges[:, 1])), shape=(n, n))
    tree = csgraph.minimum_spanning_tree(graph).tocoo()
    free = np.zeros((2 * side + 1, 2 * side + 1), dtype=bool)
    r, c = np.divmod(np.arange(n), side)
    free[2 * r + 1, 2 * c + 1] = True
    ra, ca = np.divmod(tree.row, side)
    rb, cb = np.divmod(tree.col, side)
    free[ra + rb + 1, ca + cb + 1] = True  # the wall cell between two joined cells
    return free


def grid_mdp(free: np.ndarray, terminals: dict[tuple[int, int], float], living_reward: float, gamma: float,
             slip: float = 0.1) -> MDP:
    """The four-move slippery MDP of a free-cell mask (reading order), with terminal cells."""
    H, W = free.shape
    cells = np.argwhere(free)
    S = len(cells)
    index = np.full((H, W), -1, dtype=np.int64)
    index[cells[:, 0], cells[:, 1]] = np.arange(S)
    moves = np.array([[-1, 0], [1, 0], [0, -1], [0, 1]])  # north, south, west, east
    sides = {0: (2, 3), 1: (2, 3), 2: (0, 1), 3: (0, 1)}
    terminal = np.zeros(S, dtype=bool)
    R = np.full((S, 4), float(living_reward))
    for (r, c), value in terminals.items():
        s = index[r, c]
        if s < 0:
            raise ValueError(f"terminals: cell {(r, c)} is not a free cell")
        terminal[s] = True
        R[s] = value

    def target(direction: int) -> np.ndarray:
        nr = np.clip(cells[:, 0] + moves[direction, 0], 0, H - 1)
        nc = np.clip(cells[:, 1] + moves[direction, 1], 0, W - 1)
        nxt = index[nr, nc]
        return np.where(nxt < 0, np.arange(S), nxt)

    targets = [target(d) for d in range(4)]
    rows, cols, vals = [], [], []
    live = np.flatnonzero(~terminal)
    for a in range(4):
        for d, p in ((a, 1.0 - 2.0 * slip), (sides[a][0], slip), (sides[a][1], slip)):
            if p <= 0:
                continue
            rows.append(live * 4 + a)
            cols.append(targets[d][live])
            vals.append(np.full(live.size, p))
    P = sp.csr_array((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(S * 4, S))
    return MDP(P, R, gamma, terminal, state_labels=[tuple(int(x) for x in cell) for cell in cells],
               action_labels=["north", "south", "west", "east"])


def grid_maze(n_states: int, gamma: float = 0.99, slip: float = 0.1, n_pits: int = 10, seed: int = 0,
              living_reward: float = -0.01) -> MDP:
    """A perfect maze with about ``n_states`` free cells: goal +1 in the far corner from the
    start (top left), ``n_pits`` random pits worth -1, slippery moves."""
    if isinstance(n_states, bool) or not isinstance(n_states, int) or n_states < 9:
        raise ValueError(f"n_states: must be an integer >= 9, got {n_states!r}")
    side = max(2, int(round((np.sqrt(2 * n_states) - 1) / 2)))
    free = maze_layout(side, seed)
    H, W = free.shape
    rng = np.random.default_rng(seed + 1)
    cells = np.argwhere(free)
    terminals = {(H - 2, W - 2): 1.0}
    for k in rng.choice(len(cells), size=min(n_pits, len(cells) - 2), replace=False):
        cell = (int(cells[k, 0]), int(cells[k, 1]))
        if cell not in terminals and cell != (1, 1):
            terminals[cell] = -1.0
    return grid_mdp(free, terminals, living_reward, gamma, slip)


def chain(n_states: int, gamma: float = 0.99, p_forward: float = 0.9, living_reward: float = -0.01) -> MDP:
    """A corridor of ``n_states`` cells; actions back (0) and forward (1) move one cell with
    probability ``p_forward`` and the other way otherwise (the ends bump); the last cell is a
    terminal goal worth 1."""
    if isinstance(n_states, bool) or not isinstance(n_states, int) or n_states < 2:
        raise ValueError(f"n_states: must be an integer >= 2, got {n_states!r}")
    S = n_states
    s = np.arange(S - 1)
    back, fwd = np.maximum(s - 1, 0), s + 1
    rows = np.concatenate([2 * s, 2 * s, 2 * s + 1, 2 * s + 1])
    cols = np.concatenate([back, fwd, fwd, back])
    vals = np.concatenate([np.full(S - 1, p_forward), np.full(S - 1, 1 - p_forward)] * 2)
    P = sp.csr_array((vals, (rows, cols)), shape=(2 * S, S))
    R = np.full((S, 2), float(living_reward))
    R[S - 1] = 1.0
    terminal = np.zeros(S, dtype=bool)
    terminal[S - 1] = True
    return MDP(P, R, gamma, terminal, action_labels=["back", "forward"])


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
