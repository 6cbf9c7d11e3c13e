"""The single-robot warehouse as an exact MDP, and the check that the physics agrees with it.

:func:`extract` turns a ``warehouse_v0`` configuration into an :class:`marl.mdp.MDP`
over states ``(cell, loaded)``: every free cell of the floor plan, empty or carrying a
part. Actions are the env's five (stay, north, south, west, east). Transitions come
from the shared motion model (:func:`marl.motion.direction_distribution` and
:func:`marl.motion.successor`), so the MDP and the simulator cannot drift apart.
Expected rewards are the env's, per step:

* ``living_penalty`` always;
* ``delivery_reward`` when a loaded robot *enters* a Makeup (``M``) cell (an empty robot
  entering a Cutting (``C``) cell picks up; staying on a station does nothing);
* ``collision_penalty`` when the executed direction is blocked by a wall or the plan's
  edge (a lone robot's blocked move begins exactly one collision; "stay" never collides);
* the opt-in potential-based ``shaping`` term, if the config turns it on.

The warehouse never terminates, so the MDP is discounted (``gamma < 1``).

:func:`sample_transitions` measures the same probabilities in the physics simulator:
it drives one robot through every (state, action) pair at least ``samples`` times and
counts where it lands. It continues episodes instead of resetting for every sample
(real physics throughout, velocity carried over as in normal use), choosing at each
step the current state's least-sampled action, or heading for the nearest state that
still needs samples, and resets only into states that no walk reaches (an empty robot
on a Cutting cell, a loaded one on a Makeup cell). :func:`delivery_cycle` turns a policy
into the expected number of steps between deliveries.
"""

from __future__ import annotations

import dataclasses
import time
from collections import deque
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import breadth_first_order

from marl import motion
from marl.floorplan import DROP, PICKUP, ROBOT_SPAWN, Cell, FloorPlan, delivery_potential
from marl.mdp import MDP, reaching

ACTION_NAMES: tuple[str, ...] = tuple(a.name.lower() for a in motion.Action)

#: Default discount of the extracted MDP (the env itself has none).
DEFAULT_GAMMA = 0.99


