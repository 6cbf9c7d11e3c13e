"""Evaluate policies on an env: seeded episodes, per-env summary figures, the evaluation table.

Warehouse figures: deliveries per episode, mean delivery time (steps from
pickup to delivery), collisions per 1,000 env steps, mean return per robot,
next to the random policy and the *upper reference*: robots x the
single-robot value-iteration optimum, which ignores congestion.

Hide-and-seek figures: the hidden fraction of the play phase, box movement
during preparation, grabs and locks per team: from the env's final infos.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from tqdm import tqdm


class TeamPolicy:
    """Acts with a different policy per group of agents (e.g. trained hiders vs random seekers)."""

    def __init__(self, assignments: dict[str, object]):
        self.assignments = assignments

    def act(self, observations, deterministic: bool = True):
        actions = {}
        groups: dict[int, tuple[object, dict]] = {}
        for agent, obs in observations.items():
            policy = self.assignments[agent]
            groups.setdefault(id(policy), (policy, {}))[1][agent] = obs
        for policy, group in groups.values():
            actions.update(policy.act(group, deterministic=deterministic))
        return actions


def run_episodes(policy, env_fn: Callable, episodes: int, seed: int = 0, deterministic: bool = True, desc: str | None = None) -> list[dict]:
    """Play ``episodes`` seeded episodes; one record per episode (final infos, KPIs, return per agent).

    ``policy`` is a policy, or a function ``env -> policy`` for policies that read
    the state of the env they act in (the value-iteration planner).
    """
    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes: must be a positive integer, got {episodes!r}")
    env = env_fn()
    if isinstance(policy, type) or not hasattr(policy, "act"):
        policy = policy(env)
    records = []
    for k in tqdm(range(episodes), desc=desc or "evaluating", unit="episode", leave=False, disable=desc is None):
        observations, infos = env.reset(seed=seed + k)
        total, steps = 0.0, 0
        while env.agents:
            actions = policy.act(observations, deterministic=deterministic)
            observations, rewards, _, _, infos = env.step(actions)
            total += sum(rewards.values()) / len(rewards)
            steps += 1
        record = {"return_per_agent": total, "steps": steps, "final_infos": infos}
        if hasattr(env, "kpis"):
            record.update(env.kpis())
        records.append(record)
    env.close()
    return records


def summarise_warehouse(records: list[dict]) -> dict:
    times = [r["mean_delivery_time"] for r in records if r["mean_delivery_time"] is not None]
    steps = sum(r["steps"] for r in records)
    deliveries = np.array([r["deliveries"] for r in records], dtype=float)
    return {
        "episodes": len(records),
        "deliveries_per_episode": float(deliveries.mean()),
        "deliveries_per_episode_std": float(deliveries.std(ddof=1)) if len(records) > 1 else 0.0,
        "mean_delivery_time": float(np.mean(times)) if times else None,
        "collisions_per_1000_steps": 1000.0 * sum(r["collisions"] for r in records) / max(steps, 1),
        "return_per_agent": float(np.mean([r["return_per_agent"] for r in records])),
    }


def summarise_hide_and_seek(records: list[dict]) -> dict:
    def team_total(key: str, team: str) -> float:
        return float(np.mean([next(iter(r["final_infos"].values()))[key][team] for r in records]))

    first = [next(iter(r["final_infos"].values())) for r in records]
    return {
        "episodes": len(records),
        "hidden_fraction": float(np.mean([f["hidden_fraction"] for f in first])),
        "box_movement_prep": float(np.mean([f["box_movement_prep"] for f in first])),
        "grabs_hider": team_total("grabs", "hider"),
        "grabs_seeker": team_total("grabs", "seeker"),
        "locks_hider": team_total("locks", "hider"),
        "locks_seeker": team_total("locks", "seeker"),
    }


SUMMARIES = {"warehouse": summarise_warehouse, "hide_and_seek": summarise_hide_and_seek}


def warehouse_upper_reference(env_kwargs: dict, gamma: float = 0.99) -> dict:
    """robots x the single-robot optimum: what a congestion-free fleet of VI-optimal robots delivers.

    Exact, from the extracted single-robot MDP: solve it by value iteration,
    then push the start state's distribution through the optimal policy's
    chain for ``max_cycles`` steps, summing the probability of a delivery at
    each step. Other robots are ignored (no congestion), so a real fleet should
    not beat it; the policy is gamma-discounted optimal, within a fraction of a
    percent of the exact finite-horizon maximum (10.10 vs 10.12 per robot on
    garment), and an evaluation over a few episodes carries noise of its own.
    """
    from marl import extract
    from marl.mdp import value_iteration

    kwargs = {k: v for k, v in env_kwargs.items() if k not in ("n_robots", "render_mode")}
    wmdp = extract.extract(gamma=gamma, **kwargs)
    solution = value_iteration(wmdp.mdp, tol=1e-6)
    P_pi = wmdp.mdp.policy_matrix(solution.policy).tocoo()
    # A delivery is a step from a loaded state (odd index) to an empty one (even index).
    delivering = (P_pi.row % 2 == 1) & (P_pi.col % 2 == 0)
    p_deliver = np.bincount(P_pi.row[delivering], weights=P_pi.data[delivering], minlength=wmdp.mdp.n_states)
    P_t = P_pi.tocsr().T.tocsr()
    dist = np.zeros(wmdp.mdp.n_states)
    dist[wmdp.start_state] = 1.0
    expected = 0.0
    for _ in range(int(wmdp.config.max_cycles)):
        expected += float(dist @ p_deliver)
        dist = P_t @ dist
    cycle = extract.delivery_cycle(wmdp, solution.policy)
    n = int(env_kwargs.get("n_robots", 4))
    return {
        "deliveries_per_episode": n * expected,
        "single_robot_deliveries_per_episode": expected,
        "single_robot_cycle_steps": cycle.cycle,
        "single_robot_first_delivery_steps": cycle.first_delivery,
        "mean_delivery_time": None,
        "gamma": gamma,
    }


def markdown_table(header: list[str], rows: list[list]) -> str:
    def cell(v):
        if v is None:
            return "-"
        if isinstance(v, float):
            return f"{v:,.2f}"
        return str(v)

    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def warehouse_table(rows: dict[str, dict], reference: dict | None) -> str:
    header = ["policy", "deliveries / episode", "% of upper reference", "mean delivery time (steps)", "collisions / 1,000 steps"]
    ref = reference["deliveries_per_episode"] if reference else None
    table = []
    for name, s in rows.items():
        share = 100.0 * s["deliveries_per_episode"] / ref if ref else None
        table.append([name, s["deliveries_per_episode"], share, s["mean_delivery_time"], s["collisions_per_1000_steps"]])
    if reference:
        table.append(["upper reference (robots x single-robot optimum)", ref, 100.0, reference["mean_delivery_time"], None])
    return markdown_table(header, table)


def hide_and_seek_table(rows: dict[str, dict]) -> str:
    header = ["hiders vs seekers", "hidden fraction", "box movement in prep (m)", "grabs H/S", "locks H/S"]
    table = [
        [name, s["hidden_fraction"], s["box_movement_prep"], f"{s['grabs_hider']:.1f}/{s['grabs_seeker']:.1f}", f"{s['locks_hider']:.1f}/{s['locks_seeker']:.1f}"]
        for name, s in rows.items()
    ]
    return markdown_table(header, table)
