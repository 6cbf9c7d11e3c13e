"""Evaluating policies on any env: seeded episodes, team match-ups, markdown tables.

What the figures of an episode *mean* is each env's own business (its ``report``
module, e.g. :mod:`envs.warehouse.report`); this module only plays the episodes
(:func:`run_episodes`), lets different policies play different agents
(:class:`TeamPolicy`) and formats tables (:func:`markdown_table`). It is duck-typed:
anything with ``act(observations, deterministic)`` is a policy here.
"""

from __future__ import annotations

from collections.abc import Callable

from marl.progress import tqdm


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


def run_episodes(
    policy, env_fn: Callable, episodes: int, seed: int = 0, deterministic: bool = True, desc: str | None = None, recorder=None
) -> list[dict]:
    """Play ``episodes`` seeded episodes; one record per episode (final infos, KPIs, return per agent).

    ``policy`` is a policy, or a function ``env -> policy`` for policies that read
    the state of the env they act in (the value-iteration planner). ``recorder``
    (e.g. a :class:`marl.heatmap.TrafficRecorder`) gets ``begin(infos)`` after each
    reset and ``record(infos)`` after each step.
    """
    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes: must be a positive integer, got {episodes!r}")
    env = env_fn()
    if isinstance(policy, type) or not hasattr(policy, "act"):
        policy = policy(env)
    records = []
    for k in tqdm(range(episodes), desc=desc or "evaluating", unit="episode", leave=False, disable=desc is None):
        observations, infos = env.reset(seed=seed + k)
        if recorder is not None:
            recorder.begin(infos)
        total, steps = 0.0, 0
        while env.agents:
            actions = policy.act(observations, deterministic=deterministic)
            observations, rewards, _, _, infos = env.step(actions)
            total += sum(rewards.values()) / len(rewards)
            steps += 1
            if recorder is not None:
                recorder.record(infos)
        record = {"return_per_agent": total, "steps": steps, "final_infos": infos}
        if hasattr(env, "kpis"):
            record.update(env.kpis())
        records.append(record)
    env.close()
    return records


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
