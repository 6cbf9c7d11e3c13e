"""How the ``marl`` command reads and judges ``warehouse_v0`` episodes (the registry's ``report``).

Figures per evaluated policy: deliveries per episode, mean delivery time (steps from
pickup to delivery), collisions per 1,000 env steps, mean return per robot, next to
random play and the *upper reference*: robots x the single-robot value-iteration
optimum (:func:`envs.warehouse.mdp.upper_reference`), which ignores congestion. The
batch task adds makespans (mean and standard error over the finished batches) against
the batch reference (:func:`envs.warehouse.mdp.batch_reference`). Each row's traffic
(occupancy and collisions per cell) is recorded by :func:`traffic_recorder`.
"""

from __future__ import annotations

import numpy as np

from envs.warehouse.mdp import batch_reference, upper_reference
from marl.evaluate import markdown_table
from envs.warehouse import drawing
from marl.heatmap import TrafficRecorder

#: The headline figure of an episode: (key, axis label).
HEADLINE = ("deliveries", "deliveries / episode")


def headline(final_infos: list[dict]) -> float:
    """Parts the whole fleet delivered in the episode."""
    return float(sum(info["deliveries"] for info in final_infos))


def matchups(trained, trained_name: str, random, env) -> dict:
    """The trained fleet and random play (baseline planners come from the policy registry)."""
    return {trained_name: trained, "random": random}


def summarise(records: list[dict]) -> dict:
    """Means over the episodes; with the batch task also the makespans (over the finished batches).

    worst_delivery_time: the mean over episodes of each one's longest delivery; batches_finished:
    the share of episodes that delivered the whole batch before ``max_cycles``; makespan_se: the
    standard error of the mean makespan (None with fewer than two finished batches).
    """
    times = [r["mean_delivery_time"] for r in records if r["mean_delivery_time"] is not None]
    worst = [r["worst_delivery_time"] for r in records if r.get("worst_delivery_time") is not None]
    steps = sum(r["steps"] for r in records)
    deliveries = np.array([r["deliveries"] for r in records], dtype=float)
    out = {
        "episodes": len(records),
        "deliveries_per_episode": float(deliveries.mean()),
        "deliveries_per_episode_std": float(deliveries.std(ddof=1)) if len(records) > 1 else 0.0,
        "mean_delivery_time": float(np.mean(times)) if times else None,
        "worst_delivery_time": float(np.mean(worst)) if worst else None,
        "collisions_per_1000_steps": 1000.0 * sum(r["collisions"] for r in records) / max(steps, 1),
        "return_per_agent": float(np.mean([r["return_per_agent"] for r in records])),
    }
    if "makespan" in records[0]:
        spans = np.array([r["makespan"] for r in records if r["makespan"] is not None], dtype=float)
        out["batches_finished"] = len(spans) / len(records)
        out["makespan"] = float(spans.mean()) if len(spans) else None
        out["makespan_se"] = float(spans.std(ddof=1) / np.sqrt(len(spans))) if len(spans) > 1 else None
    return out


def references(env_kwargs: dict) -> dict:
    """The upper reference of the env, and the batch reference for the batch task (none for
    continuous actions: the MDP has grid moves)."""
    if env_kwargs.get("continuous", False):
        return {"upper_reference": None}
    out = {"upper_reference": upper_reference(env_kwargs)}
    if env_kwargs.get("task") == "batch":
        out["batch_reference"] = batch_reference(env_kwargs)
    return out


def table(rows: dict[str, dict], references: dict) -> str:
    """The continuing task's table, or the batch task's when the rows carry makespans."""
    if rows and "makespan" in next(iter(rows.values())):
        return batch_table(rows, references.get("batch_reference"))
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


def batch_table(rows: dict[str, dict], reference: dict | None) -> str:
    """The batch task's table: makespan +- its standard error, finished share, delivery times, collisions."""
    header = ["policy", "makespan (steps)", "batches finished", "mean / worst delivery time (steps)", "collisions / 1,000 steps"]

    def span(s):
        if s.get("makespan") is None:
            return None
        return f"{s['makespan']:,.1f} ± {s['makespan_se']:,.1f}" if s.get("makespan_se") is not None else f"{s['makespan']:,.1f}"

    def times(s):
        if s["mean_delivery_time"] is None:
            return None
        return f"{s['mean_delivery_time']:.1f} / {s['worst_delivery_time']:.1f}"

    table = [[name, span(s), f"{100 * s['batches_finished']:.0f}%", times(s), s["collisions_per_1000_steps"]] for name, s in rows.items()]
    if reference:
        table.append([f"reference ({reference['n_parts']} parts / robots x single-robot cycle)", f"{reference['makespan']:,.1f}", None, None, None])
    return markdown_table(header, table)


def traffic_recorder(env) -> TrafficRecorder:
    """Counts where the robots of ``env`` stand and collide, step by step (:mod:`marl.heatmap`)."""
    return TrafficRecorder(env.plan, outlines=drawing.STATION_OUTLINES)


def curve_references(evaluation: dict) -> dict[str, float]:
    """Random play and the upper reference as lines on the learning curve."""
    label = HEADLINE[1]
    lines = {f"{label}: random": evaluation["rows"]["random"]["deliveries_per_episode"]}
    if evaluation.get("upper_reference"):
        lines[f"{label}: upper reference"] = evaluation["upper_reference"]["deliveries_per_episode"]
    return lines