@dataclass(frozen=True, eq=False)
class WarehouseMDP:
    """The extracted MDP and the maps between its states and the floor plan.

    State ``2 * i + loaded`` is free cell ``cells[i]`` (reading order) without / with a part.
    """

    mdp: MDP
    plan: FloorPlan
    cells: tuple[Cell, ...]
    config: object  # envs.warehouse.config.WarehouseConfig (kept untyped: marl/ knows no env)

    @cached_property
    def cell_index(self) -> dict[Cell, int]:
        return {cell: i for i, cell in enumerate(self.cells)}

    def state(self, cell: Cell, loaded: bool) -> int:
        """The state index of a robot on ``cell``, carrying a part or not."""
        try:
            return 2 * self.cell_index[tuple(cell)] + int(bool(loaded))
        except KeyError:
            raise ValueError(f"cell: {cell!r} is not a free cell of layout {self.plan.name!r}") from None

    def label(self, state: int) -> tuple[Cell, bool]:
        return self.cells[state // 2], bool(state % 2)

    @property
    def start_state(self) -> int:
        """An empty robot on the plan's first ``R`` cell (the first free cell if there is none)."""
        spawns = self.plan.cells(ROBOT_SPAWN)
        return self.state(spawns[0] if spawns else self.cells[0], False)

    def grids(self, values) -> tuple[np.ndarray, np.ndarray]:
        """``values[state]`` laid out on the plan: (empty, loaded) arrays of shape (H, W), NaN on walls."""
        values = np.asarray(values, dtype=np.float64)
        out = np.full((2, self.plan.height, self.plan.width), np.nan)
        rows, cols = np.array(self.cells).T
        out[0, rows, cols] = values[0::2]
        out[1, rows, cols] = values[1::2]
        return out[0], out[1]


def _warehouse_config(config=None, **kwargs):
    from envs.warehouse.config import WarehouseConfig  # marl/ imports an env only here, lazily

    if config is None:
        return WarehouseConfig(**{"n_robots": 1, **kwargs})
    if kwargs:
        return dataclasses.replace(config, **kwargs)
    return config


def potential(plan: FloorPlan) -> np.ndarray:
    """The env's shaping potential per (load, cell), shape (2, H, W): the env's own definition,
    :func:`marl.floorplan.delivery_potential` (minus the path left in the delivery cycle)."""
    return delivery_potential(plan)


def extract(config=None, gamma: float = DEFAULT_GAMMA, **config_kwargs) -> WarehouseMDP:
    """The single-robot MDP of a warehouse config (or of ``WarehouseConfig(**config_kwargs)``).

    Only the plan, ``slip`` and the reward fields of the config matter; ``n_robots`` is
    ignored (the MDP is one robot's). ``gamma`` must lie in [0, 1): the warehouse has no end.
    """
    config = _warehouse_config(config, **config_kwargs)
    if isinstance(gamma, bool) or not isinstance(gamma, (int, float)) or not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma: the warehouse never terminates, so gamma must lie in [0, 1), got {gamma!r}")
    if config.continuous:
        raise ValueError("continuous: the MDP has the discrete grid actions; extract a config with continuous=False")
    plan = config.plan
    cells = tuple(plan.free_cells)
    index = {cell: i for i, cell in enumerate(cells)}
    phi = potential(plan)
    S, A = 2 * len(cells), len(motion.Action)
    rows, cols, probs = [], [], []
    R = np.zeros((S, A))
    for i, cell in enumerate(cells):
        for loaded in (False, True):
            s = 2 * i + loaded
            for action in motion.Action:
                row = s * A + int(action)
                outcome: dict[int, float] = {}
                expected = config.living_penalty
                for direction, p in motion.direction_distribution(action, config.slip):
                    nxt = motion.successor(plan, cell, direction)
                    blocked = direction != motion.Action.STAY and nxt == cell
                    entered = nxt != cell
                    picks = entered and not loaded and plan.char(nxt) == PICKUP
                    delivers = entered and loaded and plan.char(nxt) == DROP
                    new_load = (loaded or picks) and not delivers
                    s_next = 2 * index[nxt] + new_load
                    outcome[s_next] = outcome.get(s_next, 0.0) + p
                    reward = config.delivery_reward * delivers + config.collision_penalty * blocked
                    if config.shaping:
                        reward += config.shaping * (config.shaping_gamma * phi[int(new_load)][nxt] - phi[int(loaded)][cell])
                    expected += p * reward
                R[s, int(action)] = expected
                for s_next, p in outcome.items():
                    rows.append(row)
                    cols.append(s_next)
                    probs.append(p)
    P = sp.csr_array((probs, (rows, cols)), shape=(S * A, S))
    labels = [(cell, loaded) for cell in cells for loaded in (False, True)]
    mdp = MDP(P, R, gamma, state_labels=labels, action_labels=list(ACTION_NAMES))
    return WarehouseMDP(mdp, plan, cells, config)


# --- delivery cycle ------------------------------------------------------------------------------


@dataclass(frozen=True)
class DeliveryCycle:
    """Expected steps between deliveries under a policy (exact, from the MDP).

    first_delivery: expected steps from the start state to the first delivery.
    cycle: expected steps between consecutive deliveries in the long run (renewal cycle
    from one delivery to the next, averaged over where deliveries happen).
    deliveries_per_100_steps: 100 / cycle.
    """

    first_delivery: float
    cycle: float

    @property
    def deliveries_per_100_steps(self) -> float:
        return 100.0 / self.cycle


def delivery_cycle(wmdp: WarehouseMDP, policy, start: int | None = None) -> DeliveryCycle:
    """Expected delivery times of a deterministic policy, by sparse linear solves.

    A delivery is a step from a loaded state to an empty one. With ``N`` the policy's
    non-delivering transitions and ``D`` its delivering ones, ``h = (I - N)^-1 1`` is the
    expected number of steps to the next delivery and ``B = (I - N)^-1 D`` says where it
    lands; the chain of delivery locations ``K = B[post, post]`` has a stationary law ``nu``
    and the long-run cycle is ``nu . h[post]`` (renewal-reward theorem).
    """
    mdp = wmdp.mdp
    start = wmdp.start_state if start is None else int(start)
    P_pi = mdp.policy_matrix(policy).tocoo()
    S = mdp.n_states
    delivering = (P_pi.row % 2 == 1) & (P_pi.col % 2 == 0)
    N = sp.csr_array((P_pi.data[~delivering], (P_pi.row[~delivering], P_pi.col[~delivering])), shape=(S, S))
    D = sp.csr_array((P_pi.data[delivering], (P_pi.row[delivering], P_pi.col[delivering])), shape=(S, S))
    # Only the states the policy visits from the start (or from a delivery) matter.
    visited = _reachable(P_pi.tocsr(), start)
    idx = np.flatnonzero(visited)
    system = (sp.identity(idx.size, format="csc") - N[idx][:, idx].tocsc())
    d_any = np.asarray(D[idx].sum(axis=1)).ravel() > 0
    if not d_any.any() or not reaching(sp.csr_array(N[idx][:, idx]), d_any).all():
        raise ValueError("policy: from some state it visits, the policy never delivers a part")
    h = spla.spsolve(system, np.ones(idx.size))
    B = spla.spsolve(system, D[idx][:, idx].toarray())
    B = np.asarray(B).reshape(idx.size, idx.size)
    post = np.flatnonzero(B.sum(axis=0) > 0)  # where deliveries land (empty robots on M cells)
    K = B[np.ix_(post, post)]
    dist = B[np.searchsorted(idx, start), post]
    mean = np.zeros_like(dist)
    for n in range(1, 100_001):  # Cesaro average of dist K^n: the stationary law of the recurrent part
        mean += (dist - mean) / n
        new = dist @ K
        if np.max(np.abs(new - dist)) < 1e-14 and n > 10:
            mean = new
            break
        dist = new
    cycle = float(mean @ h[post] / mean.sum())
    return DeliveryCycle(first_delivery=float(h[np.searchsorted(idx, start)]), cycle=cycle)


def _reachable(graph: sp.csr_array, start: int) -> np.ndarray:
    """Bool (S,): the states a path in ``graph`` from ``start`` visits."""
    order = breadth_first_order(graph, start, directed=True, return_predecessors=False)
    out = np.zeros(graph.shape[0], dtype=bool)
    out[order] = True
    return out


# --- the empirical check against the physics ---------------------------------------------------------


@dataclass(frozen=True, eq=False)
class EmpiricalTransitions:
    """What :func:`sample_transitions` measured in the simulator.

    counts: (S*A, S) landing counts per (state, action) row; reward_sum / reward_sq: (S, A)
    sums of the rewards received and of their squares; steps / resets / seconds: cost of the run.
    """

    counts: np.ndarray
    reward_sum: np.ndarray
    reward_sq: np.ndarray
    steps: int
    resets: int
    seconds: float

    @property
    def samples(self) -> np.ndarray:
        """(S, A) samples per (state, action)."""
        return self.counts.sum(axis=1).reshape(self.reward_sum.shape)

    def frequencies(self) -> np.ndarray:
        n = self.counts.sum(axis=1, keepdims=True)
        return self.counts / np.maximum(n, 1)

    def compare(self, wmdp: WarehouseMDP) -> "TransitionCheck":
        """Worst gaps between these frequencies / mean rewards and an MDP over the same states."""
        mdp = wmdp.mdp
        if self.counts.shape != mdp.P.shape:
            raise ValueError(f"wmdp: the samples are for a {self.counts.shape} MDP, this one is {mdp.P.shape}")
        gap = np.abs(self.frequencies() - mdp.P.toarray())
        row, col = np.unravel_index(int(np.argmax(gap)), gap.shape)
        s, a = divmod(int(row), mdp.n_actions)
        n = self.samples
        mean = self.reward_sum / np.maximum(n, 1)
        reward_gap = np.abs(mean - mdp.R)
        rs, ra = np.unravel_index(int(np.argmax(reward_gap)), reward_gap.shape)
        return TransitionCheck(
            worst_gap=float(gap[row, col]),
            worst_pair=(wmdp.label(s), ACTION_NAMES[a], wmdp.label(int(col))),
            worst_reward_gap=float(reward_gap[rs, ra]),
            worst_reward_pair=(wmdp.label(int(rs)), ACTION_NAMES[int(ra)]),
            min_samples=int(n.min()),
            steps=self.steps,
            resets=self.resets,
            seconds=self.seconds,
        )


@dataclass(frozen=True)
class TransitionCheck:
    """The outcome of comparing simulator frequencies with the MDP.

    worst_gap: max over (s, a, s') of |empirical frequency - P(s' | s, a)|, at worst_pair
    ((cell, loaded), action, (cell, loaded)). worst_reward_gap: max over (s, a) of
    |mean reward received - R(s, a)|. min_samples: the fewest samples any (s, a) got.
    """

    worst_gap: float
    worst_pair: tuple
    worst_reward_gap: float
    worst_reward_pair: tuple
    min_samples: int
    steps: int
    resets: int
    seconds: float

    def summary(self) -> str:
        (cell, loaded), action, (nxt, nxt_loaded) = self.worst_pair
        return (
            f"worst |P_hat - P| = {self.worst_gap:.4f} at {cell} {'loaded' if loaded else 'empty'} --{action}--> "
            f"{nxt} {'loaded' if nxt_loaded else 'empty'}; worst |mean reward - R| = {self.worst_reward_gap:.4f}; "
            f">= {self.min_samples} samples per (state, action), {self.steps} env steps, {self.resets} resets, "
            f"{self.seconds:.1f} s"
        )


def sample_transitions(wmdp: WarehouseMDP, samples: int = 2000, seed: int = 0, progress: bool = False) -> EmpiricalTransitions:
    """Drive one robot in ``warehouse_v0`` until every (state, action) has ``samples`` outcomes.

    The env is the config's (same plan, slip, rewards and physics) with one robot, no
    time limit to speak of, and no range-finder rays or neighbour features (observations
    only; the dynamics do not read them). The robot's state is read from
    ``env.robot_cells`` / ``env.loaded`` after every step.
    """
    from envs import warehouse_v0

    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ValueError(f"samples: must be a positive integer, got {samples!r}")
    cfg = dataclasses.replace(wmdp.config, n_robots=1, n_rays=0, n_neighbours=0, max_cycles=10**9, render_mode=None)
    env = warehouse_v0.parallel_env(**{f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)})
    agent = env.possible_agents[0]
    mdp = wmdp.mdp
    S, A = mdp.shape
    intended = _intended_successors(wmdp)
    remaining = np.full((S, A), samples, dtype=np.int64)
    counts = np.zeros((S * A, S), dtype=np.int64)
    reward_sum = np.zeros((S, A))
    reward_sq = np.zeros((S, A))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=S * A * samples, desc="sampling transitions", unit="sample", mininterval=0.5)
    started = time.perf_counter()

    def reset_to(state: int) -> int:
        cell, loaded = wmdp.label(state)
        env.reset(seed=None, options={"start_cells": [cell], "loaded": [loaded]})
        return state

    env.reset(seed=seed, options={"start_cells": [wmdp.label(wmdp.start_state)[0]], "loaded": [False]})
    current = wmdp.start_state
    steps = resets = 0
    distance = None
    while True:
        if remaining[current].any():
            action = int(np.argmax(remaining[current]))
        else:
            if distance is None:
                todo = remaining.any(axis=1)
                if not todo.any():
                    break
                distance = _distance_to(todo, intended)
            if distance[current] < 0:  # no walk leads to the unfinished states: start there
                current = reset_to(int(np.flatnonzero(remaining.any(axis=1))[0]))
                resets += 1
                continue
            nxt = distance[intended[current]]
            action = int(np.argmin(np.where(nxt < 0, np.iinfo(np.int64).max, nxt)))
        _, rewards, _, _, _ = env.step({agent: action})
        cell, loaded = env.robot_cells[0], env.loaded[0]
        new = 2 * wmdp.cell_index[cell] + int(loaded)
        counts[current * A + action, new] += 1
        r = rewards[agent]
        reward_sum[current, action] += r
        reward_sq[current, action] += r * r
        if remaining[current, action] > 0:
            remaining[current, action] -= 1
            if bar is not None:
                bar.update(1)
            if remaining[current, action] == 0 and not remaining[current].any():
                distance = None  # a state is done: the targets changed
        steps += 1
        current = new
    if bar is not None:
        bar.close()
    env.close()
    return EmpiricalTransitions(counts, reward_sum, reward_sq, steps, resets, time.perf_counter() - started)


