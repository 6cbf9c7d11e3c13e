"""The empirical check of the warehouse MDP against the physics: sample every (state, action) in the simulator.

:func:`sample_transitions` measures in ``warehouse_v0`` the probabilities that
:func:`envs.warehouse.mdp.extract` computes from the shared motion model: it drives one robot
through every (state, action) pair at least ``samples`` times and counts where it lands.
It continues episodes instead of resetting for every sample (real physics throughout,
velocity carried over as in normal use), choosing at each step the current state's
least-sampled action, or heading for the nearest state that still needs samples, and
resets only into states that no walk reaches (an empty robot on a Cutting cell, a loaded
one on a Makeup cell). :meth:`EmpiricalTransitions.compare` gives the worst gaps.
"""

from __future__ import annotations

import dataclasses
import time
from collections import deque
from dataclasses import dataclass

import numpy as np
from marl.progress import tqdm

from envs.warehouse.mdp import ACTION_NAMES, WarehouseMDP
from envs.warehouse.stations import after_move
from envs.warehouse.warehouse import WarehouseEnv
from marl import motion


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
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ValueError(f"samples: must be a positive integer, got {samples!r}")
    cfg = dataclasses.replace(wmdp.config, n_robots=1, n_rays=0, n_neighbours=0, max_cycles=10**9, render_mode=None)
    env = WarehouseEnv(**{f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)})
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
            out[s, int(action)] = wmdp.state(nxt, after_move(plan, cell, loaded, nxt)[0])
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
