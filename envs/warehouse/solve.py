"""``solve``: the one-robot warehouse solved exactly, the hook behind ``marl solve warehouse``.

:func:`solve` extracts the single-robot MDP of ``warehouse_v0`` (:mod:`envs.warehouse.mdp`),
solves it by value or policy iteration, and returns what a user reads: V(start), the
optimal expected delivery cycle, the average-reward optimum (the shortest achievable
cycle), optionally a check against the physics simulator, and the value map (empty and
loaded) written as a PNG. The library speaks parameters; the CLI's flags map onto them
(:data:`OPTIONS`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from envs.warehouse import drawing
from envs.warehouse import mdp as extract
from envs.warehouse.mdp_check import sample_transitions
from marl.mdp import policy_iteration, value_iteration
from marl.floorplan import layout_argument
from marl.options import Option
from marl.valuemap import Panel, save_value_map
from marl.validation import check_integer_at_least

METHODS = {"vi": "value iteration", "pi": "policy iteration"}

#: The parameters ``marl solve warehouse`` offers as flags (their defaults are :func:`solve`'s).
OPTIONS = (
    Option("--layout", "layout", "warehouse layout: a built-in name or a floor-plan file", parse=layout_argument, default="garment"),
    Option("--gamma", "gamma", "warehouse discount in [0, 1)", default=extract.DEFAULT_GAMMA),
    Option("--slip", "slip", "warehouse slip to each side (default: the env's)", parse=float, default=None),
    Option("--no-plot", "no_plot", "warehouse: do not write the value map", default=False),
    Option("--check", "check", "warehouse: sample every (state, action) N times in the simulator", default=0),
)


@dataclass
class Solution:
    """What :func:`solve` found: ``json`` (the machine-readable result) and ``text`` (the lines a person reads)."""

    json: dict
    text: list[str]


def solve(layout="garment", gamma: float = extract.DEFAULT_GAMMA, slip: float | None = None, method: str = "vi",
          tol: float = 1e-10, check: int = 0, plot: str | os.PathLike | None = None, no_plot: bool = False,
          plot_folder: str | os.PathLike = "runs/solve", progress: bool = True) -> Solution:  # fmt: skip
    """Solve the one-robot MDP of ``layout`` (a built-in name, plan text or rows).

    plot: where the value map goes (default ``plot_folder/warehouse_LAYOUT_values.png``);
    ``no_plot``: write none. check: samples of every (state, action) in the simulator
    (0: no check). progress: a progress bar while checking."""
    if method not in METHODS:
        raise ValueError(f"method: must be one of {list(METHODS)}, got {method!r}")
    check_integer_at_least("check", check, 0)
    kwargs = {"layout": layout} if slip is None else {"layout": layout, "slip": slip}
    wmdp = extract.extract(gamma=gamma, **kwargs)
    mdp = wmdp.mdp
    result = value_iteration(mdp, tol=tol) if method == "vi" else policy_iteration(mdp)
    cycle = extract.delivery_cycle(wmdp, result.policy)
    (start_cell, _), step_s = wmdp.label(wmdp.start_state), wmdp.config.step_seconds
    names = list(extract.ACTION_NAMES)
    empty_v, loaded_v = wmdp.grids(result.V)
    empty_a, loaded_a = (
        [[None if np.isnan(g[r, c]) else names[int(a[r, c])] for c in range(g.shape[1])] for r in range(g.shape[0])]
        for g, a in zip((empty_v, loaded_v), wmdp.grids(result.policy))
    )
    plot = None if no_plot else str(plot or Path(plot_folder) / f"warehouse_{wmdp.plan.name}_values.png")
    if plot:
        outlines = drawing.STATION_OUTLINES
        save_value_map(plot, [
            Panel(f"{wmdp.plan.name}: V* of an empty robot (heading for Cutting)", wmdp.plan, empty_v, empty_a, outlines=outlines),
            Panel(f"{wmdp.plan.name}: V* of a loaded robot (heading for Makeup)", wmdp.plan, loaded_v, loaded_a, outlines=outlines),
        ], scale=44, bar_label=f"V*: expected discounted return (gamma {gamma:g}) from the cell")  # fmt: skip
    best = extract.best_delivery_cycle(wmdp)
    checked = sample_transitions(wmdp, samples=check, seed=0, progress=progress).compare(wmdp) if check else None
    out = {
        "layout": wmdp.plan.name,
        "gamma": gamma,
        "slip": wmdp.config.slip,
        "method": method,
        "iterations": result.iterations,
        "error_bound": result.error_bound,
        "n_states": mdp.n_states,
        "start": list(start_cell),
        "v_start": float(result.V[wmdp.start_state]),
        "cycle_steps": cycle.cycle,
        "first_delivery_steps": cycle.first_delivery,
        "values": {"empty": _nulls(empty_v), "loaded": _nulls(loaded_v)},
        "policy": {"empty": empty_a, "loaded": loaded_a},
        "plot": plot,
        "q": _q_tables(wmdp, result.Q),
        "average_reward": _average_reward_json(best, cycle),
    }
    if checked is not None:
        out["check"] = {"samples": checked.min_samples, "worst_gap": checked.worst_gap, "worst_reward_gap": checked.worst_reward_gap}
    text = [
        f"warehouse {wmdp.plan.name!r}, one robot: {mdp.n_states} states ({len(wmdp.cells)} cells x empty/loaded) x "
        f"{mdp.n_actions} actions; slip {wmdp.config.slip:g}, gamma {gamma:g}",
        f"solved by {METHODS[method]} in {result.iterations} {'sweeps' if method == 'vi' else 'policy evaluations'}; "
        f"max|V - V*| <= {result.error_bound:.1e}",
        f"V*(start {start_cell}, empty) = {result.V[wmdp.start_state]:.4f}",
        f"optimal expected delivery cycle: {cycle.cycle:.2f} steps ({cycle.cycle * step_s:.2f} s simulated, "
        f"{cycle.deliveries_per_100_steps:.2f} deliveries per 100 steps)",
        f"expected steps from the start to the first delivery: {cycle.first_delivery:.2f}",
        _average_reward_line(best, cycle),
    ]
    if checked is not None:
        text.append(f"simulator check: {checked.summary()}")
    if plot:
        text.append(f"value map written to {plot}")
    return Solution(out, text)


def _nulls(grid: np.ndarray) -> list[list]:
    return [[None if np.isnan(v) else float(v) for v in row] for row in grid]


def _q_tables(wmdp, Q: np.ndarray) -> dict:
    """Q per cell as {action: value}, for an empty and for a loaded robot (null on walls)."""
    names = list(wmdp.mdp.action_labels)
    out = {}
    for loaded, key in ((False, "empty"), (True, "loaded")):
        table = [[None] * wmdp.plan.width for _ in range(wmdp.plan.height)]
        for cell in wmdp.cells:
            table[cell[0]][cell[1]] = {name: (float(q) if np.isfinite(q) else None) for name, q in zip(names, Q[wmdp.state(cell, loaded)])}
        out[key] = table
    return out


def _average_reward_json(best, cycle) -> dict:
    return {
        "objective": "deliveries per step (relative value iteration)",
        "best_cycle_steps": best.cycle,
        "best_cycle_range": list(best.cycle_range),
        "gain_deliveries_per_step": best.result.gain,
        "discounted_policy_cycle_steps": cycle.cycle,
    }


def _average_reward_line(best, cycle) -> str:
    lo, hi = best.cycle_range
    return (f"average-reward optimum (relative value iteration on the delivery rate): best expected cycle "
            f"{best.cycle:.3f} steps (proved to +-{max(hi - best.cycle, best.cycle - lo):.0e}); the discounted policy above: "
            f"{cycle.cycle:.3f} steps")