def _intended_successors(wmdp: WarehouseMDP) -> np.ndarray:
    """(S, A): the state each action leads to when it is executed as intended."""
    S, A = wmdp.mdp.shape
    out = np.zeros((S, A), dtype=np.int64)
    plan = wmdp.plan
    for s in range(S):
        cell, loaded = wmdp.label(s)
        for action in motion.Action:
            nxt = motion.successor(plan, cell, action)
            entered = nxt != cell
            picks = entered and not loaded and plan.char(nxt) == PICKUP
            delivers = entered and loaded and plan.char(nxt) == DROP
            out[s, int(action)] = wmdp.state(nxt, (loaded or picks) and not delivers)
    return out


def _distance_to(targets: np.ndarray, successors: np.ndarray) -> np.ndarray:
    """Fewest intended moves from each state to a target state (-1 where none leads there)."""
    S = successors.shape[0]
    predecessors: list[list[int]] = [[] for _ in range(S)]
    for s in range(S):
        for t in set(successors[s].tolist()):
            predecessors[t].append(s)
    distance = np.full(S, -1, dtype=np.int64)
    queue = deque(int(t) for t in np.flatnonzero(targets))
    distance[list(queue)] = 0
    while queue:
        t = queue.popleft()
        for s in predecessors[t]:
            if distance[s] < 0:
                distance[s] = distance[t] + 1
                queue.append(s)
    return distance


