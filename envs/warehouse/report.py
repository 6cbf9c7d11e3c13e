"""How the ``marl`` command reads and judges ``warehouse_v0`` episodes (the registry's ``report``).

Figures per evaluated policy: deliveries per episode, mean delivery time (steps from
pickup to delivery), collisions per 1,000 env steps, mean return per robot, next to
random play and the *upper reference*: robots x the single-robot value-iteration
optimum (:func:`envs.warehouse.mdp.upper_reference`), which ignores congestion.
"""

from __future__ import annotations

import numpy as np

from envs.warehouse.mdp import upper_reference
from marl.evaluate import markdown_table

#: The headline figure of an episode: (key, axis label).
HEADLINE = ("deliveries", "deliveries / episode")


def headline(final_infos: list[dict]) -> float:
    """Parts the whole fleet delivered in the episode."""
    return float(sum(info["deliveries"] for info in final_infos))


def matchups(trained, trained_name: str, random, env) -> dict:
    """The trained fleet and random play (baseline planners come from the policy registry)."""
    return {trained_name: trained, "random": random}


def summarise(records: list[dict]) -> dict:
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


def references(env_kwargs: dict) -> dict:
    """The upper reference of the env (none for continuous actions: the MDP has grid moves)."""
    if env_kwargs.get("continuous", False):
        return {"upper_reference": None}
    return {"upper_reference": upper_reference(env_kwargs)}


def table(rows: dict[str, dict], references: dict) -> str:
    header = ["policy", "deliveries / episode", "% of upper reference", "mean delivery time (steps)", "collisions / 1,000 steps"]
    reference = references.get("upper_reference")
    ref = reference["deliveries_per_episode"] if reference else None
    table = []
    for name, s in rows.items():
        share = 100.0 * s["deliveries_per_episode"] / ref if ref else None
        table.append([name, s["deliveries_per_episode"], share, s["mean_delivery_time"], s["collisions_per_1000_steps"]])
    if reference:
        table.append(["upper reference (robots x single-robot optimum)", ref, 100.0, reference["mean_delivery_time"], None])
    return markdown_table(header, table)


def curve_references(evaluation: dict) -> dict[str, float]:
    """Random play and the upper reference as lines on the learning curve."""
    label = HEADLINE[1]
    lines = {f"{label}: random": evaluation["rows"]["random"]["deliveries_per_episode"]}
    if evaluation.get("upper_reference"):
        lines[f"{label}: upper reference"] = evaluation["upper_reference"]["deliveries_per_episode"]
    return lines
