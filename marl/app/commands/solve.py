"""``marl solve``: solve a grid world or the single-robot warehouse exactly.

``marl solve SPEC.toml|NAME [--method vi|pi] [--json] [--plot FILE.png]`` loads a grid
world (a TOML spec, or the name of a shipped example: ``classic``, ``pit``,
``two_exits``), solves it and prints the value table and the policy as arrows; ``--json``
prints ``{"values": [[...]], "policy": [[...]], "iterations": N, "method": ...}``
instead (``null`` for walls; a terminal shows its own value and a ``null`` action).

``marl solve warehouse [--layout garment] [--gamma 0.99] [--plot FILE.png]`` extracts
the one-robot MDP of ``warehouse_v0``, solves it, prints V(start) and the optimal
expected delivery cycle, and writes the value map (empty and loaded) as a PNG;
``--check N`` also samples every (state, action) N times in the physics simulator and
prints the worst gap between the measured frequencies and the MDP.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from envs.registry import layout_argument
from envs.warehouse import mdp as extract
from envs.warehouse.mdp_check import sample_transitions
from marl import gridworld
from marl.mdp import policy_iteration, value_iteration
from marl.valuemap import Panel, save_value_map

METHODS = {"vi": "value iteration", "pi": "policy iteration"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "world",
        help=f"a grid-world spec (.toml), a shipped world ({', '.join(gridworld.shipped_names())}), or 'warehouse'",
    )
    parser.add_argument("--method", choices=sorted(METHODS), default="vi", help="vi: value iteration (default); pi: policy iteration")
    parser.add_argument("--tol", type=float, default=1e-10, help="value iteration: proved bound on max|V - V*| (default 1e-10)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON instead of tables")
    parser.add_argument("--plot", metavar="FILE.png", default=None, help="write a value heat map with policy arrows")
    warehouse = parser.add_argument_group("warehouse only")
    warehouse.add_argument("--layout", default=None, help="warehouse layout: a built-in name (default garment) or a floor-plan file")
    warehouse.add_argument("--gamma", type=float, default=None, help="warehouse discount in [0, 1) (default 0.99)")
    warehouse.add_argument("--slip", type=float, default=None, help="warehouse slip to each side (default: the env's 0.1)")
    warehouse.add_argument("--no-plot", action="store_true", help="warehouse: do not write the value map")
    warehouse.add_argument("--check", type=int, default=0, metavar="N", help="warehouse: sample every (state, action) N times in the simulator")


def run(args: argparse.Namespace) -> int:
    if args.world == "warehouse":
        return _run_warehouse(args)
    for flag in ("layout", "gamma", "slip"):
        if getattr(args, flag) is not None:
            raise ValueError(f"--{flag}: only for 'marl solve warehouse'; a grid world sets it in its spec")
    if args.check or args.no_plot:
        raise ValueError("--check / --no-plot: only for 'marl solve warehouse'")
    world = gridworld.load(args.world)
    result = world.solve(args.method, tol=args.tol)
    values = world.grid([float(v) for v in result.V])
    policy = world.policy_grid(result.policy)
    if args.plot:
        terminals = {cell for cell in world.cells if world.is_terminal(cell)}
        grid = np.array([[np.nan if v is None else v for v in row] for row in values])
        title = f"{world.name}: V* and the optimal policy ({METHODS[args.method]}, gamma {world.gamma:g}, slip {world.slip:g})"
        save_value_map(args.plot, [Panel(title, world.plan, grid, policy, terminals)])
    if args.json:
        print(json.dumps({
            "world": world.name,
            "values": values,
            "policy": policy,
            "iterations": result.iterations,
            "method": args.method,
            "error_bound": result.error_bound,
            "gamma": world.gamma,
            "slip": world.slip,
            "q": _grid_q(world, result.Q),
        }))
        return 0
    arrows = _arrows()
    print(f"{world.name}: {world.description or 'grid world'}")
    print(f"solved by {METHODS[args.method]} in {result.iterations} {'sweeps' if args.method == 'vi' else 'policy evaluations'}; "
          f"max|V - V*| <= {result.error_bound:.1e}")
    print("\nvalues:")
    for r, row in enumerate(values):
        print(" ".join(f"{'#####':>8}" if v is None else f"{v:8.3f}" for v in row))
    print("\npolicy:")
    for r, row in enumerate(policy):
        marks = []
        for c, action in enumerate(row):
            ch = world.plan.rows[r][c]
            marks.append(ch if action is None else arrows[action])
        print(" ".join(marks))
    if args.plot:
        print(f"\nvalue map written to {args.plot}")
    return 0


def _arrows() -> dict[str, str]:
    encoding = getattr(sys.stdout, "encoding", None) or "ascii"
    try:
        "".join(gridworld.ARROWS.values()).encode(encoding)
        return gridworld.ARROWS
    except (UnicodeEncodeError, LookupError):
        return gridworld.ASCII_ARROWS


def _run_warehouse(args: argparse.Namespace) -> int:
    gamma = extract.DEFAULT_GAMMA if args.gamma is None else args.gamma
    kwargs = {"layout": layout_argument(args.layout or "garment")}  # a built-in name or a plan file
    if args.slip is not None:
        kwargs["slip"] = args.slip
    if args.check < 0:
        raise ValueError(f"--check: must be a non-negative number of samples, got {args.check}")
    wmdp = extract.extract(gamma=gamma, **kwargs)
    mdp = wmdp.mdp
    result = value_iteration(mdp, tol=args.tol) if args.method == "vi" else policy_iteration(mdp)
    cycle = extract.delivery_cycle(wmdp, result.policy)
    (start_cell, _), step_s = wmdp.label(wmdp.start_state), wmdp.config.step_seconds
    names = list(extract.ACTION_NAMES)
    empty_v, loaded_v = wmdp.grids(result.V)
    empty_a, loaded_a = (
        [[None if np.isnan(g[r, c]) else names[int(a[r, c])] for c in range(g.shape[1])] for r in range(g.shape[0])]
        for g, a in zip((empty_v, loaded_v), wmdp.grids(result.policy))
    )
    plot = None if args.no_plot else (args.plot or f"warehouse_{wmdp.plan.name}_values.png")
    if plot:
        save_value_map(plot, [
            Panel(f"{wmdp.plan.name}: V* of an empty robot (heading for Cutting)", wmdp.plan, empty_v, empty_a),
            Panel(f"{wmdp.plan.name}: V* of a loaded robot (heading for Makeup)", wmdp.plan, loaded_v, loaded_a),
        ], scale=44)
    best = extract.best_delivery_cycle(wmdp)
    check = None
    if args.check:
        check = sample_transitions(wmdp, samples=args.check, seed=0, progress=not args.json).compare(wmdp)
    if args.json:
        out = {
            "layout": wmdp.plan.name,
            "gamma": gamma,
            "slip": wmdp.config.slip,
            "method": args.method,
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
            "q": _warehouse_q(wmdp, result.Q),
            "average_reward": _average_reward_json(best, cycle),
        }
        if check is not None:
            out["check"] = {"samples": check.min_samples, "worst_gap": check.worst_gap, "worst_reward_gap": check.worst_reward_gap}
        print(json.dumps(out))
        return 0
    print(f"warehouse {wmdp.plan.name!r}, one robot: {mdp.n_states} states ({len(wmdp.cells)} cells x empty/loaded) x "
          f"{mdp.n_actions} actions; slip {wmdp.config.slip:g}, gamma {gamma:g}")
    print(f"solved by {METHODS[args.method]} in {result.iterations} {'sweeps' if args.method == 'vi' else 'policy evaluations'}; "
          f"max|V - V*| <= {result.error_bound:.1e}")
    print(f"V*(start {start_cell}, empty) = {result.V[wmdp.start_state]:.4f}")
    print(f"optimal expected delivery cycle: {cycle.cycle:.2f} steps ({cycle.cycle * step_s:.2f} s simulated, "
          f"{cycle.deliveries_per_100_steps:.2f} deliveries per 100 steps)")
    print(f"expected steps from the start to the first delivery: {cycle.first_delivery:.2f}")
    print(_average_reward_line(best, cycle))
    if check is not None:
        print(f"simulator check: {check.summary()}")
    if plot:
        print(f"value map written to {plot}")
    return 0


def _nulls(grid: np.ndarray) -> list[list]:
    return [[None if np.isnan(v) else float(v) for v in row] for row in grid]


# --- additions for issue 11 (Q-values in --json; the average-reward optimum) ------------------------


def _q_cell(names, row) -> dict:
    return {name: (float(q) if np.isfinite(q) else None) for name, q in zip(names, row)}


def _grid_q(world, Q: np.ndarray) -> list[list]:
    """Q per cell as {action: value} (null on walls and terminals, which have no actions)."""
    names = list(gridworld.ACTION_NAMES)
    return world.grid([None if world.is_terminal(cell) else _q_cell(names, Q[s]) for s, cell in enumerate(world.cells)])


def _warehouse_q(wmdp, Q: np.ndarray) -> dict:
    """Q per cell as {action: value}, for an empty and for a loaded robot (null on walls)."""
    names = list(wmdp.mdp.action_labels)
    out = {}
    for loaded, key in ((False, "empty"), (True, "loaded")):
        table = [[None] * wmdp.plan.width for _ in range(wmdp.plan.height)]
        for cell in wmdp.cells:
            table[cell[0]][cell[1]] = _q_cell(names, Q[wmdp.state(cell, loaded)])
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
