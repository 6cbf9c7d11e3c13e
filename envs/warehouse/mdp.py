"""The single-robot warehouse as an exact MDP: the env's own transition table (as frozen_lake owns its P).

:func:`extract` turns a ``warehouse_v0`` configuration into an :class:`marl.mdp.MDP`
over states ``(cell, loaded)``: every free cell of the floor plan, empty or carrying a
part. Actions are the env's five (stay, north, south, west, east). Transitions come
from the shared motion model (:func:`marl.motion.direction_distribution` and
:func:`marl.motion.successor`) and the station rule of :mod:`envs.warehouse.stations`,
so the MDP and the simulator cannot drift apart. Expected rewards are the env's, per step:

* ``living_penalty`` always;
* ``delivery_reward`` when a loaded robot *enters* a Makeup (``M``) cell (an empty robot
  entering a Cutting (``C``) cell picks up; staying on a station does nothing);
* ``collision_penalty`` when the executed direction is blocked by a wall or the plan's
  edge (a lone robot's blocked move begins exactly one collision; "stay" never collides);
* the opt-in potential-based ``shaping`` term, if the config turns it on.

The warehouse never terminates, so the MDP is discounted (``gamma < 1``).

:func:`delivery_cycle` turns a policy into the expected number of steps between
deliveries; :func:`upper_reference` is the fleet's yardstick: robots x the deliveries of
the single-robot optimum in an episode, which ignores congestion. The check against the
physics simulator is :mod:`envs.warehouse.mdp_check`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import breadth_first_order

from envs.warehouse.config import WarehouseConfig
from envs.warehouse.stations import after_move, delivery_potential
from marl import motion
from envs.warehouse.layouts import ROBOT_SPAWN
from marl.floorplan import Cell, FloorPlan
from marl.mdp import MDP, reaching, relative_value_iteration, value_iteration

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
    config: WarehouseConfig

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

    @staticmethod
    def delivers(states: np.ndarray, next_states: np.ndarray) -> np.ndarray:
        """Bool per transition: a part is delivered, i.e. the robot goes from a loaded state to
        an empty one (the only way a robot becomes empty)."""
        return (states % 2 == 1) & (next_states % 2 == 0)

    def delivering(self, P: sp.coo_array) -> np.ndarray:
        """Bool mask of the entries of a (S, S) transition matrix that deliver a part."""
        return self.delivers(P.row, P.col)

    def grids(self, values) -> tuple[np.ndarray, np.ndarray]:
        """``values[state]`` laid out on the plan: (empty, loaded) arrays of shape (H, W), NaN on walls."""
        values = np.asarray(values, dtype=np.float64)
        out = np.full((2, self.plan.height, self.plan.width), np.nan)
        rows, cols = np.array(self.cells).T
        out[0, rows, cols] = values[0::2]
        out[1, rows, cols] = values[1::2]
        return out[0], out[1]


def _warehouse_config(config=None, **kwargs) -> WarehouseConfig:
    if config is None:
        return WarehouseConfig(**{"n_robots": 1, **kwargs})
    if kwargs:
        return dataclasses.replace(config, **kwargs)
    return config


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
    phi = delivery_potential(plan)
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
                    new_load, delivers = after_move(plan, cell, loaded, nxt)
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
    delivering = wmdp.delivering(P_pi)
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


# --- the fleet's yardstick -----------------------------------------------------------------------


def upper_reference(env_kwargs: dict, gamma: float = DEFAULT_GAMMA) -> dict:
    """robots x the single-robot optimum: what a congestion-free fleet of VI-optimal robots delivers.

    Exact, from the extracted single-robot MDP: solve it by value iteration,
    then push the start state's distribution through the optimal policy's
    chain for ``max_cycles`` steps, summing the probability of a delivery at
    each step. Other robots are ignored (no congestion), so a real fleet should
    not beat it; the policy is gamma-discounted optimal, within a fraction of a
    percent of the exact finite-horizon maximum (10.10 vs 10.12 per robot on
    garment), and an evaluation over a few episodes carries noise of its own.
    """
    kwargs = {k: v for k, v in env_kwargs.items() if k not in ("n_robots", "render_mode")}
    wmdp = extract(gamma=gamma, **kwargs)
    solution = value_iteration(wmdp.mdp, tol=1e-6)
    P_pi = wmdp.mdp.policy_matrix(solution.policy).tocoo()
    delivering = wmdp.delivering(P_pi)
    p_deliver = np.bincount(P_pi.row[delivering], weights=P_pi.data[delivering], minlength=wmdp.mdp.n_states)
    P_t = P_pi.tocsr().T.tocsr()
    dist = np.zeros(wmdp.mdp.n_states)
    dist[wmdp.start_state] = 1.0
    expected = 0.0
    for _ in range(int(wmdp.config.max_cycles)):
        expected += float(dist @ p_deliver)
        dist = P_t @ dist
    cycle = delivery_cycle(wmdp, solution.policy)
    n = int(env_kwargs.get("n_robots", WarehouseConfig.n_robots))
    return {
        "deliveries_per_episode": n * expected,
        "single_robot_deliveries_per_episode": expected,
        "single_robot_cycle_steps": cycle.cycle,
        "single_robot_first_delivery_steps": cycle.first_delivery,
        "mean_delivery_time": None,
        "gamma": gamma,
    }


def batch_reference(env_kwargs: dict, gamma: float = DEFAULT_GAMMA) -> dict:
    """The batch task's reference makespan: n_parts / robots x the exact single-robot expected cycle.

    The batch analogue of :func:`upper_reference`: robots that never meet, each delivering
    its share of the batch at the single-robot optimum's long-run rate (:func:`delivery_cycle`).
    It ignores congestion and how far the spawn cells lie from the stations, so it is a
    yardstick, not a bound.
    """
    upper = upper_reference(env_kwargs, gamma)
    n, parts = int(env_kwargs.get("n_robots", WarehouseConfig.n_robots)), int(env_kwargs["n_parts"])
    return {
        "makespan": parts / n * upper["single_robot_cycle_steps"],
        "n_parts": parts,
        "single_robot_cycle_steps": upper["single_robot_cycle_steps"],
        "single_robot_first_delivery_steps": upper["single_robot_first_delivery_steps"],
        "gamma": gamma,
    }


# --- the delivery rate: the warehouse's real objective (average reward) -------------------------


def delivery_rate_mdp(wmdp: WarehouseMDP) -> MDP:
    """The same dynamics with reward = the probability of a delivery this step (nothing else).

    Its optimal average reward (gain) is the best long-run deliveries per step, so
    ``1 / gain`` is the shortest achievable expected delivery cycle."""
    mdp = wmdp.mdp
    S, A = mdp.shape
    P = mdp.P.tocoo()
    delivering = wmdp.delivers(P.row // A, P.col)  # rows are (state, action) pairs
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
    result = relative_value_iteration(delivery_rate_mdp(wmdp), tol=tol)
    g, b = result.gain, result.error_bound
    return BestCycle(1.0 / g, (1.0 / (g + b), 1.0 / (g - b) if g > b else float("inf")), result)