# --- the delivery rate: the warehouse's real objective (average reward) -------------------------


def delivery_rate_mdp(wmdp: WarehouseMDP) -> MDP:
    """The same dynamics with reward = the probability of a delivery this step (nothing else).

    Its optimal average reward (gain) is the best long-run deliveries per step, so
    ``1 / gain`` is the shortest achievable expected delivery cycle."""
    mdp = wmdp.mdp
    S, A = mdp.shape
    P = mdp.P.tocoo()
    delivering = ((P.row // A) % 2 == 1) & (P.col % 2 == 0)  # a loaded state to an empty one
    R = np.bincount(P.row[delivering], weights=P.data[delivering], minlength=S * A).reshape(S, A)
    return MDP(mdp.P, R, mdp.gamma, state_labels=mdp.state_labels, action_labels=mdp.action_labels)


@dataclass(frozen=True, eq=False)
class BestCycle:
    """The average-reward optimum of the delivery rate (relative value iteration).

    cycle: the shortest achievable expected steps per delivery, ``1 / gain``; cycle_range:
    the proved interval around it; result: the solver's result (gain, bias, policy)."""

    cycle: float
    cycle_range: tuple[float, float]
    result: object


def best_delivery_cycle(wmdp: WarehouseMDP, tol: float = 1e-12) -> BestCycle:
    """The shortest expected delivery cycle any policy achieves, proved to ``tol`` in deliveries per step."""
    from marl.mdp import relative_value_iteration

    result = relative_value_iteration(delivery_rate_mdp(wmdp), tol=tol)
    g, b = result.gain, result.error_bound
    return BestCycle(1.0 / g, (1.0 / (g + b), 1.0 / (g - b) if g > b else float("inf")), result)
